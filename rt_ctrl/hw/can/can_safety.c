/* SPDX-License-Identifier: MIT */
/* can_safety.c - the safety board's state machine as the CAN backend sees it: a
 * MODE it reported (arming on IDLE, a fault on leaving ACTIVE while armed) and
 * the poll scheduler (MODE / PEN at safety_poll_hz, missed polls make a fault).
 * RT path: no allocation, no stdio (docs/can.md). */
#include "hw/can/can_be.h"

#include <stdio.h>

void can_safety_mode_seen(can_be *b, int mode)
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
        can_latch(b, HW_DEACTIVATE, "safety board left ACTIVE: %s%s%s",
              mode == WAM_SAFETY_ESTOP ? "E-stop" : mode == WAM_SAFETY_IDLE ? "IDLE" : "mode?",
              pend[0] ? "; pendant: " : "", pend);
    } else if (mode == WAM_SAFETY_IDLE) {
        b->armed = 1;               /* Shift-Idle on the pendant: ready to activate */
        b->torque_sent = 0;
    }
}

void can_safety_poll(can_be *b)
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
        can_latch(b, HW_ERROR, "safety board (node %d) did not answer %d polls in a row",
              WAM_CAN_SAFETY_ID, b->polls_missed);
    }
    /* MODE is what ends torque, PEN explains why. While torque is enabled read MODE
     * three polls in four, otherwise alternate. */
    unsigned k = b->poll_seq++;
    int pen = can_torque_allowed(b) ? (k % 4 == 3) : (k % 2 == 1);
    int prop = pen ? b->sp->pen : b->sp->mode;
    struct can_frame f;
    wam_can_encode_get(&f, wam_can_id_node(WAM_CAN_SAFETY_ID), prop);
    if (b->tr.send(b->tr.ctx, &f, b->send_timeout_ns) == CAN_SOCK_OK) {
        b->poll_prop = prop;
        b->st.safety_polls++;
    }
}
