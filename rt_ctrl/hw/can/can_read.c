/* SPDX-License-Identifier: MIT */
/* can_read.c - the CAN backend's read: one bounded receive window per cycle (the
 * fence against stale replies, the position request, the replies), never
 * allocating or printing (docs/can.md). */
#include "hw/can/can_be.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static void handle_error_frame(can_be *b, const struct can_frame *f)
{
    b->st.error_frames++;
    unsigned bits = can_err_fault_bits(b, f);
    if (bits) {
        char what[80];
        can_describe_err_classes(bits, what, sizeof what);
        can_latch(b, HW_ERROR, "CAN error frame on %s: %s", b->label, what);
    }
}


static void handle_frame(can_be *b, const struct can_frame *f, int in_window)
{
    wam_can_id_fields id;
    if (wam_can_id_parse(f->can_id, &id) != 0 || !id.is_group) {
        b->st.ignored_frames++;
        return;
    }
    if (id.to == WAM_CAN_GRP_POSITION && id.from >= 1 && id.from <= WAM_DOF) {
        int from; int32_t c;
        if (wam_can_parse_position(f, &from, &c) != 0) {
            b->st.ignored_frames++;
            return;
        }
        const unsigned bit = 1u << (from - 1);
        if (in_window) {
            /* The only request outstanding is this cycle's (older ones were answered
             * or written off before it was sent). A puck answers in order, so of two
             * replies in one window the first was the late one: keep the newest. */
            if (b->got & bit)
                b->st.late_replies++;
            b->counts[from - 1] = c;
            b->got |= bit;
        } else {
            /* Before this cycle's request: an answer to an earlier one, never used. */
            b->st.late_replies++;
        }
        b->owed &= ~bit;
        return;
    }
    if (id.to == WAM_CAN_GRP_PROPERTY && id.from >= 1 && id.from <= WAM_DOF) {
        /* The answer to a marker (GET STAT): the puck answers in order, so every
         * position reply it owed has come before this one. */
        int prop; int32_t v;
        const unsigned bit = 1u << (id.from - 1);
        if (wam_can_parse_property(f, WAM_PROP_STAT, &prop, &v) == 0 && (b->desync & bit)) {
            b->desync &= ~bit;
            b->st.resyncs++;
        } else {
            b->st.ignored_frames++;
        }
        return;
    }
    if (id.to == WAM_CAN_GRP_PROPERTY && id.from == WAM_CAN_SAFETY_ID) {
        int prop; int32_t v;
        if (wam_can_parse_property(f, -1, &prop, &v) != 0) {
            b->st.ignored_frames++;
            return;
        }
        if (prop == b->poll_prop) {
            b->poll_prop = -1;
            b->polls_missed = 0;
        }
        if (prop == b->sp->pen) {
            b->pen = (uint32_t)v;
            b->pen_valid = 1;
        } else if (prop == b->sp->mode) {
            can_safety_mode_seen(b, (int)v);
        } else if (prop == WAM_PROP_STAT && b->sync_owed > 0) {
            b->sync_owed--;       /* lockstep: the bus has answered everything before it */
        }
        return;
    }
    if (id.from == WAM_CAN_SAFETY_ID && id.to == WAM_CAN_GRP_WHOLE_BUS) {
        /* 0x540: the board's own frame to group 0. Its content is undocumented
         * (libbarrett drops it); when it reads as SET MODE != TORQUE while we
         * command torque, take it as a hint and poll MODE at once: MODE stays
         * the only authority, this just shortens the detection to a cycle. */
        int prop; int32_t v;
        if (wam_can_parse_property(f, b->mp->mode, &prop, &v) == 0 && v != WAM_MODE_TORQUE
            && can_torque_allowed(b))
            b->poll_now = 1;
        b->st.ignored_frames++;
        return;
    }
    b->st.ignored_frames++;
}

/* Receive one frame within timeout and dispatch it. Returns the transport code. */
static int pump(can_be *b, int64_t timeout_ns, int in_window)
{
    struct can_frame f;
    int rc = b->tr.recv(b->tr.ctx, &f, timeout_ns);
    if (rc == CAN_SOCK_OK)
        handle_frame(b, &f, in_window);
    else if (rc == CAN_SOCK_ERRFRAME)
        handle_error_frame(b, &f);
    else if (rc == CAN_SOCK_ERROR)
        can_latch(b, HW_ERROR, "CAN receive on %s failed: %s", b->label, strerror(tr_errno(b)));
    return rc;
}

/* Receive until the pucks in *pending have answered (pump clears their bits) or
 * the deadline passes. */
static void pump_until(can_be *b, int64_t deadline, const unsigned *pending, int in_window)
{
    for (;;) {
        int64_t left = deadline - now_ns(b);
        if (!*pending || left <= 0)
            break;
        if (pump(b, left, in_window) == CAN_SOCK_ERROR)
            break;
    }
}

/* Lockstep: the end of a cycle phase is a bus event, not a deadline. After the
 * phase's requests a GET STAT goes to the safety board; the simulated bus answers
 * frames in the order they were sent, so once that reply is in, every answer to
 * the requests before it has come, and what has not come is missing, however slow
 * the host. Only a bus that stopped answering altogether meets the bound
 * (window_ns = lockstep_reply_timeout, seconds of silence). A sync still owed from
 * an earlier phase is waited for too: its answers come first. */
static void lockstep_sync(can_be *b, int send, int in_window)
{
    if (send) {
        struct can_frame f;
        wam_can_encode_get(&f, wam_can_id_node(WAM_CAN_SAFETY_ID), WAM_PROP_STAT);
        if (b->tr.send(b->tr.ctx, &f, b->send_timeout_ns) == CAN_SOCK_OK) {
            b->sync_owed++;
            b->st.syncs++;
        }
    }
    int64_t deadline = now_ns(b) + b->window_ns;
    for (;;) {
        int64_t left = deadline - now_ns(b);
        if (b->sync_owed <= 0 || left <= 0)
            break;
        int rc = pump(b, left, in_window);
        if (rc == CAN_SOCK_ERROR)
            break;
        if (rc == CAN_SOCK_OK || rc == CAN_SOCK_ERRFRAME)
            deadline = now_ns(b) + b->window_ns;   /* the bus is alive: silence is what counts */
    }
}

/* ---- per cycle -------------------------------------------------------------------- */

static void fill_state(can_be *b, hw_state *out)
{
    memcpy(out->q, b->q, sizeof out->q);
    memcpy(out->qd, b->vf.qd, sizeof out->qd);
    memcpy(out->tau_meas, b->tau_echo, sizeof out->tau_meas);
}

/* Fence. Replies carry no sequence number, so a reply is used only if no earlier
 * request can still be answered when this cycle's request goes out:
 * 1. replies owed to the last request are waited for (up to the window; a
 *    merely late batch arrives here and is dropped as stale);
 * 2. a puck that stays silent is out of step: it gets a marker (GET STAT to the
 *    puck alone) and no position request goes out until every marker has been
 *    answered; the puck answers in order, so all it owed came before.
 * Faulted: nothing drives torque any more, so requests just keep flowing.
 * Returns 1 when the fence holds (no position request this cycle). */
static int fence(can_be *b, int64_t start)
{
    if (b->fault) {
        b->owed = 0;
        b->desync = 0;
    }
    if (b->owed) {
        b->st.fences++;
        /* Lockstep: the last cycle's sync was answered, so what is owed is not
         * coming (unless that sync is still owed: then wait for it first). */
        if (b->cfg.lockstep)
            lockstep_sync(b, 0, 0);
        else
            pump_until(b, start + b->window_ns, &b->owed, 0);
        b->desync |= b->owed;
        b->owed = 0;
    }
    if (!b->desync)
        return 0;
    for (int p = 1; p <= WAM_DOF; p++)
        if (b->desync & (1u << (p - 1))) {
            struct can_frame m;
            wam_can_encode_get(&m, wam_can_id_node(p), WAM_PROP_STAT);
            if (b->tr.send(b->tr.ctx, &m, b->send_timeout_ns) == CAN_SOCK_OK)
                b->st.markers++;
        }
    if (b->cfg.lockstep)
        lockstep_sync(b, 1, 0);
    else
        pump_until(b, start + b->window_ns, &b->desync, 0);
    return b->desync != 0;
}

/* This cycle's position request and its replies. Returns the send's code. */
static int request_positions(can_be *b, int64_t start)
{
    /* The position request goes out every cycle but a fenced one (one period):
     * the safety board treats silence as a heartbeat fault. */
    struct can_frame req;
    wam_can_encode_get(&req, wam_can_id_group(WAM_CAN_GRP_WAM), b->mp->p);
    int src = b->tr.send(b->tr.ctx, &req, b->send_timeout_ns);
    if (src != CAN_SOCK_OK)
        return src;
    b->owed = ALL_PUCKS;
    if (b->cfg.lockstep) {
        lockstep_sync(b, 1, 1);
        return src;
    }
    int64_t deadline = start + b->window_ns;
    for (;;) {
        int64_t left = deadline - now_ns(b);
        if (b->got == ALL_PUCKS || left <= 0)
            break;
        if (pump(b, left, 1) == CAN_SOCK_ERROR)
            break;
    }
    return src;
}

/* All 7 replies: the new joint state (a jump beyond position_jump_max is a fault). */
static void take_positions(can_be *b, int64_t start)
{
    double q[WAM_DOF];
    wam_can_counts_to_joint(&b->x, b->counts, q);
    if (b->have_q && !b->fault) {
        double lim = b->cfg.position_jump_max * (double)(b->since_fresh > 0 ? b->since_fresh : 1);
        for (int i = 0; i < WAM_DOF; i++)
            if (fabs(q[i] - b->q[i]) > lim) {
                can_latch(b, HW_ERROR, "joint %d position jumped %.3f rad in %d cycle(s) (limit %.3f)",
                      i + 1, q[i] - b->q[i], b->since_fresh > 0 ? b->since_fresh : 1, lim);
                break;
            }
    }
    /* The state keeps updating after a fault (telemetry); torque stays off.
     * Lockstep: the plant advanced exactly one period per cycle, whatever the
     * wall clock did, so the nominal time since the last complete cycle is the
     * right divisor (a wall-clock one would read a slow cycle as a slow arm). */
    double dts = !b->have_q ? 0.0
               : b->cfg.lockstep ? b->dt * (double)(b->since_fresh > 0 ? b->since_fresh : 1)
               : (double)(start - b->t_fresh_ns) / NS_PER_S;
    wam_can_velfilt_update(&b->vf, q, dts);
    memcpy(b->q, q, sizeof q);
    b->have_q = 1;
    b->t_fresh_ns = start;
    b->since_fresh = 1;
    b->missed = 0;
    b->fresh = 1;
}

/* An incomplete cycle: why (into hw.reason), and a fault after missed_reply_cycles. */
static void note_missing(can_be *b, int fenced, int src)
{
    b->st.nodata_cycles++;
    b->since_fresh++;
    b->missed++;
    b->missing_mask = fenced ? b->desync : ALL_PUCKS & ~b->got;
    char who[32];
    can_mask_list(b->missing_mask, who, sizeof who);
    char *reason = b->hw.reason;
    size_t rn = sizeof b->hw.reason;
    if (fenced)
        snprintf(reason, rn, "puck(s) %s out of step: waiting for the "
                 "marker reply (no position request this cycle), %d cycle(s)", who, b->missed);
    else if (src != CAN_SOCK_OK)
        snprintf(reason, rn, "GET P not sent on %s (%s), %d cycle(s)",
                 b->label, src == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)),
                 b->missed);
    else
        snprintf(reason, rn, "no position reply from puck(s) %s, %d cycle(s)",
                 who, b->missed);
    if (b->missed < b->cfg.missed_reply_cycles)
        return;
    if (fenced)
        can_latch(b, HW_ERROR, "position replies from puck(s) %s late or out of step for %d "
              "consecutive cycles (limit %d)", who, b->missed, b->cfg.missed_reply_cycles);
    else if (src != CAN_SOCK_OK)
        can_latch(b, HW_ERROR, "position request not sent on %s for %d consecutive cycles",
              b->label, b->missed);
    else
        can_latch(b, HW_ERROR, "missing position replies from puck(s) %s for %d consecutive "
              "cycles (limit %d)", who, b->missed, b->cfg.missed_reply_cycles);
}

int can_read(hw_backend *hw, double t, hw_state *out)
{
    (void)t;
    can_be *b = impl(hw);
    b->st.cycles++;
    int64_t start = now_ns(b);

    /* Anything already queued belongs to an earlier cycle (late replies, poll answers). */
    for (int guard = 0; guard < 64; guard++) {
        int rc = pump(b, 0, 0);
        if (rc != CAN_SOCK_OK && rc != CAN_SOCK_ERRFRAME)
            break;
    }
    b->got = 0;
    b->fresh = 0;
    int fenced = fence(b, start);
    int src = fenced ? CAN_SOCK_NODATA : request_positions(b, start);
    if (b->got == ALL_PUCKS)
        take_positions(b, start);
    else
        note_missing(b, fenced, src);
    fill_state(b, out);
    if (!b->have_q)
        return can_report(b, HW_NODATA);
    return can_report(b, b->fresh ? HW_OK : HW_NODATA);
}
