/* SPDX-License-Identifier: MIT */
/* shuttle.h - point-mass shuttlecock with quadratic drag (Cohen et al. 2015):
 *   dv/dt = g - |v| v / L,   L = aero_length = 2M/(rho S C_D),
 * terminal speed U = sqrt(g L). Integrated with classical RK4. */
#ifndef SIM_SHUTTLE_H
#define SIM_SHUTTLE_H

typedef struct {
    double p[3];   /* m, world */
    double v[3];   /* m/s, world */
} shuttle_state;

typedef struct {
    double gravity;      /* m/s², magnitude, acting along -z */
    double inv_length;   /* 1/aero_length, 1/m */
} shuttle_model;

void shuttle_model_init(shuttle_model *m, double gravity, double aero_length);
/* Acceleration at velocity v. */
void shuttle_accel(const shuttle_model *m, const double v[3], double a[3]);
/* One RK4 step of length h (s), in place. */
void shuttle_rk4(const shuttle_model *m, shuttle_state *s, double h);

#endif
