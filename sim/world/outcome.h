/* SPDX-License-Identifier: MIT */
/* outcome.h - classification of a shuttle flight against the court and the
 * task reward. The tracker sees the flight as a sequence of straight segments
 * (one per shuttle substep) and detects, in order along each segment, the
 * crossing of the net plane x = net_x and the floor z = 0.
 *
 * The net is a wall of height net_height over the whole plane x = net_x (the
 * posts stand on the doubles sidelines, so a shuttle passing beside them lands
 * out anyway). A shuttle that meets the net drops: it is marked landed at the
 * net, at (net_x, y of the crossing). */
#ifndef SIM_OUTCOME_H
#define SIM_OUTCOME_H

#include "world/sim.h"

typedef struct {
    double net_x, net_height, half_length, half_width;
    int    hit, cleared_net, hit_net, landed, done;
    double landing_x, landing_y;
    double net_clearance;        /* -inf until a +x crossing or a net hit */
    double min_racket_distance;  /* before the first hit; +inf until measured */
    double hit_time;             /* -1 until hit */
    double last_p[3];            /* last known position (for max_time endings) */
    double impact_speed;         /* m/s, racket point speed at the first hit; 0 until hit */
} outcome_tracker;

void outcome_init(outcome_tracker *o, const wam_task_params *task);

/* Feed a segment p0 -> p1 of the flight. Returns 1 if the flight ended on it
 * (floor or net); the end point is then written to p_end (may be NULL). */
int outcome_segment(outcome_tracker *o, const double p0[3], const double p1[3], double p_end[3]);

/* Record the racket distance (only counts before the first hit) and a hit. */
void outcome_racket_distance(outcome_tracker *o, double distance);
void outcome_mark_hit(outcome_tracker *o, double time);
/* Record the measured racket speed at the hit (kept from the first hit only). */
void outcome_impact_speed(outcome_tracker *o, double speed);

/* The rollout timed out in flight: landing point = last position. */
void outcome_timeout(outcome_tracker *o);

/* Fill out (reward included) from the tracker. */
void outcome_fill(const outcome_tracker *o, const wam_task_params *task, sim_outcome_t *out);

/* Reward of an outcome per the task's [reward] table (docs/tasks.md). */
double outcome_reward(const wam_task_params *task, const sim_outcome_t *o, int hit_net,
                      double net_deficit);

/* Shuttle-only flight from (p, v) at time t0 with RK4 at the task's
 * dt_shuttle, until it lands, meets the net or reaches rollout max_time. For
 * tests and for outcome prediction from a measured state (no racket: the
 * flight is classified as hit if already_hit, min_racket_distance is given). */
void outcome_fly(const wam_task_params *task, const double p[3], const double v[3], double t0,
                 int already_hit, double min_racket_distance, sim_outcome_t *out);

#endif
