/* SPDX-License-Identifier: MIT */
/* shuttle.c - drag flight of the shuttle. The position does not enter the
 * dynamics, but RK4 is applied to the full (p, v) state so that the position
 * is fourth-order accurate too. */
#include "shuttle/shuttle.h"

#include <math.h>

void shuttle_model_init(shuttle_model *m, double gravity, double aero_length)
{
    m->gravity = gravity;
    m->inv_length = 1.0 / aero_length;
}

void shuttle_accel(const shuttle_model *m, const double v[3], double a[3])
{
    double speed = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double k = speed * m->inv_length;
    a[0] = -k * v[0];
    a[1] = -k * v[1];
    a[2] = -m->gravity - k * v[2];
}

void shuttle_rk4(const shuttle_model *m, shuttle_state *s, double h)
{
    double k1v[3], k2v[3], k3v[3], k4v[3];
    double v2[3], v3[3], v4[3];
    shuttle_accel(m, s->v, k1v);
    for (int i = 0; i < 3; i++) v2[i] = s->v[i] + 0.5 * h * k1v[i];
    shuttle_accel(m, v2, k2v);
    for (int i = 0; i < 3; i++) v3[i] = s->v[i] + 0.5 * h * k2v[i];
    shuttle_accel(m, v3, k3v);
    for (int i = 0; i < 3; i++) v4[i] = s->v[i] + h * k3v[i];
    shuttle_accel(m, v4, k4v);
    for (int i = 0; i < 3; i++) {
        /* dp/dt = v: the position stages are the velocity stages. */
        s->p[i] += h / 6.0 * (s->v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        s->v[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
    }
}
