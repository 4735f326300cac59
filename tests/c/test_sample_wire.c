/* test_sample_wire.c - malformed policy_sample_t packets never reach the generated
 * decoder unchecked: each is dropped (ids unreadable) or rejected with a reason
 * naming the field and the limit, and a well-formed one still passes. Run under
 * ASan/UBSan (make asan-test): before the pre-decoder, the negative string length,
 * the huge n_weights and the unterminated session were out-of-bounds reads/writes. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "runtime/wire/sample_wire.h"
#include "runtime/wire/validate.h"

static wam_robot_params robot;
static wam_task_params task;
static validate_ctx V;
static double W[WAM_DOF * DMP_MAX_BASIS];

static int encode_n(uint8_t *buf, int cap, const char *session, int nb, int nw);

/* A contextual sample: n_context, n_gain, the deadline and the fallback as given. */
static int ctx_nc = 0, ctx_ng = 0, ctx_fallback = 0;
static double ctx_deadline = 0.0, ctx_scale0 = 1.0;
static double G[(2 * WAM_DOF + 1 + WAM_DOF * DMP_MAX_BASIS) * 6];

static int encode_good(uint8_t *buf, int cap, const char *session)
{
    return encode_n(buf, cap, session, 5, 35);
}

static int encode_n(uint8_t *buf, int cap, const char *session, int nb, int nw)
{
    static const double qs[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
    static const double qh[WAM_DOF] = { 0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
    static const double qdh[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };
    wamlcm_policy_sample_t m;
    memset(&m, 0, sizeof m);
    m.session = (char *)session;
    m.iteration = 3;
    m.sample_index = 4;
    m.sample_id = 1234;
    m.attempt = 1;
    for (int i = 0; i < 16; i++) m.token[i] = (int8_t)(0xA0 + i);
    memcpy(m.q_start, qs, sizeof m.q_start);
    memcpy(m.q_hit, qh, sizeof m.q_hit);
    memcpy(m.qd_hit, qdh, sizeof m.qd_hit);
    m.t_hit = 0.5;
    m.t_end = 0.8;
    m.n_basis = nb;
    m.n_weights = nw;
    for (int i = 0; i < nw; i++) W[i] = 0.05 * (i % 3);
    m.weights = W;
    double mean[6] = { -4.0, 0.0, 2.5, 9.0, 0.0, 3.0 }, scale[6] = { 1, 1, 1, 1, 1, 1 };
    scale[0] = ctx_scale0;
    m.n_context = ctx_nc;
    m.context_mean = mean;
    m.context_scale = scale;
    m.n_gain = ctx_ng;
    for (int i = 0; i < ctx_ng && i < (int)(sizeof G / sizeof G[0]); i++) G[i] = 1e-4 * (i % 5);
    m.gain = G;
    m.estimate_deadline = ctx_deadline;
    m.fallback = (int8_t)ctx_fallback;
    return wamlcm_policy_sample_t_encode(buf, 0, cap, &m);
}

static void put32(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    p[0] = (uint8_t)(u >> 24); p[1] = (uint8_t)(u >> 16); p[2] = (uint8_t)(u >> 8); p[3] = (uint8_t)u;
}

/* Run the whole intake path (pre-decoder, decode, validation) on a heap copy of
 * exactly len bytes, so ASan sees any read past the packet. */
static int intake(const uint8_t *src, size_t len, job_id *id, char *reason, size_t n)
{
    uint8_t *copy = malloc(len ? len : 1);
    memcpy(copy, src, len);
    static ctrl_job job;
    int rc = validate_packet(&V, copy, len, &job, id, reason, n);
    free(copy);
    return rc;
}

static void expect(const uint8_t *buf, size_t len, int want, const char *needle, const char *what)
{
    job_id id;
    char reason[512] = "";
    int rc = intake(buf, len, &id, reason, sizeof reason);
    CHECK(rc == want, "%s: rc %d, want %d (%s)", what, rc, want, reason);
    CHECK(strstr(reason, needle) != NULL, "%s: reason '%s' names '%s'", what, reason, needle);
    if (want == SAMPLE_WIRE_REJECT) {
        CHECK(id.sample_id == 1234 && id.attempt == 1 && id.iteration == 3 && id.sample_index == 4,
              "%s: ids recovered (%lld/%d)", what, (long long)id.sample_id, id.attempt);
        CHECK(id.token[0] == 0xA0 && id.token[15] == 0xAF, "%s: token recovered (a REJECTED result echoes it)", what);
    }
}

int main(void)
{
    char err[256];
    CHECK(wam_robot_load("config/wam7.toml", &robot, err, sizeof err) == 0, "%s", err);
    CHECK(wam_task_load("config/tasks/wam_badminton.toml", &task, err, sizeof err) == 0, "%s", err);
    V = (validate_ctx){ .robot = &robot, .task = &task, .dt = 0.002 };
    static uint8_t buf[8192], pkt[8192];
    const char *sess = "run-1";
    int len = encode_good(buf, sizeof buf, sess);
    CHECK(len > 0 && (size_t)len == sample_wire_size(strlen(sess), 35), "encoded %d bytes", len);
    const size_t s = 20 + strlen(sess) + 1;     /* first byte after the session */

    job_id id;
    char reason[512] = "";
    CHECK(intake(buf, (size_t)len, &id, reason, sizeof reason) == SAMPLE_WIRE_OK,
          "good packet: %s", reason);
    CHECK(strcmp(id.session, "run-1") == 0 && id.sample_id == 1234, "good ids");
    CHECK(id.token[0] == 0xA0 && id.token[15] == 0xAF, "good token");

    /* Wrong fingerprint: not a policy_sample_t at all. */
    memcpy(pkt, buf, (size_t)len); pkt[3] ^= 0x55;
    expect(pkt, (size_t)len, SAMPLE_WIRE_DROP, "fingerprint", "wrong fingerprint");

    /* Negative session length (the decoder's memcpy of (size_t)-1 bytes). */
    memcpy(pkt, buf, (size_t)len); put32(pkt + 16, -1);
    expect(pkt, (size_t)len, SAMPLE_WIRE_DROP, "session: length field -1", "negative string length");
    memcpy(pkt, buf, (size_t)len); put32(pkt + 16, 0);
    expect(pkt, (size_t)len, SAMPLE_WIRE_DROP, "session: length field 0", "zero string length");
    /* A session length beyond the packet. */
    memcpy(pkt, buf, (size_t)len); put32(pkt + 16, 100000);
    expect(pkt, (size_t)len, SAMPLE_WIRE_DROP, "outside 1..", "string length past the end");

    /* n_weights >= 2^28: 8 * n overflows the decoder's int byte count. */
    memcpy(pkt, buf, (size_t)len); put32(pkt + s + 232, 1 << 28);
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "n_weights: 268435456 outside 0..448", "n_weights 2^28");
    memcpy(pkt, buf, (size_t)len); put32(pkt + s + 232, -7);
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "n_weights: -7 outside", "negative n_weights");
    /* n_weights within its cap but not 7 * n_basis: a rule the layout does not know. */
    int l42 = encode_n(pkt, sizeof pkt, sess, 5, 42);
    expect(pkt, (size_t)l42, SAMPLE_WIRE_REJECT, "n_weights: 42 != 7 * n_basis (35)", "n_weights vs n_basis");
    memcpy(pkt, buf, (size_t)len); put32(pkt + s + 228, 6); put32(pkt + s + 232, 42);
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "truncated: 559 bytes, weights needs 598",
           "consistent counts, too few bytes");
    memcpy(pkt, buf, (size_t)len); put32(pkt + s + 228, 1000);
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "n_basis: 1000 outside 1..64", "n_basis cap");

    /* Truncated: before the ids (dropped), inside the fixed fields and inside the
     * weights (rejected, ids known), and one byte too many. */
    expect(buf, 12, SAMPLE_WIRE_DROP, "truncated", "12 bytes");
    expect(buf, s + 10, SAMPLE_WIRE_DROP, "sample_id needs", "cut in the ids");
    expect(buf, s + 100, SAMPLE_WIRE_REJECT, "q_hit needs", "cut in the fixed part");
    expect(buf, (size_t)len - 20, SAMPLE_WIRE_REJECT, "weights needs", "cut in the weights");
    expect(buf, (size_t)len - 3, SAMPLE_WIRE_REJECT, "estimate_deadline needs", "cut in the context");
    memcpy(pkt, buf, (size_t)len); pkt[len] = 0;
    expect(pkt, (size_t)len + 1, SAMPLE_WIRE_REJECT, "size: 560 bytes, expected 559", "trailing byte");
    /* Every length short of the whole packet is refused, dropped or rejected. */
    for (size_t k = 0; k < (size_t)len; k++) {
        job_id jd;
        char r2[512] = "";
        int rc2 = intake(buf, k, &jd, r2, sizeof r2);
        CHECK(rc2 != SAMPLE_WIRE_OK && r2[0], "cut at %zu bytes: rc %d (%s)", k, rc2, r2);
    }

    /* Unterminated session: the NUL replaced by a character; the ids that follow
     * are still at their offsets, and the echoed session is terminated. */
    memcpy(pkt, buf, (size_t)len); pkt[20 + strlen(sess)] = 'X';
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "session: not NUL-terminated", "unterminated session");
    intake(pkt, (size_t)len, &id, reason, sizeof reason);
    CHECK(strlen(id.session) == strlen(sess) && !strncmp(id.session, sess, strlen(sess)),
          "echoed session '%s' is the 5 characters, terminated", id.session);
    memcpy(pkt, buf, (size_t)len); pkt[21] = 0;
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "embedded NUL", "embedded NUL");

    /* Over-long session: 80 characters (limit 63), rejected with the ids, echoed
     * truncated. */
    char longs[81];
    memset(longs, 'a', 80); longs[80] = '\0';
    int l2 = encode_good(pkt, sizeof pkt, longs);
    expect(pkt, (size_t)l2, SAMPLE_WIRE_REJECT, "session: length 80 exceeds 63", "over-long session");
    intake(pkt, (size_t)l2, &id, reason, sizeof reason);
    CHECK(strlen(id.session) == 63, "echoed truncated to 63: %zu", strlen(id.session));

    /* Validation still runs after the wire checks (a NaN weight). */
    memcpy(pkt, buf, (size_t)len);
    memset(pkt + s + 236, 0xFF, 8);     /* weights[1] = NaN */
    expect(pkt, (size_t)len, SAMPLE_WIRE_REJECT, "weights[1]: non-finite", "NaN weight");

    /* The contextual strike: a full gain is taken into the job; the rules the layout
     * does not know are rejected with the field named. */
    const int np = 2 * WAM_DOF + 1 + 35;
    ctx_nc = 6; ctx_ng = np * 6; ctx_deadline = 0.3; ctx_fallback = 1;
    int lc = encode_good(pkt, sizeof pkt, sess);
    static ctrl_job cj;
    job_id cid;
    CHECK(validate_packet(&V, pkt, (size_t)lc, &cj, &cid, reason, sizeof reason) == SAMPLE_WIRE_OK,
          "contextual sample: %s", reason);
    CHECK(cj.n_context == 6 && cj.fallback == 1 && cj.estimate_deadline == 0.3 && cj.context_mean[0] == -4.0
          && cj.gain[np * 6 - 1] == G[np * 6 - 1], "contextual fields in the job");
    ctx_nc = 3; ctx_ng = np * 3;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "n_context: 3, expected 0", "n_context 3");
    ctx_nc = 6; ctx_ng = np * 6 - 1;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "n_gain: 299 != n_params (50) * n_context (6)", "n_gain");
    ctx_ng = np * 6; ctx_deadline = 0.6;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "estimate_deadline: 0.600000 s outside (0, t_hit", "deadline");
    ctx_deadline = 0.3; ctx_fallback = 2;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "fallback: 2", "fallback");
    ctx_fallback = 0; ctx_scale0 = 0.0;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "context_scale[1]: 0, must be > 0", "scale");
    ctx_nc = 0; ctx_ng = 6;
    lc = encode_good(pkt, sizeof pkt, sess);
    expect(pkt, (size_t)lc, SAMPLE_WIRE_REJECT, "n_gain: 6 != n_params (50) * n_context (0)", "gain of a fixed strike");
    return check_summary("test_sample_wire");
}
