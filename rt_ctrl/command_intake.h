/* SPDX-License-Identifier: MIT */
/* command_intake.h - what a raw packet on WAM_COMMAND_<id> asks of this controller
 * (non-RT; lcm_bridge.c acts on the answer).
 *
 * The packet is bound-checked against the layout generated from
 * lcmtypes/controller_command_t.lcm (lcm_wire.h) before the lcm-gen decoder sees it;
 * then: a command for another controller is ignored, an unknown one refused, and
 * COMMAND_REACTIVATE refused on a backend without CAP_REACTIVATE.
 */
#ifndef RT_COMMAND_INTAKE_H
#define RT_COMMAND_INTAKE_H

#include <stddef.h>
#include <stdint.h>

enum command_rc {
    COMMAND_DO_REACTIVATE = 0,   /* ask the RT thread to clear the latched fault */
    COMMAND_MALFORMED = 1,       /* failed the layout check: reason says why */
    COMMAND_NOT_OURS = 2,        /* for another controller id */
    COMMAND_UNKNOWN = 3,         /* a command code this controller does not know */
    COMMAND_CANNOT = 4           /* known, but this backend cannot (no CAP_REACTIVATE) */
};

/* buf[0..len) for controller self_id with capabilities caps (CAP_* bits). Returns an
 * enum command_rc; reason gets a line for every outcome but COMMAND_DO_REACTIVATE. */
int command_intake(const void *buf, size_t len, const char *self_id, int32_t caps,
                   char *reason, size_t n);

#endif
