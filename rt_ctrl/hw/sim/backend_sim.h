/* SPDX-License-Identifier: MIT */
/* backend_sim.h - the ODE plant in lockstep behind the hardware interface
 * (hw/api/backend.h), with the sim's rollout observer (observer/observer_sim.h). */
#ifndef RT_BACKEND_SIM_H
#define RT_BACKEND_SIM_H

#include "hw/api/backend.h"

extern const hw_backend_kind hw_backend_sim_kind;   /* its registry entry */

/* The sim backend. Returns NULL on failure with a message in err.
 * dt is the control period (s). It also yields its rollout observer
 * in *observer (may be NULL: not wanted), owned by the backend and valid until
 * hw_backend_destroy. */
hw_backend *backend_sim_create(const wam_robot_params *robot, const wam_tool_params *tool,
                               const wam_task_params *task, double dt,
                               rollout_observer **observer, char *err, size_t n);

#endif
