/* SPDX-License-Identifier: MIT */
/* command_intake.c - a raw controller_command_t, checked and judged (command_intake.h). */
#include "command_intake.h"

#include <stdio.h>
#include <string.h>

#include "lcm_wire.h"
#include "wam_wire.h"
#include "wamlcm_controller_command_t.h"
#include "wamlcm_controller_status_t.h"

int command_intake(const void *buf, size_t len, const char *self_id, int32_t caps,
                   char *reason, size_t n)
{
    if (n) reason[0] = '\0';
    if (lcm_wire_check(&wam_wire_controller_command_t, buf, len, NULL, reason, n) != 0)
        return COMMAND_MALFORMED;
    wamlcm_controller_command_t m;
    memset(&m, 0, sizeof m);
    /* The layout check bounds len by the caps: a few dozen bytes. */
    if (wamlcm_controller_command_t_decode(buf, 0, (int)len, &m) != (int)len) {
        snprintf(reason, n, "decode: the LCM decoder refused a %zu-byte packet", len);
        wamlcm_controller_command_t_decode_cleanup(&m);
        return COMMAND_MALFORMED;
    }
    int rc;
    if (strcmp(m.controller_id, self_id) != 0) {
        snprintf(reason, n, "command for controller '%s', this is '%s'", m.controller_id, self_id);
        rc = COMMAND_NOT_OURS;
    } else if (m.command != WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE) {
        snprintf(reason, n, "command %d refused: unknown (COMMAND_REACTIVATE = %d)", m.command,
                 WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE);
        rc = COMMAND_UNKNOWN;
    } else if (!(caps & WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE)) {
        snprintf(reason, n, "reactivate refused: this backend cannot be re-activated (no CAP_REACTIVATE)");
        rc = COMMAND_CANNOT;
    } else {
        rc = COMMAND_DO_REACTIVATE;
    }
    wamlcm_controller_command_t_decode_cleanup(&m);
    return rc;
}
