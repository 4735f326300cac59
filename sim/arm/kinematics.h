/* SPDX-License-Identifier: MIT */
/* kinematics.h - the arm's forward kinematics (arm_fk, with the robot file read by the
 * configuration library) for callers outside the simulator: the learner's and the CAN
 * mock's own kinematics are checked against it through ctypes. */
#ifndef SIM_KINEMATICS_H
#define SIM_KINEMATICS_H

#include <stddef.h>

/* Read the robot file at robot_path and write the world poses of the base and DH
 * frames 1..7 for n joint configurations q (n x 7, rad) to frames (n x 8 x 4 x 4,
 * row-major homogeneous transforms, m). Returns 0, or -1 with a message in err
 * (nothing written) for a NULL argument, an unreadable or invalid robot file or a
 * non-finite q. */
int wamsim_robot_fk(const char *robot_path, size_t n, const double *q, double *frames,
                    char *err, size_t errlen);

#endif
