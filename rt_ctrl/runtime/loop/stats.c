/* SPDX-License-Identifier: MIT */
/* stats.c - lock-free µs histogram. */
#include "runtime/loop/stats.h"

void stats_init(stats_hist *h)
{
    for (int i = 0; i < STATS_BINS; i++) atomic_init(&h->bins[i], 0);
    atomic_init(&h->count, 0);
    atomic_init(&h->max_ns, 0);
}

void stats_add_ns(stats_hist *h, int64_t ns)
{
    if (ns < 0) ns = 0;
    int64_t us = ns / 1000;
    int bin = us >= STATS_BINS - 1 ? STATS_BINS - 1 : (int)us;
    atomic_fetch_add_explicit(&h->bins[bin], 1, memory_order_relaxed);
    atomic_fetch_add_explicit(&h->count, 1, memory_order_relaxed);
    /* Only the RT thread writes, so a plain compare is enough. */
    if ((uint64_t)ns > atomic_load_explicit(&h->max_ns, memory_order_relaxed))
        atomic_store_explicit(&h->max_ns, (uint64_t)ns, memory_order_relaxed);
}

uint64_t stats_count(stats_hist *h)
{
    return atomic_load_explicit(&h->count, memory_order_relaxed);
}

double stats_quantile_us(stats_hist *h, double q)
{
    /* Sum the bins themselves: count may run ahead of them by a sample or two. */
    uint64_t total = 0;
    for (int i = 0; i < STATS_BINS; i++)
        total += atomic_load_explicit(&h->bins[i], memory_order_relaxed);
    if (total == 0) return 0.0;
    uint64_t rank = (uint64_t)(q * (double)(total - 1)) + 1, acc = 0;
    for (int i = 0; i < STATS_BINS; i++) {
        acc += atomic_load_explicit(&h->bins[i], memory_order_relaxed);
        if (acc >= rank) return i == STATS_BINS - 1 ? stats_max_us(h) : i + 0.5;
    }
    return stats_max_us(h);
}

double stats_max_us(stats_hist *h)
{
    return (double)atomic_load_explicit(&h->max_ns, memory_order_relaxed) / 1000.0;
}
