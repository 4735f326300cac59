/* SPDX-License-Identifier: MIT */
/* sample_wire.h - bound-checks a raw policy_sample_t packet before the generated
 * LCM decoder sees it (non-RT).
 *
 * The decoder lcm-gen 1.3.1 writes trusts the length fields of the wire format: a
 * negative string length becomes a memcpy of (size_t)-1 bytes, and n_weights >= 2^28
 * overflows its `int` byte count. So every packet on WAM_SAMPLE_<id> is walked here
 * first, field by field, against the buffer it arrived in:
 *
 *   fingerprint (8) | utime (8) | session: int32 len, len bytes, last one NUL |
 *   iteration, sample_index (int32) | sample_id (int64) | attempt (int32) | token (16) |
 *   noise_seed (int64) | q_start, q_hit, qd_hit (7 doubles each) | t_hit, t_end |
 *   n_basis, n_weights (int32) | weights (n_weights doubles)        all big-endian
 *
 * Checks, in order: the fingerprint; the session length in 1..the bytes left, a NUL
 * as its last byte and nowhere else, at most SAMPLE_SESSION_MAX characters;
 * n_basis in 1..DMP_MAX_BASIS and n_weights = 7 * n_basis (so at most
 * SAMPLE_WEIGHTS_MAX); and the total size, which must match the fields exactly.
 *
 * Outcome:
 *   SAMPLE_WIRE_OK      safe to hand to wamlcm_policy_sample_t_decode
 *   SAMPLE_WIRE_REJECT  malformed, but the ids (session, iteration, sample_index,
 *                       sample_id, attempt, token) were recovered into *id: answer with a
 *                       REJECTED result carrying `reason`
 *   SAMPLE_WIRE_DROP    malformed before the ids (wrong fingerprint, bad session
 *                       length, truncated): nobody to answer, count and drop
 * Reasons name the field and the limit, e.g. "n_weights: 268435456 outside 0..448",
 * "session: length 80 exceeds 63", "size: 900 bytes, expected 860 for n_weights 35".
 */
#ifndef RT_SAMPLE_WIRE_H
#define RT_SAMPLE_WIRE_H

#include <stddef.h>
#include <stdint.h>

#include "job.h"

#define SAMPLE_SESSION_MAX (JOB_SESSION_LEN - 1)
#define SAMPLE_WEIGHTS_MAX (WAM_DOF * DMP_MAX_BASIS)

enum sample_wire_rc { SAMPLE_WIRE_OK = 0, SAMPLE_WIRE_REJECT = 1, SAMPLE_WIRE_DROP = 2 };

/* Walk buf[0..len). id gets the recovered ids (session NUL-terminated, truncated
 * to SAMPLE_SESSION_MAX) for OK and REJECT; reason gets why for REJECT and DROP. */
int sample_wire_check(const void *buf, size_t len, job_id *id, char *reason, size_t n);

/* Bytes of a well-formed packet with a session of slen characters and nw weights. */
size_t sample_wire_size(size_t slen, int32_t nw);

#endif
