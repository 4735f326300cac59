/* test_backend_can.c - the CAN backend's start-up and per-cycle logic against a
 * scripted fake bus: a virtual clock plus C models of pucks 1-7 and the safety
 * board that answer the host's frames the way docs/references.md describes. Every frame
 * the backend sends is logged with its time, so the tests assert the exact
 * per-cycle pattern, "no torque frame before activation / after a fault / from
 * stale data", and fault reasons within two cycles. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/can/error.h>

#include "hw/backends.h"
#include "fake_can_bus.h"
#include "wamlcm_controller_status_t.h"

/* ---- start-up --------------------------------------------------------------------- */

static void test_startup_ok(void)
{
    fakebus *b = calloc(1, sizeof *b); fake_init(b);
    wam_robot_params r; robot_init(&r);
    can_config cfg; test_config(&cfg);
    can_transport t; char err[256] = "";
    hw_backend *hw = make(b, &t, &r, &cfg, err, sizeof err);
    CHECK(hw != NULL, "startup: %s", err);
    if (!hw) { free(b); return; }
    CHECK(strcmp(hw->name, "can") == 0 && (hw->flags & HW_SAFE_TORQUE_OFF), "vtable");
    CHECK(hw->rollout_begin == NULL, "no rollout hook");
    /* GET STAT to 1..7 and 10 first, in that order. */
    static const uint32_t order[8] = {1, 2, 3, 4, 5, 6, 7, 10};
    for (int i = 0; i < 8; i++)
        CHECK(b->log[i].f.can_id == order[i] && b->log[i].f.len == 1 && b->log[i].f.data[0] == 5,
              "probe %d: id %x", i, (unsigned)b->log[i].f.can_id);
    /* No wake-up SETs when everything is READY; MODE=IDLE on group 4 sent. */
    int stat_sets = 0, mode_idle = 0;
    for (int i = 0; i < b->nlog; i++) {
        const struct can_frame *f = &b->log[i].f;
        if (f->data[0] == 0x85) stat_sets++;
        if (f->can_id == 0x404 && f->len == 4 && !memcmp(f->data, "\x88\x00\x00\x00", 4)) mode_idle++;
    }
    CHECK(stat_sets == 0 && mode_idle == 1, "stat sets %d, MODE=IDLE %d", stat_sets, mode_idle);
    CHECK(count_torque(b, 0) == 0, "no torque frames at start-up");
    CHECK(b->set_p_count == 0, "zeroed arm: no SET P");
    hw_backend_destroy(hw);
    free(b);
}

/* Start-up routes property replies by node (can_mailbox.h): a reply of another node
 * that comes while one node is asked is kept in its own box, and a reply already
 * there when that node is asked (stale: before its request) is not taken as the
 * answer. Here puck 5 "said" STAT = ERR before anyone asked: start-up still reads
 * its real STAT (READY) and succeeds. */
static void test_startup_routes_replies_by_node(void)
{
    can_fixture fx;
    fixture_init(&fx);
    reply_prop(fx.b, 5, WAM_PROP_STAT, WAM_STAT_ERR, 0, 0);
    reply_prop(fx.b, 10, WAM_PROP_VERS, 1, 0, 0);
    char err[256] = "";
    hw_backend *hw = make(fx.b, &fx.t, &fx.r, &fx.cfg, err, sizeof err);
    CHECK(hw != NULL, "start-up with stale replies of other nodes on the bus: %s", err);
    fixture_end(&fx, hw);
}

static void test_startup_wake(void)
{
    fakebus *b = calloc(1, sizeof *b); fake_init(b);
    b->stat[3] = WAM_STAT_RESET; b->stat[10] = WAM_STAT_RESET;
    wam_robot_params r; robot_init(&r);
    can_config cfg; test_config(&cfg); cfg.wake_wait = 1.0;
    can_transport t; char err[256] = "";
    hw_backend *hw = make(b, &t, &r, &cfg, err, sizeof err);
    CHECK(hw != NULL, "wake: %s", err);
    int64_t t3 = -1, t10 = -1, next = -1;
    for (int i = 0; i < b->nlog; i++) {
        const struct can_frame *f = &b->log[i].f;
        if (f->len == 4 && !memcmp(f->data, "\x85\x00\x02\x00", 4)) {
            if (f->can_id == 3) t3 = b->log[i].t;
            if (f->can_id == 10) t10 = b->log[i].t;
            next = i + 1 < b->nlog ? b->log[i + 1].t : -1;
        }
    }
    CHECK(t3 >= 0 && t10 >= 0, "SET STAT=2 (85 00 02 00) to pucks 3 and 10");
    CHECK(t10 - t3 >= 10 * MS, "10 ms apart: %lld ns", (long long)(t10 - t3));
    CHECK(next - t10 >= 1000 * MS, "silent for wake_wait: %lld ns", (long long)(next - t10));
    CHECK(b->stat[3] == WAM_STAT_READY && b->stat[10] == WAM_STAT_READY, "awake");
    hw_backend_destroy(hw);
    free(b);
}

static void expect_fail(fakebus *b, const can_config *cfg, const char *must1, const char *must2,
                        const char *what)
{
    wam_robot_params r; robot_init(&r);
    can_transport t; char err[256] = "";
    hw_backend *hw = make(b, &t, &r, cfg, err, sizeof err);
    CHECK(hw == NULL, "%s: should fail", what);
    CHECK(strstr(err, must1) != NULL && (!must2 || strstr(err, must2) != NULL),
          "%s: message '%s'", what, err);
    CHECK(count_torque(b, 0) == 0, "%s: no torque", what);
    hw_backend_destroy(hw);
}

static void test_startup_refusals(void)
{
    can_config cfg; test_config(&cfg);
    fakebus *b = calloc(1, sizeof *b);

    fake_init(b); b->vers[4] = 174;
    expect_fail(b, &cfg, "puck 4", "174", "old motor firmware");
    can_config nounits = cfg;
    nounits.units = CAN_UNITS_CTS;      /* ipnm and j2mp never read */
    fake_init(b);
    expect_fail(b, &nounits, "[can] ipnm j2mp missing", "motor units", "no motor units");
    fake_init(b); b->vers[10] = 60;
    expect_fail(b, &cfg, "safety", "60", "old safety firmware");
    fake_init(b); b->present[6] = 0;
    expect_fail(b, &cfg, "puck 6", "STAT", "missing puck");
    fake_init(b); b->present[10] = 0;
    expect_fail(b, &cfg, "safety board", "STAT", "missing safety board");
    fake_init(b); b->stat[2] = WAM_STAT_ERR;
    expect_fail(b, &cfg, "puck 2", "ERR", "puck in ERR");
    fake_init(b); b->zero = 0;
    expect_fail(b, &cfg, "not zeroed", "zero_policy", "not zeroed");
    fake_init(b); b->pidx[6] = 3;
    can_config strict = cfg; strict.set_groups = 0;
    expect_fail(b, &strict, "puck 6 PIDX", "expected 2", "wrong PIDX, set_groups false");
    fake_init(b); b->cts[1] = 0;
    expect_fail(b, &cfg, "puck 1", "CTS", "bad CTS");
    free(b);
}

static void test_startup_groups_and_units(void)
{
    fakebus *b = calloc(1, sizeof *b); fake_init(b);
    b->grp[5][1] = 1; b->pidx[5] = 4; b->grp[2][2] = 0;
    b->ipnm[2] = 3000;     /* mismatch with the config: the puck's value wins */
    wam_robot_params r; robot_init(&r);
    can_config cfg; test_config(&cfg);
    can_transport t; char err[256] = "";
    hw_backend *hw = make(b, &t, &r, &cfg, err, sizeof err);
    CHECK(hw != NULL, "groups: %s", err);
    if (!hw) { free(b); return; }
    CHECK(b->grp[5][1] == 2 && b->pidx[5] == 1 && b->grp[2][2] == 4, "groups rewritten");

    /* Activate and check a torque on joint 2 uses IPNM 3000 for puck 2. */
    double tau[WAM_DOF] = {0, -27.05, 0.454, -5.430, -0.060, -0.254, -0.001};
    run_cycle(b, hw, tau, 1);
    b->safety_mode = WAM_SAFETY_ACTIVE;
    for (int k = 0; k < 30; k++) run_cycle(b, hw, tau, 1);
    CHECK(b->torque_frames > 0, "torque after activation");
    wam_can_xform x;
    int cts[WAM_DOF]; double ip[WAM_DOF];
    for (int i = 0; i < WAM_DOF; i++) { cts[i] = 4096; ip[i] = b->ipnm[i + 1]; }
    wam_can_xform_init(&x, J2MP, cts, ip, err, sizeof err);
    double pu[WAM_DOF];
    wam_can_joint_to_puck_torque(&x, tau, pu);
    for (int i = 0; i < WAM_DOF; i++)
        CHECK(b->torque[i + 1] == wam_can_torque_quantize(pu[i]), "puck %d torque %d vs %d", i + 1,
              b->torque[i + 1], wam_can_torque_quantize(pu[i]));
    CHECK(b->torque[2] == (int)floor(-0.4923 * 3000 - 0.5) || abs(b->torque[2] + 1477) <= 2,
          "IPNM from the puck: %d", b->torque[2]);
    CHECK(b->torque[1] == 0 && b->torque[3] > 1100, "worked example units: %d %d", b->torque[1], b->torque[3]);
    hw_backend_destroy(hw);
    free(b);
}

static void test_startup_zero_home(void)
{
    fakebus *b = calloc(1, sizeof *b); fake_init(b);
    b->zero = 0;
    for (int p = 1; p <= 7; p++) b->pos[p] = 12345;   /* power-up garbage */
    wam_robot_params r; robot_init(&r);
    can_config cfg; test_config(&cfg); cfg.zero_policy = CAN_ZERO_HOME;
    can_transport t; char err[256] = "";
    hw_backend *hw = make(b, &t, &r, &cfg, err, sizeof err);
    CHECK(hw != NULL, "zero home: %s", err);
    if (!hw) { free(b); return; }
    CHECK(b->set_p_count == 7 && b->zero == 1 && b->ifault == 8, "SET P x7, ZERO=1, IFAULT=8");
    /* IFAULT comes before the first SET P, ZERO after the last. */
    int i_if = -1, i_p = -1, i_z = -1, i_plast = -1;
    for (int i = 0; i < b->nlog; i++) {
        const struct can_frame *f = &b->log[i].f;
        if (f->can_id == 10 && f->data[0] == (0x80 | 55)) i_if = i;
        if (f->can_id >= 1 && f->can_id <= 7 && f->data[0] == (0x80 | 48)) {
            if (i_p < 0) i_p = i;
            i_plast = i;
            CHECK(f->len == 6, "SET P is 32-bit (DLC 6)");
        }
        if (f->can_id == 10 && f->data[0] == (0x80 | 42)) i_z = i;
    }
    CHECK(i_if >= 0 && i_if < i_p && i_plast < i_z, "order IFAULT %d < P %d..%d < ZERO %d",
          i_if, i_p, i_plast, i_z);
    hw_state s;
    run_cycle(b, hw, (double[WAM_DOF]){0}, 0);
    hw->read(hw, 0, &s);
    for (int i = 0; i < WAM_DOF; i++) CHECK_NEAR(s.q[i], r.home_q[i], 1e-3, "at home after zeroing");
    hw_backend_destroy(hw);
    free(b);
}

/* ---- cycles -------------------------------------------------------------------------- */


static void test_cycle_pattern(void)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    can_transport t;
    hw_backend *hw = ready(b, &t, &r, &cfg);
    if (!hw) { free(b); return; }
    const double q0[WAM_DOF] = {0.1, -1.9, 0.2, 3.0, -0.3, 0.4, 0.5};
    set_pose(b, &r, q0);
    double tau[WAM_DOF] = {1, 2, 3, 4, 0.5, 0.5, 0.1};

    /* Before activation (safety IDLE): GET P every cycle, never a torque frame. */
    int from = b->nlog;
    for (int k = 0; k < 100; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        CHECK(k == 0 || c.rr == HW_OK, "read %d rc %d", k, c.rr);
        CHECK(c.rw == HW_OK, "write rc");
        CHECK(count_ids(b, c.first_log, 0x404) == 1, "one GET P per cycle");
        const struct can_frame *f0 = &b->log[c.first_log].f;
        CHECK(f0->can_id == 0x404 && f0->len == 1 && f0->data[0] == 0x30, "GET P first: 404#30");
    }
    CHECK(count_torque(b, from) == 0, "no torque frame before activation");
    /* Safety polls at 50 Hz = every 10 cycles at 500 Hz, to node 10, DLC 1. */
    int polls = count_ids(b, from, 0x00A);
    CHECK(polls == 10, "safety polls in 100 cycles: %d", polls);

    hw_state s;
    hw->read(hw, 0, &s);
    for (int i = 0; i < WAM_DOF; i++) CHECK_NEAR(s.q[i], q0[i], 2e-3, "decoded q");
    hw->write(hw, tau, 1);

    /* Shift-Activate: the next MODE poll sees ACTIVE, torque frames follow. */
    b->safety_mode = WAM_SAFETY_ACTIVE;
    int64_t t_act = b->now;
    int first_torque_cycle = -1;
    for (int k = 0; k < 40; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        int nt = count_torque(b, c.first_log);
        if (nt && first_torque_cycle < 0) first_torque_cycle = k;
        if (first_torque_cycle >= 0) {
            CHECK(nt == 2, "two torque frames per active cycle: %d", nt);
            /* Exact pattern in a cycle without a poll: 0x404, 0x401, 0x402. */
            int n = b->nlog - c.first_log;
            if (n == 3)
                CHECK(b->log[c.first_log + 1].f.can_id == 0x401 && b->log[c.first_log + 2].f.can_id == 0x402
                      && b->log[c.first_log + 1].f.len == 8 && b->log[c.first_log + 2].f.len == 8,
                      "pattern 404, 401, 402");
            else
                CHECK(n == 4 && b->log[c.first_log + 3].f.can_id == 0x00A, "poll after torques");
        }
    }
    CHECK(first_torque_cycle >= 0 && first_torque_cycle <= 20, "activation seen within 2 polls: %d",
          first_torque_cycle);
    for (int i = 0; i < b->nlog; i++)
        if (b->log[i].t < t_act) CHECK(b->log[i].f.can_id != 0x401 && b->log[i].f.can_id != 0x402,
                                       "no torque before activation");
    /* Wrist frame: slot 4 is zero. */
    for (int i = b->nlog - 1; i >= 0; i--)
        if (b->log[i].f.can_id == 0x402) {
            int16_t v[4];
            wam_can_decode_torques(&b->log[i].f, NULL, v);
            CHECK(v[3] == 0, "slot 4 of 0x402 is 0");
            break;
        }
    hw_backend_destroy(hw);
    free(b);
}


static void test_missing_replies(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {1, 1, 1, 1, 0.1, 0.1, 0.01};

    /* One missing reply: that cycle reads NODATA and sends no torque frame. */
    b->drop_mask = 1u << 2;
    cyc c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_NODATA && strstr(hw->reason, "puck(s) 3"), "nodata: %d '%s'", c.rr, hw->reason);
    CHECK(count_torque(b, c.first_log) == 0, "no torque from stale data");
    b->drop_mask = 0;
    /* The reply might still come: the next cycle is a fence (it waits, sends no
     * request); the one after writes it off and is complete again. */
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_NODATA && count_ids(b, c.first_log, 0x404) == 0 && count_ids(b, c.first_log, 0x003) == 1
          && strstr(hw->reason, "out of step")
          && strstr(hw->reason, "puck(s) 3") && count_torque(b, c.first_log) == 0,
          "fence cycle: %d '%s'", c.rr, hw->reason);
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_OK && count_torque(b, c.first_log) == 2, "recovers within 2 cycles");
    backend_can_stats st0; backend_can_get_stats(hw, &st0);
    CHECK(st0.markers == 1 && st0.resyncs == 1 && st0.fences == 1, "markers %ld, resyncs %ld, "
          "fences %ld", st0.markers, st0.resyncs, st0.fences);

    /* A late reply (after the window): NODATA, then drained next cycle as late. */
    b->late_mask = 1u << 1; b->late_ns = 1500 * US;
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_NODATA && count_torque(b, c.first_log) == 0, "late reply: nodata");
    b->late_mask = 0;
    c = run_cycle(b, hw, tau, 1);
    backend_can_stats st; backend_can_get_stats(hw, &st);
    CHECK(c.rr == HW_OK && st.late_replies == 1, "late reply drained: %ld", st.late_replies);

    /* missed_reply_cycles in a row: fault naming the puck, torque off, GET P goes on. */
    b->drop_mask = 1u << 4;
    int fault_at = -1, prev404 = 1;
    for (int k = 0; k < 10; k++) {
        c = run_cycle(b, hw, tau, 1);
        if (c.rr == HW_ERROR && fault_at < 0) {
            fault_at = k;
            CHECK(strstr(hw->reason, "puck(s) 5") && strstr(hw->reason, "5 consecutive"),
                  "reason '%s'", hw->reason);
            char why[HW_REASON_LEN];
            CHECK(hw->safety_ok(hw, why, sizeof why) == HW_ERROR && strstr(why, "puck(s) 5"),
                  "safety_ok reports the fault");
            CHECK(count_ids(b, c.first_log, 0x404) == 2, "GET P + MODE=IDLE to group 4");
        }
        if (fault_at >= 0) CHECK(count_torque(b, c.first_log) == 0, "no torque after fault");
        /* Before the fault a fence skips at most every other request; after it,
         * requests go out every cycle. */
        int n404 = count_ids(b, c.first_log, 0x404);
        CHECK(n404 >= 1 || (fault_at < 0 && prev404 >= 1), "position requests keep flowing (%d)", k);
        prev404 = n404;
    }
    CHECK(fault_at == fx.cfg.missed_reply_cycles - 1, "fault after %d cycles: %d", fx.cfg.missed_reply_cycles,
          fault_at);
    CHECK(b->mode[1] == WAM_MODE_IDLE, "pucks idled");
    /* Replies come back: still no torque (the fault latches). */
    b->drop_mask = 0;
    for (int k = 0; k < 30; k++) {
        c = run_cycle(b, hw, tau, 1);
        CHECK(c.rr == HW_OK && count_torque(b, c.first_log) == 0, "latched");
    }
    fixture_end(&fx, hw);
}

static void test_error_frames(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0};

    /* An error frame queued before a late reply: the drain goes past both, so the
     * late reply is not taken for this cycle's. */
    struct can_frame e = { .can_id = CAN_ERR_FLAG | CAN_ERR_LOSTARB, .len = 8 };
    push(b, b->now, &e, 1);
    struct can_frame late = { .can_id = wam_can_id_reply(3, WAM_CAN_GRP_POSITION), .len = 3 };
    wam_can_pos22_encode(b->pos[3], late.data);
    push(b, b->now, &late, 0);
    b->drop_mask = 1u << 2;
    cyc c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_NODATA && count_torque(b, c.first_log) == 0, "stale reply not used: %d", c.rr);
    b->drop_mask = 0;
    c = run_cycle(b, hw, tau, 1);   /* fence for puck 3's missing reply */
    CHECK(c.rr == HW_NODATA, "fence: %d", c.rr);
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_OK && count_torque(b, c.first_log) == 2, "lost arbitration: only counted");
    e.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL; e.data[1] = CAN_ERR_CRTL_RX_WARNING;
    push(b, b->now, &e, 1);
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_OK, "controller warning: only counted");

    e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF; e.data[1] = 0;
    push(b, b->now + 200 * US, &e, 1);   /* inside the reply window */
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_ERROR && strstr(hw->reason, "bus-off") && strstr(hw->reason, "fake0"),
          "bus-off: %d '%s'", c.rr, hw->reason);
    CHECK(count_torque(b, c.first_log) == 0, "no torque in the bus-off cycle");
    backend_can_stats st; backend_can_get_stats(hw, &st);
    CHECK(st.error_frames == 3, "error frames counted: %ld", st.error_frames);
    fixture_end(&fx, hw);
}

static void test_estop(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0.5, 0, 0, 0, 0, 0, 0};
    /* E-stop: the board drops to mode 0 and latches a heartbeat fault in PEN. */
    b->safety_mode = WAM_SAFETY_ESTOP;
    b->pen = 0u << 26 | 0x79u << 16 | 0x1 | 0x1 << 3 | 0x1 << 6 | 0x4 << 9 | 0x1 << 12;
    int fault_at = -1;
    for (int k = 0; k < 40; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        if ((c.rr == HW_DEACTIVATE || c.rw == HW_DEACTIVATE) && fault_at < 0) {
            fault_at = k;
            CHECK(strstr(hw->reason, "E-stop"), "reason '%s'", hw->reason);
        }
        if (fault_at >= 0) CHECK(count_torque(b, c.first_log) == 0, "no torque after E-stop");
        CHECK(count_ids(b, c.first_log, 0x404) >= 1, "GET P continues in fault");
    }
    /* Detection within the poll period (10 cycles at 50 Hz polls, MODE 3 in 4). */
    CHECK(fault_at >= 0 && fault_at <= 25, "E-stop detected at cycle %d", fault_at);
    char why[HW_REASON_LEN];
    CHECK(hw->safety_ok(hw, why, sizeof why) == HW_DEACTIVATE, "safety_ok: deactivate");
    fixture_end(&fx, hw);
}

/* Lifecycle: a latched fault (E-stop) is cleared by backend_can_activate without
 * a restart; torque flows again only after the board is seen IDLE, then ACTIVE. */
static void test_fault_clear_activate(void)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    can_transport t;
    char err[256] = "";
    hw_backend *hw = active(b, &t, &r, &cfg);
    if (!hw) { free(b); return; }
    double tau[WAM_DOF] = {0.5, 0, 0, 0, 0, 0, 0};
    b->safety_mode = WAM_SAFETY_ESTOP;
    int faulted = 0;
    for (int k = 0; k < 40 && !faulted; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        faulted = c.rr == HW_DEACTIVATE || c.rw == HW_DEACTIVATE;
    }
    char why[HW_REASON_LEN];
    CHECK(faulted && hw->safety_ok(hw, why, sizeof why) == HW_DEACTIVATE, "E-stop latched");
    /* Still latched while nobody clears it, whatever the board does. */
    b->safety_mode = WAM_SAFETY_IDLE;
    for (int k = 0; k < 10; k++) run_cycle(b, hw, tau, 1);
    b->safety_mode = WAM_SAFETY_ACTIVE;
    int from = b->nlog;
    for (int k = 0; k < 20; k++) run_cycle(b, hw, tau, 1);
    CHECK(count_torque(b, from) == 0, "latched: no torque without activate");
    CHECK(hw->safety_ok(hw, why, sizeof why) == HW_DEACTIVATE, "latched: still faulted");

    /* The operator resets the board (Shift-Idle) and the backend is activated, through
     * the vtable as rt_ctrl's controller does it (ctrl_io_reactivate, CAP_REACTIVATE). */
    b->safety_mode = WAM_SAFETY_IDLE;
    CHECK(hw->reactivate == backend_can_activate, "the CAN backend re-activates through its vtable");
    CHECK(hw_backend_capabilities(hw, NULL) & WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE, "CAP_REACTIVATE advertised");
    CHECK(hw->reactivate(hw, err, sizeof err) == 0, "activate: %s", err);
    CHECK(hw->safety_ok(hw, why, sizeof why) == HW_OK, "fault cleared: %s", why);
    backend_can_stats st;
    backend_can_get_stats(hw, &st);
    CHECK(!st.torque_enabled && st.safety_mode == WAM_SAFETY_IDLE, "armed, not active yet");
    from = b->nlog;
    int bad = 0;
    for (int k = 0; k < 5; k++) { cyc c = run_cycle(b, hw, tau, 1); bad += c.rr != HW_OK || c.rw != HW_OK; }
    CHECK(count_torque(b, from) == 0, "IDLE: no torque");
    b->safety_mode = WAM_SAFETY_ACTIVE;    /* Shift-Activate */
    from = b->nlog;
    for (int k = 0; k < 30; k++) { cyc c = run_cycle(b, hw, tau, 1); bad += c.rr != HW_OK || c.rw != HW_OK; }
    CHECK(bad == 0, "cycles again without a fault (%d bad)", bad);
    CHECK(count_torque(b, from) > 0, "torque flows again after IDLE -> ACTIVE");
    backend_can_get_stats(hw, &st);
    CHECK(st.torque_enabled, "torque enabled");

    /* Not a CAN backend: refused, not misread. */
    static hw_backend other;
    CHECK(backend_can_activate(&other, err, sizeof err) == -1 && strstr(err, "not a CAN backend"),
          "activate refuses another backend: %s", err);
    hw_backend_destroy(hw);
    free(b);
}

/* Like the mock's board: leaving ACTIVE is announced as SET MODE=0 to group 0
 * (0x540). The backend takes it as a hint, polls MODE at once, and faults within
 * two cycles. */
static void test_estop_broadcast(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0.5, 0, 0, 0, 0, 0, 0};
    for (int k = 0; k < 3; k++) run_cycle(b, hw, tau, 1);   /* mid poll period */
    b->safety_mode = WAM_SAFETY_ESTOP;
    struct can_frame f;
    wam_can_encode_set(&f, wam_can_id_reply(10, 0), 8, 0, 2);
    CHECK(f.can_id == 0x540, "broadcast id");
    push(b, b->now + 100 * US, &f, 0);
    int fault_at = -1;
    for (int k = 0; k < 5; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        if ((c.rr == HW_DEACTIVATE || c.rw == HW_DEACTIVATE) && fault_at < 0) fault_at = k;
        CHECK(count_torque(b, c.first_log) == 0, "no torque after the announcement (%d)", k);
    }
    CHECK(fault_at >= 0 && fault_at <= 1, "fault within two cycles: %d", fault_at);
    fixture_end(&fx, hw);
}

static void test_active_at_start_and_disable(void)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    can_transport t; char err[256] = "";
    fake_init(b); robot_init(&r);
    b->safety_mode = WAM_SAFETY_ACTIVE;    /* left active by a previous program */
    hw_backend *hw = make(b, &t, &r, &cfg, err, sizeof err);
    CHECK(hw != NULL, "active at start: %s", err);
    if (!hw) { free(b); return; }
    double tau[WAM_DOF] = {0.2, 0, 0, 0, 0, 0, 0};
    for (int k = 0; k < 50; k++) run_cycle(b, hw, tau, 1);
    CHECK(b->torque_frames == 0, "ACTIVE without a fresh IDLE: no torque");
    b->safety_mode = WAM_SAFETY_IDLE;       /* Shift-Idle */
    for (int k = 0; k < 30; k++) run_cycle(b, hw, tau, 1);
    CHECK(b->torque_frames == 0, "IDLE: no torque");
    b->safety_mode = WAM_SAFETY_ACTIVE;     /* Shift-Activate */
    for (int k = 0; k < 30; k++) run_cycle(b, hw, tau, 1);
    CHECK(b->torque_frames > 0, "IDLE then ACTIVE: torque");

    /* The controller stops torque (its own fault): pucks idled, no torque after. */
    int before = b->torque_frames;
    cyc c = run_cycle(b, hw, tau, 0);
    CHECK(count_ids(b, c.first_log, 0x404) == 2 && b->mode[1] == WAM_MODE_IDLE, "MODE=IDLE sent");
    for (int k = 0; k < 30; k++) run_cycle(b, hw, tau, 1);
    CHECK(b->torque_frames == before, "no torque until the pendant re-activates");
    hw_backend_destroy(hw);
    free(b);
}

static void test_jump_and_velocity(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0};
    /* Constant joint velocity 0.5 rad/s on every joint: qd converges to 0.5. */
    double q[WAM_DOF] = {0};
    hw_state s;
    for (int k = 0; k < 200; k++) {
        for (int i = 0; i < WAM_DOF; i++) q[i] = 0.5 * DT * k;
        set_pose(b, &fx.r, q);
        int64_t start = b->now;
        hw->read(hw, 0, &s);
        hw->write(hw, tau, 1);
        b->now = start + (int64_t)(DT * 1e9);
    }
    for (int i = 0; i < WAM_DOF; i++) CHECK_NEAR(s.qd[i], 0.5, 0.02, "filtered velocity");
    /* A 0.3 rad step on joint 4 in one cycle: fault at once, no torque frame. */
    q[3] += 0.3;
    set_pose(b, &fx.r, q);
    cyc c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_ERROR && strstr(hw->reason, "joint 4") && strstr(hw->reason, "jump"),
          "jump: %d '%s'", c.rr, hw->reason);
    CHECK(count_torque(b, c.first_log) == 0, "no torque on a jump");
    fixture_end(&fx, hw);
}

static void test_safety_silent(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0};
    b->safety_silent = 1;
    int fault = 0;
    for (int k = 0; k < 80 && !fault; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        if (c.rw == HW_ERROR || c.rr == HW_ERROR) {
            fault = 1;
            CHECK(strstr(hw->reason, "safety board"), "reason '%s'", hw->reason);
        }
    }
    CHECK(fault, "silent safety board is a fault");
    fixture_end(&fx, hw);
}

/* Frames 0x00A#05 (lockstep's sync GET STAT to the safety board) the backend sent since `from`. */
static int count_syncs(const fakebus *b, int from)
{
    int n = 0;
    for (int i = from; i < b->nlog; i++)
        if (b->log[i].f.can_id == 0x00A && b->log[i].f.len == 1 && b->log[i].f.data[0] == 5) n++;
    return n;
}

/* A lockstep backend on a bus that answers in order (can_mock), activated. */
static hw_backend *lockstep_active(fakebus *b, can_transport *t, wam_robot_params *r, can_config *cfg)
{
    fake_init(b); robot_init(r);
    b->in_order = 1;
    cfg->lockstep = 1;
    cfg->missed_reply_cycles = 2;
    char err[256] = "";
    hw_backend *hw = make(b, t, r, cfg, err, sizeof err);
    CHECK(hw != NULL, "lockstep start-up: %s", err);
    if (!hw) return NULL;
    double z[WAM_DOF] = {0};
    run_cycle(b, hw, z, 1);
    b->safety_mode = WAM_SAFETY_ACTIVE;
    for (int k = 0; k < 25; k++) run_cycle(b, hw, z, 1);
    backend_can_stats st;
    backend_can_get_stats(hw, &st);
    CHECK(st.torque_enabled, "lockstep: active");
    return hw;
}

/* [can] lockstep (test rigs): a cycle ends when the bus has answered its sync GET
 * (GET STAT to the safety board after the requests), never at a deadline. A bus far
 * slower than a period, and than the former 0.5 s per-cycle bound, gives complete
 * cycles with torque; velocities use the nominal period; a dropped or a
 * one-request-behind puck still faults after missed_reply_cycles naming that puck
 * alone; only a bus that stops answering waits lockstep_reply_timeout of silence. */
static void test_lockstep(void)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    can_transport t;
    hw_backend *hw = active(b, &t, &r, &cfg);
    CHECK(hw && !(hw->flags & HW_LOCKSTEP), "no lockstep by default");
    if (hw) {
        double z[WAM_DOF] = {0};
        int first = b->nlog;
        for (int k = 0; k < 20; k++) run_cycle(b, hw, z, 1);
        CHECK(count_syncs(b, first) == 0, "no sync GET on the real arm");
    }
    hw_backend_destroy(hw);

    test_config(&cfg);
    hw = lockstep_active(b, &t, &r, &cfg);
    if (!hw) { free(b); return; }
    CHECK(hw->flags & HW_LOCKSTEP, "lockstep flag");
    double tau[WAM_DOF] = {1, 1, 1, 1, 0.1, 0.1, 0.01};
    /* The whole bus answers 2 s late (1000 periods, 4x the former per-cycle bound). */
    b->lag_ns = 2000 * MS;
    double q[WAM_DOF] = {0};
    hw_state s;
    int ok = 1, layout = 1;
    int64_t t0 = b->now;
    for (int k = 0; k < 50; k++) {
        for (int i = 0; i < WAM_DOF; i++) q[i] = 0.5 * DT * k;
        set_pose(b, &r, q);
        int first = b->nlog;
        int rr = hw->read(hw, 0, &s);
        hw->write(hw, tau, 1);
        if (rr != HW_OK || count_torque(b, first) != 2) ok = 0;
        /* GET P, then the sync GET, then (after the replies) the two torque frames. */
        if (b->log[first].f.can_id != 0x404 || count_syncs(b, first) != 1
            || b->log[first + 1].f.can_id != 0x00A) layout = 0;
    }
    CHECK(ok, "every 2-s cycle complete, with torque");
    CHECK(layout, "each lockstep cycle: GET P, then one sync GET STAT to node 10");
    CHECK(b->now - t0 >= 50 * 2000 * MS, "the cycles really took 2 s each");
    /* 0.5 rad/s of plant time, although each cycle took 1000 periods of wall time. */
    for (int i = 0; i < WAM_DOF; i++) CHECK_NEAR(s.qd[i], 0.5, 0.02, "nominal-period velocity");
    backend_can_stats st; backend_can_get_stats(hw, &st);
    CHECK(st.late_replies == 0 && st.fences == 0, "no late replies (%ld), no fences (%ld)",
          st.late_replies, st.fences);
    CHECK(st.syncs >= 50, "syncs counted: %ld", st.syncs);
    /* A silent puck on the slow bus: missing at once (the sync reply came), fault
     * after missed_reply_cycles, naming puck 3 only. */
    b->drop_mask = 1u << 2;
    cyc c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_NODATA && count_torque(b, c.first_log) == 0, "first miss: nodata");
    CHECK(b->now - b->log[c.first_log].t < 2100 * MS, "a missing reply costs no extra wait");
    c = run_cycle(b, hw, tau, 1);
    CHECK(c.rr == HW_ERROR && strstr(hw->reason, "puck(s) 3 "), "second miss: fault '%s'", hw->reason);
    hw_backend_destroy(hw);

    /* Always one request behind (can_mock's "delay 3 1"), on a slow bus: never used,
     * the marker cannot resynchronise it, fault naming puck 3. */
    test_config(&cfg);
    hw = lockstep_active(b, &t, &r, &cfg);
    if (hw) {
        b->lag_ns = 700 * MS;
        b->hold_mask = 1u << 2;
        int fault = 0;
        for (int k = 0; k < 4 && !fault; k++) {
            c = run_cycle(b, hw, tau, 1);
            fault = c.rr == HW_ERROR;
        }
        CHECK(fault && strstr(hw->reason, "puck(s) 3 "), "one behind: fault '%s'", hw->reason);
        hw_backend_destroy(hw);
    }

    /* A bus that stops answering altogether: the cycle ends after
     * lockstep_reply_timeout of silence, all pucks missing. */
    test_config(&cfg);
    cfg.lockstep_reply_timeout = 3.0;
    hw = lockstep_active(b, &t, &r, &cfg);
    if (hw) {
        b->drop_mask = ALL_PUCKS_MASK;
        b->safety_silent = 1;
        c = run_cycle(b, hw, tau, 1);
        int64_t took = b->now - b->log[c.first_log].t;
        CHECK(c.rr == HW_NODATA && took >= 3000 * MS && took < 3100 * MS,
              "stopped bus: nodata after the silence bound (%.3f s)", (double)took / 1e9);
        c = run_cycle(b, hw, tau, 1);
        CHECK(c.rr == HW_ERROR && strstr(hw->reason, "1,2,3,4,5,6,7"), "stopped bus: fault '%s'",
              hw->reason);
        hw_backend_destroy(hw);
    }
    free(b);
}

/* A safety-board fault (torque, velocity, heartbeat) drops ACTIVE to IDLE, not to
 * E-stop: that is a fault too, not a fresh Shift-Idle. */
static void test_safety_idle_fault(void)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    can_transport t;
    hw_backend *hw = active(b, &t, &r, &cfg);
    if (!hw) { free(b); return; }
    double tau[WAM_DOF] = {0.5, 0, 0, 0, 0, 0, 0};
    b->safety_mode = WAM_SAFETY_IDLE;
    int fault_at = -1;
    for (int k = 0; k < 40; k++) {
        cyc c = run_cycle(b, hw, tau, 1);
        if ((c.rr == HW_DEACTIVATE || c.rw == HW_DEACTIVATE) && fault_at < 0) {
            fault_at = k;
            CHECK(strstr(hw->reason, "IDLE"), "reason '%s'", hw->reason);
        }
        if (fault_at >= 0) CHECK(count_torque(b, c.first_log) == 0, "no torque after IDLE");
    }
    CHECK(fault_at >= 0 && fault_at <= 25, "IDLE detected at cycle %d", fault_at);
    hw_backend_destroy(hw);
    free(b);
}


/* Replies that come after the wait (seen in a HIL capture under load): those of
 * cycle k must never be used as cycle k+1's, and the backend must be in step again
 * within 2 cycles of the last late request (STALE_RESYNC_CYCLES). Every cycle has
 * its own pose, so a reply from an earlier request is recognisable by its value. */
#define STALE_RESYNC_CYCLES 2

static int pose_matches(const hw_state *s, const double q[WAM_DOF])
{
    for (int i = 0; i < WAM_DOF; i++)
        if (fabs(s->q[i] - q[i]) > 3e-4) return 0;
    return 1;
}

static void stale_scenario(int64_t late_ns, int late_cycles, const char *what)
{
    fakebus *b = calloc(1, sizeof *b);
    wam_robot_params r; can_config cfg; test_config(&cfg);
    cfg.missed_reply_cycles = 50;   /* watch resynchronisation, not the fault */
    can_transport t;
    hw_backend *hw = active(b, &t, &r, &cfg);
    if (!hw) { free(b); return; }
    double tau[WAM_DOF] = {0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.01};
    double q[WAM_DOF];
    const int K = 5, N = 40;
    int stale_used = 0, first_ok_after = -1, torque_without_fresh = 0;
    for (int k = 0; k < N; k++) {
        for (int i = 0; i < WAM_DOF; i++) q[i] = 0.002 * k;   /* a new pose each cycle (from the start pose 0) */
        set_pose(b, &r, q);
        b->late_mask = (k >= K && k < K + late_cycles) ? ALL_PUCKS_MASK : 0;
        b->late_ns = late_ns;
        int64_t start = b->now;
        int first = b->nlog;
        hw_state s;
        int rr = hw->read(hw, 0, &s);
        hw->write(hw, tau, 1);
        if (b->now < start + (int64_t)(DT * 1e9)) b->now = start + (int64_t)(DT * 1e9);
        if (rr == HW_OK && !pose_matches(&s, q)) {
            stale_used++;
            fprintf(stderr, "%s: cycle %d used q[0] = %.4f, its own pose is %.4f\n", what, k,
                    s.q[0], q[0]);
        }
        if (rr != HW_OK && count_torque(b, first) != 0) torque_without_fresh++;
        if (k >= K + late_cycles && rr == HW_OK && first_ok_after < 0)
            first_ok_after = k - (K + late_cycles - 1);
    }
    backend_can_stats st; backend_can_get_stats(hw, &st);
    printf("test_backend_can: %s: stale used %d, in step %d cycle(s) after the last late "
           "request, late %ld, fences %ld, markers %ld\n", what, stale_used, first_ok_after,
           st.late_replies, st.fences, st.markers);
    CHECK(stale_used == 0, "%s: no cycle used an earlier request's replies (%d did)", what, stale_used);
    CHECK(first_ok_after >= 1 && first_ok_after <= STALE_RESYNC_CYCLES,
          "%s: in step within %d cycles: %d", what, STALE_RESYNC_CYCLES, first_ok_after);
    CHECK(torque_without_fresh == 0, "%s: no torque frame in a cycle without fresh replies", what);
    CHECK(st.torque_enabled, "%s: no fault", what);
    CHECK(st.late_replies >= 7, "%s: late replies counted: %ld", what, st.late_replies);
    hw_backend_destroy(hw);
    free(b);
}

/* A puck that is always one request behind (every reply, markers included, comes
 * out only with the next request): it cannot be brought back in step, so its
 * replies are never used and the backend faults naming it. */
static void test_always_one_behind(void)
{
    can_fixture fx;
    fixture_init(&fx);
    hw_backend *hw = fixture_active(&fx);
    if (!hw) { fixture_end(&fx, NULL); return; }
    fakebus *b = fx.b;
    double tau[WAM_DOF] = {0.5, 0, 0, 0, 0, 0, 0};
    double q[WAM_DOF];
    int stale_used = 0, fault_at = -1;
    b->hold_mask = 1u << 2;
    for (int k = 0; k < 20; k++) {
        for (int i = 0; i < WAM_DOF; i++) q[i] = 0.002 * k;
        set_pose(b, &fx.r, q);
        int64_t start = b->now;
        hw_state s;
        int rr = hw->read(hw, 0, &s);
        hw->write(hw, tau, 1);
        if (b->now < start + (int64_t)(DT * 1e9)) b->now = start + (int64_t)(DT * 1e9);
        if (rr == HW_OK && fault_at < 0 && !pose_matches(&s, q)) stale_used++;
        if (rr == HW_ERROR && fault_at < 0) {
            fault_at = k;
            CHECK(strstr(hw->reason, "puck(s) 3") != NULL, "reason '%s'", hw->reason);
        }
    }
    CHECK(stale_used == 0, "one behind: never used (%d)", stale_used);
    CHECK(fault_at >= 0 && fault_at < fx.cfg.missed_reply_cycles, "faults within %d cycles: %d",
          fx.cfg.missed_reply_cycles, fault_at);
    fixture_end(&fx, hw);
}

static void test_stale_replies(void)
{
    /* One request answered 2.1 ms late: its replies land in the next window among
     * that cycle's own (the old code kept "the newest" and used them). */
    stale_scenario(DT * 1e9 + 100 * US, 1, "one late batch");
    /* ... and 2.6 ms late: after that cycle's own. */
    stale_scenario(DT * 1e9 + 600 * US, 1, "one later batch");
    /* Three cycles of 1.2-period latency: the old code ran one request behind. */
    stale_scenario((int64_t)(1.2 * DT * 1e9), 3, "latency 1.2 periods x3");
    /* Replies just after the window (0.6 of the period). */
    stale_scenario((int64_t)(0.6 * DT * 1e9), 4, "latency 0.6 periods x4");
}

static void test_config_keys(void)
{
    can_config c; char err[256];
    can_config_defaults(&c);
    CHECK(can_config_load_string("[can]\nmissed_reply_cycles = 3\nzero_policy = \"home\"\n"
                                 "error_faults = [\"busoff\", \"ack\"]\nsafety_vl2 = 1.5\n"
                                 "set_groups = false\n", &c, err, sizeof err) == 0, "load: %s", err);
    CHECK(c.missed_reply_cycles == 3 && c.zero_policy == CAN_ZERO_HOME && !c.set_groups
          && c.error_fault_mask == (CAN_ERR_BUSOFF | CAN_ERR_ACK) && c.safety_vl2 == 1.5, "values");
    CHECK(c.reply_window == 0.5, "untouched default");
    can_config_defaults(&c);
    CHECK(can_config_load_string("[can]\nmised_reply_cycles = 3\n", &c, err, sizeof err) == -1,
          "typo rejected: %s", err);
    CHECK(can_config_load_string("[can]\nzero_policy = \"maybe\"\n", &c, err, sizeof err) == -1
          && strstr(err, "zero_policy"), "bad policy: %s", err);
    CHECK(can_config_load_string("[can]\nerror_faults = [\"bus-off\"]\n", &c, err, sizeof err) == -1,
          "bad class: %s", err);
    CHECK(can_config_load_string("[can]\nreply_window = 2.0\n", &c, err, sizeof err) == -1
          && strstr(err, "<string>:2: [can] reply_window = 2 out of range [0.05, 1]"), "range: %s", err);
    can_config_defaults(&c);
    CHECK(!c.lockstep && c.lockstep_reply_timeout == 30.0, "lockstep off by default");
    CHECK(can_config_load_string("[can]\nlockstep = true\nlockstep_reply_timeout = 2.0\n", &c, err,
                                 sizeof err) == 0 && c.lockstep && c.lockstep_reply_timeout == 2.0,
          "lockstep keys: %s", err);
    CHECK(can_config_load_string("[can]\nlockstep_reply_timeout = 0\n", &c, err, sizeof err) == -1,
          "timeout range: %s", err);
    FILE *f = fopen("config/wam7.toml", "r");
    if (f) {
        fclose(f);
        can_config_defaults(&c);
        CHECK(can_config_load("config/wam7.toml", &c, err, sizeof err) == 0, "wam7.toml: %s", err);
        CHECK(!c.lockstep, "wam7.toml: never lockstep on the real arm");
    }
}

int main(void)
{
    test_startup_ok();
    test_startup_wake();
    test_startup_refusals();
    test_startup_groups_and_units();
    test_startup_zero_home();
    test_cycle_pattern();
    test_missing_replies();
    test_error_frames();
    test_estop();
    test_estop_broadcast();
    test_fault_clear_activate();
    test_startup_routes_replies_by_node();
    test_active_at_start_and_disable();
    test_jump_and_velocity();
    test_safety_silent();
    test_lockstep();
    test_safety_idle_fault();
    test_stale_replies();
    test_always_one_behind();
    test_config_keys();
    return check_summary("test_backend_can");
}
