/* SPDX-License-Identifier: MIT */
/* pdgrav.c - PD + gravity compensation torque law. */
#include "core/pdgrav.h"

void pdgrav_torque(const double grav[WAM_DOF], const double kp[WAM_DOF],
                   const double kd[WAM_DOF], const double q[WAM_DOF],
                   const double qd[WAM_DOF], const double q_des[WAM_DOF],
                   const double qd_des[WAM_DOF], const double *ff, double tau[WAM_DOF])
{
    for (int j = 0; j < WAM_DOF; j++) {
        tau[j] = grav[j] + kp[j] * (q_des[j] - q[j]) + kd[j] * (qd_des[j] - qd[j]);
        if (ff) tau[j] += ff[j];
    }
}

void pdgrav_damped(const double grav[WAM_DOF], const double fault_kd[WAM_DOF],
                   const double qd[WAM_DOF], double tau[WAM_DOF])
{
    for (int j = 0; j < WAM_DOF; j++) tau[j] = grav[j] - fault_kd[j] * qd[j];
}
