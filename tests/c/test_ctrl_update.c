/* test_ctrl_update.c - the controller core driven as a pure function, without any
 * backend: inputs in (what a read, a reset, the safety board and the observer
 * said), torque out; the same state and inputs give the same outputs. Also the
 * words of the safety events (rt_ctrl --strike prints them). */
#include <math.h>
#include <string.h>

#include "check.h"
#include "core/controller.h"
#include "fixture.h"

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;
static kdl_dyn *dyn;

static const double Q0[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };

static void init(ctrl *c, unsigned caps, int has_observer)
{
    char err[256];
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .caps = caps, .hw_name = "none",
                        .has_observer = has_observer, .dt = 0.002, .feedforward = 1 };
    CHECK(ctrl_init(c, &cfg, err, sizeof err) == 0, "ctrl_init: %s", err);
}

/* A good read at q (at rest), nothing else to say. */
static ctrl_inputs read_at(const double q[WAM_DOF])
{
    ctrl_inputs in;
    memset(&in, 0, sizeof in);
    in.read = HW_OK;
    memcpy(in.st.q, q, sizeof in.st.q);
    in.safety = HW_OK;
    return in;
}

static unsigned cycle(ctrl *c, const ctrl_inputs *in, ctrl_outputs *out)
{
    unsigned ev = ctrl_update(c, in, out);
    return ev | ctrl_written(c, HW_OK, "", in->now, NULL);
}

static ctrl_job job_at(const double q[WAM_DOF])
{
    ctrl_job j;
    memset(&j, 0, sizeof j);
    strcpy(j.id.session, "pure");
    j.id.sample_id = 5;
    memcpy(j.q_start, q, sizeof j.q_start);
    memcpy(j.q_hit, q, sizeof j.q_hit);
    j.q_hit[1] += 0.1;
    j.t_hit = 0.3;
    j.t_end = 0.4;
    j.n_basis = 5;
    return j;
}

static void test_hold(void)
{
    static ctrl c;
    ctrl_outputs out;
    init(&c, CTRL_CAP_TORQUE_OFF, 0);
    ctrl_inputs in = read_at(Q0);
    CHECK(cycle(&c, &in, &out) == 0, "no event");
    CHECK(c.mode == CTRL_HOLD && out.torque_enabled == 1, "first read -> HOLD, torque on");
    double g[WAM_DOF];
    CHECK(kdl_dyn_gravity(dyn, Q0, g) == 0, "gravity");
    for (int j = 0; j < WAM_DOF; j++)
        CHECK_NEAR(out.tau[j], g[j], 1e-9, "at rest on the pose: τ = G(q)");
    CHECK(c.cycles == 1 && fabs(c.t - 0.002) < 1e-12, "ctrl_written advanced the clock");

    /* Pure: the same state and inputs give the same torque. */
    static ctrl a, b;
    a = c;
    b = c;
    in.st.q[3] += 0.01;
    ctrl_outputs oa, ob;
    ctrl_update(&a, &in, &oa);
    ctrl_update(&b, &in, &ob);
    /* Compared field by field: struct padding is not part of a value (it differed under ASan). */
    CHECK(memcmp(oa.tau, ob.tau, sizeof oa.tau) == 0 && oa.torque_enabled == ob.torque_enabled, "same in, same out");
    CHECK(a.mode == b.mode && a.cycles == b.cycles && a.t == b.t && a.nodata == b.nodata
          && memcmp(a.tau_cmd, b.tau_cmd, sizeof a.tau_cmd) == 0 && memcmp(a.grav, b.grav, sizeof a.grav) == 0
          && memcmp(a.q_des, b.q_des, sizeof a.q_des) == 0 && memcmp(a.sat, b.sat, sizeof a.sat) == 0
          && a.safety_events_total == b.safety_events_total, "same in, same next state");
    CHECK(oa.tau[3] < g[3], "joint 4 pushed back towards the hold pose");
}

static void test_faults_from_inputs(void)
{
    static ctrl c;
    ctrl_outputs out;
    char why[256];
    init(&c, CTRL_CAP_TORQUE_OFF, 0);
    ctrl_inputs in = read_at(Q0);
    cycle(&c, &in, &out);

    in.safety = HW_DEACTIVATE;
    strcpy(in.safety_why, "safety board: E-stop");
    CHECK(cycle(&c, &in, &out) & CTRL_EV_FAULT, "the safety input faults");
    fault_format(&c.fault, why, sizeof why);
    CHECK(strcmp(why, "backend none: safety board: E-stop") == 0, "reason names the backend: %s", why);
    CHECK(c.mode == CTRL_FAULT && out.torque_enabled == 0, "torque-off backend: no torque in FAULT");

    init(&c, 0, 0);
    in = read_at(Q0);
    cycle(&c, &in, &out);
    in.read = HW_NODATA;
    unsigned ev = 0;
    for (int i = 0; i < HW_NODATA_LIMIT - 1; i++) ev |= cycle(&c, &in, &out);
    CHECK(!(ev & CTRL_EV_FAULT) && c.mode == CTRL_HOLD, "missing reads below the limit: no fault");
    CHECK(cycle(&c, &in, &out) & CTRL_EV_FAULT, "the limit-th missing read faults");
    CHECK(out.torque_enabled == 1, "gravity hold backend: damped hold in FAULT");

    in = read_at(Q0);
    in.read = HW_ERROR;
    strcpy(in.read_why, "bus gone");
    init(&c, 0, 0);
    cycle(&c, &in, &out);
    fault_format(&c.fault, why, sizeof why);
    CHECK(c.mode == CTRL_FAULT && strstr(why, "bus gone"), "a failed read: %s", why);
    CHECK(ctrl_written(&c, HW_ERROR, "late", 0, NULL) == 0, "a failed write in FAULT adds nothing");
}

/* A resettable backend: the core asks for the reset, the caller says how it went. */
static void test_reset_and_playback(void)
{
    static ctrl c;
    ctrl_outputs out;
    init(&c, CTRL_CAP_RESET, 1);
    ctrl_inputs in = read_at(Q0);
    cycle(&c, &in, &out);
    ctrl_job j = job_at(Q0);
    j.q_start[0] = 0.3;
    CHECK(ctrl_wants_begin(&c, HW_OK) == 0, "no job: no reset");
    CHECK(ctrl_start(&c, &j, 0) == 0, "start");
    CHECK(ctrl_wants_begin(&c, HW_OK) == 1, "PREPARE on a resettable backend: reset");
    CHECK(ctrl_wants_begin(&c, HW_ERROR) == 0, "not after a failed read");
    in.begun = 1;
    in.begin = HW_OK;
    memcpy(in.st_begun.q, j.q_start, sizeof in.st_begun.q);
    cycle(&c, &in, &out);
    CHECK(c.mode == CTRL_PLAYBACK && c.st.q[0] == 0.3, "playback from the reset state");

    /* After t_end the observer's outcome ends the job. */
    in = read_at(j.q_hit);
    unsigned ev = 0;
    for (int k = 0; k < 400 && !(ev & CTRL_EV_RESULT); k++) {
        in.has_outcome = c.t_roll > 0.45;
        in.outcome.done = in.has_outcome;
        in.outcome.reward = 1.5;
        ev |= cycle(&c, &in, &out);
    }
    CHECK(ev & CTRL_EV_RESULT, "a result");
    CHECK(c.result.status == JOB_OK && c.result.has_outcome && c.result.outcome.reward == 1.5,
          "OK with the observer's outcome");
    CHECK(c.t_roll > 0.45 && c.t_roll < 0.46, "ended when the outcome said done: %.4f", c.t_roll);
}

/* Saturation during a job: the result counts it by joint, and the words name the limit. */
static void test_safety_events(void)
{
    static ctrl c;
    ctrl_outputs out;
    init(&c, CTRL_CAP_TORQUE_OFF, 0);
    ctrl_inputs in = read_at(Q0);
    cycle(&c, &in, &out);
    ctrl_job j = job_at(Q0);
    ctrl_start(&c, &j, 0);
    /* The arm lags far behind on joint 2 for 3 playback cycles, twice: two spells
     * at torque_max. (No reset here: PREPARE first moves to q_start, ~3 s.) */
    unsigned ev = 0;
    int played = 0;
    for (int k = 0; k < 5000 && !(ev & CTRL_EV_RESULT); k++) {
        in = read_at(c.mode == CTRL_PLAYBACK ? c.q_des : Q0);
        if (c.mode == CTRL_PLAYBACK) {
            if ((played >= 20 && played < 23) || (played >= 30 && played < 33)) in.st.q[1] -= 0.5;
            played++;
        }
        ev |= cycle(&c, &in, &out);
    }
    CHECK(ev & CTRL_EV_RESULT, "a result");
    const ctrl_result *r = &c.result;
    CHECK(r->status == JOB_OK && r->safety_events == 2, "2 events, got %d (status %d)", r->safety_events, r->status);
    CHECK(r->sat_entries[1] == 2 && r->sat_cycles[1] == 6, "joint 2: 2 spells, 6 cycles (%d, %d)",
          r->sat_entries[1], r->sat_cycles[1]);
    char words[256];
    safety_events_format(r->safety_events, r->sat_entries, r->sat_cycles, words, sizeof words);
    CHECK(strcmp(words, "2 (torque limit: joint 2 for 6 cycles in 2 spells)") == 0, "words: %s", words);

    int32_t e[WAM_DOF] = { 0, 1, 0, 0, 0, 1, 0 }, cy[WAM_DOF] = { 0, 2, 0, 0, 0, 1, 0 };
    safety_events_format(2, e, cy, words, sizeof words);
    CHECK(strcmp(words, "2 (torque limit: joint 2 for 2 cycles; joint 6 for 1 cycle)") == 0, "words: %s", words);
    int32_t none[WAM_DOF] = { 0 };
    safety_events_format(0, none, none, words, sizeof words);
    CHECK(strcmp(words, "0") == 0, "none: %s", words);
    char tiny[8];
    int len = safety_events_format(2, e, cy, tiny, sizeof tiny);
    CHECK(len > (int)sizeof tiny && strlen(tiny) == sizeof tiny - 1, "cut to the buffer, full length returned");
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, &dyn, err, sizeof err) == 0, "%s", err);
    if (!dyn) return check_summary("test_ctrl_update");
    test_hold();
    test_faults_from_inputs();
    test_reset_and_playback();
    test_safety_events();
    fixture_free(dyn);
    return check_summary("test_ctrl_update");
}
