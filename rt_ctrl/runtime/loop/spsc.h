/* SPDX-License-Identifier: MIT */
/* spsc.h - lock-free single-producer/single-consumer ring of fixed-size elements
 * (C11 atomics): the only channel between the RT thread and the non-RT thread.
 *
 * Storage is allocated once by spsc_init (non-RT); push/pop never allocate, never
 * block and never wait: push returns -1 when full (the producer drops or retries),
 * pop returns -1 when empty. head is written only by the producer, tail only by the
 * consumer; a release store publishes the element copy, an acquire load sees it.
 * Exactly one thread may push and exactly one (other or same) thread may pop.
 *
 * Example:
 *   spsc r; spsc_init(&r, 4, sizeof(int));       capacity rounded up to a power of 2
 *   int v = 7; spsc_push(&r, &v) -> 0;  spsc_pop(&r, &v) -> 0, v == 7;  spsc_pop -> -1
 */
#ifndef RT_SPSC_H
#define RT_SPSC_H

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    /* Separate cache lines so the two sides do not false-share. */
    _Alignas(64) atomic_size_t head;   /* next slot to write (producer) */
    _Alignas(64) atomic_size_t tail;   /* next slot to read (consumer) */
    _Alignas(64) size_t mask;          /* capacity − 1 */
    size_t elem_size;
    unsigned char *buf;
} spsc;

/* Allocate room for at least min_capacity elements (>= 1). Returns 0 or -1. */
static inline int spsc_init(spsc *r, size_t min_capacity, size_t elem_size)
{
    size_t cap = 1;
    while (cap < min_capacity) cap <<= 1;
    r->buf = calloc(cap, elem_size);
    if (!r->buf) return -1;
    /* Touch every page now so the RT side never takes a first-touch fault. */
    memset(r->buf, 0, cap * elem_size);
    r->mask = cap - 1;
    r->elem_size = elem_size;
    atomic_init(&r->head, 0);
    atomic_init(&r->tail, 0);
    return 0;
}

static inline void spsc_free(spsc *r) { free(r->buf); r->buf = NULL; }

static inline size_t spsc_capacity(const spsc *r) { return r->mask + 1; }

/* Producer: copy *elem in. Returns 0, or -1 if the ring is full. */
static inline int spsc_push(spsc *r, const void *elem)
{
    size_t h = atomic_load_explicit(&r->head, memory_order_relaxed);
    size_t t = atomic_load_explicit(&r->tail, memory_order_acquire);
    if (h - t > r->mask) return -1;
    memcpy(r->buf + (h & r->mask) * r->elem_size, elem, r->elem_size);
    atomic_store_explicit(&r->head, h + 1, memory_order_release);
    return 0;
}

/* Consumer: copy the oldest element out. Returns 0, or -1 if the ring is empty. */
static inline int spsc_pop(spsc *r, void *elem)
{
    size_t t = atomic_load_explicit(&r->tail, memory_order_relaxed);
    size_t h = atomic_load_explicit(&r->head, memory_order_acquire);
    if (h == t) return -1;
    memcpy(elem, r->buf + (t & r->mask) * r->elem_size, r->elem_size);
    atomic_store_explicit(&r->tail, t + 1, memory_order_release);
    return 0;
}

/* Either side: elements currently queued (a snapshot). */
static inline size_t spsc_count(spsc *r)
{
    size_t h = atomic_load_explicit(&r->head, memory_order_acquire);
    size_t t = atomic_load_explicit(&r->tail, memory_order_acquire);
    return h - t;
}

#endif
