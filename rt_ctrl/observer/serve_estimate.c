/* SPDX-License-Identifier: MIT */
/* serve_estimate.c - the field rules of a serve estimate (see serve_estimate.h). */
#include "observer/serve_estimate.h"

#include <math.h>
#include <stdio.h>

static int finite3(const double *v, const char *name, char *reason, size_t n)
{
    for (int i = 0; i < 3; i++)
        if (!isfinite(v[i])) {
            snprintf(reason, n, "%s[%d]: non-finite (%g)", name, i + 1, v[i]);
            return -1;
        }
    return 0;
}

int serve_estimate_check(const serve_estimate *e, char *reason, size_t n)
{
    if (e->sample_id < 0) {
        snprintf(reason, n, "sample_id: %lld, must be >= 0", (long long)e->sample_id);
        return -1;
    }
    if (!(isfinite(e->t_obs) && e->t_obs >= 0.0)) {
        snprintf(reason, n, "t_obs: %f s, must be >= 0", e->t_obs);
        return -1;
    }
    if (finite3(e->x, "position", reason, n) || finite3(e->x + 3, "velocity", reason, n)) return -1;
    for (int i = 0; i < SERVE_STATE_DIM * SERVE_STATE_DIM; i++)
        if (!isfinite(e->cov[i])) {
            snprintf(reason, n, "covariance[%d]: non-finite (%g)", i + 1, e->cov[i]);
            return -1;
        }
    for (int i = 0; i < SERVE_STATE_DIM; i++) {
        double d = e->cov[i * SERVE_STATE_DIM + i];
        if (d < 0.0) {
            snprintf(reason, n, "covariance[%d]: variance %g < 0", i * SERVE_STATE_DIM + i + 1, d);
            return -1;
        }
    }
    return 0;
}
