/* SPDX-License-Identifier: MIT */
/* backend_can.c - the WAM's pucks and safety board over CAN (see backend_can.h,
 * docs/can.md): the vtable, the per-cycle path (one bounded receive window per
 * cycle, never allocating or printing), the safety-board polls, the fault latch
 * and stats. Start-up (configure, activate) is can_startup.c. */
#include "hw/can/backend_can_impl.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/can/error.h>





void can_latch(can_be *b, int code, const char *fmt, ...)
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
void can_say(const can_be *b, const char *fmt, ...)
{
    if (b->cfg.quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "rt_ctrl: can: ");
    vfprintf(stderr, fmt, ap);
    va_end(ap);
}

int can_torque_allowed(const can_be *b)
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

void can_describe_err_classes(unsigned cls, char *out, size_t n)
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
unsigned can_err_fault_bits(const can_be *b, const struct can_frame *f)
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
        /* Lockstep: the last cycle's sync was answered, so what is owed is not
         * coming (unless that sync is still owed: then wait for it first). */
        if (b->cfg.lockstep)
            lockstep_sync(b, 0, 0);
        else
            pump_until(b, start + b->window_ns, &b->owed, 0);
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
        if (b->cfg.lockstep)
            lockstep_sync(b, 1, 0);
        else
            pump_until(b, start + b->window_ns, &b->desync, 0);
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
        if (b->cfg.lockstep) {
            lockstep_sync(b, 1, 1);
        } else {
            int64_t deadline = start + b->window_ns;
            for (;;) {
                int64_t left = deadline - now_ns(b);
                if (b->got == ALL_PUCKS || left <= 0)
                    break;
                if (pump(b, left, 1) == CAN_SOCK_ERROR)
                    break;
            }
        }
    }

    if (b->got == ALL_PUCKS) {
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
                can_latch(b, HW_ERROR, "position replies from puck(s) %s late or out of step for %d "
                      "consecutive cycles (limit %d)", who, b->missed, b->cfg.missed_reply_cycles);
            else if (src != CAN_SOCK_OK)
                can_latch(b, HW_ERROR, "position request not sent on %s for %d consecutive cycles",
                      b->label, b->missed);
            else
                can_latch(b, HW_ERROR, "missing position replies from puck(s) %s for %d consecutive "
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
            can_latch(b, HW_ERROR, "non-finite torque command for joint %d", i + 1);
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
            can_latch(b, HW_ERROR, "torque frame 0x%03X not sent on %s: %s", (unsigned)f.can_id,
                  b->label, rc == CAN_SOCK_NODATA ? "TX queue full" : strerror(tr_errno(b)));
            return -1;
        }
        b->st.torque_frames++;
    }
    wam_can_puck_to_joint_torque(&b->x, applied, b->tau_echo);
    b->torque_sent = 1;
    return 0;
}


static int can_write(hw_backend *hw, const double tau[WAM_DOF], int torque_enabled)
{
    can_be *b = impl(hw);
    memset(b->tau_echo, 0, sizeof b->tau_echo);
    if (!b->fault) {
        /* poll_now: the board announced idling the pucks; send nothing until MODE says. */
        if (torque_enabled && can_torque_allowed(b) && b->fresh && !b->poll_now) {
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
            can_safety_poll(b);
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
    out->torque_enabled = can_torque_allowed(b);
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
    /* Real arm: the replies must be in within part of the period. Lockstep (test
     * rigs): a cycle ends at the bus's answer to its sync GET (lockstep_sync); the
     * only wall-clock bound is on a bus that stopped answering altogether, for
     * receives and sends alike. */
    b->window_ns = b->cfg.lockstep ? (int64_t)(b->cfg.lockstep_reply_timeout * NS_PER_S)
                                   : (int64_t)(b->cfg.reply_window * dt * NS_PER_S);
    b->send_timeout_ns = b->cfg.lockstep ? b->window_ns
                                         : (int64_t)(SEND_TIMEOUT_FRAC * dt * NS_PER_S);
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
    b->hw.reactivate = backend_can_activate;
    b->hw.impl = b;

    memcpy(b->home_q, robot->home_q, sizeof b->home_q);

    if (b->cfg.lockstep)
        can_say(b, "[can] lockstep = true: time-dilated test-rig mode, never use it on the real arm\n");
    if (can_configure(b, err, n) != 0)
        goto fail;
    if (backend_can_activate(&b->hw, err, n) != 0)
        goto fail;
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
