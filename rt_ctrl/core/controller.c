/* SPDX-License-Identifier: MIT */
/* controller.c - per-cycle controller core (modes, DMP playback, PD + gravity, safety):
 * pure, the hardware's and the observer's words come in as ctrl_inputs. */
#include "core/controller.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core/pdgrav.h"

/* A joint outside its soft range at start-up gets this much room around it (rad). */
#define WIDEN_MARGIN 0.05
/* can prepare: peak speed of the move to q_start as a fraction of vel_max, its
 * minimum duration, and the settle check that must pass before the strike. */
#define PREPARE_SPEED_FRAC 0.25
#define PREPARE_MIN_TAU    2.0     /* s */
#define PREPARE_POS_TOL    0.02    /* rad */
#define PREPARE_VEL_TOL    0.05    /* rad/s */
#define PREPARE_SETTLE_MAX 3.0     /* s after the move's end */

int ctrl_init(ctrl *c, const ctrl_config *cfg, char *err, size_t n)
{
    if (!cfg->robot || !cfg->task || !cfg->dyn || !(cfg->dt > 0.0)) {
        snprintf(err, n, "controller: incomplete configuration");
        return -1;
    }
    memset(c, 0, sizeof *c);
    c->robot = cfg->robot;
    c->dyn = cfg->dyn;
    c->caps = cfg->caps;
    c->hw_name = cfg->hw_name;
    c->has_observer = cfg->has_observer;
    c->dt = cfg->dt;
    c->max_time = cfg->task->rollout_max_time;
    c->feedforward = cfg->feedforward;
    dmp_consts_from_task(cfg->task, &c->dk);
    memcpy(c->kp, cfg->robot->kp, sizeof c->kp);
    memcpy(c->kd, cfg->robot->kd, sizeof c->kd);
    memcpy(c->fault_kd, cfg->robot->fault_kd, sizeof c->fault_kd);
    safety_limits_soft(&c->soft, cfg->robot);
    c->lim = c->soft;
    c->mode = CTRL_IDLE;
    return 0;
}

static void enter_hold(ctrl *c, const double q[WAM_DOF])
{
    c->mode = CTRL_HOLD;
    c->post_hold = 0;
    for (int j = 0; j < WAM_DOF; j++) {
        c->q_hold[j] = q[j];
        c->q_des[j] = q[j];
        c->qd_des[j] = 0.0;
        c->qdd_des[j] = 0.0;
    }
}

static void finish_job(ctrl *c, int status, double now, const rollout_outcome *o)
{
    ctrl_result *r = &c->result;
    memset(r, 0, sizeof *r);
    r->id = c->job.id;
    r->status = status;
    if (status == JOB_FAULT) r->fault = c->fault;
    if (status == JOB_ABORTED) r->abort_why = c->abort_why ? c->abort_why : ABORT_SHUTDOWN;
    if (c->has_observer && o) {
        r->outcome = *o;
        r->has_outcome = 1;
    }
    r->safety_events = c->job_safety_events;
    memcpy(r->sat_entries, c->job_sat_entries, sizeof r->sat_entries);
    memcpy(r->sat_cycles, c->job_sat_cycles, sizeof r->sat_cycles);
    r->max_tracking_error = c->job_max_err;
    r->sim_time = c->t_roll;
    r->wall_time = now - c->wall_start;
    r->context_status = c->ctx_status;
    r->t_estimate = c->ctx_t_est;
    r->n_context_used = c->ctx_n_used;
    memcpy(r->context_used, c->ctx_used, sizeof r->context_used);
    c->has_job = 0;
    c->rollouts_done++;
}

static unsigned latch_fault(ctrl *c, const fault_info *f, double now, const rollout_outcome *o)
{
    unsigned ev = CTRL_EV_FAULT;
    c->fault = *f;
    c->mode = CTRL_FAULT;
    c->post_hold = 0;
    c->prepare_settling = 0;
    if (c->has_job) {
        finish_job(c, JOB_FAULT, now, o);
        ev |= CTRL_EV_RESULT;
    }
    return ev;
}

static unsigned backend_fault(ctrl *c, const char *reason, double now, const rollout_outcome *o)
{
    fault_info f;
    fault_set_backend(&f, c->hw_name, reason);
    return latch_fault(c, &f, now, o);
}

/* The observer's outcome of this cycle, or NULL. */
static const rollout_outcome *outcome_of(const ctrl_inputs *in)
{
    return in->has_outcome ? &in->outcome : NULL;
}

int ctrl_start(ctrl *c, const ctrl_job *job, double now)
{
    if (c->has_job) return -1;
    if (c->mode == CTRL_FAULT && !(c->caps & CTRL_CAP_RESET)) {
        /* Nothing can reset the real arm: the fault latches, the job is refused. */
        memset(&c->result, 0, sizeof c->result);
        c->result.id = job->id;
        c->result.status = JOB_FAULT;
        c->result.abort_why = ABORT_IN_FAULT;
        c->result.fault = c->fault;
        return CTRL_EV_RESULT;
    }
    c->job = *job;
    c->has_job = 1;
    c->wall_start = now;
    c->job_safety_events = 0;
    c->job_max_err = 0.0;
    memset(c->job_sat_entries, 0, sizeof c->job_sat_entries);
    memset(c->job_sat_cycles, 0, sizeof c->job_sat_cycles);
    c->t_roll = 0.0;
    c->t_phase = 0.0;
    c->prepare_settling = 0;
    c->post_hold = 0;
    c->traj.n_steps = 0;      /* no prepare move planned yet */
    c->abort_why = ABORT_NONE;
    c->ctx_done = 0;
    c->ctx_status = JOB_CONTEXT_NONE;
    c->ctx_t_est = 0.0;
    c->ctx_n_used = 0;
    memset(c->ctx_used, 0, sizeof c->ctx_used);
    c->mode = CTRL_PREPARE;
    return 0;
}

unsigned ctrl_abort(ctrl *c, double now, const rollout_outcome *o)
{
    if (!c->has_job) return 0;
    int was_fault = c->mode == CTRL_FAULT;
    finish_job(c, JOB_ABORTED, now, o);
    if (!was_fault) enter_hold(c, c->st.q);
    return CTRL_EV_RESULT;
}

/* Strike from the job's q_start, strict soft limits from here on. */
static unsigned start_playback(ctrl *c, double now, const rollout_outcome *o)
{
    const ctrl_job *j = &c->job;
    c->lim = c->soft;
    if (dmp_init_strike(&c->traj, &c->dk, c->dt, j->q_start, j->q_hit, j->qd_hit,
                        j->t_hit, j->t_end, j->weights) != 0) {
        fault_info f = { .kind = FAULT_PREPARE, .joint = -1 };
        return latch_fault(c, &f, now, o);
    }
    c->mode = CTRL_PLAYBACK;
    c->fault.kind = FAULT_NONE;
    c->t_roll = 0.0;
    c->post_hold = 0;
    return 0;
}

/* can: plan the discrete move from the current pose to q_start (docs/dmp.md). */
static void plan_prepare_move(ctrl *c)
{
    double tau = PREPARE_MIN_TAU;
    for (int j = 0; j < WAM_DOF; j++) {
        /* Peak speed of a critically damped DMP step is about 4.6·|Δ|/τ. */
        double need = 4.6 * fabs(c->job.q_start[j] - c->st.q[j])
                      / (PREPARE_SPEED_FRAC * c->robot->vel_max[j]);
        if (need > tau) tau = need;
    }
    c->lim = c->soft;
    safety_limits_widen(&c->lim, c->robot, c->st.q, WIDEN_MARGIN);
    dmp_init_discrete(&c->traj, &c->dk, c->dt, c->st.q, c->job.q_start, tau, 1.5 * tau, NULL);
}

/* sim: the caller reset the plant at q_start with the sample's serve noise and read
 * it again (ctrl_wants_begin); strike from there. This runs right after the cycle's
 * read, before the safety checks, so the state of a faulted plant is never checked
 * again: the reset is what clears the fault. */
static unsigned reset_and_start(ctrl *c, const ctrl_inputs *in)
{
    if (in->begin != HW_OK) return backend_fault(c, in->begin_why, in->now, outcome_of(in));
    c->st = in->st_begun;
    c->nodata = 0;
    memset(c->sat, 0, sizeof c->sat);
    return start_playback(c, in->now, outcome_of(in));
}

/* can: the discrete move to q_start, then a settle check. */
static unsigned step_prepare(ctrl *c, double now, const rollout_outcome *o)
{
    if (c->traj.n_steps == 0) plan_prepare_move(c);
    if (dmp_step(&c->traj, c->q_des, c->qd_des, c->qdd_des)) return 0;
    /* The move is done: wait for the arm to settle at q_start. */
    int worst = -1;
    double worst_err = 0.0;
    int settled = 1;
    for (int j = 0; j < WAM_DOF; j++) {
        double e = fabs(c->st.q[j] - c->job.q_start[j]);
        if (e > PREPARE_POS_TOL || fabs(c->st.qd[j]) > PREPARE_VEL_TOL) settled = 0;
        if (e > worst_err) { worst_err = e; worst = j; }
    }
    if (settled) return start_playback(c, now, o);
    c->prepare_settling = 1;
    if (c->t_phase > c->traj.t_end + PREPARE_SETTLE_MAX) {
        fault_info f = { .kind = FAULT_PREPARE, .joint = worst, .value = worst_err,
                         .hi = PREPARE_POS_TOL };
        return latch_fault(c, &f, now, o);
    }
    return 0;
}

static unsigned step_playback(ctrl *c, const ctrl_inputs *in, double now, const rollout_outcome *o)
{
    if (!c->post_hold) {
        int why = ctrl_context_step(c, in);
        if (why != ABORT_NONE) {
            /* The fallback says abort: no strike without its serve. */
            c->abort_why = why;
            finish_job(c, JOB_ABORTED, now, o);
            enter_hold(c, c->st.q);
            return CTRL_EV_RESULT;
        }
    }
    int playing = dmp_step(&c->traj, c->q_des, c->qd_des, c->qdd_des);
    fault_info f;
    if (safety_check_desired(c->q_des, c->qd_des, &f) != 0) return latch_fault(c, &f, now, o);
    if (playing) {
        for (int j = 0; j < WAM_DOF; j++) {
            double e = fabs(c->q_des[j] - c->st.q[j]);
            if (e > c->job_max_err) c->job_max_err = e;
        }
        return 0;
    }
    /* After t_end: hold the final pose until the shuttle is done or max_time. */
    c->post_hold = 1;
    int done = 1;
    if (c->has_observer)
        done = c->t_roll >= c->max_time - 0.5 * c->dt || (o && o->done);
    if (!done) return 0;
    finish_job(c, JOB_OK, now, o);
    enter_hold(c, c->q_des);
    return CTRL_EV_RESULT;
}

/* The safe-state torque: damped gravity hold, or nothing. Returns torque_enabled. */
static int fault_torque(ctrl *c, double tau[WAM_DOF])
{
    memset(tau, 0, sizeof(double) * WAM_DOF);
    if (c->caps & CTRL_CAP_TORQUE_OFF) return 0;
    for (int j = 0; j < WAM_DOF; j++)
        if (!isfinite(c->st.q[j]) || !isfinite(c->st.qd[j])) return 0;
    if (kdl_dyn_gravity(c->dyn, c->st.q, c->grav) != 0) return 0;
    pdgrav_damped(c->grav, c->fault_kd, c->st.qd, tau);
    for (int j = 0; j < WAM_DOF; j++) {
        if (!isfinite(tau[j])) { memset(tau, 0, sizeof(double) * WAM_DOF); return 0; }
        tau[j] = fmax(-c->lim.torque_max[j], fmin(c->lim.torque_max[j], tau[j]));
    }
    return 1;
}

/* Processing the read ends in a fault: no data too long, or a failed read. */
static int read_faults(const ctrl *c, int r)
{
    if (r == HW_OK) return 0;
    if (r == HW_NODATA)
        return c->nodata + 1 >= HW_NODATA_LIMIT && c->mode != CTRL_FAULT && c->mode != CTRL_IDLE;
    return c->mode != CTRL_FAULT;
}

int ctrl_wants_begin(const ctrl *c, int read_rc)
{
    return c->mode == CTRL_PREPARE && (c->caps & CTRL_CAP_RESET) && !read_faults(c, read_rc);
}

/* Saturation this cycle: the events (joints newly saturated) by joint, and the
 * cycles each joint spends saturated, for the job's result. */
static void count_saturation(ctrl *c, const int was[WAM_DOF], int events)
{
    c->safety_events_total += events;
    if (!c->has_job) return;
    c->job_safety_events += events;
    for (int j = 0; j < WAM_DOF; j++) {
        if (c->sat[j] && !was[j]) c->job_sat_entries[j]++;
        if (c->sat[j]) c->job_sat_cycles[j]++;
    }
}

unsigned ctrl_update(ctrl *c, const ctrl_inputs *in, ctrl_outputs *out)
{
    unsigned ev = 0;
    fault_info f;
    const double now = in->now;
    const rollout_outcome *o = outcome_of(in);

    /* 1. the read */
    int r = in->read;
    if (r == HW_OK) {
        c->st = in->st;
        c->nodata = 0;
        if (c->mode == CTRL_IDLE) {
            /* First state: hold where the arm is, even if it rests outside the soft range. */
            c->lim = c->soft;
            safety_limits_widen(&c->lim, c->robot, in->st.q, WIDEN_MARGIN);
            enter_hold(c, in->st.q);
        }
    } else if (r == HW_NODATA) {
        if (read_faults(c, r)) {
            f = (fault_info){ .kind = FAULT_NODATA, .joint = -1, .value = c->nodata + 1,
                              .hi = HW_NODATA_LIMIT };
            ev |= latch_fault(c, &f, now, o);
        }
        c->nodata++;
    } else if (c->mode != CTRL_FAULT) {
        ev |= backend_fault(c, in->read_why, now, o);
    }

    if (in->begun && c->mode == CTRL_PREPARE && (c->caps & CTRL_CAP_RESET))
        ev |= reset_and_start(c, in);

    /* 2. hardware safety and 3. limits */
    if (c->mode != CTRL_FAULT && c->mode != CTRL_IDLE && in->safety != HW_OK)
        ev |= backend_fault(c, in->safety_why, now, o);
    if (c->mode != CTRL_FAULT && c->mode != CTRL_IDLE
        && safety_check_state(&c->lim, &c->st, &f) != 0)
        ev |= latch_fault(c, &f, now, o);

    /* 4. mode logic: desired trajectory */
    if (c->mode == CTRL_PREPARE) ev |= step_prepare(c, now, o);
    if (c->mode == CTRL_PLAYBACK) ev |= step_playback(c, in, now, o);
    if (c->mode == CTRL_HOLD)
        for (int j = 0; j < WAM_DOF; j++) {
            c->q_des[j] = c->q_hold[j];
            c->qd_des[j] = 0.0;
            c->qdd_des[j] = 0.0;
        }

    /* 5. torque */
    double *tau = out->tau;
    memset(tau, 0, sizeof out->tau);
    int enabled = 0;
    if (c->mode != CTRL_FAULT && c->mode != CTRL_IDLE) {
        /* One RNE pass: during the strike G(q) + M(q) q̈_des + C(q, q̇_des) q̇_des
         * (measured q, desired rates: no velocity noise is fed back), else G(q). */
        int kr = c->feedforward && c->mode == CTRL_PLAYBACK && !c->post_hold
                     ? kdl_dyn_inverse(c->dyn, c->st.q, c->qd_des, c->qdd_des, 1, c->grav)
                     : kdl_dyn_gravity(c->dyn, c->st.q, c->grav);
        const double *ff = NULL;
        if (kr != 0) {
            f = (fault_info){ .kind = FAULT_DYNAMICS, .joint = -1, .value = kr };
            ev |= latch_fault(c, &f, now, o);
        } else {
            pdgrav_torque(c->grav, c->kp, c->kd, c->st.q, c->st.qd, c->q_des, c->qd_des, ff, tau);
            int was[WAM_DOF];
            memcpy(was, c->sat, sizeof was);
            int events = safety_saturate(&c->lim, tau, c->sat, &f);
            if (events < 0) {
                ev |= latch_fault(c, &f, now, o);
            } else {
                enabled = 1;
                count_saturation(c, was, events);
            }
        }
    }
    if (c->mode == CTRL_FAULT) enabled = fault_torque(c, tau);
    memcpy(c->tau_cmd, tau, sizeof c->tau_cmd);
    out->torque_enabled = enabled;
    return ev;
}

unsigned ctrl_written(ctrl *c, int write_rc, const char *why, double now, const rollout_outcome *o)
{
    unsigned ev = 0;
    /* 6. the write */
    if (write_rc != HW_OK && c->mode != CTRL_FAULT) ev |= backend_fault(c, why, now, o);

    /* 7. time */
    c->t += c->dt;
    c->t_phase += c->dt;
    if (c->mode == CTRL_PLAYBACK) c->t_roll += c->dt;
    c->cycles++;
    return ev;
}

int ctrl_rearm_check(const ctrl *c, char *err, size_t n)
{
    if (c->mode != CTRL_FAULT) {
        snprintf(err, n, "not in fault (mode %d): nothing to clear", c->mode);
        return -1;
    }
    if (c->has_job) {
        snprintf(err, n, "a job is running");
        return -1;
    }
    if (!(c->caps & CTRL_CAP_REARM)) {
        snprintf(err, n, "backend %s cannot be re-activated (restart rt_ctrl)", c->hw_name ? c->hw_name : "?");
        return -1;
    }
    return 0;
}

void ctrl_rearmed(ctrl *c)
{
    c->fault = (fault_info){ .kind = FAULT_NONE, .joint = -1 };
    c->mode = CTRL_IDLE;          /* the next good read holds where the arm is */
    c->nodata = 0;
    c->post_hold = 0;
    c->prepare_settling = 0;
}
