/* SPDX-License-Identifier: MIT */
/* observer_sim.h - the rollout observer of the ODE world (sim/world/sim.h): the sim's
 * own shuttle outcome, converted to rollout_outcome. Used by the sim backend. */
#ifndef RT_OBSERVER_SIM_H
#define RT_OBSERVER_SIM_H

#include "observer/observer.h"
#include "observer/vision_model.h"
#include "world/sim.h"

/* The observer's state: the world it reads and the camera that watches the serve. */
typedef struct {
    const sim_world *w;
    vision_model     vision;
} observer_sim_ctx;

/* Point obs at world w (not owned; w must outlive obs) through ctx (the caller's
 * storage), with the task's [vision] camera (none without the table). No allocation. */
void observer_sim_init(rollout_observer *obs, observer_sim_ctx *ctx, const sim_world *w,
                       const wam_task_params *task);

/* A new rollout (the plant was reset with noise_seed): the camera starts over. */
void observer_sim_begin(observer_sim_ctx *ctx, uint64_t noise_seed);

/* The conversion itself (tested field by field). */
void observer_sim_convert(const sim_outcome_t *in, rollout_outcome *out);

#endif
