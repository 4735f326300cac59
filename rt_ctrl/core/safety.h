/* SPDX-License-Identifier: MIT */
/* safety.h - per-cycle limit checks and torque saturation (RT-safe), and the fault
 * record that carries the reason out of the RT thread.
 *
 * The RT thread never formats text: a fault is stored as a fault_info (kind, joint,
 * value, limits, backend reason copied verbatim) and fault_format() turns it into the
 * reason string on the non-RT side. Joints are numbered 1..7 in reasons.
 *
 * Example reasons (fault_format):
 *   "joint 4 position 3.050000 rad outside soft limits [-0.800000, 3.000000]"
 *   "joint 2 velocity -3.200000 rad/s exceeds limit 3.000000"
 *   "joint 3 measured position is non-finite (nan)"
 *   "joint 1 commanded torque is non-finite (inf) before saturation (limit 70.000000)"
 *   "backend sim: plant state became non-finite"
 */
#ifndef RT_SAFETY_H
#define RT_SAFETY_H

#include <stddef.h>
#include <stdint.h>
#include "hw/api/hw_state.h"

enum fault_kind {
    FAULT_NONE = 0,
    FAULT_NONFINITE_Q,       /* measured position */
    FAULT_NONFINITE_QD,      /* measured velocity */
    FAULT_NONFINITE_TAU_MEAS,/* measured torque */
    FAULT_NONFINITE_DES,     /* desired trajectory */
    FAULT_NONFINITE_TAU,     /* computed torque */
    FAULT_POS_LIMIT,
    FAULT_VEL_LIMIT,
    FAULT_BACKEND,           /* read/write/safety_ok said so; reason in backend[] */
    FAULT_NODATA,            /* too many consecutive HW_NODATA reads */
    FAULT_DYNAMICS,          /* KDL returned an error */
    FAULT_PREPARE,           /* the move to q_start did not converge */
};

typedef struct {
    int    kind;             /* enum fault_kind */
    int    joint;            /* 0-based, -1 if not joint specific */
    double value, lo, hi;    /* offending value and its limits (units per kind) */
    char   backend[HW_REASON_LEN];   /* backend name + reason for FAULT_BACKEND */
} fault_info;

typedef struct {
    double pos_lo[WAM_DOF], pos_hi[WAM_DOF];   /* rad, the enforced position range */
    double vel_max[WAM_DOF];                   /* rad/s */
    double torque_max[WAM_DOF];                /* N·m, saturation */
    int    widened;                            /* pos range includes a start-up pose */
} safety_limits;

/* Soft limits of the robot config. */
void safety_limits_soft(safety_limits *l, const wam_robot_params *robot);

/* A joint that is outside its soft range at q (the arm rests at home, outside the
 * soft range, when it powers up) gets its range widened to include q plus margin
 * rad, so holding that pose or leaving it towards the soft range is not a fault;
 * joints inside the soft range keep it. Returns the number of limits widened. */
int safety_limits_widen(safety_limits *l, const wam_robot_params *robot,
                        const double q[WAM_DOF], double margin);

/* Non-finite q/qd/tau_meas, position range, velocity limit. Returns 0 if the state
 * is safe, else -1 with *f filled in. */
int safety_check_state(const safety_limits *l, const hw_state *s, fault_info *f);

/* Non-finite desired position/velocity (from the DMP). Returns 0 or -1 with *f. */
int safety_check_desired(const double q_des[WAM_DOF], const double qd_des[WAM_DOF],
                         fault_info *f);

/* Saturate tau in place to ±torque_max. sat[] holds each joint's saturation state
 * across cycles; the return value counts joints that newly entered saturation this
 * cycle (the safety events; saturation itself is not a fault). A non-finite tau is
 * a fault: returns -1 with *f, tau untouched. */
int safety_saturate(const safety_limits *l, double tau[WAM_DOF], int sat[WAM_DOF],
                    fault_info *f);

/* Record a backend fault: "backend <name>: <reason>". */
void fault_set_backend(fault_info *f, const char *hw_name, const char *reason);

/* The reason text of a fault (non-RT). Returns the snprintf length. */
int fault_format(const fault_info *f, char *buf, size_t n);

/* The safety events of a rollout in words (non-RT): the count, then which limit,
 * which joints, for how many cycles, e.g. "2 (torque limit: joint 2 for 2 cycles)",
 * "3 (torque limit: joint 2 for 5 cycles in 2 spells; joint 6 for 1 cycle)", "0".
 * entries/cycles: by joint (ctrl_result.sat_entries, sat_cycles). Returns the
 * snprintf length. */
int safety_events_format(int32_t events, const int32_t entries[WAM_DOF],
                         const int32_t cycles[WAM_DOF], char *buf, size_t n);

#endif
