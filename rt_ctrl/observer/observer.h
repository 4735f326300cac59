/* SPDX-License-Identifier: MIT */
/* observer.h - who judges a rollout: the shuttle outcome is a task concept, not a
 * hardware one, so it lives behind its own small interface next to the hardware
 * vtable (backend.h), as a vision system would on the real arm.
 *
 * Two kinds exist:
 *   - the sim observer (rt_ctrl/observer/observer_sim.c): reads the ODE world's outcome; it
 *     comes with the sim backend, which owns it (backend_sim_create).
 *   - none (NULL): the outcome is external (the vision system on the real arm, or
 *     can_mock's outcome stand-in in HIL tests). rt_ctrl then publishes no OK
 *     result; the external observer does (docs/rt_ctrl.md).
 *
 * RT rules: outcome() runs on the RT thread every cycle after t_end: no
 * allocation, no stdio, no blocking. Returns 0, or -1 if no outcome is available.
 */
#ifndef RT_OBSERVER_H
#define RT_OBSERVER_H

#include "observer/serve_estimate.h"

/* The outcome of one rollout so far; final once done. Units: m, s. */
typedef struct {
    int    done;                 /* final: shuttle landed, met the net, or max_time reached */
    int    hit;                  /* racket touched the shuttle */
    int    cleared_net;          /* crossed the net plane above the net top */
    int    landed_in;            /* landed in the opponent's court */
    int    returned;             /* hit && cleared_net && landed_in */
    double landing_x, landing_y; /* m */
    double net_clearance;        /* m above the net top (negative: met the net) */
    double min_racket_distance;  /* m, closest approach before the hit */
    double hit_time;             /* s, or -1 */
    double reward;               /* per the task's [reward] table */
    double impact_speed;         /* m/s, measured racket speed at the hit (0 without one) */
} rollout_outcome;

typedef struct rollout_observer rollout_observer;

struct rollout_observer {
    const char *name;            /* "sim", ... (informational) */
    int  (*outcome)(rollout_observer *obs, rollout_outcome *out);
    /* Optional (NULL: none): where the racket and the shuttle are now, for traces
     * (rt_ctrl --trace). m, court frame; normal is a unit vector. Returns 0 or -1. */
    int  (*scene)(rollout_observer *obs, double racket[3], double normal[3], double shuttle[3]);
    /* Optional (NULL: none): the serve estimate delivered this cycle, if any (the sim's
     * vision model, vision_model.h). Called once per control cycle during a rollout,
     * on the RT thread. Returns 1 with *out (sample_id left to the caller), else 0. */
    int  (*estimate)(rollout_observer *obs, serve_estimate *out);
    void *impl;                  /* observer private data */
};

static inline int rollout_observer_get(rollout_observer *obs, rollout_outcome *out)
{
    return obs && obs->outcome ? obs->outcome(obs, out) : -1;
}

#endif
