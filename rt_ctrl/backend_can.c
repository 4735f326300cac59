/* SPDX-License-Identifier: MIT */
/* backend_can.c - the WAM's pucks and safety board over CAN (see backend_can.h,
 * docs/can.md). Start-up is plain blocking code; the per-cycle path does one
 * bounded receive window per cycle and never allocates or prints. */
#include "backend_can.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/can/error.h>

#include "wam_can.h"

#define NS_PER_S 1000000000.0
#define ALL_PUCKS 0x7Fu                       /* bit i = puck i+1 */
#define SET_SPACING_NS 10000000               /* 10 ms between wake-ups / safety SETs */
#define P_SPACING_NS 1000000                  /* 1 ms between per-puck SET P */
#define STAT_RECHECK_S 0.05                   /* GET STAT after the wake-up wait */
#define SEND_TIMEOUT_FRAC 0.1                 /* of dt: room in a full TX queue */

typedef struct {
    hw_backend hw;                /* first: the vtable handed to rt_ctrl */
    can_transport tr;
    can_socket sock;              /* used when we opened the socket ourselves */
    int own_socket;
    char label[IFNAMSIZ + 8];
    can_config cfg;
    wam_can_xform x;
    const wam_can_motor_props *mp;
    const wam_can_safety_props *sp;
    double dt;
    int64_t send_timeout_ns;
    int64_t window_ns;

    /* per-cycle state */
    int32_t counts[WAM_DOF];
    unsigned got;                 /* replies seen in this cycle's window */
    unsigned missing_mask;        /* pucks missing in the last incomplete cycle */
    unsigned owed;                /* pucks whose reply to the last GET P has not come */
    unsigned desync;              /* pucks out of step: a marker (GET STAT) is awaited */
    int fresh;                    /* this cycle has all 7 replies */
    int have_q;                   /* q below is valid */
    int missed;                   /* consecutive incomplete cycles */
    int since_fresh;              /* cycles since the last complete one */
    int64_t t_fresh_ns;           /* cycle start of the last complete cycle */
    double q[WAM_DOF];
    double tau_echo[WAM_DOF];
    wam_can_velfilt vf;

    /* safety board */
    int safety_mode;              /* -1 until seen */
    int armed;                    /* IDLE seen since start / the last torque-off */
    int torque_sent;              /* torque frames went out since arming */
    int idle_sent;                /* MODE=IDLE already sent for the latched fault */
    int poll_every, poll_countdown;
    int poll_prop;                /* property of the outstanding poll, -1 none */
    unsigned poll_seq;            /* polls sent, picks MODE or PEN */
    int poll_now;                 /* poll MODE in this cycle's write (0x540 hint) */
    int polls_missed;
    uint32_t pen;
    int pen_valid;

    /* fault: latched until destroy */
    int fault;                    /* HW_ERROR or HW_DEACTIVATE, 0 none */
    int fault_reported;
    char fault_reason[HW_REASON_LEN];

    backend_can_stats st;
} can_be;

static can_be *impl(hw_backend *hw) { return (can_be *)hw->impl; }

static int64_t now_ns(can_be *b) { return b->tr.now_ns(b->tr.ctx); }

static int tr_errno(can_be *b) { return b->tr.last_errno ? b->tr.last_errno(b->tr.ctx) : 0; }

static void latch(can_be *b, int code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

static void latch(can_be *b, int code, const char *fmt, ...)
{
    if (b->fault)
        return;               /* keep the first reason: it is the cause */
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(b->fault_reason, sizeof b->fault_reason, fmt, ap);
    va_end(ap);
    b->fault = code;
    b->fault_reported = 0;
}

/* Start-up notes for the operator (non-RT only). */
static void say(const can_be *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void say(const can_be *b, const char *fmt, ...)
{
    if (b->cfg.quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "rt_ctrl: can: ");
    vfprintf(stderr, fmt, ap);
    va_end(ap);
}

static int torque_allowed(const can_be *b)
{
    return !b->fault && b->armed && b->safety_mode == WAM_SAFETY_ACTIVE;
}

static void mask_list(unsigned mask, char *out, size_t n)
{
    size_t k = 0;
    out[0] = '\0';
    for (int i = 0; i < WAM_DOF && k < n; i++)
        if (mask & (1u << i))
            k += (size_t)snprintf(out + k, n - k, "%s%d", k ? "," : "", i + 1);
}

/* ---- frames seen during cycles ------------------------------------------------ */

static void describe_err_classes(unsigned cls, char *out, size_t n)
{
    static const struct { unsigned bit; const char *name; } t[] = {
        {CAN_ERR_BUSOFF, "bus-off"}, {CAN_ERR_TX_TIMEOUT, "tx-timeout"}, {CAN_ERR_ACK, "no-ack"},
        {CAN_ERR_CRTL, "controller"}, {CAN_ERR_TRX, "transceiver"}, {CAN_ERR_RESTARTED, "restarted"},
        {CAN_ERR_PROT, "protocol"}, {CAN_ERR_BUSERROR, "bus-error"}, {CAN_ERR_LOSTARB, "lost-arbitration"},
    };
    size_t k = 0;
    out[0] = '\0';
    for (size_t i = 0; i < sizeof t / sizeof t[0] && k < n; i++)
        if (cls & t[i].bit)
            k += (size_t)snprintf(out + k, n - k, "%s%s", k ? "," : "", t[i].name);
    if (!k)
        snprintf(out, n, "class 0x%x", cls);
}

/* Which classes of an error frame make a fault under cfg. */
static unsigned err_fault_bits(const can_be *b, const struct can_frame *f)
{
    unsigned cls = f->can_id & CAN_ERR_MASK;
    unsigned bits = cls & b->cfg.error_fault_mask;
    if (bits & CAN_ERR_CRTL) {
        /* Warning levels are normal on a busy bus; overflow and error-passive are not. */
        const unsigned serious = CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW
                               | CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE;
        if (!(f->data[1] & serious))
            bits &= ~(unsigned)CAN_ERR_CRTL;
    }
    return bits;
}

static void handle_error_frame(can_be *b, const struct can_frame *f)
{
    b->st.error_frames++;
    unsigned bits = err_fault_bits(b, f);
    if (bits) {
        char what[80];
        describe_err_classes(bits, what, sizeof what);
        latch(b, HW_ERROR, "CAN error frame on %s: %s", b->label, what);
    }
}

static void handle_safety_mode(can_be *b, int mode)
{
    int prev = b->safety_mode;
    b->safety_mode = mode;
    if (b->fault)
        return;
    /* Leaving ACTIVE while armed is a fault whatever the new mode: the board's own
     * faults (torque, velocity, heartbeat) drop it to IDLE, not only to E-stop, so
     * this check must come before IDLE is taken as "ready to activate". */
    if (prev == WAM_SAFETY_ACTIVE && mode != WAM_SAFETY_ACTIVE && b->armed) {
        char pend[96] = "";
        if (b->pen_valid) {
            wam_pendant p;
            wam_pendant_decode(b->pen, &p);
            wam_pendant_describe(&p, pend, sizeof pend);
        }
        latch(b, HW_DEACTIVATE, "safety board left ACTIVE: %s%s%s",
              mode == WAM_SAFETY_ESTOP ? "E-stop" : mode == WAM_SAFETY_IDLE ? "IDLE" : "mode?",
              pend[0] ? "; pendant: " : "", pend);
    } else if (mode == WAM_SAFETY_IDLE) {
        b->armed = 1;               /* Shift-Idle on the pendant: ready to activate */
        b->torque_sent = 0;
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
            handle_safety_mode(b, (int)v);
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
            && torque_allowed(b))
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
        latch(b, HW_ERROR, "CAN receive on %s failed: %s", b->label, strerror(tr_errno(b)));
    return rc;
}

/* Return the latched fault once (then normal codes; safety_ok keeps reporting it). */
static int report(can_be *b, int normal)
{
    if (b->fault && !b->fault_reported) {
        b->fault_reported = 1;
        snprintf(b->hw.reason, sizeof b->hw.reason, "%s", b->fault_reason);
        return b->fault;
    }
    return normal;
}

/* ---- per cycle -------------------------------------------------------------------- */

static void fill_state(can_be *b, hw_state *out)
{
    memcpy(out->q, b->q, sizeof out->q);
    memcpy(out->qd, b->vf.qd, sizeof out->qd);
    memcpy(out->tau_meas, b->tau_echo, sizeof out->tau_meas);
}

static int can_read(hw_backend *hw, double t, hw_state *out)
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

    /* Fence. Replies carry no sequence number, so a reply is used only if no earlier
     * request can still be answered when this cycle's request goes out:
     * 1. replies owed to the last request are waited for (up to the window; a
     *    merely late batch arrives here and is dropped as stale);
     * 2. a puck that stays silent is out of step: it gets a marker (GET STAT to the
     *    puck alone) and no position request goes out until every marker has been
     *    answered; the puck answers in order, so all it owed came before.
     * Faulted: nothing drives torque any more, so requests just keep flowing. */
    int fenced = 0;
    b->got = 0;
    b->fresh = 0;
    if (b->fault) {
        b->owed = 0;
        b->desync = 0;
    }
    if (b->owed) {
        b->st.fences++;
        int64_t deadline = start + b->window_ns;
        for (;;) {
            int64_t left = deadline - now_ns(b);
            if (!b->owed || left <= 0)
                break;
            if (pump(b, left, 0) == CAN_SOCK_ERROR)
                break;
        }
        b->desync |= b->owed;
        b->owed = 0;
    }
    if (b->desync) {
        for (int p = 1; p <= WAM_DOF; p++)
            if (b->desync & (1u << (p - 1))) {
                struct can_frame m;
                wam_can_encode_get(&m, wam_can_id_node(p), WAM_PROP_STAT);
                if (b->tr.send(b->tr.ctx, &m, b->send_timeout_ns) == CAN_SOCK_OK)
                    b->st.markers++;
            }
        int64_t deadline = start + b->window_ns;
        for (;;) {
            int64_t left = deadline - now_ns(b);
            if (!b->desync || left <= 0)
                break;
            if (pump(b, left, 0) == CAN_SOCK_ERROR)
                break;
        }
        fenced = b->desync != 0;
    }
    int src = CAN_SOCK_NODATA;
    if (!fenced) {
        /* The position request goes out every cycle but a fenced one (one period):
         * the safety board treats silence as a heartbeat fault. */
        struct can_frame req;
        wam_can_encode_get(&req, wam_can_id_group(WAM_CAN_GRP_WAM), b->mp->p);
        src = b->tr.send(b->tr.ctx, &req, b->send_timeout_ns);
    }
    if (src == CAN_SOCK_OK) {
        b->owed = ALL_PUCKS;
        int64_t deadline = start + b->window_ns;
        for (;;) {
            int64_t left = deadline - now_ns(b);
            if (b->got == ALL_PUCKS || left <= 0)
                break;
            if (pump(b, left, 1) == CAN_SOCK_ERROR)
                break;
        }
    }

    if (b->got == ALL_PUCKS) {
        double q[WAM_DOF];
        wam_can_counts_to_joint(&b->x, b->counts, q);
        if (b->have_q && !b->fault) {
            double lim = b->cfg.position_jump_max * (double)(b->since_fresh > 0 ? b->since_fresh : 1);
            for (int i = 0; i < WAM_DOF; i++)
                if (fabs(q[i] - b->q[i]) > lim) {
                    latch(b, HW_ERROR, "joint %d position jumped %.3f rad in %d cycle(s) (limit %.3f)",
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
    } else {
        b->st.nodata_cycles++;
        b->since_fresh++;
        b->missed++;
        b->missing_mask = fenced ? b->desync : ALL_PUCKS & ~b->got;
        char who[32];
        mask_list(b->missing_mask, who, sizeof who);
        if (fenced)
            snprintf(hw->reason, sizeof hw->reason, "puck(s) %s out of step: waiting for the "
                     "marker reply (no position request this cycle), %d cycle(s)", who, b->missed);
        else if (src != CAN_SOCK_OK)
            snprintf(hw->reason, sizeof hw->reason, "GET P not sent on %s (%s), %d cycle(s)",
                     b->label, src == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)),
                     b->missed);
        else
            snprintf(hw->reason, sizeof hw->reason, "no position reply from puck(s) %s, %d cycle(s)",
                     who, b->missed);
        if (b->missed >= b->cfg.missed_reply_cycles) {
            if (fenced)
                latch(b, HW_ERROR, "position replies from puck(s) %s late or out of step for %d "
                      "consecutive cycles (limit %d)", who, b->missed, b->cfg.missed_reply_cycles);
            else if (src != CAN_SOCK_OK)
                latch(b, HW_ERROR, "position request not sent on %s for %d consecutive cycles",
                      b->label, b->missed);
            else
                latch(b, HW_ERROR, "missing position replies from puck(s) %s for %d consecutive "
                      "cycles (limit %d)", who, b->missed, b->cfg.missed_reply_cycles);
        }
    }
    fill_state(b, out);
    if (!b->have_q)
        return report(b, HW_NODATA);
    return report(b, b->fresh ? HW_OK : HW_NODATA);
}

static int send_idle(can_be *b)
{
    struct can_frame f;
    wam_can_encode_set(&f, wam_can_id_group(WAM_CAN_GRP_WAM), b->mp->mode, WAM_MODE_IDLE, 2);
    return b->tr.send(b->tr.ctx, &f, b->send_timeout_ns);
}

static int send_torques(can_be *b, const double tau[WAM_DOF])
{
    for (int i = 0; i < WAM_DOF; i++)
        if (!isfinite(tau[i])) {
            latch(b, HW_ERROR, "non-finite torque command for joint %d", i + 1);
            return -1;
        }
    double pu[WAM_DOF], applied[WAM_DOF];
    int16_t v[2][4] = {{0}};
    wam_can_joint_to_puck_torque(&b->x, tau, pu);
    for (int i = 0; i < WAM_DOF; i++) {
        int q = wam_can_torque_quantize(pu[i]);
        v[i / 4][i % 4] = (int16_t)q;     /* PIDX = 1..4 for pucks 1-4, 1..3 for 5-7 */
        applied[i] = q;
    }
    static const int groups[2] = { WAM_CAN_GRP_LOWER, WAM_CAN_GRP_UPPER };
    for (int g = 0; g < 2; g++) {
        struct can_frame f;
        wam_can_encode_torques(&f, groups[g], b->mp->t, v[g]);
        int rc = b->tr.send(b->tr.ctx, &f, b->send_timeout_ns);
        if (rc != CAN_SOCK_OK) {
            latch(b, HW_ERROR, "torque frame 0x%03X not sent on %s: %s", (unsigned)f.can_id,
                  b->label, rc == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)));
            return -1;
        }
        b->st.torque_frames++;
    }
    wam_can_puck_to_joint_torque(&b->x, applied, b->tau_echo);
    b->torque_sent = 1;
    return 0;
}

static void poll_safety(can_be *b)
{
    if (b->poll_now) {
        b->poll_now = 0;
        b->poll_countdown = b->poll_every;
        b->poll_seq = 0;      /* next poll reads MODE */
    } else if (--b->poll_countdown > 0) {
        return;
    }
    b->poll_countdown = b->poll_every;
    if (b->poll_prop >= 0 && ++b->polls_missed >= b->cfg.safety_missed_polls) {
        latch(b, HW_ERROR, "safety board (node %d) did not answer %d polls in a row",
              WAM_CAN_SAFETY_ID, b->polls_missed);
    }
    /* MODE is what ends torque, PEN explains why. While torque is enabled read MODE
     * three polls in four, otherwise alternate. */
    unsigned k = b->poll_seq++;
    int pen = torque_allowed(b) ? (k % 4 == 3) : (k % 2 == 1);
    int prop = pen ? b->sp->pen : b->sp->mode;
    struct can_frame f;
    wam_can_encode_get(&f, wam_can_id_node(WAM_CAN_SAFETY_ID), prop);
    if (b->tr.send(b->tr.ctx, &f, b->send_timeout_ns) == CAN_SOCK_OK) {
        b->poll_prop = prop;
        b->st.safety_polls++;
    }
}

static int can_write(hw_backend *hw, const double tau[WAM_DOF], int torque_enabled)
{
    can_be *b = impl(hw);
    memset(b->tau_echo, 0, sizeof b->tau_echo);
    if (!b->fault) {
        /* poll_now: the board announced idling the pucks; send nothing until MODE says. */
        if (torque_enabled && torque_allowed(b) && b->fresh && !b->poll_now) {
            send_torques(b, tau);
        } else if (!torque_enabled && b->torque_sent) {
            /* The controller stopped commanding torque while the arm was active: idle
             * the pucks rather than leave the last torque applied; activating again
             * needs the pendant (Shift-Idle, then Shift-Activate). */
            send_idle(b);
            b->torque_sent = 0;
            b->armed = 0;
        }
        /* A cycle without fresh replies sends no torque frame: the pucks keep the
         * previous command for that one period, like any late cycle. */
        if (!b->fault)
            poll_safety(b);
    }
    /* Torque off is the real arm's safe state: idle the pucks once (a SET, not a
     * torque frame); read() keeps requesting positions. */
    if (b->fault && !b->idle_sent && send_idle(b) == CAN_SOCK_OK)
        b->idle_sent = 1;
    return report(b, HW_OK);
}

static int can_safety_ok(hw_backend *hw, char *reason, size_t n)
{
    can_be *b = impl(hw);
    if (!b->fault)
        return HW_OK;
    snprintf(reason, n, "%s", b->fault_reason);
    b->fault_reported = 1;
    return b->fault;
}

static void can_destroy(hw_backend *hw)
{
    if (!hw)
        return;
    can_be *b = impl(hw);
    if (b->tr.send && b->mp) {
        /* Leave the arm idle; positions stop now, which the safety board will notice
         * only as the expected end of a session (it idles the pucks itself). */
        send_idle(b);
    }
    if (b->own_socket)
        can_socket_close(&b->sock);
    free(b);
}

int backend_can_get_stats(const hw_backend *hw, backend_can_stats *out)
{
    if (!hw || hw->kind != &hw_backend_can_kind)
        return -1;
    const can_be *b = (const can_be *)hw->impl;
    *out = b->st;
    out->safety_mode = b->safety_mode;
    out->torque_enabled = torque_allowed(b);
    return 0;
}

/* ---- start-up ------------------------------------------------------------------------ */

static const char *node_name(int node, char *buf, size_t n)
{
    if (node == WAM_CAN_SAFETY_ID)
        snprintf(buf, n, "safety board (node %d)", node);
    else
        snprintf(buf, n, "puck %d", node);
    return buf;
}

/* GET prop from node; waits up to timeout_s for the matching group-6 reply.
 * Returns 0, 1 on timeout, -1 on a bus error (message in err). */
static int get_prop(can_be *b, int node, int prop, double timeout_s, int32_t *value,
                    char *err, size_t n)
{
    struct can_frame f;
    wam_can_encode_get(&f, wam_can_id_node(node), prop);
    int rc = b->tr.send(b->tr.ctx, &f, (int64_t)(0.1 * NS_PER_S));
    if (rc != CAN_SOCK_OK) {
        snprintf(err, n, "GET property %d to node %d not sent on %s: %s", prop, node, b->label,
                 rc == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)));
        return -1;
    }
    const uint32_t want = wam_can_id_reply(node, WAM_CAN_GRP_PROPERTY);
    int64_t deadline = now_ns(b) + (int64_t)(timeout_s * NS_PER_S);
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
            unsigned bits = err_fault_bits(b, &f);
            if (bits) {
                char what[80];
                describe_err_classes(bits, what, sizeof what);
                snprintf(err, n, "CAN error frame on %s during start-up: %s", b->label, what);
                return -1;
            }
            continue;
        }
        int p; int32_t v;
        if (f.can_id == want && wam_can_parse_property(&f, prop, &p, &v) == 0) {
            *value = v;
            return 0;
        }
        /* anything else (other replies, the 0x540 broadcast) is not ours: skip it */
    }
}

/* get_prop that must succeed. */
static int need_prop(can_be *b, int node, int prop, const char *what, int32_t *v, char *err, size_t n)
{
    int rc = get_prop(b, node, prop, b->cfg.probe_timeout, v, err, n);
    if (rc > 0) {
        char nb[32];
        snprintf(err, n, "%s did not answer GET %s (property %d) within %.0f ms on %s",
                 node_name(node, nb, sizeof nb), what, prop, b->cfg.probe_timeout * 1e3, b->label);
    }
    return rc == 0 ? 0 : -1;
}

static int set_prop(can_be *b, int node_or_group_id, int prop, int32_t value, int nbytes,
                    char *err, size_t n)
{
    struct can_frame f;
    wam_can_encode_set(&f, (uint32_t)node_or_group_id, prop, value, nbytes);
    int rc = b->tr.send(b->tr.ctx, &f, (int64_t)(0.1 * NS_PER_S));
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
                     node_name(nodes[i], nb, sizeof nb), b->cfg.probe_timeout * 1e3, b->label);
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
            say(b, "warning: puck %d CTS = %d, config [can] cts = %d; "
                    "using the puck's value\n", p, c, u->cts[p - 1]);
        if (fabs((double)ip - u->ipnm[p - 1]) > 0.5)
            say(b, "warning: puck %d IPNM = %d, config [can] ipnm = %g; "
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
            say(b, "puck %d %s = %d, setting %d\n", p, names[k], v, want[k]);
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

static int startup_safety(can_be *b, const wam_robot_params *robot, char *err, size_t n)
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
        say(b, "defining the current pose as [home] (ZERO was %d)\n", zero);
        if (set_prop(b, (int)safety, b->sp->ifault, b->cfg.ifault, 2, err, n))
            return -1;
        b->tr.sleep_ns(b->tr.ctx, SET_SPACING_NS);
        int32_t c[WAM_DOF];
        wam_can_joint_to_counts(&b->x, robot->home_q, c);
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
        say(b, "safety board in E-stop: release it, then Shift-Idle and "
                "Shift-Activate on the pendant\n");
    else if (mode == WAM_SAFETY_ACTIVE)
        say(b, "safety board already ACTIVE: torque needs a fresh "
                "Shift-Idle, then Shift-Activate\n");
    else
        say(b, "arm ready: press Shift-Activate on the pendant\n");
    return 0;
}

hw_backend *backend_can_create_transport(const can_transport *t, const char *label,
                                         const wam_robot_params *robot, const can_config *cfg,
                                         double dt, char *err, size_t n)
{
    if (!t || !robot || !(dt > 0.0)) {
        snprintf(err, n, "backend_can: transport, robot and dt > 0 are required");
        return NULL;
    }
    can_be *b = calloc(1, sizeof *b);
    if (!b) {
        snprintf(err, n, "backend_can: out of memory");
        return NULL;
    }
    b->tr = *t;
    snprintf(b->label, sizeof b->label, "%s", label ? label : "can");
    if (cfg) b->cfg = *cfg; else can_config_defaults(&b->cfg);
    b->dt = dt;
    b->send_timeout_ns = (int64_t)(SEND_TIMEOUT_FRAC * dt * NS_PER_S);
    /* Real arm: the replies must be in within part of the period. Lockstep (test
     * rigs): an absolute bound; the cycle goes on as soon as all 7 are in. */
    b->window_ns = b->cfg.lockstep ? (int64_t)(b->cfg.lockstep_reply_timeout * NS_PER_S)
                                   : (int64_t)(b->cfg.reply_window * dt * NS_PER_S);
    b->safety_mode = -1;
    b->poll_prop = -1;
    b->poll_every = (int)lrint(1.0 / (b->cfg.safety_poll_hz * dt));
    if (b->poll_every < 1) b->poll_every = 1;
    b->poll_countdown = b->poll_every;
    wam_can_velfilt_init(&b->vf, b->cfg.velocity_cutoff);

    b->hw.kind = &hw_backend_can_kind;
    b->hw.name = "can";
    b->hw.flags = HW_SAFE_TORQUE_OFF | (b->cfg.lockstep ? HW_LOCKSTEP : 0u);
    b->hw.read = can_read;
    b->hw.write = can_write;
    b->hw.rollout_begin = NULL;
    b->hw.safety_ok = can_safety_ok;
    b->hw.destroy = can_destroy;
    b->hw.impl = b;

    if (b->cfg.lockstep)
        say(b, "[can] lockstep = true: time-dilated test-rig mode, never use it on the real arm\n");
    drain(b);
    if (startup_find_and_wake(b, err, n) || startup_firmware(b, err, n)
        || startup_units(b, err, n) || startup_groups(b, err, n))
        goto fail;
    if (set_prop(b, (int)wam_can_id_group(WAM_CAN_GRP_WAM), b->mp->mode, WAM_MODE_IDLE, 2, err, n))
        goto fail;
    if (startup_safety(b, robot, err, n))
        goto fail;
    drain(b);
    return &b->hw;
fail:
    b->mp = NULL;   /* nothing to idle in destroy: start-up did not finish */
    free(b);
    return NULL;
}

hw_backend *backend_can_create_cfg(const char *ifname, const wam_robot_params *robot,
                                   const can_config *cfg, double dt, char *err, size_t n)
{
    can_socket *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, n, "backend_can: out of memory");
        return NULL;
    }
    if (can_socket_open(s, ifname, err, n) != 0) {
        free(s);
        return NULL;
    }
    can_transport t;
    can_socket_transport(s, &t);
    hw_backend *hw = backend_can_create_transport(&t, ifname, robot, cfg, dt, err, n);
    if (!hw) {
        can_socket_close(s);
        free(s);
        return NULL;
    }
    /* Move the socket into the backend so the transport points at memory it owns. */
    can_be *b = impl(hw);
    b->sock = *s;
    free(s);
    can_socket_transport(&b->sock, &b->tr);
    b->own_socket = 1;
    return hw;
}

/* can://IFNAME[?config=FILE]. The [can] keys (can_config.h) come from the robot
 * file (cfg->robot_path, may be NULL) and then from FILE, which wins. The
 * outcome is external: no observer. */
static hw_backend *can_open(const hw_url *url, const hw_backend_config *c,
                            rollout_observer **observer, char *err, size_t n)
{
    *observer = NULL;
    if (strlen(url->target) >= IFNAMSIZ) {
        snprintf(err, n, "CAN interface '%s': longer than %d characters", url->target,
                 IFNAMSIZ - 1);
        return NULL;
    }
    can_config cfg;
    can_config_defaults(&cfg);
    const char *file = hw_url_get(url, "config");
    if (c->robot_path && c->robot_path[0] && can_config_load(c->robot_path, &cfg, err, n) != 0)
        return NULL;
    if (file && can_config_load(file, &cfg, err, n) != 0)
        return NULL;
    return backend_can_create_cfg(url->target, c->robot, &cfg, c->dt, err, n);
}

static const char *const can_options[] = { "config", NULL };

const hw_backend_kind hw_backend_can_kind = {
    .scheme = "can",
    .usage = "can://IFNAME[?config=FILE]",
    .needs_target = 1,
    .options = can_options,
    .open = can_open,
};
