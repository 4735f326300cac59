/* SPDX-License-Identifier: MIT */
/* sample_wire.c - the checks of a raw policy_sample_t packet (see sample_wire.h): the
 * generated layout check, then the field rules that are not about layout. */
#include "runtime/wire/sample_wire.h"

#include <stdio.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"

#define F(name) WAM_WIRE_POLICY_SAMPLE_T_F_##name

/* The caps of lcmtypes/policy_sample_t.lcm are this controller's buffers. */
_Static_assert(WAMLCM_POLICY_SAMPLE_T_SESSION_MAX == SAMPLE_SESSION_MAX, "session cap != job.h buffer");
_Static_assert(WAMLCM_POLICY_SAMPLE_T_N_WEIGHTS_MAX == SAMPLE_WEIGHTS_MAX, "n_weights cap != DMP_MAX_BASIS * 7");
_Static_assert(WAMLCM_POLICY_SAMPLE_T_N_CONTEXT_MAX == JOB_CONTEXT_MAX, "n_context cap != job.h buffer");
_Static_assert(WAMLCM_POLICY_SAMPLE_T_N_GAIN_MAX == JOB_GAIN_MAX, "n_gain cap != job.h buffer");

size_t sample_wire_size(size_t slen, int32_t nw)
{
    /* fingerprint, utime, session (length, characters, NUL), then the fixed fields:
     * iteration .. attempt 20, token 16, noise_seed 8, 3 * 7 doubles, t_hit, t_end,
     * n_basis, n_weights 24, the weights; a fixed strike's context: n_context 4, n_gain 4,
     * estimate_deadline 8, fallback 1. */
    return 8 + 8 + 4 + (slen + 1) + 20 + 16 + 8 + 168 + 24 + 8 * (size_t)(nw > 0 ? nw : 0) + 17;
}

/* The ids, from a walk that reached attempt. */
static void read_ids(const void *buf, const lcm_wire_walk *w, job_id *id)
{
    size_t chars;
    const char *s = lcm_wire_string(buf, w, F(SESSION), &chars);
    size_t copy = chars < SAMPLE_SESSION_MAX ? chars : SAMPLE_SESSION_MAX;
    for (size_t i = 0; i < copy; i++) id->session[i] = s[i] ? s[i] : '?';
    id->session[copy] = '\0';
    id->iteration = (int32_t)w->ival[F(ITERATION)];
    id->sample_index = (int32_t)w->ival[F(SAMPLE_INDEX)];
    id->sample_id = w->ival[F(SAMPLE_ID)];
    id->attempt = (int32_t)w->ival[F(ATTEMPT)];
    /* The token, echoed in every answer (also a REJECTED one), where it is in the packet. */
    if (w->walked > F(TOKEN)) memcpy(id->token, (const uint8_t *)buf + w->off[F(TOKEN)], JOB_TOKEN_LEN);
}

int sample_wire_check(const void *buf, size_t len, job_id *id, char *reason, size_t n)
{
    memset(id, 0, sizeof *id);
    lcm_wire_walk w;
    int bad = lcm_wire_check(&wam_wire_policy_sample_t, buf, len, &w, reason, n);
    if (w.walked <= F(ATTEMPT)) return bad ? SAMPLE_WIRE_DROP : SAMPLE_WIRE_OK;
    read_ids(buf, &w, id);
    if (bad) return SAMPLE_WIRE_REJECT;
    /* The layout holds; the rules it does not know. */
    int64_t nb = w.ival[F(N_BASIS)], nw = w.ival[F(N_WEIGHTS)];
    if (nb < 1 || nb > DMP_MAX_BASIS) {
        snprintf(reason, n, "n_basis: %lld outside 1..%d", (long long)nb, DMP_MAX_BASIS);
        return SAMPLE_WIRE_REJECT;
    }
    if (nw != WAM_DOF * nb) {
        snprintf(reason, n, "n_weights: %lld != 7 * n_basis (%lld)", (long long)nw, (long long)(WAM_DOF * nb));
        return SAMPLE_WIRE_REJECT;
    }
    return SAMPLE_WIRE_OK;
}
