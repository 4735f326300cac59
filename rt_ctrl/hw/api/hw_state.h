/* SPDX-License-Identifier: MIT */
/* hw_state.h - what a backend's read gives the controller, and the codes and
 * capability flags of the hardware interface (backend.h): the plain data the pure
 * controller core (core/controller.h) takes as input, without the vtable.
 *
 * Units: rad, rad/s, N·m. Joint order 1..7 as in config/wam7.toml.
 */
#ifndef RT_HW_STATE_H
#define RT_HW_STATE_H

#include "wam_config.h"   /* WAM_DOF */

enum hw_return {
    HW_OK = 0,
    HW_NODATA = 1,        /* no fresh data this cycle; not a fault by itself */
    HW_ERROR = 2,         /* fault: reason in hw_backend.reason */
    HW_DEACTIVATE = 3,    /* fault, hardware already in its own safe state */
};

#define HW_NODATA_LIMIT 10      /* consecutive HW_NODATA reads that make a fault */
#define HW_REASON_LEN 128

/* Backend capability flags. */
enum hw_flags {
    /* Safe state after a fault is torque off (write with torque_enabled = 0) rather
     * than gravity hold with fault_kd damping. Set by the CAN backend. */
    HW_SAFE_TORQUE_OFF = 1u << 0,
    /* The backend can run faster (or slower) than real time (lockstep plant): the
     * RT loop may skip sleeping while a rollout runs and keeps no wall-clock rate.
     * Set by the sim backend, and by the CAN backend with [can] lockstep = true
     * (test rigs against a simulated bus only, never the real arm). */
    HW_LOCKSTEP = 1u << 1,
};

typedef struct {
    double q[WAM_DOF];        /* rad, measured joint position */
    double qd[WAM_DOF];       /* rad/s, measured (filtered) joint velocity */
    double tau_meas[WAM_DOF]; /* N·m, torque applied by the plant (sim) or echoed command (can) */
} hw_state;

#endif
