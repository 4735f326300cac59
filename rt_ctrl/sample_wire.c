/* SPDX-License-Identifier: MIT */
/* sample_wire.c - bound checks of a raw policy_sample_t packet (see sample_wire.h). */
#include "sample_wire.h"

#include <stdio.h>
#include <string.h>

#include "wamlcm_policy_sample_t.h"

/* Offsets after the session string (s = 20 + session length field). */
#define OFF_TOKEN     20                 /* after iteration 4, sample_index 4, sample_id 8, attempt 4 */
#define OFF_IDS_END   36                 /* through token 16 */
#define OFF_N_BASIS   228
#define OFF_FIXED_END 236                /* through n_weights */
#define HEAD          20                 /* fingerprint 8, utime 8, session length 4 */

static uint64_t be64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v = (v << 8) | p[i];
    return v;
}

static int32_t be32(const uint8_t *p)
{
    return (int32_t)((uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]);
}

size_t sample_wire_size(size_t slen, int32_t nw)
{
    return HEAD + (slen + 1) + OFF_FIXED_END + 8 * (size_t)(nw > 0 ? nw : 0);
}

int sample_wire_check(const void *buf, size_t len, job_id *id, char *reason, size_t n)
{
    const uint8_t *b = buf;
    memset(id, 0, sizeof *id);
    if (n) reason[0] = '\0';
    if (!b || len < HEAD) {
        snprintf(reason, n, "truncated: %zu bytes, the header needs %d", len, HEAD);
        return SAMPLE_WIRE_DROP;
    }
    uint64_t fp = be64(b);
    if (fp != (uint64_t)__wamlcm_policy_sample_t_get_hash()) {
        snprintf(reason, n, "fingerprint 0x%016llx is not policy_sample_t's 0x%016llx",
                 (unsigned long long)fp, (unsigned long long)__wamlcm_policy_sample_t_get_hash());
        return SAMPLE_WIRE_DROP;
    }
    int32_t sl = be32(b + 16);
    size_t left = len - HEAD;
    if (sl < 1 || (size_t)sl > left) {
        snprintf(reason, n, "session: length field %d outside 1..%zu (bytes left)", (int)sl, left);
        return SAMPLE_WIRE_DROP;
    }
    const uint8_t *str = b + HEAD;
    size_t chars = (size_t)sl - 1;          /* the length counts the NUL */
    const size_t s = HEAD + (size_t)sl;     /* first byte after the session */
    if (len - s < OFF_IDS_END) {
        snprintf(reason, n, "truncated: %zu bytes, the ids need %zu", len, s + OFF_IDS_END);
        return SAMPLE_WIRE_DROP;
    }
    /* The ids are readable: from here on a malformed packet gets a REJECTED answer. */
    size_t copy = chars < SAMPLE_SESSION_MAX ? chars : SAMPLE_SESSION_MAX;
    for (size_t i = 0; i < copy; i++) id->session[i] = str[i] ? (char)str[i] : '?';
    id->session[copy] = '\0';
    id->iteration = be32(b + s);
    id->sample_index = be32(b + s + 4);
    id->sample_id = (int64_t)be64(b + s + 8);
    id->attempt = be32(b + s + 16);
    memcpy(id->token, b + s + OFF_TOKEN, JOB_TOKEN_LEN);
    if (str[chars] != 0) {
        snprintf(reason, n, "session: not NUL-terminated (byte %zu of %d is 0x%02x)", chars + 1,
                 (int)sl, str[chars]);
        return SAMPLE_WIRE_REJECT;
    }
    const void *nul = memchr(str, 0, chars);
    if (nul) {
        snprintf(reason, n, "session: embedded NUL at byte %zu of %zu characters",
                 (size_t)((const uint8_t *)nul - str) + 1, chars);
        return SAMPLE_WIRE_REJECT;
    }
    if (chars > SAMPLE_SESSION_MAX) {
        snprintf(reason, n, "session: length %zu exceeds %d", chars, SAMPLE_SESSION_MAX);
        return SAMPLE_WIRE_REJECT;
    }
    if (len - s < OFF_FIXED_END) {
        snprintf(reason, n, "truncated: %zu bytes, the fixed fields need %zu", len,
                 s + OFF_FIXED_END);
        return SAMPLE_WIRE_REJECT;
    }
    int32_t nb = be32(b + s + OFF_N_BASIS);
    int32_t nw = be32(b + s + OFF_N_BASIS + 4);
    if (nw < 0 || nw > SAMPLE_WEIGHTS_MAX) {
        snprintf(reason, n, "n_weights: %d outside 0..%d", (int)nw, SAMPLE_WEIGHTS_MAX);
        return SAMPLE_WIRE_REJECT;
    }
    if (nb < 1 || nb > DMP_MAX_BASIS) {
        snprintf(reason, n, "n_basis: %d outside 1..%d", (int)nb, DMP_MAX_BASIS);
        return SAMPLE_WIRE_REJECT;
    }
    if (nw != WAM_DOF * nb) {
        snprintf(reason, n, "n_weights: %d != 7 * n_basis (%d)", (int)nw, WAM_DOF * nb);
        return SAMPLE_WIRE_REJECT;
    }
    size_t want = sample_wire_size(chars, nw);
    if (len != want) {
        snprintf(reason, n, "size: %zu bytes, expected %zu for n_weights %d", len, want, (int)nw);
        return SAMPLE_WIRE_REJECT;
    }
    return SAMPLE_WIRE_OK;
}
