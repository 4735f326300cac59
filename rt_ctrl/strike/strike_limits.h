/* SPDX-License-Identifier: MIT */
/* strike_limits.h - the ranges of `rt_ctrl --strike` that are not fields of the
 * file: the control rate and --speed, derived from the robot's limits
 * (docs/rt_ctrl.md, "Playing a strike from a file", derivation there).
 *
 * Rate. The joint PD runs on samples: the torque computed from the state read at
 * cycle k is held for the period dt. For one joint of inertia I under
 * τ = −kp e − kd ė, Jury's test on that zero-order-hold model gives stability for
 * kd·dt/I < 2 and kp·dt/kd < 2. The joints are coupled through M(q): the modes of
 * M q̈ = −Kd q̇ decay as exp(−λ t) with λ the eigenvalues of M(q)⁻¹ Kd, and the
 * sampled loop keeps the fastest one only for λ_max·dt < 2. Hence
 *     rate_min = max( max over the strike's poses of λ_max(M(q)⁻¹ Kd) / 2,
 *                     max_j kp_j / (2 kd_j) )                (STRIKE_DAMP_MAX = 2)
 * On config/wam7.toml with the racket the wrist binds (axes 5 and 7 align near
 * q6 = 0): λ_max 822 1/s at the poses of the corpus strike, rate_min 411 Hz; the
 * simulator faults at 380 Hz (joint 7 velocity) and plays it at 400 and 500 Hz.
 *
 * Speed. --speed F plays q(F·t): velocities scale by F ≤ 1 and accelerations by
 * F² ≤ 1, so a strike that passes the velocity check at F = 1 passes it slowed (the
 * whole slowed trajectory is checked anyway). The slowed rollout lasts
 * max_time / F; it is integrated before it may run, played, traced and waited for,
 * so it is bounded by STRIKE_PLAY_MAX_S of playback: F_min = max_time / STRIKE_PLAY_MAX_S
 * (0.0083 for max_time 5 s).
 */
#ifndef RT_STRIKE_LIMITS_H
#define RT_STRIKE_LIMITS_H

#include <stddef.h>

#include "core/kdl_dyn.h"
#include "strike/strike_file.h"

#define STRIKE_DAMP_MAX 2.0        /* λ·dt and kp·dt/kd below this: Jury's bound */
#define STRIKE_PLAY_MAX_S 600.0    /* s, longest slowed rollout */
#define STRIKE_RATE_POSES 256      /* poses of the strike at which M(q) is evaluated */

/* Slowest --speed for this task. */
double strike_speed_min(const wam_task_params *task);

/* Lowest control rate (Hz) for the strike s on this arm (dyn: its model with the
 * tool). *lambda: λ_max over the poses (1/s); *joint: the 1-based joint whose kp/kd
 * binds, or 0 when λ_max does. Returns 0, or -1 if the model failed (err). */
int strike_rate_min(kdl_dyn *dyn, const wam_robot_params *robot, const wam_task_params *task,
                    const strike_file *s, double *rate_min, int *joint, double *lambda,
                    char *err, size_t n);

/* λ_max(M(q)⁻¹ Kd) at q (1/s); exposed for tests. Returns 0 or -1. */
int strike_damp_rate(kdl_dyn *dyn, const double kd[WAM_DOF], const double q[WAM_DOF], double *lambda);

#endif
