/* SPDX-License-Identifier: MIT */
/* arm_frame.h - rigid frames of the WAM's DH chain: forward kinematics and mapping
 * points and directions to the world. Pure functions; the ODE model (arm.h), the
 * joint-space dynamics (arm_dyn.h) and the batch kinematics (kinematics.h) build
 * on it. */
#ifndef SIM_ARM_FRAME_H
#define SIM_ARM_FRAME_H

#include "wam_config.h"

typedef struct {
    double R[3][3];   /* rotation, world <- frame */
    double p[3];      /* origin, world */
} arm_frame;

/* Standard DH forward kinematics: frames[0] is the base frame (world pose from
 * base_position, base_yaw), frames[i] = frames[i-1] * Rz(q_i + theta_i) Tz(d_i)
 * Tx(a_i) Rx(alpha_i) for i = 1..7 (frames[7] = flange). Pure function. */
void arm_fk(const wam_robot_params *r, const double q[WAM_DOF], arm_frame frames[WAM_DOF + 1]);

/* Map a point / direction given in a frame to the world. */
void arm_frame_point(const arm_frame *f, const double local[3], double world[3]);
void arm_frame_dir(const arm_frame *f, const double local[3], double world[3]);

#endif
