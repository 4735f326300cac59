/* SPDX-License-Identifier: MIT */
/* observer_sim.h - the rollout observer of the ODE world (sim/world/sim.h): the sim's
 * own shuttle outcome, converted to rollout_outcome. Used by the sim backend. */
#ifndef RT_OBSERVER_SIM_H
#define RT_OBSERVER_SIM_H

#include "observer/observer.h"
#include "world/sim.h"

/* Point obs at world w (not owned; w must outlive obs). No allocation. */
void observer_sim_init(rollout_observer *obs, const sim_world *w);

/* The conversion itself (tested field by field). */
void observer_sim_convert(const sim_outcome_t *in, rollout_outcome *out);

#endif
