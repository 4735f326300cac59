/* SPDX-License-Identifier: MIT */
/* dmp.c - strike and discrete DMPs (docs/dmp.md). */
#include "core/dmp.h"

#include <math.h>
#include <string.h>

void dmp_consts_from_task(const wam_task_params *task, dmp_consts *out)
{
    out->n_basis = task->dmp_n_basis;
    out->alpha_y = task->dmp_alpha_y;
    out->beta_y = task->dmp_beta_y;
    out->alpha_x = task->dmp_alpha_x;
    out->follow_through = task->dmp_follow_through;
}

static void basis_setup(dmp *d)
{
    int n = d->k.n_basis;
    if (n == 1) { d->c[0] = 1.0; d->h[0] = 1.0; return; }
    for (int i = 0; i < n; i++)
        d->c[i] = exp(-d->k.alpha_x * (double)i / (double)(n - 1));
    for (int i = 0; i < n - 1; i++) {
        double dc = d->c[i + 1] - d->c[i];
        d->h[i] = 4.0 * log(2.0) / (dc * dc);
    }
    d->h[n - 1] = d->h[n - 2];
}

static int common_init(dmp *d, const dmp_consts *k, double dt, double tau, double t_end,
                       const double *weights)
{
    if (!(k->n_basis >= 1 && k->n_basis <= DMP_MAX_BASIS) || !(dt > 0.0) || !(tau > 0.0)
        || !(t_end >= 0.0) || !isfinite(t_end))
        return -1;
    /* The grid in range before lround: t_end/dt beyond a long's range (t_end 1e17 s
     * at 2 ms) would overflow it and leave a grid that covers nothing. */
    double steps = t_end / dt;
    if (!(steps <= (double)DMP_MAX_STEPS)) return -1;
    memset(d, 0, sizeof *d);
    d->k = *k;
    d->dt = dt;
    d->tau = tau;
    d->n_steps = lround(t_end / dt) + 1;
    d->t_end = (double)(d->n_steps - 1) * dt;
    for (int j = 0; j < WAM_DOF; j++)
        for (int i = 0; i < k->n_basis; i++)
            d->w[j][i] = weights ? weights[j * k->n_basis + i] : 0.0;
    basis_setup(d);
    return 0;
}

int dmp_init_strike(dmp *d, const dmp_consts *k, double dt,
                    const double y0[WAM_DOF], const double g[WAM_DOF],
                    const double gd[WAM_DOF], double t_hit, double t_end,
                    const double *weights)
{
    if (!(t_end >= t_hit)) return -1;
    if (common_init(d, k, dt, t_hit, t_end, weights) != 0) return -1;
    d->kind = DMP_STRIKE;
    double T = t_hit;
    for (int j = 0; j < WAM_DOF; j++) {
        double h = g[j] - y0[j];
        d->y0[j] = y0[j]; d->g[j] = g[j]; d->gd[j] = gd[j];
        d->y_last[j] = y0[j];
        d->a3[j] = (10.0 * h - 4.0 * gd[j] * T) / (T * T * T);
        d->a4[j] = (-15.0 * h + 7.0 * gd[j] * T) / (T * T * T * T);
        d->a5[j] = (6.0 * h - 3.0 * gd[j] * T) / (T * T * T * T * T);
    }
    return 0;
}

int dmp_init_discrete(dmp *d, const dmp_consts *k, double dt,
                      const double y0[WAM_DOF], const double g[WAM_DOF],
                      double tau, double t_end, const double *weights)
{
    if (common_init(d, k, dt, tau, t_end, weights) != 0) return -1;
    d->kind = DMP_DISCRETE;
    for (int j = 0; j < WAM_DOF; j++) {
        d->y0[j] = y0[j]; d->g[j] = g[j]; d->gd[j] = 0.0;
        d->e[j] = y0[j] - g[j];   /* fixed goal: the error starts at y0 − g */
        d->y_last[j] = y0[j];
    }
    return 0;
}

double dmp_phase(const dmp *d, double t)
{
    if (d->moved && t >= d->t_move) return d->x_move * exp(-d->k.alpha_x * (t - d->t_move) / d->tau);
    return exp(-d->k.alpha_x * t / d->tau);
}

int dmp_move_goal(dmp *d, const double g[WAM_DOF], const double gd[WAM_DOF], double t_hit,
                  const double *weights)
{
    double ts = dmp_time(d);
    if (d->kind != DMP_STRIKE || !(ts < d->tau) || !isfinite(t_hit) || !(t_hit > ts)
        || !(t_hit <= d->t_end + 0.5 * d->dt))
        return -1;
    for (int j = 0; j < WAM_DOF; j++)
        if (!isfinite(g[j]) || !isfinite(gd[j])) return -1;
    double p0[WAM_DOF], v0[WAM_DOF], a0[WAM_DOF];
    dmp_goal(d, ts, p0, v0, a0);
    double x = dmp_phase(d, ts), D = t_hit - ts, D2 = D * D, D3 = D2 * D;
    for (int j = 0; j < WAM_DOF; j++) {
        /* What the new quintic must add to p0 + v0 s + a0 s^2 / 2 by s = D. */
        double h = g[j] - p0[j] - v0[j] * D - 0.5 * a0[j] * D2;
        double hv = gd[j] - v0[j] - a0[j] * D;
        double ha = -a0[j];
        d->m[0][j] = p0[j];
        d->m[1][j] = v0[j];
        d->m[2][j] = 0.5 * a0[j];
        d->m[3][j] = (10.0 * h - 4.0 * hv * D + 0.5 * ha * D2) / D3;
        d->m[4][j] = (-15.0 * h + 7.0 * hv * D - ha * D2) / (D3 * D);
        d->m[5][j] = (6.0 * h - 3.0 * hv * D + 0.5 * ha * D2) / (D3 * D2);
        d->g[j] = g[j];
        d->gd[j] = gd[j];
    }
    if (weights)
        for (int j = 0; j < WAM_DOF; j++)
            for (int i = 0; i < d->k.n_basis; i++) d->w[j][i] = weights[j * d->k.n_basis + i];
    d->moved = 1;
    d->t_move = ts;
    d->x_move = x;
    d->tau = t_hit;
    return 0;
}

void dmp_forcing(const dmp *d, double x, double f[WAM_DOF])
{
    double psi[DMP_MAX_BASIS], sum = 0.0;
    int n = d->k.n_basis;
    for (int i = 0; i < n; i++) {
        double u = x - d->c[i];
        psi[i] = exp(-d->h[i] * u * u);
        sum += psi[i];
    }
    for (int j = 0; j < WAM_DOF; j++) {
        double acc = 0.0;
        for (int i = 0; i < n; i++) acc += psi[i] * d->w[j][i];
        /* Σψ underflows only far outside the centres, where x ≈ 0 anyway. */
        f[j] = sum > 0.0 ? x * acc / sum : 0.0;
        if (d->kind == DMP_DISCRETE) f[j] *= d->g[j] - d->y0[j];
    }
}

void dmp_goal(const dmp *d, double t, double gm[WAM_DOF], double gmd[WAM_DOF],
              double gmdd[WAM_DOF])
{
    if (d->kind == DMP_DISCRETE) {
        for (int j = 0; j < WAM_DOF; j++) { gm[j] = d->g[j]; gmd[j] = 0.0; gmdd[j] = 0.0; }
        return;
    }
    double T = d->tau;
    if (d->moved && t >= d->t_move && t <= T) {
        double sv = t - d->t_move, s2 = sv * sv, s3 = s2 * sv;
        for (int j = 0; j < WAM_DOF; j++) {
            const double c0 = d->m[0][j], c1 = d->m[1][j], c2 = d->m[2][j];
            const double c3 = d->m[3][j], c4 = d->m[4][j], c5 = d->m[5][j];
            gm[j] = c0 + c1 * sv + c2 * s2 + c3 * s3 + c4 * s3 * sv + c5 * s3 * s2;
            gmd[j] = c1 + 2.0 * c2 * sv + 3.0 * c3 * s2 + 4.0 * c4 * s3 + 5.0 * c5 * s3 * sv;
            gmdd[j] = 2.0 * c2 + 6.0 * c3 * sv + 12.0 * c4 * s2 + 20.0 * c5 * s3;
        }
        return;
    }
    if (t <= T) {
        for (int j = 0; j < WAM_DOF; j++) {
            double t2 = t * t, t3 = t2 * t;
            gm[j] = d->y0[j] + d->a3[j] * t3 + d->a4[j] * t3 * t + d->a5[j] * t3 * t2;
            gmd[j] = 3.0 * d->a3[j] * t2 + 4.0 * d->a4[j] * t3 + 5.0 * d->a5[j] * t3 * t;
            gmdd[j] = 6.0 * d->a3[j] * t + 12.0 * d->a4[j] * t2 + 20.0 * d->a5[j] * t3;
        }
        return;
    }
    double tf = d->k.follow_through, s = t - T, decay = exp(-s / tf);
    for (int j = 0; j < WAM_DOF; j++) {
        gm[j] = d->g[j] + d->gd[j] * tf * (1.0 - decay);
        gmd[j] = d->gd[j] * decay;
        gmdd[j] = -(d->gd[j] / tf) * decay;
    }
}

int dmp_step(dmp *d, double y[WAM_DOF], double yd[WAM_DOF], double ydd[WAM_DOF])
{
    if (d->step >= d->n_steps) {
        /* Finished: hold the last output position at rest. */
        for (int j = 0; j < WAM_DOF; j++) { y[j] = d->y_last[j]; yd[j] = 0.0; ydd[j] = 0.0; }
        return 0;
    }
    double t = dmp_time(d);
    double gm[WAM_DOF], gmd[WAM_DOF], gmdd[WAM_DOF], f[WAM_DOF];
    dmp_goal(d, t, gm, gmd, gmdd);
    dmp_forcing(d, dmp_phase(d, t), f);
    double ay = d->k.alpha_y, by = d->k.beta_y, tau = d->tau, dt = d->dt;
    for (int j = 0; j < WAM_DOF; j++) {
        double edd = (-ay * by * d->e[j] - ay * tau * d->ed[j] + f[j]) / (tau * tau);
        y[j] = gm[j] + d->e[j];
        d->y_last[j] = y[j];
        yd[j] = gmd[j] + d->ed[j];
        ydd[j] = gmdd[j] + edd;
        d->ed[j] += edd * dt;
        d->e[j] += d->ed[j] * dt;
    }
    d->step++;
    return 1;
}

int dmp_check_walk(dmp *d, const wam_robot_params *r, dmp_violation *v)
{
    const double vm = r->validation_margin > 0.0 ? r->validation_margin : 1.0;
    const double pm = r->validation_position_margin;
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    v->kind = DMP_BAD_NONE;
    for (;;) {
        double t = dmp_time(d);
        if (!dmp_step(d, y, yd, ydd)) return 0;
        for (int j = 0; j < WAM_DOF; j++) {
            int kind = DMP_BAD_NONE;
            if (!isfinite(y[j]) || !isfinite(yd[j])) kind = DMP_BAD_NONFINITE;
            else if (y[j] < r->soft_pos_min[j] + pm || y[j] > r->soft_pos_max[j] - pm) kind = DMP_BAD_POSITION;
            else if (fabs(yd[j]) > vm * r->vel_max[j]) kind = DMP_BAD_VELOCITY;
            if (kind != DMP_BAD_NONE) {
                *v = (dmp_violation){ .kind = kind, .joint = j, .t = t, .y = y[j], .yd = yd[j] };
                return -1;
            }
        }
    }
}
