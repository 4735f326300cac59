/* test_spsc.c - the lock-free SPSC ring (rt_ctrl/runtime/loop/spsc.h) and the µs histogram
 * (rt_ctrl/runtime/loop/stats.h): order, full/empty, wrap-around, and a two-thread run. */
#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>

#include "check.h"
#include "runtime/loop/spsc.h"
#include "runtime/loop/stats.h"

typedef struct { uint64_t seq; double payload[5]; } rec;

#define N_STRESS 2000000

static void *producer(void *arg)
{
    spsc *r = arg;
    rec x = { 0 };
    for (uint64_t i = 0; i < N_STRESS; i++) {
        x.seq = i;
        x.payload[0] = (double)i;
        x.payload[4] = -(double)i;
        /* Retry until the consumer drains; yield meanwhile: on a loaded host the two
         * threads may share one core, and a pure spin would burn whole time slices. */
        while (spsc_push(r, &x) != 0) sched_yield();
    }
    return NULL;
}

int main(void)
{
    spsc r;
    CHECK(spsc_init(&r, 3, sizeof(int)) == 0, "init");
    CHECK(spsc_capacity(&r) == 4, "capacity rounded up to 4, got %zu", spsc_capacity(&r));
    int v = 0;
    CHECK(spsc_pop(&r, &v) == -1, "empty pop fails");
    for (int i = 0; i < 4; i++) CHECK(spsc_push(&r, &i) == 0, "push %d", i);
    int extra = 9;
    CHECK(spsc_push(&r, &extra) == -1, "push into a full ring fails");
    CHECK(spsc_count(&r) == 4, "count 4");
    for (int i = 0; i < 4; i++) {
        CHECK(spsc_pop(&r, &v) == 0 && v == i, "FIFO order: %d", v);
    }
    CHECK(spsc_pop(&r, &v) == -1, "empty again");
    /* Wrap-around many times. */
    int ok = 1;
    for (int i = 0; i < 1000; i++) {
        int a = i, b = -1, c = 2 * i, d = -1;
        ok &= spsc_push(&r, &a) == 0 && spsc_push(&r, &c) == 0;
        ok &= spsc_pop(&r, &b) == 0 && spsc_pop(&r, &d) == 0 && b == a && d == c;
    }
    CHECK(ok, "wrap-around keeps order");
    spsc_free(&r);

    /* One producer thread, this thread consumes: every record once, in order. */
    spsc s;
    CHECK(spsc_init(&s, 64, sizeof(rec)) == 0, "init stress");
    pthread_t th;
    pthread_create(&th, NULL, producer, &s);
    uint64_t expect = 0;
    int in_order = 1, intact = 1;
    rec x;
    while (expect < N_STRESS) {
        if (spsc_pop(&s, &x) != 0) { sched_yield(); continue; }
        if (x.seq != expect) in_order = 0;
        if (x.payload[0] != (double)x.seq || x.payload[4] != -(double)x.seq) intact = 0;
        expect++;
    }
    pthread_join(th, NULL);
    CHECK(in_order, "two threads: all %d records in order", N_STRESS);
    CHECK(intact, "two threads: records intact");
    CHECK(spsc_pop(&s, &x) == -1, "nothing extra");
    spsc_free(&s);

    /* Histogram: 1 µs bins, bin-centre quantiles, exact max. */
    static stats_hist h;
    stats_init(&h);
    CHECK(stats_quantile_us(&h, 0.5) == 0.0, "empty histogram -> 0");
    stats_add_ns(&h, 3200);
    stats_add_ns(&h, 5000);
    stats_add_ns(&h, 900000);
    CHECK_NEAR(stats_quantile_us(&h, 0.5), 5.5, 1e-12, "median is the middle sample's bin");
    CHECK_NEAR(stats_quantile_us(&h, 0.0), 3.5, 1e-12, "min bin");
    CHECK_NEAR(stats_quantile_us(&h, 1.0), 900.5, 1e-12, "max bin");
    CHECK_NEAR(stats_max_us(&h), 900.0, 1e-12, "exact max");
    for (int i = 0; i < 97; i++) stats_add_ns(&h, 10000);
    CHECK(stats_count(&h) == 100, "count");
    CHECK_NEAR(stats_quantile_us(&h, 0.99), 10.5, 1e-12, "p99 of 100 samples");
    stats_add_ns(&h, 60LL * 1000 * 1000 * 1000);   /* beyond the last bin */
    CHECK_NEAR(stats_quantile_us(&h, 1.0), 60e6, 1e-3, "overflow bin reports the max");
    stats_add_ns(&h, -5);
    CHECK(stats_count(&h) == 102, "negative clamps into bin 0");
    return check_summary("test_spsc");
}
