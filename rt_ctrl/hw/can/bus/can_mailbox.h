/* SPDX-License-Identifier: MIT */
/* can_mailbox.h - property replies routed by node, as libbarrett's bus manager keeps
 * received frames per node id: a reply from node k waits in k's box until asked for,
 * so waiting for one node's answer never throws away another node's. Used by the CAN
 * backend's start-up (GET with a timeout); the per-cycle path dispatches by node
 * directly (backend_can.c handle_frame). No allocation. */
#ifndef CAN_MAILBOX_H
#define CAN_MAILBOX_H

#include <linux/can.h>
#include <stdint.h>

#define CAN_MBOX_NODES 32   /* 5-bit node ids */
#define CAN_MBOX_DEPTH 4    /* replies kept per node; the oldest goes when full */

typedef struct {
    int     prop;
    int32_t value;
} can_mbox_entry;

typedef struct {
    can_mbox_entry q[CAN_MBOX_NODES][CAN_MBOX_DEPTH];
    int  n[CAN_MBOX_NODES];
    long routed;            /* property replies stored */
    long overflowed;        /* stored replies pushed out by newer ones (never asked for) */
    long discarded;         /* replies thrown away unread (stale: before a new request) */
} can_mailbox;

void can_mbox_init(can_mailbox *m);

/* Store f if it is a property reply of a node (to group 6): 1 stored, 0 not one
 * (positions, broadcasts, malformed: the caller decides). */
int can_mbox_route(can_mailbox *m, const struct can_frame *f);

/* Take the oldest reply of node for prop: 0 (value set), -1 none. */
int can_mbox_take(can_mailbox *m, int node, int prop, int32_t *value);

/* Drop node's replies for prop (prop < 0: all of node's; node < 0: every node's). */
void can_mbox_discard(can_mailbox *m, int node, int prop);

#endif
