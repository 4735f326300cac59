/* SPDX-License-Identifier: MIT */
/* stats.h - a µs histogram the RT thread fills and the non-RT thread reads
 * (relaxed atomics per bin: no locks, a reader sees a slightly stale but valid
 * picture). Bins are 1 µs wide up to STATS_BINS−1 µs; the last bin collects
 * everything beyond. The exact maximum is kept separately in ns.
 *
 * Example: add 3.2, 5.0, 900.0 µs -> median 5.5 (bin centre), max 900.0. */
#ifndef RT_STATS_H
#define RT_STATS_H

#include <stdatomic.h>
#include <stdint.h>

#define STATS_BINS 20000

typedef struct {
    atomic_uint_least32_t bins[STATS_BINS];
    atomic_uint_least64_t count;
    atomic_uint_least64_t max_ns;
} stats_hist;

void stats_init(stats_hist *h);

/* RT side: add one sample (ns). */
void stats_add_ns(stats_hist *h, int64_t ns);

/* Reader side: quantile q in [0, 1] in µs (bin centre; 0 if empty). */
double stats_quantile_us(stats_hist *h, double q);
double stats_max_us(stats_hist *h);
uint64_t stats_count(stats_hist *h);

#endif
