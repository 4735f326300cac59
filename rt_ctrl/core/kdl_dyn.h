/* SPDX-License-Identifier: MIT */
/* kdl_dyn.h - C API over KDL's recursive Newton-Euler solver for the WAM chain:
 * gravity compensation and inverse dynamics (the one C++ file, kdl_dyn.cpp).
 *
 * The chain is built from config/wam7.toml (standard DH, link mass, COM and inertia
 * in DH frame i about the COM, docs/references.md "KDL"); a present tool is added to link 7
 * as a rigid payload (its COM and inertia are given in flange frame 7). Gravity is
 * the robot's world gravity rotated into the base frame (base_yaw).
 *
 * create/destroy are non-RT (they allocate); gravity/inverse are RT-safe: all KDL
 * work arrays are preallocated in create. Not thread-safe: one kdl_dyn per thread.
 */
#ifndef RT_KDL_DYN_H
#define RT_KDL_DYN_H

#include <stddef.h>
#include "wam_config.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct kdl_dyn kdl_dyn;

/* tool may be NULL or have present = 0 (bare flange). Returns NULL on failure with
 * a message in err. Free with kdl_dyn_destroy(). */
kdl_dyn *kdl_dyn_create(const wam_robot_params *robot, const wam_tool_params *tool,
                        char *err, size_t n);
void kdl_dyn_destroy(kdl_dyn *d);   /* NULL-safe */

/* Joint torques (N·m) that cancel gravity at q (rad): τ = G(q). Returns 0, or -1
 * if KDL reported an error. */
int kdl_dyn_gravity(kdl_dyn *d, const double q[WAM_DOF], double tau[WAM_DOF]);

/* Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ [+ G(q) if with_gravity]. Returns 0 or -1. */
int kdl_dyn_inverse(kdl_dyn *d, const double q[WAM_DOF], const double qd[WAM_DOF],
                    const double qdd[WAM_DOF], int with_gravity, double tau[WAM_DOF]);

#ifdef __cplusplus
}
#endif

#endif
