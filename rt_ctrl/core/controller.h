/* SPDX-License-Identifier: MIT */
/* controller.h - the per-cycle controller core: a struct plus pure per-cycle
 * functions over preallocated state, no threads, no I/O (libbarrett's systems/ layer;
 * tests step it by hand like ManualExecutionManager).
 *
 * One cycle (ctrl_cycle): backend read -> safety checks -> mode logic (DMP step)
 * -> τ = G(q) + PD (+ feedforward) -> saturation -> backend write; ros2_control's
 * read/update/write. Modes (controller_status_t MODE_*):
 *   IDLE     until the first good read, no torque;
 *   HOLD     gravity + PD at a fixed pose (start-up pose, or the last rollout's end);
 *   PREPARE  sim: rollout_begin resets the plant at q_start (one cycle);
 *            can: discrete DMP from the current pose to q_start, then a settle check;
 *   PLAYBACK strike DMP on [0, t_end], then hold its final pose until the rollout
 *            observer's outcome is done or the task's max_time (reported as
 *            PLAYBACK, busy); without an observer (can) the job ends at t_end;
 *   FAULT    safe state: sim gravity hold with fault_kd damping; HW_SAFE_TORQUE_OFF
 *            backends get torque off. A new job clears it only on a backend with
 *            rollout_begin (sim: the plant is reset); elsewhere the fault latches.
 *
 * RT-safe: no allocation, no stdio, no locks. Not thread-safe: one thread owns it.
 */
#ifndef RT_CONTROLLER_H
#define RT_CONTROLLER_H

#include "hw/api/backend.h"
#include "core/dmp.h"
#include "core/job.h"
#include "core/kdl_dyn.h"
#include "observer/observer.h"
#include "core/safety.h"

enum ctrl_mode { CTRL_IDLE = 0, CTRL_HOLD = 1, CTRL_PREPARE = 2, CTRL_PLAYBACK = 3, CTRL_FAULT = 4 };

/* Events returned by ctrl_cycle / ctrl_start (bit set). */
enum ctrl_event {
    CTRL_EV_RESULT = 1u << 0,   /* c->result holds a finished job's result */
    CTRL_EV_FAULT  = 1u << 1,   /* a new fault was latched in c->fault */
};

typedef struct {
    const wam_robot_params *robot;
    const wam_task_params  *task;
    kdl_dyn    *dyn;            /* owned by the caller */
    hw_backend *hw;             /* owned by the caller */
    rollout_observer *observer; /* the rollout's judge (sim), NULL = external (can); owned by the caller */
    double      dt;             /* s, control period */
    int         feedforward;    /* add inverse-dynamics feedforward in PLAYBACK */
} ctrl_config;

typedef struct {
    /* configuration (copied; tests may edit gains after ctrl_init) */
    const wam_robot_params *robot;
    kdl_dyn    *dyn;
    hw_backend *hw;
    rollout_observer *obs;      /* NULL: outcome external, jobs end at t_end */
    dmp_consts  dk;
    double      dt, max_time;
    int         feedforward;
    double      kp[WAM_DOF], kd[WAM_DOF], fault_kd[WAM_DOF];
    safety_limits soft;         /* the robot's soft limits */
    safety_limits lim;          /* enforced now (soft, or widened at a start-up pose) */

    /* state */
    int      mode;              /* enum ctrl_mode */
    int      prepare_settling;  /* can prepare: the DMP is done, waiting to settle */
    int      post_hold;         /* playback finished, holding the final pose */
    double   t;                 /* s, controller time since start */
    double   t_roll;            /* s, rollout time (PLAYBACK) */
    double   t_phase;           /* s, time in the current PREPARE phase */
    long     cycles;
    int      nodata;            /* consecutive HW_NODATA reads */
    hw_state st;
    double   q_hold[WAM_DOF];
    double   q_des[WAM_DOF], qd_des[WAM_DOF], qdd_des[WAM_DOF];
    double   grav[WAM_DOF], ff[WAM_DOF], tau_cmd[WAM_DOF];
    int      sat[WAM_DOF];
    long     safety_events_total;
    dmp      traj;              /* the running DMP (strike or prepare move) */

    int      has_job;
    ctrl_job job;
    double   wall_start;        /* s, wall clock at job start */
    int32_t  job_safety_events;
    double   job_max_err;

    fault_info  fault;          /* latched while mode == CTRL_FAULT */
    ctrl_result result;         /* valid after CTRL_EV_RESULT until the next event */
    long     rollouts_done;
} ctrl;

/* Set up from cfg (no allocation). Mode starts IDLE. Returns 0 or -1 with err. */
int ctrl_init(ctrl *c, const ctrl_config *cfg, char *err, size_t n);

/* Whether a job is running (a new one would be refused). */
static inline int ctrl_busy(const ctrl *c) { return c->has_job; }

/* Start a validated job; it runs from the next ctrl_cycle. now: wall clock (s).
 * Returns 0 when the job was taken; CTRL_EV_RESULT when it was refused at once
 * (latched fault on a backend that cannot reset: result status FAULT, reason the
 * latched fault); -1 if a job is already running (nothing changes). */
int ctrl_start(ctrl *c, const ctrl_job *job, double now);

/* One control cycle. now: wall clock (s), only used for results' wall_time.
 * Returns a mask of enum ctrl_event. */
unsigned ctrl_cycle(ctrl *c, double now);

/* Clear a latched fault on a backend that can re-arm (hw->reactivate): mode IDLE,
 * then HOLD at the pose of the next good read. Between cycles, from the thread that
 * cycles the controller. Returns 0, or -1 with err (not in fault, a job running,
 * the backend cannot, or its reactivate failed; the controller stays as it was). */
int ctrl_reactivate(ctrl *c, char *err, size_t n);

/* Stop the running job (shutdown): result status ABORTED. Returns CTRL_EV_RESULT if
 * there was a job, else 0. The controller goes to HOLD (or stays in FAULT). */
unsigned ctrl_abort(ctrl *c, double now);

#endif
