/* SPDX-License-Identifier: MIT */
/* estimate_wire.c - the checks of a raw serve_estimate_t packet (see estimate_wire.h). */
#include "runtime/serve/estimate_wire.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"

_Static_assert(JOB_CONTEXT_MAX == 6, "the context is (position[3], velocity[3])");

static int finite_at(const double *v, int k, const char *name, int off, char *reason, size_t n)
{
    for (int i = 0; i < k; i++)
        if (!isfinite(v[i])) {
            snprintf(reason, n, "%s[%d]: non-finite (%g)", name, i - off + 1, v[i]);
            return -1;
        }
    return 0;
}

int estimate_check(const serve_estimate *e, char *reason, size_t n)
{
    if (e->sample_id < 0) {
        snprintf(reason, n, "sample_id: %lld, must be >= 0", (long long)e->sample_id);
        return -1;
    }
    if (!(isfinite(e->t_obs) && e->t_obs >= 0.0)) {
        snprintf(reason, n, "t_obs: %f s, must be >= 0", e->t_obs);
        return -1;
    }
    if (finite_at(e->x, 3, "position", 0, reason, n) || finite_at(e->x + 3, 3, "velocity", 0, reason, n)
        || finite_at(e->cov, JOB_CONTEXT_MAX * JOB_CONTEXT_MAX, "covariance", 0, reason, n))
        return -1;
    for (int i = 0; i < JOB_CONTEXT_MAX; i++) {
        double d = e->cov[i * JOB_CONTEXT_MAX + i];
        if (d < 0.0) {
            snprintf(reason, n, "covariance[%d]: variance %g < 0", i * JOB_CONTEXT_MAX + i + 1, d);
            return -1;
        }
    }
    return 0;
}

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
    return estimate_check(out, reason, n);
}
