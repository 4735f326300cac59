/* SPDX-License-Identifier: MIT */
/* command_check.c - the checks of a controller_command_t (see command_check.h). */
#include "runtime/wire/command_check.h"

#include <inttypes.h>
#include <stdio.h>
#include <string.h>

#include "wamlcm_controller_status_t.h"

int command_check(const command_ctx *c, const wamlcm_controller_command_t *m, char *reason, size_t n)
{
    if (n) reason[0] = '\0';
    if (!m->controller_id || strcmp(m->controller_id, c->controller_id) != 0) {
        snprintf(reason, n, "controller_id: not %s", c->controller_id);
        return COMMAND_NOT_OURS;
    }
    if (m->instance != c->instance) {
        snprintf(reason, n, "instance: %" PRId64 " is not this run's %" PRId64 " (a command for an earlier run)",
                 m->instance, c->instance);
        return COMMAND_STALE_INSTANCE;
    }
    if (m->seq != c->command_seq) {
        snprintf(reason, n, "seq: %" PRId64 " is not the next command's %" PRId64 " (a replay or a copy)",
                 m->seq, c->command_seq);
        return COMMAND_STALE_SEQ;
    }
    const int64_t age = c->now_us - m->utime;
    if (age > WAMLCM_CONTROLLER_COMMAND_T_COMMAND_MAX_AGE_US || age < -WAMLCM_CONTROLLER_COMMAND_T_COMMAND_MAX_AGE_US) {
        snprintf(reason, n, "utime: %.1f s from this controller's clock (limit %.0f s)", (double)age * 1e-6,
                 (double)WAMLCM_CONTROLLER_COMMAND_T_COMMAND_MAX_AGE_US * 1e-6);
        return COMMAND_NOT_FRESH;
    }
    if (m->command != WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE) {
        snprintf(reason, n, "command %d: unknown (COMMAND_REACTIVATE = %d)", m->command,
                 WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE);
        return COMMAND_UNKNOWN;
    }
    if (!(c->capabilities & WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE)) {
        snprintf(reason, n, "reactivate: this backend cannot be re-activated (no CAP_REACTIVATE)");
        return COMMAND_CANNOT;
    }
    return COMMAND_DO;
}
