/* test_safety.c - every per-cycle limit and non-finite value faults with the expected
 * reason; saturation is an event, not a fault; the safe state per backend kind. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "core/controller.h"
#include "fake_backend.h"
#include "fixture.h"
#include "runtime/loop/ctrl_io.h"

/* The controller c cycled against the fake f (read -> ctrl_update -> write). */
#define IO(cp, fp) (&(ctrl_io){ .c = (cp), .hw = &(fp)->base, .obs = fake_observer(fp) })

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;
static kdl_dyn *dyn;

static const double Q0[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };

static void setup(ctrl *c, fake_backend *f, int resettable)
{
    char err[256];
    fake_init(f, resettable, Q0);
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .dt = 0.002, .feedforward = 1 };
    ctrl_io_configure(&cfg, &f->base, fake_observer(f));
    CHECK(ctrl_init(c, &cfg, err, sizeof err) == 0, "ctrl_init: %s", err);
    ctrl_io_cycle(IO(c, f), 0.0);   /* idle -> hold */
}

static void expect_fault(ctrl *c, unsigned ev, const char *needle)
{
    char reason[256];
    fault_format(&c->fault, reason, sizeof reason);
    CHECK(ev & CTRL_EV_FAULT, "fault event (%s)", needle);
    CHECK(c->mode == CTRL_FAULT, "mode FAULT (%s)", needle);
    CHECK(strstr(reason, needle) != NULL, "reason '%s' contains '%s'", reason, needle);
}

static void test_limits(void)
{
    static ctrl c;
    static fake_backend f;

    setup(&c, &f, 1);
    CHECK(c.mode == CTRL_HOLD, "first read -> HOLD");
    CHECK(f.enabled == 1, "torque enabled in hold");
    f.st.q[3] = 3.05;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 4 position 3.050000 rad outside soft limits [-0.800000, 3.000000]");

    setup(&c, &f, 1);
    f.st.q[0] = -2.6;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 1 position -2.600000 rad outside soft limits [-2.500000, 2.500000]");

    setup(&c, &f, 1);
    f.st.qd[1] = -3.2;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 2 velocity -3.200000 rad/s exceeds limit 3.000000");

    setup(&c, &f, 1);
    f.st.qd[6] = 25.5;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 7 velocity 25.500000 rad/s exceeds limit 25.000000");

    setup(&c, &f, 1);
    f.st.q[2] = NAN;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 3 measured position is non-finite (nan)");
    CHECK(f.enabled == 0, "non-finite q: no torque at all, even on the sim");

    setup(&c, &f, 1);
    f.st.qd[4] = INFINITY;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 5 measured velocity is non-finite (inf)");

    setup(&c, &f, 1);
    f.st.tau_meas[5] = NAN;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 6 measured torque is non-finite (nan)");

    /* A non-finite computed torque (here: a broken gain). */
    setup(&c, &f, 1);
    c.kp[1] = NAN;
    f.st.q[1] += 0.01;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 2 commanded torque is non-finite (nan)");

    /* Backend failures. */
    setup(&c, &f, 1);
    f.read_rc = HW_ERROR;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "backend fake: fake read failed");

    setup(&c, &f, 1);
    f.write_rc = HW_DEACTIVATE;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "backend fake: fake write failed");

    setup(&c, &f, 0);
    f.safety_rc = HW_ERROR;
    strcpy(f.safety_reason, "safety board: velocity fault");
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "backend fake: safety board: velocity fault");

    setup(&c, &f, 1);
    f.read_rc = HW_NODATA;
    unsigned ev = 0;
    for (int i = 0; i < HW_NODATA_LIMIT - 1; i++) ev |= ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(!(ev & CTRL_EV_FAULT) && c.mode == CTRL_HOLD, "a few NODATA reads are tolerated");
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "no data for 10 consecutive cycles");
}

static void test_saturation(void)
{
    static ctrl c;
    static fake_backend f;
    setup(&c, &f, 1);
    /* 0.2 rad error on J1 at kp 900 = 180 N·m > 70: saturates, counted once. */
    f.st.q[0] = Q0[0] - 0.2;
    unsigned ev = ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(!(ev & CTRL_EV_FAULT) && c.mode == CTRL_HOLD, "saturation is not a fault");
    CHECK_NEAR(f.tau[0], robot.torque_max[0], 1e-12, "J1 torque clipped to +torque_max");
    CHECK(c.safety_events_total == 1, "one safety event, got %ld", c.safety_events_total);
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.safety_events_total == 1, "staying saturated is the same event");
    f.st.q[0] = Q0[0];
    ctrl_io_cycle(IO(&c, &f), 0);
    f.st.q[0] = Q0[0] + 0.2;
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK_NEAR(f.tau[0], -robot.torque_max[0], 1e-12, "clipped to -torque_max");
    CHECK(c.safety_events_total == 2, "re-entering saturation is a new event");
    for (int j = 0; j < WAM_DOF; j++)
        CHECK(fabs(f.tau[j]) <= robot.torque_max[j], "joint %d within torque_max", j + 1);
}

static void test_safe_states(void)
{
    static ctrl c;
    static fake_backend f;
    /* sim-like: damped gravity hold, torque on. */
    setup(&c, &f, 1);
    f.st.qd[1] = 3.5;
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_FAULT, "fault");
    f.st.qd[1] = 1.0;
    ctrl_io_cycle(IO(&c, &f), 0);
    double g[WAM_DOF];
    kdl_dyn_gravity(dyn, f.st.q, g);
    CHECK(f.enabled == 1, "sim safe state keeps torque on");
    CHECK_NEAR(f.tau[1], g[1] - robot.fault_kd[1] * 1.0, 1e-9, "tau = G - fault_kd qd");
    CHECK(c.mode == CTRL_FAULT, "fault latches until a new job");

    /* CAN-like: torque off. */
    setup(&c, &f, 0);
    f.st.qd[1] = 3.5;
    ctrl_io_cycle(IO(&c, &f), 0);
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_FAULT && f.enabled == 0, "torque-off backend: no torque in fault");
    for (int j = 0; j < WAM_DOF; j++) CHECK_NEAR(f.tau[j], 0, 0, "zero torque");
}

/* Start-up at the home pose, which lies outside the soft range (q2 = -2.0 < -1.9,
 * q4 = 3.13 > 3.0): holding it is fine, moving further out is not. */
static void test_startup_outside_soft(void)
{
    static ctrl c;
    static fake_backend f;
    char err[256];
    fake_init(&f, 1, robot.home_q);
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .dt = 0.002, .feedforward = 1 };
    ctrl_io_configure(&cfg, &f.base, fake_observer(&f));
    ctrl_init(&c, &cfg, err, sizeof err);
    for (int i = 0; i < 10; i++) ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_HOLD, "holding the home pose is not a fault");
    f.st.q[3] = 3.19;   /* beyond home + 0.05 margin */
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 4 position 3.190000 rad outside soft limits [-0.800000, 3.180000]");
    /* Joints inside the soft range keep their soft limits. */
    fake_init(&f, 1, robot.home_q);
    ctrl_init(&c, &cfg, err, sizeof err);
    ctrl_io_cycle(IO(&c, &f), 0);
    f.st.q[0] = 2.51;
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "joint 1 position 2.510000 rad outside soft limits [-2.500000, 2.500000]");
}

static ctrl_job small_job(void)
{
    ctrl_job j;
    memset(&j, 0, sizeof j);
    strcpy(j.id.session, "s");
    j.id.sample_id = 42;
    memcpy(j.q_start, Q0, sizeof j.q_start);
    memcpy(j.q_hit, Q0, sizeof j.q_hit);
    j.q_hit[0] += 0.2;
    j.t_hit = 0.3;
    j.t_end = 0.4;
    j.n_basis = 5;
    return j;
}

static void test_fault_during_job(void)
{
    static ctrl c;
    static fake_backend f;
    setup(&c, &f, 1);
    ctrl_job j = small_job();
    CHECK(ctrl_start(&c, &j, 0) == 0, "start");
    CHECK(ctrl_start(&c, &j, 0) == -1, "a second job is refused while busy");
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_PLAYBACK && f.begins == 1, "sim reset then playback");
    f.st.qd[0] = 2.5;
    unsigned ev = ctrl_io_cycle(IO(&c, &f), 0);
    CHECK((ev & CTRL_EV_RESULT) && (ev & CTRL_EV_FAULT), "fault ends the job with a result");
    CHECK(c.result.status == JOB_FAULT && c.result.id.sample_id == 42, "result FAULT for sample 42");
    char reason[256];
    fault_format(&c.result.fault, reason, sizeof reason);
    CHECK(strstr(reason, "joint 1 velocity 2.500000") != NULL, "result reason: %s", reason);
    CHECK(!ctrl_busy(&c), "free again");

    /* sim: the next job resets the plant and clears the fault. */
    f.st.qd[0] = 0;
    CHECK(ctrl_start(&c, &j, 0) == 0, "new job accepted in fault on a resettable backend");
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_PLAYBACK && c.fault.kind == FAULT_NONE, "fault cleared by the reset");

    /* CAN-like: the fault latches and a job is refused with a FAULT result. */
    setup(&c, &f, 0);
    f.st.q[0] = 2.6;
    ctrl_io_cycle(IO(&c, &f), 0);
    f.st.q[0] = Q0[0];
    CHECK(ctrl_start(&c, &j, 0) == CTRL_EV_RESULT, "refused at once");
    CHECK(c.result.status == JOB_FAULT && c.result.abort_why == ABORT_IN_FAULT, "refused: in fault");
    CHECK(!ctrl_busy(&c) && c.mode == CTRL_FAULT, "still in fault, not busy");

    /* Abort (shutdown) of a running job. */
    setup(&c, &f, 1);
    ctrl_start(&c, &j, 0);
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(ctrl_io_abort(IO(&c, &f), 1.0) == CTRL_EV_RESULT && c.result.status == JOB_ABORTED, "abort -> ABORTED");
    CHECK(ctrl_io_abort(IO(&c, &f), 1.0) == 0, "nothing to abort");
}

/* A latched fault on a backend that can re-arm (CAN) is cleared by ctrl_io_reactivate
 * without a restart: IDLE, then HOLD at the pose of the next read; jobs run again.
 * Refused (controller unchanged) when not in fault, on a backend that cannot, or
 * when the backend's reactivate fails. */
static void test_reactivate(void)
{
    static ctrl c;
    static fake_backend f;
    char err[256];

    setup(&c, &f, 0);
    CHECK(ctrl_io_reactivate(IO(&c, &f), err, sizeof err) == -1 && strstr(err, "not in fault"),
          "nothing to clear in HOLD: %s", err);
    CHECK(c.mode == CTRL_HOLD && f.reactivations == 0, "HOLD untouched");

    f.safety_rc = HW_DEACTIVATE;
    snprintf(f.safety_reason, sizeof f.safety_reason, "safety board: E-stop");
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "E-stop");
    ctrl_job j = small_job();
    CHECK(ctrl_start(&c, &j, 0) == CTRL_EV_RESULT && c.result.status == JOB_FAULT,
          "latched: a job is refused");

    f.reactivate_rc = -1;
    CHECK(ctrl_io_reactivate(IO(&c, &f), err, sizeof err) == -1 && strstr(err, "fake reactivate failed"),
          "a failed reactivate is reported: %s", err);
    CHECK(c.mode == CTRL_FAULT && c.fault.kind != FAULT_NONE, "still in fault after a failed reactivate");

    f.reactivate_rc = 0;
    CHECK(ctrl_io_reactivate(IO(&c, &f), err, sizeof err) == 0, "reactivate: %s", err);
    CHECK(c.mode == CTRL_IDLE && c.fault.kind == FAULT_NONE && f.reactivations == 1, "fault cleared, IDLE");
    f.st.q[1] += 0.1;   /* the arm sagged while torque was off */
    ctrl_io_cycle(IO(&c, &f), 0);
    CHECK(c.mode == CTRL_HOLD && f.enabled == 1, "next read: HOLD, torque on");
    CHECK(fabs(c.q_hold[1] - (Q0[1] + 0.1)) < 1e-12, "holds where the arm is now");
    CHECK(ctrl_start(&c, &j, 0) == 0, "a job runs again");

    /* A sim-like backend cannot (and need not: each rollout resets the plant). */
    setup(&c, &f, 1);
    f.safety_rc = HW_ERROR;
    snprintf(f.safety_reason, sizeof f.safety_reason, "broken");
    expect_fault(&c, ctrl_io_cycle(IO(&c, &f), 0), "broken");
    CHECK(ctrl_io_reactivate(IO(&c, &f), err, sizeof err) == -1 && strstr(err, "cannot be re-activated"),
          "sim-like: refused: %s", err);
    CHECK(c.mode == CTRL_FAULT, "sim-like: still in fault");
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, &dyn, err, sizeof err) == 0, "%s", err);
    if (!dyn) return check_summary("test_safety");
    test_limits();
    test_saturation();
    test_safe_states();
    test_startup_outside_soft();
    test_fault_during_job();
    test_reactivate();
    fixture_free(dyn);
    return check_summary("test_safety");
}
