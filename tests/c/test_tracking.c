/* test_tracking.c - a DMP strike played on the simulated arm (sim backend, racket,
 * default damping/friction) through the controller's per-cycle function, stepped by
 * hand: tracked within the tolerances stated in docs/rt_ctrl.md. Also checks that
 * the rollout ends with one OK result carrying the sim outcome, and that the
 * inverse-dynamics feedforward helps. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "core/controller.h"
#include "fixture.h"
#include "hw/sim/backend_sim.h"
#include "runtime/loop/ctrl_io.h"

/* Stated tolerances (docs/rt_ctrl.md "Tracking"). */
#define TRACK_RMS_TOL 0.010   /* rad, RMS over joints and playback cycles */
#define TRACK_MAX_TOL 0.030   /* rad, max over joints and playback cycles */

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;

static const double Q_START[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
static const double Q_HIT[WAM_DOF] = { 0.6, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
static const double QD_HIT[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };

typedef struct { double rms, max; int status; long cycles; ctrl_result res; } run_stats;

static run_stats run(int feedforward, const double *weights)
{
    char err[256];
    run_stats rs = { 0 };
    double dt = 0.002;
    kdl_dyn *dyn = kdl_dyn_create(&robot, &tool, err, sizeof err);
    rollout_observer *obs = NULL;
    hw_backend *hw = backend_sim_create(&robot, &tool, &task, dt, &obs, err, sizeof err);
    CHECK(dyn && hw, "create: %s", err);
    if (!dyn || !hw) return rs;
    static ctrl c;
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .dt = dt, .feedforward = feedforward };
    ctrl_io_configure(&cfg, hw, obs);
    const ctrl_io io = { .c = &c, .hw = hw, .obs = obs };
    CHECK(ctrl_init(&c, &cfg, err, sizeof err) == 0, "%s", err);
    for (int i = 0; i < 5; i++) ctrl_io_cycle(&io, 0);   /* hold at home */
    char why0[256];
    fault_format(&c.fault, why0, sizeof why0);
    CHECK(c.mode == CTRL_HOLD, "hold at start-up (mode %d: %s)", c.mode, why0);

    ctrl_job j;
    memset(&j, 0, sizeof j);
    strcpy(j.id.session, "track");
    j.id.sample_id = 7;
    j.noise_seed = 1;
    memcpy(j.q_start, Q_START, sizeof j.q_start);
    memcpy(j.q_hit, Q_HIT, sizeof j.q_hit);
    memcpy(j.qd_hit, QD_HIT, sizeof j.qd_hit);
    j.t_hit = 0.5;
    j.t_end = 0.8;
    j.n_basis = task.dmp_n_basis;
    if (weights) memcpy(j.weights, weights, sizeof(double) * WAM_DOF * (size_t)j.n_basis);
    CHECK(ctrl_start(&c, &j, 0) == 0, "start");

    double sum2 = 0;
    long n = 0, results = 0;
    for (long k = 0; k < 5 * 500 + 100; k++) {
        unsigned ev = ctrl_io_cycle(&io, 0);
        /* Playback cycles with the trajectory still moving (not the final hold). */
        if (c.mode == CTRL_PLAYBACK && !c.post_hold) {
            for (int q = 0; q < WAM_DOF; q++) {
                double e = c.q_des[q] - c.st.q[q];
                sum2 += e * e;
                rs.max = fmax(rs.max, fabs(e));
            }
            n++;
        }
        if (ev & CTRL_EV_RESULT) { results++; rs.res = c.result; }
        if (ev & CTRL_EV_FAULT) {
            char why[256];
            fault_format(&c.fault, why, sizeof why);
            CHECK(0, "unexpected fault: %s", why);
            break;
        }
        if (!ctrl_busy(&c) && results) break;
    }
    rs.rms = n ? sqrt(sum2 / (double)(n * WAM_DOF)) : INFINITY;
    rs.cycles = n;
    rs.status = results == 1 ? rs.res.status : -1;
    CHECK(results == 1, "exactly one result, got %ld", results);
    CHECK(c.mode == CTRL_HOLD, "back to hold after the rollout");
    hw_backend_destroy(hw);
    kdl_dyn_destroy(dyn);
    return rs;
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, NULL, err, sizeof err) == 0, "%s", err);

    run_stats ff = run(1, NULL);
    printf("test_tracking: feedforward: RMS %.4f rad, max %.4f rad over %ld cycles\n",
           ff.rms, ff.max, ff.cycles);
    CHECK(ff.status == JOB_OK, "result OK, got %d", ff.status);
    CHECK(ff.cycles == lround(0.8 / 0.002) + 1, "playback cycles %ld", ff.cycles);
    CHECK(ff.rms < TRACK_RMS_TOL, "RMS %.4f < %.3f rad", ff.rms, TRACK_RMS_TOL);
    CHECK(ff.max < TRACK_MAX_TOL, "max %.4f < %.3f rad", ff.max, TRACK_MAX_TOL);
    CHECK_NEAR(ff.res.max_tracking_error, ff.max, 1e-12, "result max_tracking_error");
    CHECK(ff.res.has_outcome, "sim outcome in the result");
    CHECK(ff.res.outcome.done || ff.res.sim_time >= task.rollout_max_time - 0.01,
          "held until the shuttle landed or max_time (sim_time %.3f)", ff.res.sim_time);
    CHECK(ff.res.sim_time >= 0.8, "rollout time covers the playback");

    printf("test_tracking: rollout sim_time %.3f s, outcome done %d hit %d landing_x %.2f reward %.3f\n", ff.res.sim_time, ff.res.outcome.done, ff.res.outcome.hit, ff.res.outcome.landing_x, ff.res.outcome.reward);
    run_stats pd = run(0, NULL);
    printf("test_tracking: PD + gravity only: RMS %.4f rad, max %.4f rad\n", pd.rms, pd.max);
    CHECK(pd.status == JOB_OK, "PD-only result OK");
    CHECK(ff.rms < pd.rms, "feedforward tracks better (%.4f vs %.4f rad RMS)", ff.rms, pd.rms);

    double w[WAM_DOF * DMP_MAX_BASIS];
    for (int i = 0; i < WAM_DOF * task.dmp_n_basis; i++) w[i] = 0.3 * sin(1.3 * i);
    run_stats wr = run(1, w);
    printf("test_tracking: weighted strike: RMS %.4f rad, max %.4f rad\n", wr.rms, wr.max);
    CHECK(wr.status == JOB_OK, "weighted result OK");
    CHECK(wr.rms < TRACK_RMS_TOL && wr.max < TRACK_MAX_TOL, "weighted strike tracked too");
    return check_summary("test_tracking");
}
