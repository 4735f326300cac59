/* SPDX-License-Identifier: MIT */
/* flight.h - whole drag flights of free shuttles (shuttle.h's model and RK4 step),
 * for callers outside the simulator: the learner designs its demonstration strike
 * with these (via ctypes), so learner and simulator share one flight model. */
#ifndef SIM_FLIGHT_H
#define SIM_FLIGHT_H

#include <stddef.h>

/* Integrate n_shuttles independent flights for n_steps RK4 steps of h (s) from
 * p0, v0 (n_shuttles x 3, m and m/s). P and V receive (n_steps + 1) x n_shuttles x 3
 * states, time-major, the first row being p0, v0. gravity in m/s² (along -z),
 * aero_length in m. Returns 0, or -1 (nothing written) for a NULL array, h <= 0,
 * aero_length <= 0 or a non-finite argument. */
int shuttle_fly(double gravity, double aero_length, size_t n_shuttles,
                const double *p0, const double *v0, double h, size_t n_steps,
                double *P, double *V);

#endif
