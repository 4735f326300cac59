/* SPDX-License-Identifier: MIT */
/* arm.h - the WAM as an ODE articulated body: 7 links (bodies at their COMs,
 * inertias from the DH link table), 7 hinges, the tool's mass merged into
 * link 7, viscous damping, Coulomb friction and mechanical stops.
 *
 * Stepping ([sim] step): "reduced" integrates the joint-space dynamics
 * (arm_dyn.h) and hands the steps that start at a stop to ODE's dWorldStep
 * with the bodies synced from the joint state; "ode" uses dWorldStep always.
 *
 * No collision geometry: the arm does not collide with itself, the floor or
 * the shuttle (the 5 g shuttle's impulse on the 20 kg arm is neglected). */
#ifndef SIM_ARM_H
#define SIM_ARM_H

#include "arm/arm_frame.h"
#include "wam_config.h"

typedef struct wam_arm wam_arm;

/* tool may be NULL or have present == 0. NULL on failure, message in err. */
wam_arm *arm_create(const wam_robot_params *r, const wam_tool_params *tool,
                    char *err, size_t errlen);
void arm_destroy(wam_arm *a);   /* NULL-safe */

/* Place every link from FK at q with zero velocity. */
void arm_reset(wam_arm *a, const double q[WAM_DOF]);

/* One physics step of dt seconds under joint torques tau (N·m), plus the
 * plant's damping and friction. Returns 0, or -1 if ODE failed or the state
 * is not finite. */
int arm_step(wam_arm *a, const double tau[WAM_DOF], double dt);

void arm_get_state(const wam_arm *a, double q[WAM_DOF], double qd[WAM_DOF]);

/* Current world frame of link i (1..7), from the ODE body pose. */
void arm_link_frame(const wam_arm *a, int link, arm_frame *f);

/* World velocity of the point of link i that is at p_world now. */
void arm_point_velocity(const wam_arm *a, int link, const double p_world[3], double v[3]);

#endif
