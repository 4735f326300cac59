/* SPDX-License-Identifier: MIT */
/* kinematics.c - arm_fk for many configurations, as homogeneous transforms. */
#include "arm/kinematics.h"

#include <math.h>
#include <stdio.h>

#include "arm/arm_frame.h"
#include "wam_config.h"

int wamsim_robot_fk(const char *robot_path, size_t n, const double *q, double *frames,
                    char *err, size_t errlen)
{
    if (!robot_path || (n && (!q || !frames))) {
        if (err && errlen) snprintf(err, errlen, "wamsim_robot_fk: NULL argument");
        return -1;
    }
    for (size_t i = 0; i < n * WAM_DOF; i++)
        if (!isfinite(q[i])) {
            if (err && errlen)
                snprintf(err, errlen, "wamsim_robot_fk: q[%zu][%zu] is not finite", i / WAM_DOF, i % WAM_DOF);
            return -1;
        }
    wam_robot_params r;
    if (wam_robot_load(robot_path, &r, err, errlen) != 0) return -1;
    for (size_t k = 0; k < n; k++) {
        arm_frame f[WAM_DOF + 1];
        arm_fk(&r, q + k * WAM_DOF, f);
        for (int j = 0; j <= WAM_DOF; j++) {
            double *T = frames + (k * (WAM_DOF + 1) + (size_t)j) * 16;
            for (int a = 0; a < 3; a++) {
                for (int b = 0; b < 3; b++) T[4 * a + b] = f[j].R[a][b];
                T[4 * a + 3] = f[j].p[a];
            }
            T[12] = T[13] = T[14] = 0.0;
            T[15] = 1.0;
        }
    }
    return 0;
}
