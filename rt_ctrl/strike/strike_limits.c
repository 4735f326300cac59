/* SPDX-License-Identifier: MIT */
/* strike_limits.c - control rate and speed ranges of rt_ctrl --strike (strike_limits.h). */
#include "strike/strike_limits.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core/dmp.h"

double strike_speed_min(const wam_task_params *task)
{
    return task->rollout_max_time / STRIKE_PLAY_MAX_S;
}

/* Cholesky factor L of the SPD matrix a (lower, in place). Returns 0 or -1. */
static int cholesky(double a[WAM_DOF][WAM_DOF])
{
    for (int j = 0; j < WAM_DOF; j++) {
        double s = a[j][j];
        for (int k = 0; k < j; k++) s -= a[j][k] * a[j][k];
        if (!(s > 0.0) || !isfinite(s)) return -1;
        a[j][j] = sqrt(s);
        for (int i = j + 1; i < WAM_DOF; i++) {
            double t = a[i][j];
            for (int k = 0; k < j; k++) t -= a[i][k] * a[j][k];
            a[i][j] = t / a[j][j];
        }
    }
    return 0;
}

/* Largest eigenvalue of the symmetric matrix a (cyclic Jacobi; a is destroyed). */
static double sym_max_eig(double a[WAM_DOF][WAM_DOF])
{
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = 0.0, diag = 0.0;
        for (int p = 0; p < WAM_DOF; p++) {
            diag += a[p][p] * a[p][p];
            for (int q = p + 1; q < WAM_DOF; q++) off += a[p][q] * a[p][q];
        }
        if (off <= 1e-30 * diag) break;
        for (int p = 0; p < WAM_DOF; p++)
            for (int q = p + 1; q < WAM_DOF; q++) {
                if (a[p][q] == 0.0) continue;
                double th = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                double t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < WAM_DOF; k++) {   /* columns p, q */
                    double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < WAM_DOF; k++) {   /* rows p, q */
                    double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
    }
    double m = a[0][0];
    for (int i = 1; i < WAM_DOF; i++) if (a[i][i] > m) m = a[i][i];
    return m;
}

int strike_damp_rate(kdl_dyn *dyn, const double kd[WAM_DOF], const double q[WAM_DOF], double *lambda)
{
    /* M(q) column by column: inverse dynamics at rest with q̈ = e_j, without gravity. */
    double m[WAM_DOF][WAM_DOF], zero[WAM_DOF] = { 0 };
    for (int j = 0; j < WAM_DOF; j++) {
        double e[WAM_DOF] = { 0 }, col[WAM_DOF];
        e[j] = 1.0;
        if (kdl_dyn_inverse(dyn, q, zero, e, 0, col) != 0) return -1;
        for (int i = 0; i < WAM_DOF; i++) m[i][j] = col[i];
    }
    for (int i = 0; i < WAM_DOF; i++)       /* symmetric up to rounding */
        for (int j = 0; j < i; j++) m[i][j] = m[j][i] = 0.5 * (m[i][j] + m[j][i]);
    if (cholesky(m) != 0) return -1;
    /* M = L Lᵀ; λ(M⁻¹ Kd) = λ(D M⁻¹ D), D = diag(√kd), = λ(Bᵀ B) with B = L⁻¹ D. */
    double b[WAM_DOF][WAM_DOF], a[WAM_DOF][WAM_DOF];
    for (int c = 0; c < WAM_DOF; c++)
        for (int i = 0; i < WAM_DOF; i++) {
            double t = i == c ? sqrt(kd[c]) : 0.0;
            for (int k = 0; k < i; k++) t -= m[i][k] * b[k][c];
            b[i][c] = t / m[i][i];
        }
    for (int i = 0; i < WAM_DOF; i++)
        for (int j = 0; j < WAM_DOF; j++) {
            double t = 0.0;
            for (int k = 0; k < WAM_DOF; k++) t += b[k][i] * b[k][j];
            a[i][j] = t;
        }
    *lambda = sym_max_eig(a);
    return isfinite(*lambda) && *lambda > 0.0 ? 0 : -1;
}

int strike_rate_min(kdl_dyn *dyn, const wam_robot_params *robot, const wam_task_params *task,
                    const strike_file *s, double *rate_min, int *joint, double *lambda,
                    char *err, size_t n)
{
    double r = 0.0;
    *joint = 0;
    *lambda = 0.0;
    for (int j = 0; j < WAM_DOF; j++) {
        double rp = robot->kp[j] / (robot->kd[j] * STRIKE_DAMP_MAX);
        if (rp > r) { r = rp; *joint = j + 1; }
    }
    /* The strike's poses: the learned path at its own rate (a slowed one visits the
     * same poses), at most STRIKE_RATE_POSES of them, q_start and the last included. */
    static dmp d;   /* large: off the stack */
    dmp_consts k;
    dmp_consts_from_task(task, &k);
    k.n_basis = s->n_basis;
    /* A t_end past max_time is refused by the sample checks; its path is not walked
     * here (t_end 1e9 s would be 5e11 steps). */
    int have_dmp = s->t_end <= task->rollout_max_time
                   && dmp_init_strike(&d, &k, 1.0 / s->rate_hz, s->q_start, s->q_hit, s->qd_hit, s->t_hit,
                                      s->t_end, s->weights) == 0;
    long steps = have_dmp ? d.n_steps : 1, stride = steps / STRIKE_RATE_POSES + 1;
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    memcpy(y, s->q_start, sizeof y);
    for (long i = 0; i < steps; i++) {
        if (have_dmp) dmp_step(&d, y, yd, ydd);
        if (i % stride != 0 && i != steps - 1) continue;
        int finite = 1;
        for (int j = 0; j < WAM_DOF; j++) finite &= isfinite(y[j]);
        if (!finite) break;     /* the sample checks name it */
        double lam;
        if (strike_damp_rate(dyn, robot->kd, y, &lam) != 0) {
            snprintf(err, n, "the arm model failed at a pose of the strike (mass matrix)");
            return -1;
        }
        if (lam > *lambda) *lambda = lam;
    }
    if (*lambda / STRIKE_DAMP_MAX > r) { r = *lambda / STRIKE_DAMP_MAX; *joint = 0; }
    *rate_min = r;
    return 0;
}
