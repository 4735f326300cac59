/* SPDX-License-Identifier: MIT */
/* arm_dyn.h - joint-space (reduced-coordinate) rigid-body dynamics of the WAM's
 * DH chain: forward kinematics with the world COMs and inertias, the joint-space
 * inertia matrix M(q) (composite rigid bodies) and the bias C(q, qd) qd + G(q)
 * (recursive Newton-Euler with qdd = 0), and a Cholesky solve for qdd.
 *
 * Pure functions on caller-owned structs, no allocation. The ODE model in arm.c
 * uses these for the steps on which no joint stop is engaged (docs/sim.md). */
#ifndef SIM_ARM_DYN_H
#define SIM_ARM_DYN_H

#include "arm/arm_frame.h"

typedef struct {
    double mass[WAM_DOF];              /* kg, link i+1 (link 7 with the tool merged) */
    double com[WAM_DOF][3];            /* COM in DH frame i+1, m */
    double inertia[WAM_DOF][3][3];     /* about the COM, frame-(i+1) axes, kg·m² */
    double gravity[3];                 /* world, m/s² */
} arm_dyn_params;

typedef struct {
    arm_frame f[WAM_DOF + 1];          /* DH frames, world (arm_fk) */
    double c[WAM_DOF][3];              /* link COMs, world */
    double I[WAM_DOF][3][3];           /* link inertias about the COM, world axes */
} arm_dyn_kin;

/* Frames, COMs and world inertias at q. */
void arm_dyn_fk(const wam_robot_params *r, const arm_dyn_params *p, const double q[WAM_DOF],
                arm_dyn_kin *k);

/* Joint-space inertia matrix M (symmetric, full) and bias b = C qd + G at the
 * pose of k: the joint torques are tau = M qdd + b. */
void arm_dyn_terms(const arm_dyn_params *p, const arm_dyn_kin *k, const double qd[WAM_DOF],
                   double M[WAM_DOF][WAM_DOF], double b[WAM_DOF]);

/* Solve M x = rhs by Cholesky (M symmetric positive definite; M is not
 * modified). Returns 0, or -1 if M is not positive definite. */
int arm_dyn_solve(const double M[WAM_DOF][WAM_DOF], const double rhs[WAM_DOF], double x[WAM_DOF]);

/* World velocity of the point at p_world on link `link` (1..7) for joint rates qd. */
void arm_dyn_point_velocity(const arm_dyn_kin *k, int link, const double qd[WAM_DOF],
                            const double p_world[3], double v[3]);

#endif
