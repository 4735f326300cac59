/* test_margin.c - an accepted sample does not trip the run-time limits in the sim.
 *
 * 40 aggressive strikes (fixed seed: fast hits near the velocity limits, wide
 * poses, large forcing weights) are validated and every accepted one is played on
 * the simulated arm through ctrl_io_cycle. With the configured validation margins
 * ([limits] validation_margin, validation_position_margin) none may fault on a
 * position or velocity limit. The same samples checked against the bare limits
 * (margin 1, 0 rad: the old validation) let some through that then fault, which
 * is what the margins are for. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "core/controller.h"
#include "fixture.h"
#include "hw/sim/backend_sim.h"
#include "runtime/loop/ctrl_io.h"
#include "runtime/wire/validate.h"

#ifndef N_SAMPLES
#define N_SAMPLES 40
#endif
#define SEED 20261214u

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;

/* xorshift64*: a fixed, portable sequence. */
static uint64_t rng = SEED;
static double urand(void)
{
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return (double)((rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
static double uni(double a, double b) { return a + (b - a) * urand(); }

/* Around the strike of test_tracking.c, made aggressive: hitting speeds up to 3.5
 * times its own (near the velocity limits), poses moved by up to 0.3 rad, strong
 * forcing weights. */
static const double Q_START[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
static const double Q_HIT[WAM_DOF] = { 0.6, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
static const double QD_HIT[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };

static void make_sample(ctrl_job *j, int k)
{
    memset(j, 0, sizeof *j);
    snprintf(j->id.session, sizeof j->id.session, "margin");
    j->id.sample_id = k;
    j->noise_seed = (uint64_t)k + 1;
    double speed = uni(0.5, 1.0);          /* fraction of the velocity limits at the hit */
    for (int i = 0; i < WAM_DOF; i++) {
        j->q_start[i] = Q_START[i] + uni(-0.2, 0.2);
        j->q_hit[i] = Q_HIT[i] + uni(-0.2, 0.2);
        j->qd_hit[i] = (QD_HIT[i] > 0 ? 1.0 : -1.0) * speed * uni(0.9, 1.0) * robot.vel_max[i];
    }
    j->t_hit = uni(0.35, 0.6);
    j->t_end = j->t_hit + uni(0.1, 0.3);
    j->n_basis = task.dmp_n_basis;
    for (int i = 0; i < WAM_DOF * j->n_basis; i++) j->weights[i] = uni(-1.0, 1.0);
}

/* Play one job on a fresh sim; returns the fault kind (FAULT_NONE if it ran). */
static double worst_meas, worst_des;   /* max |qd| / vel_max over the accepted runs */

static int play(const ctrl_job *job, char *why, size_t n)
{
    char err[256];
    double dt = 0.002;
    kdl_dyn *dyn = kdl_dyn_create(&robot, &tool, err, sizeof err);
    rollout_observer *obs = NULL;
    hw_backend *hw = backend_sim_create(&robot, &tool, &task, dt, &obs, err, sizeof err);
    static ctrl c;
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .dt = dt, .feedforward = 1 };
    if (hw) ctrl_io_configure(&cfg, hw, obs);
    const ctrl_io io = { .c = &c, .hw = hw, .obs = obs };
    int kind = -1;
    if (!dyn || !hw || ctrl_init(&c, &cfg, err, sizeof err) != 0) {
        snprintf(why, n, "setup: %s", err);
        goto out;
    }
    for (int i = 0; i < 5; i++) ctrl_io_cycle(&io, 0);
    ctrl_job j = *job;
    ctrl_start(&c, &j, 0);
    kind = FAULT_NONE;
    why[0] = '\0';
    for (long k = 0; k < 6 * 500; k++) {
        unsigned ev = ctrl_io_cycle(&io, 0);
        if (c.mode == CTRL_PLAYBACK)
            for (int q = 0; q < WAM_DOF; q++) {
                worst_meas = fmax(worst_meas, fabs(c.st.qd[q]) / robot.vel_max[q]);
                worst_des = fmax(worst_des, fabs(c.qd_des[q]) / robot.vel_max[q]);
            }
        if (ev & CTRL_EV_FAULT) {
            kind = c.fault.kind;
            fault_format(&c.fault, why, n);
            break;
        }
        if (ev & CTRL_EV_RESULT) break;
    }
out:
    hw_backend_destroy(hw);
    kdl_dyn_destroy(dyn);
    return kind;
}

typedef struct { int accepted, faulted_limit, faulted_other; } tally;

static tally run_all(double margin, double pmargin, const char *label)
{
    tally t = { 0, 0, 0 };
    wam_robot_params r = robot;
    r.validation_margin = margin;
    r.validation_position_margin = pmargin;
    validate_ctx v = { .robot = &r, .task = &task, .dt = 0.002 };
    rng = SEED;
    worst_meas = worst_des = 0;
    for (int k = 0; k < N_SAMPLES; k++) {
        static ctrl_job job;
        char reason[512];
        make_sample(&job, k);
        if (validate_trajectory(&v, &job, reason, sizeof reason) != 0) {
            if (getenv("MARGIN_VERBOSE")) printf("test_margin: %s: sample %d rejected: %s\n", label, k, reason);
            continue;
        }
        t.accepted++;
        char why[512];
        int kind = play(&job, why, sizeof why);
        if (kind == FAULT_POS_LIMIT || kind == FAULT_VEL_LIMIT) {
            t.faulted_limit++;
            printf("test_margin: %s: sample %d accepted, then faulted: %s\n", label, k, why);
        } else if (kind != FAULT_NONE) {
            t.faulted_other++;
            printf("test_margin: %s: sample %d accepted, then faulted (other): %s\n", label, k, why);
        }
    }
    printf("test_margin: %s: %d of %d accepted, %d faulted on a limit, %d otherwise; "
           "largest |qd|/velocity_max planned %.3f, measured %.3f\n", label, t.accepted,
           N_SAMPLES, t.faulted_limit, t.faulted_other, worst_des, worst_meas);
    return t;
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, NULL, err, sizeof err) == 0, "%s", err);
    CHECK(robot.validation_margin == 0.9 && robot.validation_position_margin == 0.05,
          "config margins %g %g", robot.validation_margin, robot.validation_position_margin);

    double vm = getenv("VM") ? atof(getenv("VM")) : robot.validation_margin;
    tally m = run_all(vm, robot.validation_position_margin, "with margins");
    CHECK(m.accepted >= 5, "enough samples accepted to mean something: %d", m.accepted);
    CHECK(m.faulted_limit == 0, "no accepted sample faults on a limit: %d did", m.faulted_limit);
    CHECK(m.faulted_other == 0, "no accepted sample faults at all: %d did", m.faulted_other);

    tally bare = run_all(1.0, 0.0, "bare limits");
    CHECK(bare.accepted > m.accepted && bare.faulted_limit > 0,
          "the bare limits let samples through that fault (%d accepted, %d faulted)",
          bare.accepted, bare.faulted_limit);
    return check_summary("test_margin");
}
