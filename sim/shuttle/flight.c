/* SPDX-License-Identifier: MIT */
/* flight.c - whole flights of free shuttles with shuttle_rk4. */
#include "shuttle/flight.h"

#include <math.h>
#include <string.h>

#include "shuttle/shuttle.h"

int shuttle_fly(double gravity, double aero_length, size_t n_shuttles,
                const double *p0, const double *v0, double h, size_t n_steps,
                double *P, double *V)
{
    if (!p0 || !v0 || !P || !V || !isfinite(gravity) || !isfinite(aero_length)
        || aero_length <= 0.0 || !isfinite(h) || h <= 0.0)
        return -1;
    for (size_t i = 0; i < 3 * n_shuttles; i++)
        if (!isfinite(p0[i]) || !isfinite(v0[i])) return -1;
    shuttle_model m;
    shuttle_model_init(&m, gravity, aero_length);
    const size_t row = 3 * n_shuttles;
    memcpy(P, p0, row * sizeof *P);
    memcpy(V, v0, row * sizeof *V);
    for (size_t j = 0; j < n_shuttles; j++) {
        shuttle_state s;
        memcpy(s.p, p0 + 3 * j, sizeof s.p);
        memcpy(s.v, v0 + 3 * j, sizeof s.v);
        for (size_t k = 1; k <= n_steps; k++) {
            shuttle_rk4(&m, &s, h);
            memcpy(P + k * row + 3 * j, s.p, sizeof s.p);
            memcpy(V + k * row + 3 * j, s.v, sizeof s.v);
        }
    }
    return 0;
}
