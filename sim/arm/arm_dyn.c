/* SPDX-License-Identifier: MIT */
/* arm_dyn.c - joint-space dynamics of the DH chain (see arm_dyn.h).
 *
 * Everything is in world axes with positions taken relative to the base origin
 * (so that the composite inertias about that point do not lose digits to the
 * base's 2 m offset from the court origin). Joint i+1 turns link i+1 about
 * z_i (column 2 of frame i) through o_i (origin of frame i). */
#include "arm/arm_dyn.h"

#include <math.h>

static void cross(const double a[3], const double b[3], double o[3])
{
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    o[0] = x; o[1] = y; o[2] = z;
}

static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void mat_vec(const double A[3][3], const double x[3], double y[3])
{
    for (int i = 0; i < 3; i++) y[i] = A[i][0] * x[0] + A[i][1] * x[1] + A[i][2] * x[2];
}

void arm_dyn_fk(const wam_robot_params *r, const arm_dyn_params *p, const double q[WAM_DOF],
                arm_dyn_kin *k)
{
    arm_fk(r, q, k->f);
    for (int i = 0; i < WAM_DOF; i++) {
        const arm_frame *f = &k->f[i + 1];
        arm_frame_point(f, p->com[i], k->c[i]);
        /* I_world = R I R' */
        double RI[3][3];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                RI[a][b] = f->R[a][0] * p->inertia[i][0][b] + f->R[a][1] * p->inertia[i][1][b]
                         + f->R[a][2] * p->inertia[i][2][b];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                k->I[i][a][b] = RI[a][0] * f->R[b][0] + RI[a][1] * f->R[b][1] + RI[a][2] * f->R[b][2];
    }
}

void arm_dyn_terms(const arm_dyn_params *p, const arm_dyn_kin *k, const double qd[WAM_DOF],
                   double M[WAM_DOF][WAM_DOF], double b[WAM_DOF])
{
    const double *base = k->f[0].p;
    double z[WAM_DOF][3], o[WAM_DOF + 1][3], c[WAM_DOF][3];
    for (int i = 0; i <= WAM_DOF; i++)
        for (int a = 0; a < 3; a++) o[i][a] = k->f[i].p[a] - base[a];
    for (int i = 0; i < WAM_DOF; i++)
        for (int a = 0; a < 3; a++) {
            z[i][a] = k->f[i].R[a][2];
            c[i][a] = k->c[i][a] - base[a];
        }

    /* Bias by recursive Newton-Euler with qdd = 0; gravity as an upward
     * acceleration of the base. a_o: acceleration of the anchor o_i. */
    double w[3] = { 0, 0, 0 }, wd[3] = { 0, 0, 0 };
    double a_o[3] = { -p->gravity[0], -p->gravity[1], -p->gravity[2] };
    double fl[WAM_DOF][3], nl[WAM_DOF][3];
    for (int i = 0; i < WAM_DOF; i++) {
        double t[3];
        cross(w, z[i], t);
        for (int a = 0; a < 3; a++) { wd[a] += t[a] * qd[i]; w[a] += z[i][a] * qd[i]; }
        double rc[3], ro[3], x[3], y[3];
        for (int a = 0; a < 3; a++) { rc[a] = c[i][a] - o[i][a]; ro[a] = o[i + 1][a] - o[i][a]; }
        double ac[3], ao[3];
        cross(wd, rc, x); cross(w, rc, t); cross(w, t, y);
        for (int a = 0; a < 3; a++) ac[a] = a_o[a] + x[a] + y[a];
        cross(wd, ro, x); cross(w, ro, t); cross(w, t, y);
        for (int a = 0; a < 3; a++) ao[a] = a_o[a] + x[a] + y[a];
        for (int a = 0; a < 3; a++) { fl[i][a] = p->mass[i] * ac[a]; a_o[a] = ao[a]; }
        double Iw[3], Iwd[3];
        mat_vec(k->I[i], w, Iw);
        mat_vec(k->I[i], wd, Iwd);
        cross(w, Iw, t);
        for (int a = 0; a < 3; a++) nl[i][a] = Iwd[a] + t[a];
    }
    double F[3] = { 0, 0, 0 }, N[3] = { 0, 0, 0 };   /* from link i+2 on, about o_{i+1} */
    for (int i = WAM_DOF - 1; i >= 0; i--) {
        double rc[3], ro[3], x[3], y[3];
        for (int a = 0; a < 3; a++) { rc[a] = c[i][a] - o[i][a]; ro[a] = o[i + 1][a] - o[i][a]; }
        cross(rc, fl[i], x);
        cross(ro, F, y);
        for (int a = 0; a < 3; a++) { N[a] = nl[i][a] + x[a] + N[a] + y[a]; F[a] += fl[i][a]; }
        b[i] = dot(z[i], N);
    }

    /* Composite rigid bodies: links i+1..7 as one body (mass m, first moment h,
     * inertia J about the base origin) moving with a unit rate of joint i+1
     * (angular velocity z_i, velocity v0 = o_i x z_i at the origin); its momentum
     * P = m v0 + z_i x h and angular momentum L = J z_i + h x v0 about the origin
     * give M[j][i] = z_j . (L - o_j x P). */
    double m = 0, h[3] = { 0, 0, 0 }, J[3][3] = { { 0 } };
    for (int i = WAM_DOF - 1; i >= 0; i--) {
        double mi = p->mass[i], cc = dot(c[i], c[i]);
        m += mi;
        for (int a = 0; a < 3; a++) {
            h[a] += mi * c[i][a];
            for (int e = 0; e < 3; e++)
                J[a][e] += k->I[i][a][e] + mi * ((a == e ? cc : 0.0) - c[i][a] * c[i][e]);
        }
        double v0[3], P[3], L[3], t[3];
        cross(o[i], z[i], v0);
        cross(z[i], h, t);
        for (int a = 0; a < 3; a++) P[a] = m * v0[a] + t[a];
        mat_vec(J, z[i], L);
        cross(h, v0, t);
        for (int a = 0; a < 3; a++) L[a] += t[a];
        for (int j = 0; j <= i; j++) {
            double oxP[3], n[3];
            cross(o[j], P, oxP);
            for (int a = 0; a < 3; a++) n[a] = L[a] - oxP[a];
            M[j][i] = M[i][j] = dot(z[j], n);
        }
    }
}

int arm_dyn_solve(const double M[WAM_DOF][WAM_DOF], const double rhs[WAM_DOF], double x[WAM_DOF])
{
    double Lc[WAM_DOF][WAM_DOF];
    for (int i = 0; i < WAM_DOF; i++) {
        for (int j = 0; j <= i; j++) {
            double s = M[i][j];
            for (int k = 0; k < j; k++) s -= Lc[i][k] * Lc[j][k];
            if (i == j) {
                if (!(s > 0)) return -1;
                Lc[i][i] = sqrt(s);
            } else {
                Lc[i][j] = s / Lc[j][j];
            }
        }
    }
    double y[WAM_DOF];
    for (int i = 0; i < WAM_DOF; i++) {
        double s = rhs[i];
        for (int k = 0; k < i; k++) s -= Lc[i][k] * y[k];
        y[i] = s / Lc[i][i];
    }
    for (int i = WAM_DOF - 1; i >= 0; i--) {
        double s = y[i];
        for (int k = i + 1; k < WAM_DOF; k++) s -= Lc[k][i] * x[k];
        x[i] = s / Lc[i][i];
    }
    return 0;
}

void arm_dyn_point_velocity(const arm_dyn_kin *k, int link, const double qd[WAM_DOF],
                            const double p_world[3], double v[3])
{
    v[0] = v[1] = v[2] = 0;
    for (int j = 0; j < link; j++) {
        double z[3] = { k->f[j].R[0][2], k->f[j].R[1][2], k->f[j].R[2][2] }, r[3], t[3];
        for (int a = 0; a < 3; a++) r[a] = p_world[a] - k->f[j].p[a];
        cross(z, r, t);
        for (int a = 0; a < 3; a++) v[a] += t[a] * qd[j];
    }
}
