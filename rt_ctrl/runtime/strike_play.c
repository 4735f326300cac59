/* SPDX-License-Identifier: MIT */
/* strike_play.c - play one strike from a file (strike_play.h). */
#include "runtime/strike_play.h"

#include <string.h>
#include <time.h>

#include "wamlcm_policy_sample_t.h"

int strike_job(const validate_ctx *v, const strike_file *s, double speed, ctrl_job *job,
               char *reason, size_t n)
{
    double w[WAM_DOF * DMP_MAX_BASIS];   /* copied by validate_sample: only for the call */
    wamlcm_policy_sample_t m;
    memset(&m, 0, sizeof m);
    m.session = (char *)"strike";
    m.noise_seed = s->noise_seed;
    for (int j = 0; j < WAM_DOF; j++) {
        m.q_start[j] = s->q_start[j];
        m.q_hit[j] = s->q_hit[j];
        m.qd_hit[j] = s->qd_hit[j] * speed;
    }
    m.t_hit = s->t_hit / speed;
    m.t_end = s->t_end / speed;
    m.n_basis = s->n_basis;
    m.n_weights = WAM_DOF * s->n_basis;
    memcpy(w, s->weights, sizeof(double) * (size_t)m.n_weights);
    m.weights = w;
    /* Contextual: theta's rows of qd_hit and t_hit, and the deadline, scale with the speed. */
    double g[JOB_GAIN_MAX];
    m.n_context = s->n_context;
    m.context_mean = (double *)s->context_mean;
    m.context_scale = (double *)s->context_scale;
    int np = 2 * WAM_DOF + 1 + m.n_weights;
    m.n_gain = np * s->n_context;
    for (int i = 0; i < m.n_gain; i++) {
        int row = i / (s->n_context ? s->n_context : 1);
        double f = row >= WAM_DOF && row < 2 * WAM_DOF ? speed : row == 2 * WAM_DOF ? 1.0 / speed : 1.0;
        g[i] = s->gain[i] * f;
    }
    m.gain = g;
    m.estimate_deadline = s->estimate_deadline / speed;
    m.fallback = (int8_t)s->fallback;
    return validate_sample(v, &m, job, reason, n);
}

/* The given estimate replaces the sim's vision model: offered every cycle of the rollout
 * (the controller takes the first one of playback), outcome and scene are the sim's. */
static int given_outcome(rollout_observer *o, rollout_outcome *out)
{
    strike_serve *g = o->impl;
    return g->inner->outcome(g->inner, out);
}

static int given_scene(rollout_observer *o, double racket[3], double normal[3], double shuttle[3])
{
    strike_serve *g = o->impl;
    return g->inner->scene ? g->inner->scene(g->inner, racket, normal, shuttle) : -1;
}

static int given_estimate(rollout_observer *o, serve_estimate *out)
{
    strike_serve *g = o->impl;
    *out = g->estimate;
    return 1;
}

rollout_observer *strike_serve_observer(strike_serve *g, rollout_observer *inner, const serve_estimate *e)
{
    g->inner = inner;
    g->estimate = *e;
    g->obs = (rollout_observer){ .name = inner->name, .outcome = given_outcome, .scene = given_scene,
                                 .estimate = given_estimate, .impl = g };
    return &g->obs;
}

void strike_scale_task(wam_task_params *task, double speed)
{
    task->dmp_follow_through /= speed;
    task->rollout_max_time /= speed;
}

int strike_play(rt_loop *rt, const ctrl_job *job, volatile sig_atomic_t *stop, double timeout_s,
                ctrl_result *out, char *fault, size_t n)
{
    static rt_event ev;   /* large: off the stack */
    fault[0] = '\0';
    double end = rt_now() + timeout_s;
    /* The strike starts from HOLD: on the real arm only after Shift-Activate. */
    int pushed = 0;
    while (!*stop && rt_now() < end) {
        if (!pushed) {
            int mode = atomic_load(&rt->mode);
            if (mode == CTRL_FAULT) {
                while (spsc_pop(&rt->events, &ev) == 0)
                    if (ev.type == RT_EV_FAULT) fault_format(&ev.fault, fault, n);
                memset(out, 0, sizeof *out);
                out->id = job->id;
                out->status = JOB_FAULT;
                return 0;
            }
            if (mode == CTRL_HOLD) {
                if (spsc_push(&rt->jobs, job) != 0) return -1;
                pushed = 1;
            }
        }
        while (spsc_pop(&rt->events, &ev) == 0) {
            if (ev.type == RT_EV_FAULT) {
                fault_format(&ev.fault, fault, n);
            } else if (ev.type == RT_EV_RESULT) {
                *out = ev.result;
                if (out->status == JOB_FAULT && !fault[0]) fault_format(&out->fault, fault, n);
                return 0;
            }
        }
        rt_telem s;
        while (spsc_pop(&rt->telem, &s) == 0) {}
        struct timespec ts = { 0, 1000000 };
        nanosleep(&ts, NULL);
    }
    return -1;
}

void strike_print_result(FILE *f, const ctrl_result *r, const char *fault)
{
    static const char *const names[] = { "ok", "rejected", "fault", "aborted" };
    fprintf(f, "status %s\n", r->status >= 0 && r->status <= 3 ? names[r->status] : "?");
    if (r->status == JOB_FAULT) fprintf(f, "reason %s\n", fault);
    if (r->has_outcome) {
        const rollout_outcome *o = &r->outcome;
        fprintf(f, "hit %d\ncleared_net %d\nlanded_in %d\nreturned %d\n", o->hit, o->cleared_net,
                o->landed_in, o->returned);
        fprintf(f, "landing_x %.6f m\nlanding_y %.6f m\nnet_clearance %.6f m\n", o->landing_x,
                o->landing_y, o->net_clearance);
        fprintf(f, "min_racket_distance %.6f m\nreward %.6f\n", o->min_racket_distance, o->reward);
    } else {
        fprintf(f, "outcome external (this backend has no observer: the vision system or an operator judges the strike)\n");
    }
    static const char *const ctx[] = { "NONE", "APPLIED", "LATE_NOMINAL", "MISSING_NOMINAL",
                                       "ABORTED_NO_ESTIMATE", "REJECTED_ADAPTED" };
    if (r->context_status != JOB_CONTEXT_NONE) {
        fprintf(f, "context_status %s\n", r->context_status >= 0 && r->context_status <= 5 ? ctx[r->context_status] : "?");
        if (r->n_context_used > 0) {
            const double *x = r->context_used;
            fprintf(f, "estimate_applied %.6f %.6f %.6f m %.6f %.6f %.6f m/s at %.6f s\n", x[0], x[1], x[2], x[3],
                    x[4], x[5], r->t_estimate);
        }
    }
    char events[256];
    safety_events_format(r->safety_events, r->sat_entries, r->sat_cycles, events, sizeof events);
    fprintf(f, "safety_events %s\nmax_tracking_error %.6f rad\nsim_time %.6f s\nwall_time %.6f s\n",
            events, r->max_tracking_error, r->sim_time, r->wall_time);
}
