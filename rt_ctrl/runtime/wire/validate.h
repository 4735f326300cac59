/* SPDX-License-Identifier: MIT */
/* validate.h - checks a received policy sample before it may run (non-RT).
 *
 * Malformed fields are rejected first (each reason names the field and the limit):
 *   "session: length 80 exceeds 63"
 *   "n_basis: 4 != task dmp n_basis 5"
 *   "n_weights: 30 != 7 * n_basis (35)"
 *   "weights[12]: non-finite (nan)"          (also q_start[j], q_hit[j], qd_hit[j], t_hit, t_end)
 *   "t_hit: 0.000000 s must be >= 0.020000 (10 control periods)"
 *   "t_end: 0.200000 s < t_hit 0.500000"
 *   "t_end: 6.000000 s exceeds rollout max_time 5.000000"
 *   "q_start[4]: 3.100000 rad outside soft limits [-0.800000, 3.000000]"
 *   "n_context: 3, expected 0 (fixed strike) or 6 (serve position, velocity)"
 *   "n_gain: 100 != n_params (50) * n_context (6)"
 *   "context_scale[2]: 0, must be > 0"   (also non-finite context_mean, gain)
 *   "estimate_deadline: 0.700000 s outside (0, t_hit 0.500000]"
 *   "fallback: 3, expected 0 (nominal) or 1 (abort)"
 * then the trajectory: the strike DMP is integrated exactly as the RT loop will
 * (dmp_step at the control dt over [0, t_end]) and every q_des/qd_des is checked:
 *   "q_des[2] = 1.950000 rad at t = 0.312000 s outside soft limits [-1.900000, 1.900000]"
 *   "qd_des[5] = -15.500000 rad/s at t = 0.402000 s exceeds velocity limit 15.000000"
 * Joint indices in reasons are 1-based (joint 1..7), like the fault reasons.
 */
#ifndef RT_VALIDATE_H
#define RT_VALIDATE_H

#include <stddef.h>
#include "core/job.h"
#include "wamlcm_policy_sample_t.h"

typedef struct {
    const wam_robot_params *robot;
    const wam_task_params  *task;
    double dt;                   /* s, the control period the RT loop uses */
} validate_ctx;

/* Returns 0 and fills *job when msg may run; -1 with the reason otherwise. */
int validate_sample(const validate_ctx *v, const wamlcm_policy_sample_t *msg,
                    ctrl_job *job, char *reason, size_t n);

/* A raw packet: sample_wire_check (bounds, sample_wire.h), then the generated decode,
 * then validate_sample. Returns SAMPLE_WIRE_OK with *job filled, SAMPLE_WIRE_REJECT
 * with the reason (ids in *id), or SAMPLE_WIRE_DROP (ids unknown). */
int validate_packet(const validate_ctx *v, const void *buf, size_t len, ctrl_job *job,
                    job_id *id, char *reason, size_t n);

/* The reason of a violation found by dmp_check_walk (core/dmp.h), as above. */
void validate_reason(const wam_robot_params *r, const dmp_violation *b, char *reason, size_t n);

/* The trajectory part alone (used by validate_sample and tests). Returns 0 or -1. */
int validate_trajectory(const validate_ctx *v, const ctrl_job *job, char *reason, size_t n);

#endif
