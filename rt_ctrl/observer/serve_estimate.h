/* SPDX-License-Identifier: MIT */
/* serve_estimate.h - one estimate of the served shuttle's state (serve_estimate_t), as
 * the controller takes it: from WAM_SERVE_<id> (runtime/serve/estimate_wire.h) or from
 * the sim's vision model (observer/vision_sim.h), checked by the same rules. */
#ifndef RT_SERVE_ESTIMATE_H
#define RT_SERVE_ESTIMATE_H

#include <stddef.h>
#include <stdint.h>

#define SERVE_STATE_DIM 6   /* (position[3], velocity[3]) */

/* x = (position, velocity), court frame, at t_obs s after rollout start. */
typedef struct {
    int64_t sample_id;      /* the rollout it belongs to (the controller's current sample) */
    double  t_obs;          /* s after rollout start */
    double  x[SERVE_STATE_DIM];                     /* m, m/s */
    double  cov[SERVE_STATE_DIM * SERVE_STATE_DIM]; /* row-major */
} serve_estimate;

/* The field rules, for an estimate off the wire and one made here alike: sample_id >= 0;
 * t_obs finite and >= 0; position, velocity, covariance finite; variances >= 0. 0, or
 * -1 with the reason naming the field ("t_obs: -0.100000 s, must be >= 0",
 * "velocity[2]: non-finite (nan)", "covariance[1]: variance -1 < 0"). Not RT: snprintf. */
int serve_estimate_check(const serve_estimate *e, char *reason, size_t n);

#endif
