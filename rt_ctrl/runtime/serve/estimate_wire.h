/* SPDX-License-Identifier: MIT */
/* estimate_wire.h - the checks of a raw serve_estimate_t packet (WAM_SERVE_<id>) before
 * it may reach the RT thread (non-RT).
 *
 * The generated layout check (lcm_wire.h: fingerprint, source length and cap, exact
 * size), the generated decode, then the field rules of observer/serve_estimate.h (the
 * same rules as an estimate of the sim's vision model).
 * Reasons name the field: "t_obs: -0.100000 s, must be >= 0", "velocity[2]: non-finite
 * (nan)", "covariance[8]: variance -1 < 0".
 */
#ifndef RT_ESTIMATE_WIRE_H
#define RT_ESTIMATE_WIRE_H

#include <stddef.h>

#include "core/job.h"

/* 0 with *out filled, or -1 with the reason. */
int estimate_wire_check(const void *buf, size_t len, serve_estimate *out, char *reason, size_t n);

#endif
