/* SPDX-License-Identifier: MIT */
/* can_startup.c - the CAN backend's lifecycle, plain blocking code (non-RT):
 * configure (find and wake the pucks, firmware, units, groups) and activate
 * (MODE=IDLE, safety limits, zeroing, the safety board's MODE), as
 * ros2_control's on_configure / on_activate (backend_can.h, docs/can.md). */
#include "hw/can/can_be.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---- start-up ------------------------------------------------------------------------ */

static const char *node_name(int node, char *buf, size_t n)
{
    if (node == WAM_CAN_SAFETY_ID)
        snprintf(buf, n, "safety board (node %d)", node);
    else
        snprintf(buf, n, "puck %d", node);
    return buf;
}

/* The wait for one start-up answer, and the room in a full TX queue. Lockstep
 * (test rigs): a simulated bus answers as fast as its host lets it, so only its
 * silence for lockstep_reply_timeout (a bus that stopped) fails a GET. */
static double probe_s(const can_be *b, double timeout_s)
{
    return b->cfg.lockstep ? fmax(timeout_s, b->cfg.lockstep_reply_timeout) : timeout_s;
}

static int64_t startup_send_ns(const can_be *b)
{
    return b->cfg.lockstep ? b->send_timeout_ns : (int64_t)(0.1 * NS_PER_S);
}

/* GET prop from node; waits up to timeout_s for node's reply. Every property reply
 * that comes meanwhile is routed to its node's box (can_mailbox.h), so another
 * node's answer is kept for it, not skipped; one already in node's box is from an
 * earlier request and is dropped before this one is sent.
 * Returns 0, 1 on timeout, -1 on a bus error (message in err). */
static int get_prop(can_be *b, int node, int prop, double timeout_s, int32_t *value,
                    char *err, size_t n)
{
    struct can_frame f;
    can_mbox_discard(&b->mbox, node, prop);
    wam_can_encode_get(&f, wam_can_id_node(node), prop);
    int rc = b->tr.send(b->tr.ctx, &f, startup_send_ns(b));
    if (rc != CAN_SOCK_OK) {
        snprintf(err, n, "GET property %d to node %d not sent on %s: %s", prop, node, b->label,
                 rc == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)));
        return -1;
    }
    int64_t deadline = now_ns(b) + (int64_t)(probe_s(b, timeout_s) * NS_PER_S);
    for (;;) {
        int64_t left = deadline - now_ns(b);
        if (left <= 0)
            return 1;
        rc = b->tr.recv(b->tr.ctx, &f, left);
        if (rc == CAN_SOCK_NODATA)
            return 1;
        if (rc == CAN_SOCK_ERROR) {
            snprintf(err, n, "CAN receive on %s failed: %s", b->label, strerror(tr_errno(b)));
            return -1;
        }
        if (rc == CAN_SOCK_ERRFRAME) {
            b->st.error_frames++;
            unsigned bits = can_err_fault_bits(b, &f);
            if (bits) {
                char what[80];
                can_describe_err_classes(bits, what, sizeof what);
                snprintf(err, n, "CAN error frame on %s during start-up: %s", b->label, what);
                return -1;
            }
            continue;
        }
        /* Not a node's property reply (positions, the 0x540 broadcast): not asked for. */
        if (can_mbox_route(&b->mbox, &f) && can_mbox_take(&b->mbox, node, prop, value) == 0)
            return 0;
    }
}

/* get_prop that must succeed. */
static int need_prop(can_be *b, int node, int prop, const char *what, int32_t *v, char *err, size_t n)
{
    int rc = get_prop(b, node, prop, b->cfg.probe_timeout, v, err, n);
    if (rc > 0) {
        char nb[32];
        snprintf(err, n, "%s did not answer GET %s (property %d) within %.0f ms on %s",
                 node_name(node, nb, sizeof nb), what, prop,
                 probe_s(b, b->cfg.probe_timeout) * 1e3, b->label);
    }
    return rc == 0 ? 0 : -1;
}

static int set_prop(can_be *b, int node_or_group_id, int prop, int32_t value, int nbytes,
                    char *err, size_t n)
{
    struct can_frame f;
    wam_can_encode_set(&f, (uint32_t)node_or_group_id, prop, value, nbytes);
    int rc = b->tr.send(b->tr.ctx, &f, startup_send_ns(b));
    if (rc != CAN_SOCK_OK) {
        snprintf(err, n, "SET property %d on id 0x%03X not sent on %s: %s", prop,
                 (unsigned)f.can_id, b->label,
                 rc == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)));
        return -1;
    }
    return 0;
}

static void drain(can_be *b)
{
    struct can_frame f;
    for (int i = 0; i < 256 && b->tr.recv(b->tr.ctx, &f, 0) != CAN_SOCK_NODATA; i++)
        ;
    can_mbox_discard(&b->mbox, -1, -1);   /* what came before is stale too */
}

static int startup_find_and_wake(can_be *b, char *err, size_t n)
{
    static const int nodes[] = {1, 2, 3, 4, 5, 6, 7, WAM_CAN_SAFETY_ID};
    enum { NN = sizeof nodes / sizeof nodes[0] };
    int32_t stat[NN];
    char nb[32];
    for (int i = 0; i < NN; i++) {
        int rc = get_prop(b, nodes[i], WAM_PROP_STAT, b->cfg.probe_timeout, &stat[i], err, n);
        if (rc < 0)
            return -1;
        if (rc > 0) {
            snprintf(err, n, "%s did not answer GET STAT within %.0f ms on %s "
                     "(arm powered? bus at 1 Mbit/s? interface up?)",
                     node_name(nodes[i], nb, sizeof nb), probe_s(b, b->cfg.probe_timeout) * 1e3,
                     b->label);
            return -1;
        }
        if (stat[i] == WAM_STAT_ERR) {
            snprintf(err, n, "%s reports STAT = ERR; power-cycle the arm",
                     node_name(nodes[i], nb, sizeof nb));
            return -1;
        }
    }
    /* Wake pucks in RESET (Monitor): talking while their transceivers come up can
     * put the host bus-off, so wake them 10 ms apart and then keep quiet. */
    int woke = 0;
    for (int i = 0; i < NN; i++) {
        if (stat[i] != WAM_STAT_RESET)
            continue;
        if (woke)
            b->tr.sleep_ns(b->tr.ctx, SET_SPACING_NS);
        if (set_prop(b, (int)wam_can_id_node(nodes[i]), WAM_PROP_STAT, WAM_STAT_READY, 2, err, n))
            return -1;
        woke++;
    }
    if (!woke)
        return 0;
    b->tr.sleep_ns(b->tr.ctx, (int64_t)(b->cfg.wake_wait * NS_PER_S));
    drain(b);
    for (int i = 0; i < NN; i++) {
        if (stat[i] != WAM_STAT_RESET)
            continue;
        int32_t s = -1;
        int rc = get_prop(b, nodes[i], WAM_PROP_STAT,
                          fmax(b->cfg.probe_timeout, STAT_RECHECK_S), &s, err, n);
        if (rc < 0)
            return -1;
        if (rc > 0 || s != WAM_STAT_READY) {
            snprintf(err, n, "%s did not leave RESET after SET STAT=READY (STAT %s)",
                     node_name(nodes[i], nb, sizeof nb), rc > 0 ? "no reply" : s == 0 ? "RESET" : "ERR");
            return -1;
        }
    }
    return 0;
}

static int startup_firmware(can_be *b, char *err, size_t n)
{
    int32_t v;
    for (int p = 1; p <= WAM_DOF; p++) {
        if (need_prop(b, p, WAM_PROP_VERS, "VERS", &v, err, n))
            return -1;
        const wam_can_motor_props *mp = wam_can_motor_props_for(p, (int)v, err, n);
        if (!mp)
            return -1;
        b->mp = mp;   /* one table: all supported motor firmware shares it */
    }
    if (need_prop(b, WAM_CAN_SAFETY_ID, WAM_PROP_VERS, "VERS", &v, err, n))
        return -1;
    b->sp = wam_can_safety_props_for((int)v, err, n);
    return b->sp ? 0 : -1;
}

static int startup_units(can_be *b, char *err, size_t n)
{
    const can_config *u = &b->cfg;
    if ((u->units & CAN_UNITS_ALL) != CAN_UNITS_ALL) {
        char miss[32] = "";
        static const struct { unsigned bit; const char *key; } keys[] = {
            { CAN_UNITS_CTS, "cts" }, { CAN_UNITS_IPNM, "ipnm" }, { CAN_UNITS_J2MP, "j2mp" },
        };
        for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
            if (!(u->units & keys[i].bit))
                snprintf(miss + strlen(miss), sizeof miss - strlen(miss), "%s%s",
                         miss[0] ? " " : "", keys[i].key);
        snprintf(err, n, "[can] %s missing: the robot file (or the ?config= file) must give "
                 "the motor units cts, ipnm and j2mp (docs/can.md)", miss);
        return -1;
    }
    int cts[WAM_DOF];
    double ipnm[WAM_DOF];
    for (int p = 1; p <= WAM_DOF; p++) {
        int32_t c, ip;
        if (need_prop(b, p, b->mp->cts, "CTS", &c, err, n)
            || need_prop(b, p, b->mp->ipnm, "IPNM", &ip, err, n))
            return -1;
        if (c <= 0 || ip <= 0) {
            snprintf(err, n, "puck %d reports CTS %d / IPNM %d (must be positive)", p, c, ip);
            return -1;
        }
        /* The puck's own values are what its firmware uses, so they win; a
         * mismatch means the config describes another arm: say so. */
        if (c != u->cts[p - 1])
            can_say(b, "warning: puck %d CTS = %d, config [can] cts = %d; "
                    "using the puck's value\n", p, c, u->cts[p - 1]);
        if (fabs((double)ip - u->ipnm[p - 1]) > 0.5)
            can_say(b, "warning: puck %d IPNM = %d, config [can] ipnm = %g; "
                    "using the puck's value\n", p, ip, u->ipnm[p - 1]);
        cts[p - 1] = c;
        ipnm[p - 1] = ip;
    }
    char e2[128];
    if (wam_can_xform_init(&b->x, u->j2mp, cts, ipnm, e2, sizeof e2) != 0) {
        snprintf(err, n, "[can] j2mp/units: %s", e2);
        return -1;
    }
    return 0;
}

static int startup_groups(can_be *b, char *err, size_t n)
{
    for (int p = 1; p <= WAM_DOF; p++) {
        const int want[4] = {
            WAM_CAN_GRP_WHOLE_BUS, p <= 4 ? WAM_CAN_GRP_LOWER : WAM_CAN_GRP_UPPER, WAM_CAN_GRP_WAM,
            p <= 4 ? p : p - 4,
        };
        const int props[4] = { b->mp->grpa, b->mp->grpb, b->mp->grpc, b->mp->pidx };
        static const char *const names[4] = { "GRPA", "GRPB", "GRPC", "PIDX" };
        for (int k = 0; k < 4; k++) {
            int32_t v;
            if (need_prop(b, p, props[k], names[k], &v, err, n))
                return -1;
            if (v == want[k])
                continue;
            if (!b->cfg.set_groups) {
                snprintf(err, n, "puck %d %s = %d, expected %d ([can] set_groups = false)",
                         p, names[k], v, want[k]);
                return -1;
            }
            can_say(b, "puck %d %s = %d, setting %d\n", p, names[k], v, want[k]);
            if (set_prop(b, (int)wam_can_id_node(p), props[k], want[k], 2, err, n))
                return -1;
            /* Read back: verifies, and paces SETs so the puck's buffer cannot overflow. */
            if (need_prop(b, p, props[k], names[k], &v, err, n))
                return -1;
            if (v != want[k]) {
                snprintf(err, n, "puck %d %s stays %d after SET %d", p, names[k], v, want[k]);
                return -1;
            }
        }
    }
    return 0;
}

static int startup_safety(can_be *b, char *err, size_t n)
{
    const struct { int prop; int value; const char *name; } lim[] = {
        { b->sp->tl2, b->cfg.safety_tl2, "TL2" },
        { b->sp->tl1, b->cfg.safety_tl1, "TL1" },
        { b->sp->vl2, (int)lrint(b->cfg.safety_vl2 * 4096.0), "VL2" },
        { b->sp->vl1, (int)lrint(b->cfg.safety_vl1 * 4096.0), "VL1" },
    };
    const uint32_t safety = wam_can_id_node(WAM_CAN_SAFETY_ID);
    for (size_t i = 0; i < sizeof lim / sizeof lim[0]; i++) {
        if (lim[i].value <= 0)
            continue;
        /* The safety board wants >= 10 ms between configuration messages. */
        b->tr.sleep_ns(b->tr.ctx, SET_SPACING_NS);
        if (set_prop(b, (int)safety, lim[i].prop, lim[i].value, 2, err, n))
            return -1;
    }

    int32_t zero;
    if (need_prop(b, WAM_CAN_SAFETY_ID, b->sp->zero, "ZERO", &zero, err, n))
        return -1;
    if (zero != 1) {
        if (b->cfg.zero_policy == CAN_ZERO_REFUSE) {
            snprintf(err, n, "arm not zeroed (safety ZERO = %d): put it at the [home] pose and "
                     "start with [can] zero_policy = \"home\"", zero);
            return -1;
        }
        /* Define the current pose as home (libbarrett definePosition): tell the safety
         * board to ignore the coming position jump, set P on each puck, record ZERO. */
        can_say(b, "defining the current pose as [home] (ZERO was %d)\n", zero);
        if (set_prop(b, (int)safety, b->sp->ifault, b->cfg.ifault, 2, err, n))
            return -1;
        b->tr.sleep_ns(b->tr.ctx, SET_SPACING_NS);
        int32_t c[WAM_DOF];
        wam_can_joint_to_counts(&b->x, b->home_q, c);
        for (int p = 1; p <= WAM_DOF; p++) {
            if (set_prop(b, (int)wam_can_id_node(p), b->mp->p, c[p - 1], 4, err, n))
                return -1;
            b->tr.sleep_ns(b->tr.ctx, P_SPACING_NS);
        }
        b->tr.sleep_ns(b->tr.ctx, SET_SPACING_NS);
        if (set_prop(b, (int)safety, b->sp->zero, 1, 2, err, n))
            return -1;
    }

    int32_t mode;
    if (need_prop(b, WAM_CAN_SAFETY_ID, b->sp->mode, "MODE", &mode, err, n))
        return -1;
    b->safety_mode = (int)mode;
    b->armed = mode == WAM_SAFETY_IDLE;
    if (mode == WAM_SAFETY_ESTOP)
        can_say(b, "safety board in E-stop: release it, then Shift-Idle and "
                "Shift-Activate on the pendant\n");
    else if (mode == WAM_SAFETY_ACTIVE)
        can_say(b, "safety board already ACTIVE: torque needs a fresh "
                "Shift-Idle, then Shift-Activate\n");
    else
        can_say(b, "arm ready: press Shift-Activate on the pendant\n");
    return 0;
}

/* Configure (ros2_control's on_configure): the bus and the pucks, nothing that
 * moves or arms: find and wake the pucks, check firmware, read the units, set the
 * groups. Leaves b->mp set once done. */
int can_configure(can_be *b, char *err, size_t n)
{
    drain(b);
    if (startup_find_and_wake(b, err, n) || startup_firmware(b, err, n)
        || startup_units(b, err, n) || startup_groups(b, err, n)) {
        b->mp = NULL;
        return -1;
    }
    return 0;
}

/* Forget the cycle and fault state: after activate the backend starts as fresh
 * from start-up (no state until the first complete cycle, torque only after the
 * safety board is seen IDLE then ACTIVE). */
static void reset_cycle_state(can_be *b)
{
    memset(b->counts, 0, sizeof b->counts);
    b->got = b->missing_mask = b->owed = b->desync = 0;
    b->sync_owed = 0;             /* activate drains the bus: nothing is owed any more */
    b->fresh = b->have_q = b->missed = b->since_fresh = 0;
    b->t_fresh_ns = 0;
    memset(b->tau_echo, 0, sizeof b->tau_echo);
    wam_can_velfilt_init(&b->vf, b->cfg.velocity_cutoff);
    b->safety_mode = -1;
    b->armed = b->torque_sent = b->idle_sent = 0;
    b->poll_countdown = b->poll_every;
    b->poll_prop = -1;
    b->poll_now = b->polls_missed = 0;
    b->pen = 0;
    b->pen_valid = 0;
    b->fault = b->fault_reported = 0;
    b->fault_reason[0] = '\0';
    b->hw.reason[0] = '\0';
}

int backend_can_activate(hw_backend *hw, char *err, size_t n)
{
    /* A CAN backend is one whose read is ours (the registry entry, hw->kind, is a
     * layer above this file). */
    if (!hw || hw->read != can_read) {
        snprintf(err, n, "backend_can_activate: not a CAN backend");
        return -1;
    }
    can_be *b = impl(hw);
    if (!b->mp) {
        snprintf(err, n, "backend_can_activate: %s is not configured", b->label);
        return -1;
    }
    reset_cycle_state(b);
    drain(b);
    if (set_prop(b, (int)wam_can_id_group(WAM_CAN_GRP_WAM), b->mp->mode, WAM_MODE_IDLE, 2, err, n))
        return -1;
    if (startup_safety(b, err, n))
        return -1;
    drain(b);
    return 0;
}

