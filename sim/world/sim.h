/* SPDX-License-Identifier: MIT */
/* sim.h - ODE simulation of the WAM 7-DOF arm, its racket, a serve machine and a
 * shuttle with quadratic drag: the plant of rt_ctrl's sim backend and of can_mock.
 *
 * Call order: sim_create -> [sim_reset -> sim_step ... -> sim_outcome]* -> sim_destroy.
 * The arm is an ODE articulated body, stepped in joint space between its stops
 * and by dWorldStep on the steps at a stop ([sim] step, docs/sim.md); the shuttle is a point mass
 * integrated with RK4 at dt_shuttle, and its contact with the racket face is a
 * swept test between substeps, so it cannot tunnel at racket speeds up to 30 m/s.
 * Not thread-safe: one sim_world per thread. Units: m, s, rad, kg, N·m.
 */
#ifndef SIM_H
#define SIM_H

#include <stdint.h>
#include "wam_config.h"

typedef struct sim_world sim_world;

typedef struct {
    int    done;                 /* shuttle landed, met the net (then it drops: landed at
                                    the net), or rollout max_time reached */
    int    hit;                  /* racket touched the shuttle */
    int    cleared_net;          /* crossed x = net_x going +x above the net top */
    int    landed_in;            /* landed in (net_x, net_x + half_length] x [-half_width, half_width] */
    int    returned;             /* hit && cleared_net && landed_in */
    double landing_x, landing_y; /* m, where the shuttle reached the floor (at the net:
                                    net_x and the crossing's y; at a time-out: last position) */
    double net_clearance;        /* m above the net top at the +x crossing, negative if it
                                    met the net (-inf if it never reached the net plane) */
    double min_racket_distance;  /* m, closest shuttle approach to the racket face disc
                                    before the hit (0 once hit, +inf without a racket) */
    double hit_time;             /* s, time of the hit (or -1) */
    double reward;               /* per task [reward] config, docs/tasks.md */
    double impact_speed;         /* m/s, measured speed of the racket point that touched the
                                    shuttle at the first hit (0 without a hit) */
} sim_outcome_t;

/* Create a world from parameters; tool may be NULL (bare flange) and task may be
 * NULL (arm only, no shuttle). Returns NULL on failure with a message in err. */
sim_world *sim_create(const wam_robot_params *robot, const wam_tool_params *tool,
                      const wam_task_params *task, double control_dt,
                      char *err, size_t errlen);

/* Convenience for bindings (can_mock via ctypes): load the three files (tool and
 * task paths may be NULL or "") and create the world. */
sim_world *sim_create_from_files(const char *robot_path, const char *tool_path,
                                 const char *task_path, double control_dt,
                                 char *err, size_t errlen);

void sim_destroy(sim_world *w);   /* NULL-safe */

/* Put the arm at rest at q (rad; every body placed from forward kinematics,
 * zero velocity), reset time to 0, and arm the serve machine with launch noise
 * drawn from noise_seed (no serve when the world has no task). Same q, seed and
 * torque sequence give a bit-identical rollout. Returns 0, or -1 for a
 * non-finite q. sim_create resets to the robot's home_q with seed 0. */
int sim_reset(sim_world *w, const double q[WAM_DOF], uint64_t noise_seed);

/* Apply joint torques tau (N·m) for one control period (sim_substeps physics
 * steps), advancing the shuttle too. Returns 0, or -1 if tau is not finite
 * (nothing is stepped) or the state became non-finite (the world then needs
 * sim_reset). Stepping after done is fine: the arm moves, the shuttle stays. */
int sim_step(sim_world *w, const double tau[WAM_DOF]);

/* Joint state after the last step. */
void sim_get_state(const sim_world *w, double q[WAM_DOF], double qd[WAM_DOF]);
double sim_time(const sim_world *w);        /* s since the last reset */

/* Shuttle state (m, m/s, world frame); returns 0 before launch (pos = launch
 * point, vel = 0), 1 in flight, 2 landed (or dropped at the net; vel = 0). A
 * world without a task always returns 0 with zeros. */
int sim_get_shuttle(const sim_world *w, double pos[3], double vel[3]);

/* Racket face centre and unit normal in the world frame (bare flange: the
 * flange origin and its z axis). */
void sim_get_racket(const sim_world *w, double center[3], double normal[3]);

/* Outcome so far (final once done is set). */
void sim_outcome(const sim_world *w, sim_outcome_t *out);

#endif
