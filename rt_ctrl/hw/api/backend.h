/* SPDX-License-Identifier: MIT */
/* backend.h - the hardware interface of rt_ctrl: one vtable, two implementations
 * (sim: ODE plant in lockstep, hw/sim/backend_sim.c; can: the WAM pucks over
 * SocketCAN, hw/can/). Shape follows ros2_control's read()/write().
 *
 * Lifecycle: create (non-RT; may allocate, open sockets, wake pucks) -> per cycle
 * read -> (controller) -> write, all on the RT thread -> destroy (non-RT).
 *
 * The shuttle outcome of a rollout is not the hardware's: it comes from a rollout
 * observer (observer.h), which the sim backend provides and the CAN backend does not
 * (the vision system, or a stand-in, publishes it there).
 *
 * RT rules for implementers: read, write and safety_ok run on the RT thread every
 * cycle: no allocation, no stdio, no blocking locks, bounded
 * syscalls only (e.g. one send/poll window per cycle on CAN). rollout_begin runs on
 * the RT thread once per rollout and may take longer (sim: resets the ODE world).
 *
 * Every int-returning call returns one of HW_OK, HW_NODATA, HW_ERROR,
 * HW_DEACTIVATE. On anything but HW_OK a human-readable reason is available from
 * hw_backend.reason (a buffer inside the backend, NUL-terminated, valid until the
 * next call); the controller copies it into its fault record. HW_NODATA from read
 * means "no fresh state this cycle" (e.g. a missing puck reply): the controller
 * reuses the last state and counts it; HW_NODATA_LIMIT consecutive ones are a
 * fault. HW_ERROR and HW_DEACTIVATE are faults; HW_DEACTIVATE additionally says the
 * hardware has already gone to its own safe state (e.g. safety board IDLE).
 *
 * Units: rad, rad/s, N·m, s. Joint order 1..7 as in config/wam7.toml.
 */
#ifndef RT_BACKEND_H
#define RT_BACKEND_H

#include <stddef.h>
#include <stdint.h>
#include "hw/api/backend_url.h"
#include "hw/api/hw_state.h"
#include "observer/observer.h"
#include "wam_config.h"   /* WAM_DOF, wam_*_params */

typedef struct hw_backend hw_backend;
typedef struct hw_backend_kind hw_backend_kind;

struct hw_backend {
    const hw_backend_kind *kind;   /* which registry entry made it (identity, not name) */
    const char *name;         /* "sim" or "can": informational (status, messages) */
    unsigned    flags;        /* enum hw_flags */
    char        reason[HW_REASON_LEN];  /* why the last call did not return HW_OK */

    /* Joint state at controller time t (s since start). */
    int  (*read)(hw_backend *hw, double t, hw_state *out);

    /* Command joint torques for the coming period. torque_enabled = 0 means send no
     * torque (sim: zero torque is applied; can: pucks get zero torque / stay idle).
     * sim: also advances the plant by one control period (lockstep). */
    int  (*write)(hw_backend *hw, const double tau[WAM_DOF], int torque_enabled);

    /* Start a rollout. sim: reset the plant at rest at q_start and arm the serve
     * with noise_seed; returns when done. can: NULL (the controller first moves the
     * arm to q_start with a discrete DMP, docs/dmp.md). */
    int  (*rollout_begin)(hw_backend *hw, const double q_start[WAM_DOF], uint64_t noise_seed);

    /* Hardware safety state. can: safety board / puck fault state, with the reason
     * written to reason[0..n) on failure; sim: always HW_OK. May be NULL (= OK). */
    int  (*safety_ok)(hw_backend *hw, char *reason, size_t n);

    /* Clear a latched fault and arm the hardware again without a restart (on the
     * thread that cycles the backend, between cycles; may take start-up time).
     * can: backend_can_activate (torque again only after the safety board is seen
     * IDLE, then ACTIVE). NULL: not possible (sim needs none: each rollout resets
     * the plant). Returns 0, or -1 with err. */
    int  (*reactivate)(hw_backend *hw, char *err, size_t n);

    /* Release everything (non-RT). NULL-safe implementations expected. */
    void (*destroy)(hw_backend *hw);

    void *impl;               /* backend private data */
};

/* What a backend needs from the rest of rt_ctrl to start. */
typedef struct {
    const wam_robot_params *robot;
    const char *robot_path;             /* file robot was read from (can: its [can] keys); may be NULL */
    const wam_tool_params  *tool;       /* tool.present = 0 for none */
    const wam_task_params  *task;
    double dt;                          /* s */
} hw_backend_config;

/* A registry entry (static const, one per backend file; the registry is hw/backends.c).
 * open() gets the parsed name, already checked against needs_target and options. */
struct hw_backend_kind {
    const char *scheme;                 /* "sim", "can" */
    const char *usage;                  /* the name's form, e.g. "can://IFNAME[?config=FILE]" */
    int         needs_target;           /* 1: TARGET required; 0: TARGET must be empty */
    const char *const *options;         /* option keys it takes, NULL-terminated (NULL: none) */
    hw_backend *(*open)(const hw_url *url, const hw_backend_config *cfg,
                        rollout_observer **observer, char *err, size_t n);
};

static inline void hw_backend_destroy(hw_backend *hw) { if (hw && hw->destroy) hw->destroy(hw); }

#endif
