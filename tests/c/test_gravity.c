/* test_gravity.c - KDL gravity compensation (rt_ctrl/core/kdl_dyn.cpp) against the
 * "model" gravity test vectors of docs/references.md (bare flange, g = 9.805), and with the racket against
 * an independent derivation: τ = ∂V/∂q of the potential energy, by finite
 * differences over hand-written DH forward kinematics. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "core/kdl_dyn.h"

static const double MODEL[4][2][WAM_DOF] = {
    { { 0, 0, 0, 0, 0, 0, 0 }, { 0, -0.1470, 0, 1.2118, 0, 0.0001, 0 } },
    { { 0, M_PI / 2, 0, 0, 0, 0, 0 }, { 0, -27.9453, -0.0604, -5.0541, -0.0624, -0.1396, 0.0001 } },
    { { 0, M_PI / 4, 0, M_PI / 2, 0, 0, 0 }, { 0, -21.5780, -0.0427, -4.4307, -0.0441, -0.0988, 0 } },
    { { 0, -2, 0, 3.13, 0, 0, 0 }, { 0, 17.3265, 0.0549, -4.0539, -0.0564, -0.1262, 0 } },
};

/* 4x4 homogeneous transforms, row-major. */
static void dh(double a, double alpha, double d, double theta, double T[16])
{
    double ct = cos(theta), st = sin(theta), ca = cos(alpha), sa = sin(alpha);
    double M[16] = { ct, -st * ca, st * sa, a * ct,
                     st, ct * ca, -ct * sa, a * st,
                     0, sa, ca, d,
                     0, 0, 0, 1 };
    memcpy(T, M, sizeof M);
}

static void mul(const double A[16], const double B[16], double C[16])
{
    double R[16];
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            R[4 * i + j] = 0;
            for (int k = 0; k < 4; k++) R[4 * i + j] += A[4 * i + k] * B[4 * k + j];
        }
    memcpy(C, R, sizeof R);
}

/* Potential energy (J) of links and tool at q, gravity along -z with magnitude g. */
static double potential(const wam_robot_params *r, const wam_tool_params *tool, const double q[WAM_DOF])
{
    double T[16] = { 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1 }, A[16];
    double V = 0, g = -r->gravity[2];
    for (int i = 0; i < WAM_DOF; i++) {
        dh(r->dh_a[i], r->dh_alpha[i], r->dh_d[i], q[i] + r->dh_theta[i], A);
        mul(T, A, T);
        const double *c = r->link_com[i];
        double z = T[8] * c[0] + T[9] * c[1] + T[10] * c[2] + T[11];
        V += r->link_mass[i] * g * z;
        if (i == WAM_DOF - 1 && tool && tool->present) {
            const double *tc = tool->com;
            double zt = T[8] * tc[0] + T[9] * tc[1] + T[10] * tc[2] + T[11];
            V += tool->mass * g * zt;
        }
    }
    return V;
}

int main(void)
{
    wam_robot_params robot;
    wam_tool_params racket, none;
    char err[256];
    memset(&none, 0, sizeof none);
    CHECK(wam_robot_load("config/wam7.toml", &robot, err, sizeof err) == 0, "%s", err);
    CHECK(wam_tool_load("config/racket.toml", &racket, err, sizeof err) == 0, "%s", err);
    CHECK_NEAR(robot.gravity[2], -9.805, 1e-12, "config gravity");

    kdl_dyn *bare = kdl_dyn_create(&robot, &none, err, sizeof err);
    kdl_dyn *with = kdl_dyn_create(&robot, &racket, err, sizeof err);
    CHECK(bare && with, "kdl_dyn_create: %s", err);
    if (!bare || !with) return check_summary("test_gravity");

    double tau[WAM_DOF];
    for (int p = 0; p < 4; p++) {
        CHECK(kdl_dyn_gravity(bare, MODEL[p][0], tau) == 0, "gravity");
        for (int j = 0; j < WAM_DOF; j++) {
            char what[64];
            snprintf(what, sizeof what, "pose %d joint %d vs the gravity test vectors", p, j + 1);
            CHECK_NEAR(tau[j], MODEL[p][1][j], 1e-3, what);
        }
    }

    /* Independent check, bare and with the racket, at a few poses. */
    const double poses[4][WAM_DOF] = {
        { 0, 0, 0, 0, 0, 0, 0 },
        { 0.3, 0.8, -0.4, 1.6, 0.5, -0.7, 0.9 },
        { -1.2, -0.6, 1.1, 2.4, -2.0, 1.2, -2.0 },
        { 0, -2, 0, 3.13, 0, 0, 0 },
    };
    const wam_tool_params *tools[2] = { &none, &racket };
    kdl_dyn *dyns[2] = { bare, with };
    double max_err = 0;
    for (int t = 0; t < 2; t++)
        for (int p = 0; p < 4; p++) {
            CHECK(kdl_dyn_gravity(dyns[t], poses[p], tau) == 0, "gravity");
            for (int j = 0; j < WAM_DOF; j++) {
                double qp[WAM_DOF], qm[WAM_DOF], h = 1e-6;
                memcpy(qp, poses[p], sizeof qp);
                memcpy(qm, poses[p], sizeof qm);
                qp[j] += h;
                qm[j] -= h;
                double dV = (potential(&robot, tools[t], qp) - potential(&robot, tools[t], qm)) / (2 * h);
                max_err = fmax(max_err, fabs(tau[j] - dV));
                CHECK_NEAR(tau[j], dV, 1e-6, t ? "racket: tau = dV/dq" : "bare: tau = dV/dq");
            }
        }
    printf("test_gravity: max |tau_kdl - dV/dq| = %.3g N·m\n", max_err);

    /* The racket's weight shows: at q = (0, π/2, 0, ...) the arm is horizontal and
     * the racket COM (0.33 m along z7) adds ≈ 0.095·9.805·(0.3609+0.33+...) on J2. */
    double tb[WAM_DOF], tr[WAM_DOF];
    kdl_dyn_gravity(bare, MODEL[1][0], tb);
    kdl_dyn_gravity(with, MODEL[1][0], tr);
    CHECK(fabs(tr[1] - tb[1]) > 0.5, "racket adds %.3f N·m on J2", tr[1] - tb[1]);

    /* Inverse dynamics with gravity at rest equals gravity; without, it is zero. */
    double zero[WAM_DOF] = { 0 }, tid[WAM_DOF];
    kdl_dyn_gravity(with, poses[1], tau);
    CHECK(kdl_dyn_inverse(with, poses[1], zero, zero, 1, tid) == 0, "inverse");
    for (int j = 0; j < WAM_DOF; j++) CHECK_NEAR(tid[j], tau[j], 1e-12, "ID at rest = G");
    kdl_dyn_inverse(with, poses[1], zero, zero, 0, tid);
    for (int j = 0; j < WAM_DOF; j++) CHECK_NEAR(tid[j], 0, 1e-12, "ID without gravity at rest = 0");

    kdl_dyn_destroy(bare);
    kdl_dyn_destroy(with);
    kdl_dyn_destroy(NULL);
    return check_summary("test_gravity");
}
