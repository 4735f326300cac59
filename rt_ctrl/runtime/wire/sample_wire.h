/* SPDX-License-Identifier: MIT */
/* sample_wire.h - the checks of a raw policy_sample_t packet before the generated LCM
 * decoder sees it (non-RT).
 *
 * First the layout, by the check generated from lcmtypes/policy_sample_t.lcm
 * (lcm_wire.h: the fingerprint; the session length in 1..the bytes left, NUL as its
 * last byte and nowhere else, at most SESSION_MAX = 63 characters; n_weights in
 * 0..N_WEIGHTS_MAX = 448; every field within the packet and the exact total size).
 * Then the rules that are not about layout: n_basis in 1..DMP_MAX_BASIS and
 * n_weights = 7 * n_basis. The .lcm caps are asserted to be this controller's buffers
 * (job.h) at compile time.
 *
 * Outcome:
 *   SAMPLE_WIRE_OK      safe to hand to wamlcm_policy_sample_t_decode
 *   SAMPLE_WIRE_REJECT  malformed, but the ids (session, iteration, sample_index,
 *                       sample_id, attempt, token) were recovered into *id: answer with a
 *                       REJECTED result carrying `reason`
 *   SAMPLE_WIRE_DROP    malformed before the ids (wrong fingerprint, bad session
 *                       length, truncated): nobody to answer, count and drop
 * Reasons name the field and the limit, e.g. "n_weights: 268435456 outside 0..448",
 * "session: length 80 exceeds 63", "size: 900 bytes, expected 860".
 */
#ifndef RT_SAMPLE_WIRE_H
#define RT_SAMPLE_WIRE_H

#include <stddef.h>
#include <stdint.h>

#include "core/job.h"

#define SAMPLE_SESSION_MAX (JOB_SESSION_LEN - 1)
#define SAMPLE_WEIGHTS_MAX (WAM_DOF * DMP_MAX_BASIS)

enum sample_wire_rc { SAMPLE_WIRE_OK = 0, SAMPLE_WIRE_REJECT = 1, SAMPLE_WIRE_DROP = 2 };

/* Walk buf[0..len). id gets the recovered ids (session NUL-terminated, truncated
 * to SAMPLE_SESSION_MAX) for OK and REJECT; reason gets why for REJECT and DROP. */
int sample_wire_check(const void *buf, size_t len, job_id *id, char *reason, size_t n);

/* Bytes of a well-formed fixed-strike packet (n_context 0) with a session of slen
 * characters and nw weights. */
size_t sample_wire_size(size_t slen, int32_t nw);

#endif
