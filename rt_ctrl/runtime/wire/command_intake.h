/* SPDX-License-Identifier: MIT */
/* command_intake.h - what a raw packet on WAM_COMMAND_<id> asks of this controller
 * (non-RT; lcm_bridge.c acts on the answer).
 *
 * The packet (its authentication trailer already checked and removed, msg_auth.h) is
 * bound-checked against the layout generated from lcmtypes/controller_command_t.lcm
 * (lcm_wire.h) before the lcm-gen decoder sees it; the decoded command is then judged by
 * command_check.h (ours, this run, the next seq, fresh, a command the backend can do).
 */
#ifndef RT_COMMAND_INTAKE_H
#define RT_COMMAND_INTAKE_H

#include <stddef.h>
#include <stdint.h>

#include "runtime/wire/command_check.h"

/* Failed the layout check or the decoder: not a controller_command_t. */
#define COMMAND_MALFORMED (-1)

/* buf[0..len) judged for the receiver `ctx`. Returns COMMAND_MALFORMED or an enum
 * command_verdict (COMMAND_DO when it is to be done); reason gets a line for every
 * outcome but COMMAND_DO; *seq (may be NULL) the command's seq when it decoded. */
int command_intake(const void *buf, size_t len, const command_ctx *ctx, int64_t *seq,
                   char *reason, size_t n);

#endif
