/* SPDX-License-Identifier: MIT */
/* strike_context.c - the contextual strike during playback (controller.h): the serve
 * estimate's strike, its check, the goal moved mid-strike, and the fallback. */
#include "core/controller.h"

#include <math.h>
#include <string.h>

int ctrl_context_theta(const ctrl_job *job, const double x[JOB_CONTEXT_MAX], double theta[JOB_PARAMS_MAX])
{
    const int nw = WAM_DOF * job->n_basis, np = 2 * WAM_DOF + 1 + nw, nc = job->n_context;
    memcpy(theta, job->q_hit, sizeof job->q_hit);
    memcpy(theta + WAM_DOF, job->qd_hit, sizeof job->qd_hit);
    theta[2 * WAM_DOF] = job->t_hit;
    memcpy(theta + 2 * WAM_DOF + 1, job->weights, sizeof(double) * (size_t)nw);
    double phi[JOB_CONTEXT_MAX];
    for (int i = 0; i < nc; i++) phi[i] = (x[i] - job->context_mean[i]) / job->context_scale[i];
    for (int k = 0; k < np; k++) {
        const double *row = job->gain + (size_t)k * (size_t)nc;
        double acc = 0.0;
        for (int i = 0; i < nc; i++) acc += row[i] * phi[i];
        theta[k] += acc;
    }
    return np;
}

/* The adapted strike, checked as a received sample's (validate.h: finite, t_hit at
 * least DMP_MIN_T_HIT_PERIODS periods and within t_end, every output inside the
 * validation limits), on a copy of the playing DMP with its goal moved; played if it
 * passes. Returns 0 (playing it) or -1 (rejected: nothing changed). */
static int apply(ctrl *c, int np)
{
    const double *th = c->theta;
    for (int k = 0; k < np; k++)
        if (!isfinite(th[k])) return -1;
    double t_hit = th[2 * WAM_DOF];
    if (!(t_hit >= DMP_MIN_T_HIT_PERIODS * c->dt) || !(t_hit <= c->job.t_end)) return -1;
    c->traj_check = c->traj;
    if (dmp_move_goal(&c->traj_check, th, th + WAM_DOF, t_hit, th + 2 * WAM_DOF + 1) != 0) return -1;
    dmp_violation bad;
    if (dmp_check_walk(&c->traj_check, c->robot, &bad) != 0) return -1;
    return dmp_move_goal(&c->traj, th, th + WAM_DOF, t_hit, th + 2 * WAM_DOF + 1);
}

static int fallback(ctrl *c, int status, int abort_why)
{
    c->ctx_done = 1;
    if (c->job.fallback == JOB_FALLBACK_ABORT) {
        c->ctx_status = status == JOB_CONTEXT_REJECTED_ADAPTED ? status : JOB_CONTEXT_ABORTED_NO_ESTIMATE;
        return abort_why;
    }
    c->ctx_status = status;
    return ABORT_NONE;
}

int ctrl_context_step(ctrl *c, const ctrl_inputs *in)
{
    if (!c->has_job || c->job.n_context == 0) return ABORT_NONE;
    const serve_estimate *e = in->has_estimate ? &in->estimate : NULL;
    if (e && e->sample_id != c->job.id.sample_id) {
        c->estimates_ignored++;
        e = NULL;
    }
    if (c->ctx_done) {
        /* Missed the deadline and played on: an estimate now makes it late, not missing. */
        if (e && c->ctx_status == JOB_CONTEXT_MISSING_NOMINAL) c->ctx_status = JOB_CONTEXT_LATE_NOMINAL;
        else if (e) c->estimates_ignored++;
        return ABORT_NONE;
    }
    if (!(c->t_roll <= c->job.estimate_deadline + 0.5 * c->dt))
        return fallback(c, e ? JOB_CONTEXT_LATE_NOMINAL : JOB_CONTEXT_MISSING_NOMINAL, ABORT_NO_ESTIMATE);
    if (!e) return ABORT_NONE;
    c->ctx_t_est = c->t_roll;
    c->ctx_n_used = c->job.n_context;
    memcpy(c->ctx_used, e->x, sizeof c->ctx_used);
    int np = ctrl_context_theta(&c->job, e->x, c->theta);
    if (apply(c, np) != 0) return fallback(c, JOB_CONTEXT_REJECTED_ADAPTED, ABORT_ADAPTED_REJECTED);
    c->ctx_done = 1;
    c->ctx_status = JOB_CONTEXT_APPLIED;
    return ABORT_NONE;
}
