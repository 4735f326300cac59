/* SPDX-License-Identifier: MIT */
/* backend_can.h - the real arm's backend: Barrett pucks and safety board over
 * SocketCAN (docs/can.md). Registered as can://IFNAME[?config=FILE]
 * (hw_backend_can_kind, below); backend_can_create_cfg() opens a raw socket; the constructor here takes any frame transport and explicit
 * settings, which is how the unit tests drive it with a scripted fake bus.
 *
 * Start-up (in the constructor, non-RT): find pucks 1-7 and the safety board
 * (GET STAT), wake pucks in RESET, check firmware (motor VERS >= 175, safety
 * VERS >= 61), read CTS/IPNM, check/set GRPA/B/C and PIDX, SET MODE=IDLE on
 * group 4, optional safety limits, zeroing check, initial safety MODE.
 *
 * Every cycle: read() drains late frames (never used), waits for replies still
 * owed to the last request (the fence: a reply is used only if no earlier request
 * can still be answered; docs/can.md), sends GET P to group 4 and waits (ppoll
 * bounded, reply_window * dt) for the 7 position replies; write() sends the two
 * packed torque frames only if torque is enabled (safety board seen IDLE then
 * ACTIVE, no fault, fresh replies this cycle), then, at safety_poll_hz, one GET
 * of the safety board's MODE or PEN (alternating).
 */
#ifndef BACKEND_CAN_H
#define BACKEND_CAN_H

#include "hw/api/backend.h"
#include "hw/can/can_config.h"
#include "hw/can/bus/can_socket.h"

extern const hw_backend_kind hw_backend_can_kind;   /* its registry entry (hw/backends.c) */

/* Lifecycle (ros2_control's on_configure / on_activate):
 *   configure: find and wake the pucks, check firmware, read the units, set the
 *              groups (the bus is up, nothing is armed);
 *   activate:  SET MODE=IDLE on the pucks, optional safety limits, the zeroing
 *              check, the safety board's MODE; forgets any latched fault and the
 *              cycle state, so torque flows again only after the board is seen
 *              IDLE, then ACTIVE (Shift-Idle, Shift-Activate).
 * The constructors do both. backend_can_activate clears a latched fault without a
 * restart; call it from the thread that cycles the backend, between cycles (it
 * takes start-up time: a few GETs and SETs). Returns 0, or -1 with err (the
 * backend stays as it was left: faulted or not activated). */
int backend_can_activate(hw_backend *hw, char *err, size_t n);

/* Create on a transport (not owned; must outlive the backend). label names the
 * bus in messages (e.g. "vcan0"). cfg NULL = defaults. NULL on failure with a
 * message in err. */
hw_backend *backend_can_create_transport(const can_transport *t, const char *label,
                                         const wam_robot_params *robot, const can_config *cfg,
                                         double dt, char *err, size_t n);

/* On the SocketCAN interface ifname with explicit settings (cfg NULL = defaults). */
hw_backend *backend_can_create_cfg(const char *ifname, const wam_robot_params *robot,
                                   const can_config *cfg, double dt, char *err, size_t n);

/* Counters for status lines and tests. */
typedef struct {
    long cycles;             /* read() calls */
    long nodata_cycles;      /* cycles with at least one missing reply */
    long late_replies;       /* position replies to an earlier request: counted, never used */
    long fences;             /* cycles that began by waiting for owed replies */
    long markers;            /* GET STAT markers sent to pucks out of step */
    long resyncs;            /* markers answered: the puck is in step again */
    long error_frames;       /* all CAN error frames seen */
    long ignored_frames;     /* frames that were neither replies nor errors */
    long torque_frames;      /* packed torque frames sent */
    long safety_polls;       /* GETs sent to the safety board */
    long syncs;              /* lockstep only: sync GETs sent to the safety board */
    int  safety_mode;        /* last safety MODE seen (enum wam_can_safety_mode), -1 unknown */
    int  torque_enabled;     /* torque frames would be sent on a fresh cycle */
} backend_can_stats;

int backend_can_get_stats(const hw_backend *hw, backend_can_stats *out);  /* 0 or -1 */

#endif
