/* SPDX-License-Identifier: MIT */
/* command_intake.c - a raw controller_command_t packet: the generated layout check, the
 * decoder, then command_check (command_intake.h). */
#include "runtime/wire/command_intake.h"

#include <stdio.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"
#include "wamlcm_controller_command_t.h"

int command_intake(const void *buf, size_t len, const command_ctx *ctx, int64_t *seq,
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
    if (seq) *seq = m.seq;
    int v = command_check(ctx, &m, reason, n);
    wamlcm_controller_command_t_decode_cleanup(&m);
    return v;
}
