/* SPDX-License-Identifier: MIT */
/* can_be.h - private to the CAN backend's files: its state (can_be) and what they
 * share. Bottom up: can_fault.c the fault latch and words; can_safety.c the safety
 * board's state and polls; can_read.c the per-cycle read; can_startup.c the
 * lifecycle (configure, activate); backend_can.c the vtable, write and stats. */
#ifndef CAN_BE_H
#define CAN_BE_H

#include <net/if.h>
#include <stdint.h>

#include "hw/can/backend_can.h"
#include "hw/can/bus/can_mailbox.h"
#include "hw/can/bus/wam_can.h"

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
    int64_t window_ns;            /* lockstep: the stall bound, lockstep_reply_timeout */

    /* per-cycle state */
    int32_t counts[WAM_DOF];
    unsigned got;                 /* replies seen in this cycle's window */
    unsigned missing_mask;        /* pucks missing in the last incomplete cycle */
    unsigned owed;                /* pucks whose reply to the last GET P has not come */
    unsigned desync;              /* pucks out of step: a marker (GET STAT) is awaited */
    int sync_owed;                /* lockstep: sync GETs to the safety board not yet answered */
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

    double home_q[WAM_DOF];       /* rad, the robot's [home] (zeroing at activate) */

    can_mailbox mbox;             /* start-up: property replies by node (can_startup.c) */

    /* fault: latched until the next backend_can_activate (or destroy) */
    int fault;                    /* HW_ERROR or HW_DEACTIVATE, 0 none */
    int fault_reported;
    char fault_reason[HW_REASON_LEN];

    backend_can_stats st;
} can_be;

static inline can_be *impl(hw_backend *hw) { return (can_be *)hw->impl; }
static inline int64_t now_ns(can_be *b) { return b->tr.now_ns(b->tr.ctx); }
static inline int tr_errno(can_be *b) { return b->tr.last_errno ? b->tr.last_errno(b->tr.ctx) : 0; }

/* can_fault.c */
void can_say(const can_be *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void can_describe_err_classes(unsigned cls, char *out, size_t n);
unsigned can_err_fault_bits(const can_be *b, const struct can_frame *f);
/* The pucks in mask as a list ("1,3,7"). */
void can_mask_list(unsigned mask, char *out, size_t n);

/* Latch a fault (the first reason stays); torque is allowed now (no fault,
 * armed, board ACTIVE). */
void can_latch(can_be *b, int code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
int can_torque_allowed(const can_be *b);
/* Return the latched fault once (its reason into hw.reason), then normal. */
int can_report(can_be *b, int normal);

/* can_read.c: the vtable's read. */
int can_read(hw_backend *hw, double t, hw_state *out);

/* can_safety.c: the board reported MODE mode; one poll slot of the write path. */
void can_safety_mode_seen(can_be *b, int mode);
void can_safety_poll(can_be *b);

/* can_startup.c: configure (find and wake the pucks, firmware, units, groups); 0 or -1. */
int can_configure(can_be *b, char *err, size_t n);

#endif
