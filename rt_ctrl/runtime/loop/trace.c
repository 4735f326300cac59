/* SPDX-License-Identifier: MIT */
/* trace.c - full-rate rollout traces (trace.h). */
#include "runtime/loop/trace.h"

#include <stdlib.h>
#include <string.h>

static int same(const job_id *a, const job_id *b)
{
    return a->sample_id == b->sample_id && a->attempt == b->attempt && strcmp(a->session, b->session) == 0;
}

int trace_init(trace_rec *tr, long cap, double dt)
{
    memset(tr, 0, sizeof *tr);
    tr->dt = dt;
    tr->active = -1;
    atomic_init(&tr->skipped, 0);
    for (int i = 0; i < TRACE_BUFFERS; i++) {
        rollout_trace *t = &tr->buf[i];
        atomic_init(&t->state, TRACE_FREE);
        t->cap = cap;
        size_t n = (size_t)cap;
        t->t = calloc(n, sizeof *t->t);
        t->mode = calloc(n, sizeof *t->mode);
        t->q = calloc(n, sizeof *t->q);
        t->qd = calloc(n, sizeof *t->qd);
        t->q_des = calloc(n, sizeof *t->q_des);
        t->qd_des = calloc(n, sizeof *t->qd_des);
        t->tau_cmd = calloc(n, sizeof *t->tau_cmd);
        t->tau_meas = calloc(n, sizeof *t->tau_meas);
        t->racket = calloc(n, sizeof *t->racket);
        t->racket_vel = calloc(n, sizeof *t->racket_vel);
        t->normal = calloc(n, sizeof *t->normal);
        t->shuttle = calloc(n, sizeof *t->shuttle);
        if (!t->t || !t->mode || !t->q || !t->qd || !t->q_des || !t->qd_des || !t->tau_cmd || !t->tau_meas
            || !t->racket || !t->racket_vel || !t->normal || !t->shuttle) {
            trace_free(tr);
            return -1;
        }
        double *base[TRACE_ROWS] = { t->q[0], t->qd[0], t->q_des[0], t->qd_des[0], t->tau_cmd[0], t->tau_meas[0],
                                     t->racket[0], t->racket_vel[0], t->normal[0], t->shuttle[0] };
        for (int r = 0; r < TRACE_ROWS; r++) {
            size_t width = r < 6 ? WAM_DOF : 3;
            t->rows[r] = calloc(n, sizeof(double *));
            if (!t->rows[r]) { trace_free(tr); return -1; }
            for (size_t k = 0; k < n; k++) t->rows[r][k] = base[r] + k * width;
        }
    }
    return 0;   /* calloc'd after mlockall(MCL_FUTURE): resident, no page faults in the RT loop */
}

void trace_free(trace_rec *tr)
{
    for (int i = 0; i < TRACE_BUFFERS; i++) {
        rollout_trace *t = &tr->buf[i];
        free(t->t); free(t->mode); free(t->q); free(t->qd); free(t->q_des); free(t->qd_des);
        free(t->tau_cmd); free(t->tau_meas); free(t->racket); free(t->racket_vel); free(t->normal);
        free(t->shuttle);
        for (int r = 0; r < TRACE_ROWS; r++) free(t->rows[r]);
        memset(t, 0, sizeof *t);
    }
}

void trace_begin(trace_rec *tr, const job_id *id)
{
    tr->active = -1;
    for (int i = 0; i < TRACE_BUFFERS; i++) {
        rollout_trace *t = &tr->buf[i];
        if (atomic_load_explicit(&t->state, memory_order_acquire) == TRACE_FREE) {
            t->id = *id;
            t->n = 0;
            t->truncated = 0;
            t->has_scene = 0;
            t->contact_index = -1;
            memset(&t->outcome, 0, sizeof t->outcome);
            atomic_store_explicit(&t->state, TRACE_RECORDING, memory_order_relaxed);
            tr->active = i;
            return;
        }
    }
    atomic_fetch_add_explicit(&tr->skipped, 1, memory_order_relaxed);
}

void trace_sample(trace_rec *tr, const ctrl *c, rollout_observer *obs)
{
    if (tr->active < 0) return;
    rollout_trace *t = &tr->buf[tr->active];
    if (t->n >= t->cap) { t->truncated = 1; return; }
    long k = t->n;
    t->t[k] = c->mode == CTRL_PLAYBACK ? c->t_roll : 0.0;
    if (k > 0 && t->t[k] < t->t[k - 1]) t->t[k] = t->t[k - 1] + tr->dt;   /* PREPARE moves on the real arm */
    t->mode[k] = (signed char)c->mode;
    memcpy(t->q[k], c->st.q, sizeof t->q[k]);
    memcpy(t->qd[k], c->st.qd, sizeof t->qd[k]);
    memcpy(t->q_des[k], c->q_des, sizeof t->q_des[k]);
    memcpy(t->qd_des[k], c->qd_des, sizeof t->qd_des[k]);
    memcpy(t->tau_cmd[k], c->tau_cmd, sizeof t->tau_cmd[k]);
    memcpy(t->tau_meas[k], c->st.tau_meas, sizeof t->tau_meas[k]);
    if (obs && obs->scene && obs->scene(obs, t->racket[k], t->normal[k], t->shuttle[k]) == 0) {
        t->has_scene = 1;
        for (int i = 0; i < 3; i++)
            t->racket_vel[k][i] = k > 0 ? (t->racket[k][i] - t->racket[k - 1][i]) / tr->dt : 0.0;
        rollout_outcome o;
        if (t->contact_index < 0 && rollout_observer_get(obs, &o) == 0 && o.hit) t->contact_index = (int)k;
    }
    t->n++;
}

void trace_end(trace_rec *tr, const ctrl_result *r)
{
    if (tr->active < 0) return;
    rollout_trace *t = &tr->buf[tr->active];
    t->status = r->status;
    if (r->has_outcome) t->outcome = r->outcome;
    atomic_store_explicit(&t->state, TRACE_READY, memory_order_release);
    tr->active = -1;
}

rollout_trace *trace_ready(trace_rec *tr, const job_id *id)
{
    for (int i = 0; i < TRACE_BUFFERS; i++) {
        rollout_trace *t = &tr->buf[i];
        if (atomic_load_explicit(&t->state, memory_order_acquire) == TRACE_READY && same(&t->id, id)) return t;
    }
    return NULL;
}

void trace_release(rollout_trace *t)
{
    atomic_store_explicit(&t->state, TRACE_FREE, memory_order_release);
}
