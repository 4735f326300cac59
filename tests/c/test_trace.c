/* test_trace.c - the full-rate trace recorder (rt_ctrl --trace): one sample per cycle,
 * cut at its capacity, handed over at the result, two buffers, a rollout without a free
 * buffer counted and not traced, a scene from the observer. */
#include <string.h>

#include "check.h"
#include "runtime/loop/trace.h"

static ctrl c;
static double t_scene;

static int scene(rollout_observer *o, double r[3], double n[3], double s[3])
{
    (void)o;
    r[0] = 2.0 * t_scene; r[1] = 0; r[2] = 1;   /* moving at 2 m/s in x */
    n[0] = 0; n[1] = 0; n[2] = 1;
    s[0] = 5; s[1] = 0; s[2] = 2;
    return 0;
}

static int outcome(rollout_observer *o, rollout_outcome *out)
{
    (void)o;
    memset(out, 0, sizeof *out);
    out->hit = t_scene >= 0.0055;
    return 0;
}

int main(void)
{
    static trace_rec tr;
    CHECK(trace_init(&tr, 5, 0.002) == 0, "init");
    job_id a = { .session = "s", .sample_id = 1 }, b = { .session = "s", .sample_id = 2 },
           d = { .session = "s", .sample_id = 3 };
    rollout_observer obs = { .name = "test", .outcome = outcome, .scene = scene };
    c.mode = CTRL_PLAYBACK;
    c.has_job = 1;
    trace_begin(&tr, &a);
    for (int k = 0; k < 7; k++) {
        c.t_roll = 0.002 * (k + 1);
        t_scene = c.t_roll;
        c.q_des[2] = 0.1 * k;
        c.tau_cmd[6] = -1.0 * k;
        trace_sample(&tr, &c, &obs);
    }
    ctrl_result r = { .id = a, .status = JOB_OK };
    CHECK(trace_ready(&tr, &a) == NULL, "not ready before its result");
    trace_end(&tr, &r);
    rollout_trace *t = trace_ready(&tr, &a);
    CHECK(t != NULL, "ready after its result");
    if (t) {
        CHECK(t->n == 5 && t->truncated, "cut at the capacity: n %ld truncated %d", t->n, t->truncated);
        CHECK(t->q_des[4][2] == 0.4 && t->tau_cmd[3][6] == -3.0, "one sample per cycle, in order");
        CHECK(t->rows[2][4][2] == 0.4 && t->rows[9][0][0] == 5.0, "row pointers into the arrays");
        CHECK(t->has_scene && t->racket_vel[0][0] == 0.0, "scene; first velocity 0");
        CHECK_NEAR(t->racket_vel[3][0], 2.0, 1e-9, "racket velocity by finite difference");
        CHECK(t->contact_index == 2, "contact at the first cycle the observer saw the hit: %d", t->contact_index);
    }
    /* the second buffer is free while the first waits for the publisher */
    trace_begin(&tr, &b);
    trace_sample(&tr, &c, &obs);
    r.id = b;
    trace_end(&tr, &r);
    trace_begin(&tr, &d);   /* both buffers unpublished: not traced */
    trace_sample(&tr, &c, &obs);
    r.id = d;
    trace_end(&tr, &r);
    CHECK(atomic_load(&tr.skipped) == 1, "a rollout without a free buffer is counted");
    CHECK(trace_ready(&tr, &d) == NULL && trace_ready(&tr, &b) != NULL, "only the traced ones are ready");
    trace_release(trace_ready(&tr, &a));
    trace_begin(&tr, &d);
    CHECK(tr.active >= 0, "a released buffer is used again");
    trace_free(&tr);
    return check_summary("test_trace");
}
