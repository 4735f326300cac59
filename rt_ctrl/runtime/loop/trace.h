/* SPDX-License-Identifier: MIT */
/* trace.h - a rollout at the full control rate (rt_ctrl --trace; rollout_trace_t).
 *
 * The RT thread records one sample per cycle of a traced rollout into one of
 * TRACE_BUFFERS preallocated buffers (no allocation, no locks): trace_begin when a
 * job starts, trace_sample every cycle while it runs, trace_end with its result.
 * The buffer then belongs to the non-RT thread (state TRACE_READY, release/acquire),
 * which publishes it before the result and gives it back (trace_release). A rollout
 * that finds no free buffer, because the publisher lags, is not traced and counted
 * (`skipped`); one longer than the buffer is cut (`truncated`).
 */
#ifndef RT_TRACE_H
#define RT_TRACE_H

#include <stdatomic.h>

#include "core/controller.h"
#include "observer/observer.h"

#define TRACE_BUFFERS 2
#define TRACE_ROWS 10
/* Most samples per buffer (441 bytes each, two buffers, locked in memory): 131 s at
 * 500 Hz. A longer rollout is cut (`truncated`). */
#define TRACE_MAX_SAMPLES 65536L

enum trace_state { TRACE_FREE = 0, TRACE_RECORDING = 1, TRACE_READY = 2 };

typedef struct {
    atomic_int state;            /* enum trace_state */
    job_id  id;
    int     status;              /* enum job_status, at TRACE_READY */
    long    n, cap;
    int     truncated, has_scene;
    int     contact_index;       /* -1: none */
    rollout_outcome outcome;     /* has_scene only */
    double *t;
    signed char *mode;
    double (*q)[WAM_DOF], (*qd)[WAM_DOF], (*q_des)[WAM_DOF], (*qd_des)[WAM_DOF];
    double (*tau_cmd)[WAM_DOF], (*tau_meas)[WAM_DOF];
    double (*racket)[3], (*racket_vel)[3], (*normal)[3], (*shuttle)[3];
    /* Row pointers into the arrays above, in this order, for the generated LCM
     * encoder (it takes a 2-D array as double **): q, qd, q_des, qd_des, tau_cmd,
     * tau_meas, racket, racket_vel, normal, shuttle. */
    double **rows[TRACE_ROWS];
} rollout_trace;

typedef struct {
    rollout_trace buf[TRACE_BUFFERS];
    double dt;
    int    active;               /* RT-private: the buffer being recorded, -1 none */
    atomic_long skipped;         /* rollouts not traced: no free buffer */
} trace_rec;

/* Allocate and prefault buffers of cap samples each (non-RT). Returns 0 or -1. */
int  trace_init(trace_rec *tr, long cap, double dt);
void trace_free(trace_rec *tr);

/* RT thread. */
void trace_begin(trace_rec *tr, const job_id *id);
void trace_sample(trace_rec *tr, const ctrl *c, rollout_observer *obs);
void trace_end(trace_rec *tr, const ctrl_result *r);

/* Non-RT thread: the ready trace of id (or NULL), then give it back. */
rollout_trace *trace_ready(trace_rec *tr, const job_id *id);
void trace_release(rollout_trace *t);

#endif
