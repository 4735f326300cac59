/* SPDX-License-Identifier: MIT */
/* command_check.h - whether a decoded controller_command_t is done (non-RT, pure).
 *
 * Who may send a command: anyone who can send to the LCM group (and, with a lab key,
 * holds it: the trailer is checked before this, msg_auth.h). What stops a stray one:
 * it must name this controller (controller_id), this run of it (instance, random per
 * start-up, from the status), the next command number (seq == command_seq from the
 * status; done commands advance it, so a replay or a second copy is refused), be fresh
 * (|now - utime| <= COMMAND_MAX_AGE_US) and be a command the backend can do
 * (COMMAND_REACTIVATE needs CAP_REACTIVATE). Checked in that order; the first that
 * fails is the verdict, with a reason naming the field and the value wanted.
 */
#ifndef RT_COMMAND_CHECK_H
#define RT_COMMAND_CHECK_H

#include <stddef.h>
#include <stdint.h>

#include "wamlcm_controller_command_t.h"

enum command_verdict {
    COMMAND_DO = 0,
    COMMAND_NOT_OURS,        /* another controller's: ignored without a log line */
    COMMAND_STALE_INSTANCE,  /* meant for an earlier run of this controller */
    COMMAND_STALE_SEQ,       /* a replay, a copy, or raced by another command */
    COMMAND_NOT_FRESH,       /* utime too far from now */
    COMMAND_UNKNOWN,         /* not a COMMAND_* */
    COMMAND_CANNOT,          /* the backend cannot do it */
};

typedef struct {
    const char *controller_id;
    int64_t     instance;
    int64_t     command_seq;
    int32_t     capabilities;    /* controller_status_t CAP_* */
    int64_t     now_us;          /* receiver's clock, µs since the epoch */
} command_ctx;

int command_check(const command_ctx *c, const wamlcm_controller_command_t *m, char *reason, size_t n);

#endif
