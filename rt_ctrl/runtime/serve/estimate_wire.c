/* SPDX-License-Identifier: MIT */
/* estimate_wire.c - the checks of a raw serve_estimate_t packet (see estimate_wire.h). */
#include "runtime/serve/estimate_wire.h"

#include <stdio.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"

_Static_assert(JOB_CONTEXT_MAX == 6, "the context is (position[3], velocity[3])");

int estimate_wire_check(const void *buf, size_t len, serve_estimate *out, char *reason, size_t n)
{
    memset(out, 0, sizeof *out);
    if (lcm_wire_check(&wam_wire_serve_estimate_t, buf, len, NULL, reason, n) != 0) return -1;
    wamlcm_serve_estimate_t m;
    memset(&m, 0, sizeof m);
    /* len was checked to be the exact size of a small packet. */
    if (wamlcm_serve_estimate_t_decode(buf, 0, (int)len, &m) != (int)len) {
        snprintf(reason, n, "decode: LCM decoder refused a %zu-byte packet", len);
        wamlcm_serve_estimate_t_decode_cleanup(&m);
        return -1;
    }
    out->sample_id = m.sample_id;
    out->t_obs = m.t_obs;
    memcpy(out->x, m.position, sizeof m.position);
    memcpy(out->x + 3, m.velocity, sizeof m.velocity);
    memcpy(out->cov, m.covariance, sizeof m.covariance);
    wamlcm_serve_estimate_t_decode_cleanup(&m);
    return serve_estimate_check(out, reason, n);
}
