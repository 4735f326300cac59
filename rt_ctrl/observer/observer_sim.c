/* SPDX-License-Identifier: MIT */
/* observer_sim.c - the sim world's shuttle outcome behind rollout_observer. */
#include "observer/observer_sim.h"

void observer_sim_convert(const sim_outcome_t *in, rollout_outcome *out)
{
    out->done = in->done;
    out->hit = in->hit;
    out->cleared_net = in->cleared_net;
    out->landed_in = in->landed_in;
    out->returned = in->returned;
    out->landing_x = in->landing_x;
    out->landing_y = in->landing_y;
    out->net_clearance = in->net_clearance;
    out->min_racket_distance = in->min_racket_distance;
    out->hit_time = in->hit_time;
    out->reward = in->reward;
    out->impact_speed = in->impact_speed;
}

static int sim_observer_outcome(rollout_observer *obs, rollout_outcome *out)
{
    sim_outcome_t o;
    sim_outcome(obs->impl, &o);
    observer_sim_convert(&o, out);
    return 0;
}

static int sim_observer_scene(rollout_observer *obs, double racket[3], double normal[3], double shuttle[3])
{
    double v[3];
    sim_get_racket(obs->impl, racket, normal);
    (void)sim_get_shuttle(obs->impl, shuttle, v);   /* before launch: the launch point */
    return 0;
}

void observer_sim_init(rollout_observer *obs, const sim_world *w)
{
    obs->name = "sim";
    obs->outcome = sim_observer_outcome;
    obs->scene = sim_observer_scene;
    obs->impl = (void *)w;   /* read only: sim_outcome takes a const world */
}
