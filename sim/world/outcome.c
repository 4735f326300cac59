/* SPDX-License-Identifier: MIT */
/* outcome.c - court classification and reward (see outcome.h, docs/tasks.md). */
#include "world/outcome.h"
#include "shuttle/shuttle.h"

#include <math.h>

/* Cap on the racket distance used by the miss shaping, so that a world without
 * a racket (distance +inf) still gives a finite reward. */
#define OUTCOME_MAX_RACKET_DISTANCE 10.0

void outcome_init(outcome_tracker *o, const wam_task_params *t)
{
    o->net_x = t->net_x;
    o->net_height = t->net_height;
    o->half_length = t->half_length;
    o->half_width = t->half_width;
    o->hit = o->cleared_net = o->hit_net = o->landed = o->done = 0;
    o->landing_x = o->landing_y = 0.0;
    o->net_clearance = -INFINITY;
    o->min_racket_distance = INFINITY;
    o->hit_time = -1.0;
    o->last_p[0] = o->last_p[1] = o->last_p[2] = 0.0;
    o->impact_speed = 0.0;
}

int outcome_segment(outcome_tracker *o, const double p0[3], const double p1[3], double p_end[3])
{
    if (o->done) return 1;
    for (int i = 0; i < 3; i++) o->last_p[i] = p1[i];
    /* Fractions along the segment of the net-plane and floor crossings. */
    double s_net = 2.0, s_floor = 2.0;
    double dx0 = p0[0] - o->net_x, dx1 = p1[0] - o->net_x;
    if ((dx0 < 0 && dx1 >= 0) || (dx0 > 0 && dx1 <= 0))
        s_net = dx0 / (dx0 - dx1);
    if (p0[2] > 0 && p1[2] <= 0)
        s_floor = p0[2] / (p0[2] - p1[2]);
    if (s_net <= 1.0 && s_net <= s_floor) {
        double y = p0[1] + s_net * (p1[1] - p0[1]);
        double z = p0[2] + s_net * (p1[2] - p0[2]);
        int toward_opponent = dx1 > dx0;
        if (z > o->net_height) {
            if (toward_opponent) {
                o->cleared_net = 1;
                o->net_clearance = z - o->net_height;
            }
        } else {
            o->hit_net = 1;
            o->net_clearance = z - o->net_height;
            o->landed = o->done = 1;
            o->landing_x = o->net_x;
            o->landing_y = y;
            o->last_p[0] = o->net_x; o->last_p[1] = y; o->last_p[2] = 0.0;
            if (p_end) for (int i = 0; i < 3; i++) p_end[i] = o->last_p[i];
            return 1;
        }
    }
    if (s_floor <= 1.0) {
        o->landed = o->done = 1;
        o->landing_x = p0[0] + s_floor * (p1[0] - p0[0]);
        o->landing_y = p0[1] + s_floor * (p1[1] - p0[1]);
        o->last_p[0] = o->landing_x; o->last_p[1] = o->landing_y; o->last_p[2] = 0.0;
        if (p_end) { p_end[0] = o->landing_x; p_end[1] = o->landing_y; p_end[2] = 0.0; }
        return 1;
    }
    return 0;
}

void outcome_racket_distance(outcome_tracker *o, double distance)
{
    if (!o->hit && distance < o->min_racket_distance) o->min_racket_distance = distance;
}

void outcome_mark_hit(outcome_tracker *o, double time)
{
    if (o->hit) return;   /* a second touch (double hit) keeps the first time */
    o->hit = 1;
    o->hit_time = time;
    o->min_racket_distance = 0.0;
}

void outcome_impact_speed(outcome_tracker *o, double speed)
{
    if (o->hit) return;   /* call before outcome_mark_hit: the first hit's speed */
    o->impact_speed = speed;
}

void outcome_timeout(outcome_tracker *o)
{
    if (o->done) return;
    o->done = 1;
    o->landing_x = o->last_p[0];
    o->landing_y = o->last_p[1];
}

/* Distance in the floor plane from (x, y) to the opponent's half
 * (net_x, net_x + half_length] x [-half_width, half_width]. */
static double distance_to_opponent_half(const wam_task_params *t, double x, double y)
{
    double dx = 0.0, dy = 0.0;
    if (x < t->net_x) dx = t->net_x - x;
    else if (x > t->net_x + t->half_length) dx = x - (t->net_x + t->half_length);
    if (fabs(y) > t->half_width) dy = fabs(y) - t->half_width;
    return sqrt(dx * dx + dy * dy);
}

double outcome_reward(const wam_task_params *t, const sim_outcome_t *o, int hit_net,
                      double net_deficit)
{
    double d = o->min_racket_distance;
    if (!(d < OUTCOME_MAX_RACKET_DISTANCE)) d = OUTCOME_MAX_RACKET_DISTANCE;
    double miss_shaping = -t->miss_penalty - d / t->miss_scale;
    if (t->reward_kind == WAM_REWARD_DISTANCE) {
        if (!o->hit) return -fabs(t->x_des - t->net_x) + miss_shaping;
        return -fabs(t->x_des - o->landing_x) - (hit_net ? net_deficit : 0.0);
    }
    if (o->returned) {
        if (t->reward_kind != WAM_REWARD_RETURN_GRADED) return 1.0;
        /* Graded: 1 plus how close to x_des it landed, in (1, 2], so returns differ
         * among themselves and still rank above every failure. */
        double e = fabs(t->x_des - o->landing_x) / t->half_length;
        return 2.0 - (e < 1.0 ? e : 1.0);
    }
    if (!o->hit) return miss_shaping;
    double shortfall = hit_net ? net_deficit
                               : distance_to_opponent_half(t, o->landing_x, o->landing_y);
    return -fmin(t->miss_penalty, shortfall);
}

void outcome_fill(const outcome_tracker *o, const wam_task_params *t, sim_outcome_t *out)
{
    out->done = o->done;
    out->hit = o->hit;
    out->cleared_net = o->cleared_net;
    double x = o->done ? o->landing_x : o->last_p[0];
    double y = o->done ? o->landing_y : o->last_p[1];
    out->landing_x = x;
    out->landing_y = y;
    out->landed_in = o->landed && !o->hit_net && x > t->net_x && x <= t->net_x + t->half_length
                     && fabs(y) <= t->half_width;
    out->returned = o->hit && o->cleared_net && out->landed_in;
    out->net_clearance = o->net_clearance;
    out->min_racket_distance = o->min_racket_distance;
    out->hit_time = o->hit_time;
    out->impact_speed = o->impact_speed;
    double deficit = o->hit_net ? -o->net_clearance : 0.0;   /* m below the net top */
    out->reward = outcome_reward(t, out, o->hit_net, deficit);
}

void outcome_fly(const wam_task_params *t, const double p[3], const double v[3], double t0,
                 int already_hit, double min_racket_distance, sim_outcome_t *out)
{
    outcome_tracker o;
    outcome_init(&o, t);
    o.min_racket_distance = min_racket_distance;
    if (already_hit) { o.hit = 1; o.hit_time = t0; }
    shuttle_model m;
    shuttle_model_init(&m, t->shuttle_gravity, t->aero_length);
    shuttle_state s = { { p[0], p[1], p[2] }, { v[0], v[1], v[2] } };
    for (int i = 0; i < 3; i++) o.last_p[i] = p[i];
    /* Step count instead of accumulated time, so the end does not drift. */
    long n_max = (long)ceil((t->rollout_max_time - t0) / t->dt_shuttle);
    for (long k = 0; k < n_max && !o.done; k++) {
        double p0[3] = { s.p[0], s.p[1], s.p[2] };
        shuttle_rk4(&m, &s, t->dt_shuttle);
        outcome_segment(&o, p0, s.p, NULL);
    }
    outcome_timeout(&o);
    outcome_fill(&o, t, out);
}
