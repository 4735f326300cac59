/* SPDX-License-Identifier: MIT */
/* serve_file.h - one serve estimate as a file (`rt_ctrl --strike FILE --serve ESTIMATE`).
 *
 * JSON (RFC 8259, duplicate keys refused, at most SERVE_FILE_MAX bytes), the fields of
 * serve_estimate_t (lcmtypes/serve_estimate_t.lcm):
 *   t_obs         s after rollout start, >= 0
 *   position[3]   m, court frame
 *   velocity[3]   m/s, court frame
 *   optional: covariance[36] (6x6 row-major; default 0), source (string), utime and
 *   sample_id (integers, informational: the estimate is for the strike played).
 * Any other key is refused; then the rules of observer/serve_estimate.h. Each error names
 * the field: "velocity: 2 numbers, expected 3", "t_obs: -0.1 s, must be >= 0".
 */
#ifndef RT_SERVE_FILE_H
#define RT_SERVE_FILE_H

#include <stddef.h>

#include "observer/serve_estimate.h"

#define SERVE_FILE_MAX (64 * 1024)

/* Parse buf[0..len) into *e. Returns 0, or -1 with err ("field: why"). */
int serve_file_parse(const char *buf, size_t len, serve_estimate *e, char *err, size_t errlen);

/* Read path (a regular file) and parse it; err names the file. */
int serve_file_load(const char *path, serve_estimate *e, char *err, size_t errlen);

#endif
