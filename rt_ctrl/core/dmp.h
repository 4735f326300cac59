/* SPDX-License-Identifier: MIT */
/* dmp.h - strike (moving goal) and discrete DMPs for 7 joints, exactly as in
 * docs/dmp.md; the Python learner (learner/dmp.py) implements the same equations.
 *
 * A dmp is a plain struct, set up by dmp_init_* (non-RT or RT: no allocation) and
 * stepped once per control cycle by dmp_step (RT-safe). Step k outputs the
 * trajectory at t_k = k·dt and then advances the error state by semi-implicit Euler:
 *   ë_k = (−α_y β_y e_k − α_y τ ė_k + f(x(t_k))) / τ²;  ė += ë_k dt;  e += ė dt.
 * Output y = g_m + e, ẏ = ġ_m + ė, ÿ = g̈_m + ë. The playback covers
 * k = 0 .. dmp_n_steps()-1, i.e. t in [0, t_end] on the grid round(t_end/dt)+1.
 * The validator (validate.c) and the RT loop use this same code, so a sample that
 * passes validation produces exactly the checked q_des/qd_des on the arm.
 */
#ifndef RT_DMP_H
#define RT_DMP_H

#include "wam_config.h"

#define DMP_MAX_BASIS 64
/* Shortest t_hit a strike may have, in control periods: below it the DMP's Euler step
 * is near instability (validate.c for a sample, strike_context.c for an adapted one). */
#define DMP_MIN_T_HIT_PERIODS 10
/* Most outputs of one playback: 2^31 (12 days at 2 kHz); a longer t_end/dt is refused
 * by dmp_init_*, so round(t_end/dt) never overflows. The strike paths have much lower
 * bounds of their own (validate.h, strike_play.h). */
#define DMP_MAX_STEPS 2147483647L

typedef struct {
    int    n_basis;
    double alpha_y, beta_y, alpha_x;
    double follow_through;      /* s */
} dmp_consts;

enum dmp_kind { DMP_STRIKE = 0, DMP_DISCRETE = 1 };

typedef struct {
    int    kind;                /* enum dmp_kind */
    dmp_consts k;
    double dt;                  /* s, control period */
    double tau;                 /* s: t_hit (strike) or the movement duration (discrete) */
    double t_end;               /* s, last output time (on the grid) */
    long   n_steps;             /* outputs: round(t_end/dt) + 1 */
    long   step;                /* next output index */
    double y0[WAM_DOF], g[WAM_DOF], gd[WAM_DOF];
    double a3[WAM_DOF], a4[WAM_DOF], a5[WAM_DOF];   /* quintic (strike) */
    double w[WAM_DOF][DMP_MAX_BASIS];               /* rad */
    double c[DMP_MAX_BASIS], h[DMP_MAX_BASIS];
    double e[WAM_DOF], ed[WAM_DOF];                 /* error to the moving goal */
    double y_last[WAM_DOF];                         /* last output, held after the end */
    /* Moved mid-strike (dmp_move_goal): from t_move on, the goal before the hit is the
     * quintic m0 + m1 s + ... + m5 s^5 in s = t - t_move, and the phase continues from
     * x_move with the new tau. */
    int    moved;
    double t_move, x_move;
    double m[6][WAM_DOF];
} dmp;

/* Constants from the task's [dmp] table. */
void dmp_consts_from_task(const wam_task_params *task, dmp_consts *out);

/* Strike DMP from rest at y0 to (g, gd) at t_hit, played until t_end. weights are
 * joint-major (7 × n_basis, rad) or NULL for zero. Returns 0, or -1 if an argument
 * is out of range (n_basis not in 1..DMP_MAX_BASIS, t_hit <= 0, t_end < t_hit, dt <= 0,
 * t_end/dt > DMP_MAX_STEPS). */
int dmp_init_strike(dmp *d, const dmp_consts *k, double dt,
                    const double y0[WAM_DOF], const double g[WAM_DOF],
                    const double gd[WAM_DOF], double t_hit, double t_end,
                    const double *weights);

/* Discrete DMP from rest at y0 to the fixed goal g with time constant tau, played
 * until t_end (>= tau; it converges without overshoot when weights are zero).
 * weights as above or NULL. Returns 0 or -1. */
int dmp_init_discrete(dmp *d, const dmp_consts *k, double dt,
                      const double y0[WAM_DOF], const double g[WAM_DOF],
                      double tau, double t_end, const double *weights);

/* Move a strike's goal at the time of its next output t_s (docs/dmp.md "Moving the
 * goal mid-strike"): the goal's quintic is re-planned from g_m(t_s), its velocity and
 * acceleration to (g, gd) with zero acceleration at the new t_hit, the phase goes on
 * from x(t_s) at the new tau = t_hit, and the weights (joint-major, NULL: unchanged)
 * switch now. The error state (e, ė) is untouched, so y and ẏ stay continuous.
 * Returns 0, or -1 (nothing changes) if d is not a strike, t_s is past its current
 * t_hit, or t_hit is not in (t_s, t_end] or not finite. RT-safe. */
int dmp_move_goal(dmp *d, const double g[WAM_DOF], const double gd[WAM_DOF], double t_hit,
                  const double *weights);

/* The first point of a playback outside the limits a sample is validated against
 * (runtime/wire/validate.h): kind 0 none, else DMP_BAD_*; joint 0-based. */
enum dmp_bad { DMP_BAD_NONE = 0, DMP_BAD_NONFINITE = 1, DMP_BAD_POSITION = 2, DMP_BAD_VELOCITY = 3 };
typedef struct {
    int    kind, joint;
    double t, y, yd;            /* s; the output there */
} dmp_violation;

/* Step d to its end (it is consumed: pass a copy) and check every output: finite, q
 * inside the soft limits less validation_position_margin, |qd| within
 * validation_margin (1 if unset) of vel_max. The one check of a received sample
 * (validate.c) and of a strike adapted mid-flight (controller.c). Returns 0, or -1
 * with *v. Bounded by d's steps; RT-safe. */
int dmp_check_walk(dmp *d, const wam_robot_params *r, dmp_violation *v);

/* Output the trajectory at the current step and advance. After the last step the
 * output stays at the final state's position with zero velocity and acceleration
 * (the controller holds it). Returns 1 if a trajectory sample was output, 0 if the
 * playback had already finished (hold output). */
int dmp_step(dmp *d, double y[WAM_DOF], double yd[WAM_DOF], double ydd[WAM_DOF]);

/* Time of the next output (s). */
static inline double dmp_time(const dmp *d) { return (double)d->step * d->dt; }

/* Phase and forcing term (exposed for tests). */
double dmp_phase(const dmp *d, double t);
void   dmp_forcing(const dmp *d, double x, double f[WAM_DOF]);

/* Moving goal of a strike (or the fixed goal of a discrete DMP) at time t. */
void dmp_goal(const dmp *d, double t, double gm[WAM_DOF], double gmd[WAM_DOF],
              double gmdd[WAM_DOF]);

#endif
