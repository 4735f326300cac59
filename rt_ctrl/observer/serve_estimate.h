/* SPDX-License-Identifier: MIT */
/* serve_estimate.h - one estimate of the served shuttle's state (serve_estimate_t), as
 * the controller takes it: from WAM_SERVE_<id> (runtime/serve/estimate_wire.h) or from
 * the sim's vision model (observer/vision_sim.h), checked by the same rules. */
#ifndef RT_SERVE_ESTIMATE_H
#define RT_SERVE_ESTIMATE_H

#include <stdint.h>

#define SERVE_STATE_DIM 6   /* (position[3], velocity[3]) */

/* x = (position, velocity), court frame, at t_obs s after rollout start. */
typedef struct {
    int64_t sample_id;      /* the rollout it belongs to (the controller's current sample) */
    double  t_obs;          /* s after rollout start */
    double  x[SERVE_STATE_DIM];                     /* m, m/s */
    double  cov[SERVE_STATE_DIM * SERVE_STATE_DIM]; /* row-major */
} serve_estimate;

#endif
