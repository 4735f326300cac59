/* SPDX-License-Identifier: MIT */
/* backend_can.c - the WAM's pucks and safety board over CAN (see backend_can.h,
 * docs/can.md): the vtable, the write path (torque frames, idling), stats and
 * construction. The read is can_read.c, the safety board can_safety.c, start-up
 * (configure, activate) can_startup.c, the fault latch can_fault.c. */
#include "hw/can/can_be.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    return can_report(b, HW_OK);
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
