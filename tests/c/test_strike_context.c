/* test_strike_context.c - the contextual strike: the gain product; the goal moved
 * mid-strike (continuous position, velocity and acceleration at the switch, the new
 * goal reached at the new t_hit); and every outcome of a contextual job driven through
 * ctrl_update (applied, late, missing, another sample's estimate, rejected adapted
 * strike, the abort fallback). */
#include <math.h>
#include <string.h>
#include <time.h>

#include <stdio.h>

#include "check.h"
#include "core/controller.h"
#include "fixture.h"

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;
static kdl_dyn *dyn;

static const double Q0[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
static const double X[JOB_CONTEXT_MAX] = { -3.5, 0.3, 2.2, 9.0, -0.4, 2.0 };

static ctrl_job job_ctx(int fallback)
{
    ctrl_job j;
    memset(&j, 0, sizeof j);
    strcpy(j.id.session, "ctx");
    j.id.sample_id = 9;
    memcpy(j.q_start, Q0, sizeof j.q_start);
    memcpy(j.q_hit, Q0, sizeof j.q_hit);
    j.q_hit[1] += 0.1;
    j.t_hit = 0.3;
    j.t_end = 0.4;
    j.n_basis = 5;
    j.n_context = JOB_CONTEXT_MAX;
    for (int i = 0; i < JOB_CONTEXT_MAX; i++) { j.context_mean[i] = 0.0; j.context_scale[i] = 1.0; }
    j.context_mean[0] = -4.0;
    j.context_scale[0] = 0.5;
    j.estimate_deadline = 0.1;
    j.fallback = fallback;
    /* theta row 0 (q_hit[0], joint 1) follows phi_1 = (x - -4) / 0.5: +0.01 rad per unit. */
    j.gain[0 * JOB_CONTEXT_MAX + 0] = 0.01;
    return j;
}

static void test_gain_product(void)
{
    ctrl_job j = job_ctx(JOB_FALLBACK_NOMINAL);
    const int np = 2 * WAM_DOF + 1 + WAM_DOF * j.n_basis;
    for (int k = 0; k < np; k++)
        for (int i = 0; i < JOB_CONTEXT_MAX; i++) j.gain[k * JOB_CONTEXT_MAX + i] = 1e-3 * (k + 1) * (i - 2);
    for (int i = 0; i < WAM_DOF * j.n_basis; i++) j.weights[i] = 0.01 * i;
    double theta[JOB_PARAMS_MAX];
    CHECK(ctrl_context_theta(&j, X, theta) == np, "n_params %d", np);
    double phi[JOB_CONTEXT_MAX], worst = 0.0;
    for (int i = 0; i < JOB_CONTEXT_MAX; i++) phi[i] = (X[i] - j.context_mean[i]) / j.context_scale[i];
    for (int k = 0; k < np; k++) {
        double base = k < 7 ? j.q_hit[k] : k < 14 ? j.qd_hit[k - 7] : k == 14 ? j.t_hit : j.weights[k - 15];
        double want = base;
        for (int i = 0; i < JOB_CONTEXT_MAX; i++) want += 1e-3 * (k + 1) * (i - 2) * phi[i];
        worst = fmax(worst, fabs(theta[k] - want));
    }
    CHECK(worst < 1e-12, "theta = theta_sample + gain @ phi: max error %.3g", worst);
    /* Zero gain: the sample's own strike, exactly. */
    memset(j.gain, 0, sizeof j.gain);
    ctrl_context_theta(&j, X, theta);
    CHECK(theta[14] == j.t_hit && theta[1] == j.q_hit[1] && theta[20] == j.weights[5], "gain 0: theta_sample");
}

static void test_move_goal(void)
{
    dmp_consts k;
    dmp_consts_from_task(&task, &k);
    static const double g[WAM_DOF] = { 0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
    static const double gd[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };
    const double dt = 0.002;
    dmp d, ref;
    CHECK(dmp_init_strike(&d, &k, dt, Q0, g, gd, 0.5, 0.8, NULL) == 0, "strike");
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    for (int s = 0; s < 100; s++) dmp_step(&d, y, yd, ydd);
    ref = d;
    double ts = dmp_time(&d), p0[WAM_DOF], v0[WAM_DOF], a0[WAM_DOF];
    dmp_goal(&d, ts, p0, v0, a0);
    double g2[WAM_DOF], gd2[WAM_DOF];
    for (int j = 0; j < WAM_DOF; j++) { g2[j] = g[j] + 0.05 * (j - 3); gd2[j] = gd[j] * 1.1; }
    CHECK(dmp_move_goal(&d, g2, gd2, 0.55, NULL) == 0, "moved at t = %.3f", ts);
    double p1[WAM_DOF], v1[WAM_DOF], a1[WAM_DOF], jump = 0.0;
    dmp_goal(&d, ts, p1, v1, a1);
    for (int j = 0; j < WAM_DOF; j++)
        jump = fmax(jump, fmax(fabs(p1[j] - p0[j]), fmax(fabs(v1[j] - v0[j]), fabs(a1[j] - a0[j]))));
    CHECK(jump < 1e-9, "goal continuous at the switch (position, velocity, acceleration): %.3g", jump);
    CHECK(fabs(dmp_phase(&d, ts) - dmp_phase(&ref, ts)) < 1e-15, "phase continuous at the switch");
    /* Just after: the goal moves on smoothly (no step between neighbouring cycles). */
    double pe[WAM_DOF], ve[WAM_DOF], ae[WAM_DOF], step = 0.0;
    dmp_goal(&d, ts + 1e-4, pe, ve, ae);
    for (int j = 0; j < WAM_DOF; j++) step = fmax(step, fabs(ae[j] - a0[j]));
    CHECK(step < 1.0, "acceleration 0.1 ms later within 1 rad/s^2: %.3g", step);
    double pt[WAM_DOF], vt[WAM_DOF], at[WAM_DOF], miss = 0.0;
    dmp_goal(&d, 0.55, pt, vt, at);
    for (int j = 0; j < WAM_DOF; j++)
        miss = fmax(miss, fmax(fabs(pt[j] - g2[j]), fmax(fabs(vt[j] - gd2[j]), fabs(at[j]))));
    CHECK(miss < 1e-9, "the new goal (g, gd, zero acceleration) at the new t_hit: %.3g", miss);
    /* The output: y and yd continuous at the switch (the error state is untouched). */
    double yr[WAM_DOF], ydr[WAM_DOF], yddr[WAM_DOF], ym[WAM_DOF], ydm[WAM_DOF], yddm[WAM_DOF], dy = 0.0;
    dmp_step(&ref, yr, ydr, yddr);
    dmp_step(&d, ym, ydm, yddm);
    for (int j = 0; j < WAM_DOF; j++) dy = fmax(dy, fmax(fabs(yr[j] - ym[j]), fabs(ydr[j] - ydm[j])));
    CHECK(dy < 1e-12, "first output after the switch = the unmoved one: %.3g", dy);
    /* Refused: past the hit, or a t_hit not ahead. */
    CHECK(dmp_move_goal(&d, g2, gd2, ts - 0.01, NULL) == -1, "t_hit behind: refused");
    CHECK(dmp_move_goal(&d, g2, gd2, 5.0, NULL) == -1, "t_hit past t_end: refused");
}

static void init(ctrl *c)
{
    char err[256];
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .caps = CTRL_CAP_RESET, .hw_name = "none",
                        .has_observer = 0, .dt = 0.002, .feedforward = 1 };
    CHECK(ctrl_init(c, &cfg, err, sizeof err) == 0, "ctrl_init: %s", err);
}

static double last_apply_us, last_other_us;   /* ctrl_update's time on the estimate's cycle, the slowest other */

/* Run a job to its result; an estimate (id, x) is given at time t_est (< 0: none). */
static const ctrl_result *run(ctrl *c, const ctrl_job *j, double t_est, int64_t id, const double x[6])
{
    ctrl_outputs out;
    init(c);
    ctrl_inputs in;
    memset(&in, 0, sizeof in);
    in.read = HW_OK;
    in.safety = HW_OK;
    memcpy(in.st.q, Q0, sizeof in.st.q);
    ctrl_update(c, &in, &out);
    ctrl_written(c, HW_OK, "", 0, NULL);
    CHECK(ctrl_start(c, j, 0) == 0, "start");
    in.begun = 1;
    in.begin = HW_OK;
    in.st_begun = in.st;
    unsigned ev = 0;
    int given = 0;
    double worst_other = 0.0;
    for (int k = 0; k < 1000 && !(ev & CTRL_EV_RESULT); k++) {
        struct timespec a, b;
        in.has_estimate = t_est >= 0 && !given && c->mode == CTRL_PLAYBACK && c->t_roll >= t_est - 1e-9;
        if (in.has_estimate) {
            given = 1;
            memset(&in.estimate, 0, sizeof in.estimate);
            in.estimate.sample_id = id;
            in.estimate.t_obs = t_est - 0.02;
            memcpy(in.estimate.x, x, sizeof in.estimate.x);
        }
        clock_gettime(CLOCK_MONOTONIC, &a);
        ev |= ctrl_update(c, &in, &out);
        clock_gettime(CLOCK_MONOTONIC, &b);
        double us = (double)(b.tv_sec - a.tv_sec) * 1e6 + (double)(b.tv_nsec - a.tv_nsec) * 1e-3;
        if (in.has_estimate) last_apply_us = us;
        else if (k > 2) worst_other = fmax(worst_other, us);
        ev |= ctrl_written(c, HW_OK, "", 0, NULL);
        in.begun = 0;
    }
    last_other_us = worst_other;
    CHECK(ev & CTRL_EV_RESULT, "a result");
    return &c->result;
}

static void test_outcomes(void)
{
    static ctrl c;
    ctrl_job j = job_ctx(JOB_FALLBACK_NOMINAL);
    const ctrl_result *r = run(&c, &j, 0.05, 9, X);
    CHECK(r->status == JOB_OK && r->context_status == JOB_CONTEXT_APPLIED, "applied: status %d context %d",
          r->status, r->context_status);
    CHECK(fabs(r->t_estimate - 0.05) < 1e-9 && r->n_context_used == 6 && r->context_used[0] == X[0],
          "applied at %.3f with the estimate's x", r->t_estimate);
    printf("test_strike_context: ctrl_update on the cycle that adapts the strike %.1f us "
           "(gain product, walk of the moved strike to t_end), slowest other cycle %.1f us\n",
           last_apply_us, last_other_us);
    /* The goal moved to q_hit[0] + 0.01 * phi_1, phi_1 = (-3.5 - -4) / 0.5 = 1. */
    CHECK(fabs(c.traj.g[0] - (j.q_hit[0] + 0.01 * (X[0] + 4.0) / 0.5)) < 1e-12, "the adapted goal: %.4f", c.traj.g[0]);

    r = run(&c, &j, -1, 0, X);
    CHECK(r->status == JOB_OK && r->context_status == JOB_CONTEXT_MISSING_NOMINAL && r->n_context_used == 0,
          "missing: nominal, context %d", r->context_status);
    CHECK(fabs(c.traj.g[0] - j.q_hit[0]) < 1e-15, "missing: the sample's own strike");

    r = run(&c, &j, 0.2, 9, X);
    CHECK(r->status == JOB_OK && r->context_status == JOB_CONTEXT_LATE_NOMINAL, "late: context %d",
          r->context_status);

    long ign = c.estimates_ignored;
    r = run(&c, &j, 0.05, 8, X);
    CHECK(r->context_status == JOB_CONTEXT_MISSING_NOMINAL && c.estimates_ignored == 1,
          "another sample's estimate ignored (%ld, was %ld)", c.estimates_ignored, ign);

    ctrl_job bad = j;
    bad.gain[14 * JOB_CONTEXT_MAX + 0] = 10.0;   /* t_hit + 10 s: past t_end */
    r = run(&c, &bad, 0.05, 9, X);
    CHECK(r->status == JOB_OK && r->context_status == JOB_CONTEXT_REJECTED_ADAPTED && r->n_context_used == 6,
          "rejected adapted strike: nominal, context %d", r->context_status);
    bad = j;
    bad.gain[1 * JOB_CONTEXT_MAX + 0] = 5.0;     /* q_hit[1] (joint 2) + 5 rad: outside the limits */
    r = run(&c, &bad, 0.05, 9, X);
    CHECK(r->context_status == JOB_CONTEXT_REJECTED_ADAPTED && fabs(c.traj.g[1] - j.q_hit[1]) < 1e-15,
          "outside the limits: rejected, nominal played");

    ctrl_job ab = job_ctx(JOB_FALLBACK_ABORT);
    r = run(&c, &ab, -1, 0, X);
    CHECK(r->status == JOB_ABORTED && r->abort_why == ABORT_NO_ESTIMATE
          && r->context_status == JOB_CONTEXT_ABORTED_NO_ESTIMATE, "abort fallback: status %d why %d context %d",
          r->status, r->abort_why, r->context_status);
    CHECK(fabs(r->sim_time - 0.1) < 0.005, "aborted at the deadline: %.3f s", r->sim_time);
    ab.gain[1 * JOB_CONTEXT_MAX + 0] = 5.0;
    r = run(&c, &ab, 0.05, 9, X);
    CHECK(r->status == JOB_ABORTED && r->abort_why == ABORT_ADAPTED_REJECTED
          && r->context_status == JOB_CONTEXT_REJECTED_ADAPTED, "abort fallback, rejected: why %d", r->abort_why);

    /* A fixed strike ignores estimates and reports no context. */
    ctrl_job fixed = job_ctx(JOB_FALLBACK_NOMINAL);
    fixed.n_context = 0;
    r = run(&c, &fixed, 0.05, 9, X);
    CHECK(r->status == JOB_OK && r->context_status == JOB_CONTEXT_NONE && r->n_context_used == 0, "fixed strike");
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, &dyn, err, sizeof err) == 0, "%s", err);
    if (!dyn) return check_summary("test_strike_context");
    test_gain_product();
    test_move_goal();
    test_outcomes();
    fixture_free(dyn);
    return check_summary("test_strike_context");
}
