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
    const observer_sim_ctx *ctx = obs->impl;
    sim_outcome_t o;
    sim_outcome(ctx->w, &o);
    observer_sim_convert(&o, out);
    return 0;
}

static int sim_observer_scene(rollout_observer *obs, double racket[3], double normal[3], double shuttle[3])
{
    const observer_sim_ctx *ctx = obs->impl;
    double v[3];
    sim_get_racket(ctx->w, racket, normal);
    (void)sim_get_shuttle(ctx->w, shuttle, v);   /* before launch: the launch point */
    return 0;
}

/* The camera sees the served shuttle in flight: launched, not yet hit, not landed. */
static int sim_observer_estimate(rollout_observer *obs, serve_estimate *out)
{
    observer_sim_ctx *ctx = obs->impl;
    if (!ctx->vision.enabled) return 0;
    double p[3], v[3];
    int flying = sim_get_shuttle(ctx->w, p, v) == 1;
    if (flying) {
        sim_outcome_t o;
        sim_outcome(ctx->w, &o);
        flying = !o.hit;
    }
    return vision_step(&ctx->vision, sim_time(ctx->w), flying, p, out);
}

void observer_sim_init(rollout_observer *obs, observer_sim_ctx *ctx, const sim_world *w,
                       const wam_task_params *task)
{
    ctx->w = w;   /* read only: sim_outcome takes a const world */
    vision_init(&ctx->vision, task);
    obs->name = "sim";
    obs->outcome = sim_observer_outcome;
    obs->scene = sim_observer_scene;
    obs->estimate = sim_observer_estimate;
    obs->impl = ctx;
}

void observer_sim_begin(observer_sim_ctx *ctx, uint64_t noise_seed)
{
    vision_reset(&ctx->vision, noise_seed);
}
