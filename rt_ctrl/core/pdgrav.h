/* SPDX-License-Identifier: MIT */
/* pdgrav.h - the joint torque law (RT-safe, pure):
 *   τ = G(q) + Kp (q_des − q) + Kd (q̇_des − q̇) + τ_ff
 * grav is G(q) from kdl_dyn_gravity at the measured q, or the model torque of one
 * RNE pass with gravity, G(q) + M(q) q̈_des + C(q, q̇_des) q̇_des (kdl_dyn_inverse),
 * during a strike; τ_ff (optional, may be NULL) is any further feedforward. */
#ifndef RT_PDGRAV_H
#define RT_PDGRAV_H

#include "wam_config.h"

void pdgrav_torque(const double grav[WAM_DOF], const double kp[WAM_DOF],
                   const double kd[WAM_DOF], const double q[WAM_DOF],
                   const double qd[WAM_DOF], const double q_des[WAM_DOF],
                   const double qd_des[WAM_DOF], const double *ff, double tau[WAM_DOF]);

/* Safe hold after a fault: τ = G(q) − K_fault q̇ (damping only, no position target). */
void pdgrav_damped(const double grav[WAM_DOF], const double fault_kd[WAM_DOF],
                   const double qd[WAM_DOF], double tau[WAM_DOF]);

#endif
