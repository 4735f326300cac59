/* test_lcm_wire.c - the layout check generated from lcmtypes/ (lcm_wire.h), the
 * command intake (command_intake.h) and the rate-limited log (rate_log.h). The packet
 * of issue 23 (25 bytes on WAM_COMMAND_<id>, a negative string length that crashed
 * rt_ctrl in the lcm-gen decoder) is refused before any decoder; every cut of a valid
 * packet is refused; a valid one passes and decodes. Run under ASan/UBSan by
 * make asan-test, on heap copies of exactly the bytes, so a read past them shows. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "runtime/wire/command_intake.h"
#include "runtime/wire/lcm_wire.h"
#include "runtime/lcm/rate_log.h"
#include "wam_wire.h"

static int check_copy(const lcm_wire_type *t, const uint8_t *src, size_t len, char *reason, size_t n)
{
    uint8_t *copy = malloc(len ? len : 1);
    memcpy(copy, src, len);
    int rc = lcm_wire_check(t, copy, len, NULL, reason, n);
    free(copy);
    return rc;
}

static int intake_copy(const uint8_t *src, size_t len, int32_t caps, char *reason, size_t n)
{
    uint8_t *copy = malloc(len ? len : 1);
    memcpy(copy, src, len);
    command_ctx ctx = { .controller_id = "cp9", .instance = 77, .command_seq = 5, .capabilities = caps,
                        .now_us = 1000000 };
    int rc = command_intake(copy, len, &ctx, NULL, reason, n);
    free(copy);
    return rc;
}

/* Every cut of a valid packet, and one byte more, are refused with a reason. */
static void cuts(const lcm_wire_type *t, const uint8_t *buf, size_t len)
{
    char reason[512];
    CHECK(check_copy(t, buf, len, reason, sizeof reason) == 0, "%s: valid packet: %s", t->name, reason);
    int bad = 0;
    for (size_t k = 0; k < len; k++)
        if (check_copy(t, buf, k, reason, sizeof reason) != -1 || !reason[0]) bad++;
    CHECK(bad == 0, "%s: %d of %zu cuts passed or had no reason", t->name, bad, len);
    uint8_t *more = calloc(1, len + 1);
    memcpy(more, buf, len);
    CHECK(check_copy(t, more, len + 1, reason, sizeof reason) == -1 && strstr(reason, "size:"),
          "%s: a trailing byte: %s", t->name, reason);
    free(more);
}

static void put32(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    p[0] = (uint8_t)(u >> 24); p[1] = (uint8_t)(u >> 16); p[2] = (uint8_t)(u >> 8); p[3] = (uint8_t)u;
}

static void commands(void)
{
    static uint8_t buf[1024];
    char reason[512];
    wamlcm_controller_command_t m = { .utime = 1000000, .controller_id = "cp9", .instance = 77, .seq = 5,
                                      .command = WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE };
    int len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    CHECK(len > 0, "encoded %d", len);
    cuts(&wam_wire_controller_command_t, buf, (size_t)len);
    const int32_t can = WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE;
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_DO, "reactivate: %s", reason);
    CHECK(intake_copy(buf, (size_t)len, 0, reason, sizeof reason) == COMMAND_CANNOT
          && strstr(reason, "CAP_REACTIVATE"), "no CAP_REACTIVATE: %s", reason);
    m.command = 9;
    len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_UNKNOWN
          && strstr(reason, "command 9: unknown"), "unknown: %s", reason);
    m.controller_id = "other";
    len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_NOT_OURS, "not ours: %s", reason);

    /* Issue 23: this packet (of the command layout before instance and seq) stopped
     * rt_ctrl with SIGSEGV (negative string length); now it is not even the type. */
    static const uint8_t crash[25] = { 0xc9, 0x7d, 0x3b, 0xdc, 0x3e, 0xc1, 0xb7, 0xcf, 0, 0, 0, 0, 0, 0, 0,
                                       0x7b, 0x9c, 0x0a, 0x1e, 0xe9, 0x63, 0x66, 0x30, 0x00, 0x01 };
    CHECK(intake_copy(crash, sizeof crash, can, reason, sizeof reason) == COMMAND_MALFORMED && reason[0],
          "issue 23 packet: %s", reason);
    /* The same attack in today's layout: a negative controller_id length. */
    m.controller_id = "cp9";
    m.command = WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE;
    len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    put32(buf + 16, (int32_t)0x9c0a1ee9);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_MALFORMED
          && strstr(reason, "controller_id: length field -1677058327 outside 1.."), "negative length: %s", reason);
    /* A positive length the decoder would malloc (and mlockall lock): refused. */
    m.controller_id = "cp9";
    len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    put32(buf + 16, 0x7fffffff);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_MALFORMED
          && strstr(reason, "length field 2147483647"), "huge length: %s", reason);
    /* Over the cap: 33 characters (CONTROLLER_ID_MAX 32). */
    char id33[34];
    memset(id33, 'a', 33); id33[33] = '\0';
    m.controller_id = id33;
    len = wamlcm_controller_command_t_encode(buf, 0, sizeof buf, &m);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_MALFORMED
          && strstr(reason, "controller_id: length 33 exceeds 32"), "over the cap: %s", reason);
    /* Another type's packet on the channel. */
    wamlcm_arm_state_t st;
    memset(&st, 0, sizeof st);
    st.controller_id = "cp9";
    len = wamlcm_arm_state_t_encode(buf, 0, sizeof buf, &st);
    CHECK(len > 0, "arm_state_t encoded %d", len);
    CHECK(intake_copy(buf, (size_t)len, can, reason, sizeof reason) == COMMAND_MALFORMED
          && strstr(reason, "is not controller_command_t's"), "wrong type: %s", reason);
    cuts(&wam_wire_arm_state_t, buf, (size_t)len);
}

static void status_and_trace(void)
{
    static uint8_t buf[8192];
    char reason[512];
    wamlcm_controller_status_t s;
    memset(&s, 0, sizeof s);
    s.controller_id = "sim0"; s.backend = "sim"; s.fault_reason = ""; s.config_hash = "0123456789abcdef";
    int len = wamlcm_controller_status_t_encode(buf, 0, sizeof buf, &s);
    cuts(&wam_wire_controller_status_t, buf, (size_t)len);
    /* An embedded NUL and an unterminated string stop nothing but are refused. */
    uint8_t *p = buf + 16 + 4;                         /* controller_id's characters */
    p[1] = 0;
    CHECK(check_copy(&wam_wire_controller_status_t, buf, (size_t)len, reason, sizeof reason) == -1
          && strstr(reason, "controller_id: embedded NUL at byte 2"), "embedded NUL: %s", reason);
    p[1] = 'i'; p[4] = 'x';
    CHECK(check_copy(&wam_wire_controller_status_t, buf, (size_t)len, reason, sizeof reason) == -1
          && strstr(reason, "controller_id: not NUL-terminated"), "unterminated: %s", reason);

    /* A 2-D variable array: n rows of 7 and of 3. */
    enum { N = 3 };
    static double t[N], rows7[N][7], rows3[N][3];
    static int8_t mode[N];
    double *r7[N], *r3[N];
    for (int i = 0; i < N; i++) { r7[i] = rows7[i]; r3[i] = rows3[i]; }
    wamlcm_rollout_trace_t tr;
    memset(&tr, 0, sizeof tr);
    tr.session = "s"; tr.controller_id = "sim0"; tr.n = N; tr.t = t; tr.mode = mode;
    tr.q = tr.qd = tr.q_des = tr.qd_des = tr.tau_cmd = tr.tau_meas = r7;
    tr.racket_pos = tr.racket_vel = tr.racket_normal = tr.shuttle_pos = r3;
    len = wamlcm_rollout_trace_t_encode(buf, 0, sizeof buf, &tr);
    CHECK(len > 0, "trace encoded %d", len);
    cuts(&wam_wire_rollout_trace_t, buf, (size_t)len);
    lcm_wire_walk w;
    CHECK(lcm_wire_check(&wam_wire_rollout_trace_t, buf, (size_t)len, &w, reason, sizeof reason) == 0
          && w.walked == wam_wire_rollout_trace_t.n_fields && w.ival[WAM_WIRE_ROLLOUT_TRACE_T_F_N] == N,
          "trace walk: %d fields, n %lld", w.walked, (long long)w.ival[WAM_WIRE_ROLLOUT_TRACE_T_F_N]);
    /* n past its cap, and negative. */
    size_t off_n = w.off[WAM_WIRE_ROLLOUT_TRACE_T_F_N];
    put32(buf + off_n, WAMLCM_ROLLOUT_TRACE_T_N_MAX + 1);
    CHECK(check_copy(&wam_wire_rollout_trace_t, buf, (size_t)len, reason, sizeof reason) == -1
          && strstr(reason, "n: 2000001 outside 0..2000000"), "n over the cap: %s", reason);
    put32(buf + off_n, -1);
    CHECK(check_copy(&wam_wire_rollout_trace_t, buf, (size_t)len, reason, sizeof reason) == -1
          && strstr(reason, "n: -1 outside"), "negative n: %s", reason);
}

static void rate_limited(void)
{
    FILE *out = tmpfile();
    CHECK(out != NULL, "tmpfile");
    if (!out) return;
    rate_log r;
    rate_log_init(&r, "WAM_COMMAND_x: malformed packet", 1.0);
    int lines = 0;
    for (int i = 0; i < 1000; i++) lines += rate_log_note(&r, out, 10.0 + i * 0.0005, "bad");
    CHECK(lines == 1, "1000 events in 0.5 s: %d line(s)", lines);
    CHECK(rate_log_note(&r, out, 11.2, "bad") == 1, "a line after the period");
    fflush(out);
    rewind(out);
    char text[512] = "";
    size_t got = fread(text, 1, sizeof text - 1, out);
    text[got] = '\0';
    CHECK(strstr(text, "(1 in all)") && strstr(text, "(1000 since the last line, 1001 in all)"),
          "the count is told: %s", text);
    fclose(out);
}

int main(void)
{
    commands();
    status_and_trace();
    rate_limited();
    return check_summary("test_lcm_wire");
}
