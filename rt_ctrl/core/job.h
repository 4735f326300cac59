/* SPDX-License-Identifier: MIT */
/* job.h - fixed-size records that cross the RT boundary: a validated sample (job)
 * going in and its result going out. No pointers, so they copy through spsc rings. */
#ifndef RT_JOB_H
#define RT_JOB_H

#include <stdint.h>
#include "core/dmp.h"
#include "observer/observer.h"
#include "observer/serve_estimate.h"
#include "core/safety.h"

#define JOB_SESSION_LEN 64
#define JOB_TOKEN_LEN 16   /* policy_sample_t.token: echoed in the result, never in the status */
/* Contextual strike (policy_sample_t n_context, gain): the context is the serve
 * estimate's (position, velocity); theta = (q_hit, qd_hit, t_hit, weights). */
#define JOB_CONTEXT_MAX SERVE_STATE_DIM
#define JOB_PARAMS_MAX (2 * WAM_DOF + 1 + WAM_DOF * DMP_MAX_BASIS)
#define JOB_GAIN_MAX (JOB_PARAMS_MAX * JOB_CONTEXT_MAX)

typedef struct {
    char    session[JOB_SESSION_LEN];
    int32_t iteration, sample_index, attempt;
    int64_t sample_id;
    uint8_t token[JOB_TOKEN_LEN];
} job_id;

typedef struct {
    job_id   id;
    uint64_t noise_seed;
    double   q_start[WAM_DOF], q_hit[WAM_DOF], qd_hit[WAM_DOF];   /* rad, rad/s */
    double   t_hit, t_end;                                       /* s */
    int32_t  n_basis;
    double   weights[WAM_DOF * DMP_MAX_BASIS];                   /* rad, joint-major */
    /* Contextual strike: n_context 0 (fixed) or JOB_CONTEXT_MAX; gain is
     * n_params x n_context row-major, n_params = 15 + 7 * n_basis. */
    int32_t  n_context;
    double   context_mean[JOB_CONTEXT_MAX], context_scale[JOB_CONTEXT_MAX];
    double   gain[JOB_GAIN_MAX];
    double   estimate_deadline;                                  /* s after playback start */
    int32_t  fallback;                                           /* enum job_fallback */
} ctrl_job;

/* Mirrors policy_sample_t FALLBACK_*. */
enum job_fallback { JOB_FALLBACK_NOMINAL = 0, JOB_FALLBACK_ABORT = 1 };

/* Mirrors rollout_result_t CONTEXT_*. */
enum job_context {
    JOB_CONTEXT_NONE = 0, JOB_CONTEXT_APPLIED = 1, JOB_CONTEXT_LATE_NOMINAL = 2,
    JOB_CONTEXT_MISSING_NOMINAL = 3, JOB_CONTEXT_ABORTED_NO_ESTIMATE = 4,
    JOB_CONTEXT_REJECTED_ADAPTED = 5
};


/* Mirrors rollout_result_t STATUS_*. */
enum job_status { JOB_OK = 0, JOB_REJECTED = 1, JOB_FAULT = 2, JOB_ABORTED = 3 };

enum job_abort { ABORT_NONE = 0, ABORT_SHUTDOWN = 1, ABORT_IN_FAULT = 2,
                 ABORT_NO_ESTIMATE = 3,     /* contextual, FALLBACK_ABORT: no estimate by the deadline */
                 ABORT_ADAPTED_REJECTED = 4 /* contextual, FALLBACK_ABORT: the adapted strike failed validation */ };

typedef struct {
    job_id        id;
    int           status;          /* enum job_status */
    int           abort_why;       /* enum job_abort, for ABORTED and refused-in-fault */
    fault_info    fault;           /* FAULT (and refused-in-fault): why */
    int           has_outcome;     /* outcome is valid (an observer gave it: sim) */
    rollout_outcome outcome;
    int32_t       safety_events;   /* joints newly saturated at torque_max, summed over cycles */
    int32_t       sat_entries[WAM_DOF];  /* those events by joint */
    int32_t       sat_cycles[WAM_DOF];   /* cycles each joint spent saturated */
    double        max_tracking_error;  /* rad, over the playback */
    double        sim_time;            /* s, rollout time */
    double        wall_time;           /* s */
    int           context_status;      /* enum job_context */
    double        t_estimate;          /* s after rollout start, when the estimate was applied */
    int32_t       n_context_used;      /* 0 or JOB_CONTEXT_MAX */
    double        context_used[JOB_CONTEXT_MAX];
} ctrl_result;

#endif
