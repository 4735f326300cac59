/* test_dmp.c - the DMP contract of docs/dmp.md (rt_ctrl/core/dmp.c). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "core/dmp.h"

static const dmp_consts K = { .n_basis = 5, .alpha_y = 25.0, .beta_y = 6.25,
                              .alpha_x = 4.605, .follow_through = 0.08 };
static const double DT = 0.002;

static void test_basis(void)
{
    dmp d;
    double y0[WAM_DOF] = { 0 }, g[WAM_DOF] = { 0 }, gd[WAM_DOF] = { 0 };
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5, 0.6, NULL) == 0, "init");
    CHECK_NEAR(d.c[0], 1.0, 1e-15, "c_0 = 1");
    CHECK_NEAR(d.c[4], exp(-4.605), 1e-15, "c_{n-1} = exp(-alpha_x)");
    CHECK_NEAR(dmp_phase(&d, 0.5), 0.01, 1e-4, "x(t_hit) = 0.01");
    for (int i = 0; i < 4; i++) {
        double mid = 0.5 * (d.c[i] + d.c[i + 1]);
        CHECK_NEAR(exp(-d.h[i] * (mid - d.c[i]) * (mid - d.c[i])), 0.5, 1e-12,
                   "neighbours cross at one half");
    }
    CHECK_NEAR(d.h[4], d.h[3], 0, "h_{n-1} = h_{n-2}");
    /* Argument checks. */
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.0, 0.6, NULL) == -1, "t_hit 0");
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5, 0.4, NULL) == -1, "t_end < t_hit");
    /* A grid longer than DMP_MAX_STEPS (--speed 1e-17: t_end 8e16 s) is refused, not
     * rounded through an overflowing lround into a grid that covers nothing. */
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5e17, 0.8e17, NULL) == -1, "t_end/dt overflow refused");
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5, DMP_MAX_STEPS * DT * 1.0001, NULL) == -1,
          "t_end/dt just past DMP_MAX_STEPS refused");
    CHECK(dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5, 1000.0, NULL) == 0 && d.n_steps == 500001,
          "long grid kept: %ld steps", d.n_steps);
    dmp_consts bad = K;
    bad.n_basis = 0;
    CHECK(dmp_init_strike(&d, &bad, DT, y0, g, gd, 0.5, 0.6, NULL) == -1, "n_basis 0");
    bad.n_basis = DMP_MAX_BASIS + 1;
    CHECK(dmp_init_strike(&d, &bad, DT, y0, g, gd, 0.5, 0.6, NULL) == -1, "n_basis too big");
}

/* Zero weights: the discrete DMP converges to g monotonically (no overshoot). */
static void test_discrete_zero_weights(void)
{
    dmp d;
    double y0[WAM_DOF] = { 0.1, -1.0, 0.5, 2.0, -0.3, 0.0, 1.2 };
    double g[WAM_DOF] = { 0.8, 0.2, -0.4, 1.0, 0.6, 0.0, -1.0 };
    double tau = 1.0, t_end = 3.0;
    CHECK(dmp_init_discrete(&d, &K, DT, y0, g, tau, t_end, NULL) == 0, "init discrete");
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    double overshoot = 0.0, max_err_end = 0.0;
    long n = 0;
    int monotone = 1;
    double prev[WAM_DOF];
    memcpy(prev, y0, sizeof prev);
    while (dmp_step(&d, y, yd, ydd)) {
        for (int j = 0; j < WAM_DOF; j++) {
            double dir = g[j] - y0[j];
            /* Progress past the goal along the direction of motion = overshoot. */
            double past = dir > 0 ? y[j] - g[j] : (dir < 0 ? g[j] - y[j] : fabs(y[j] - g[j]));
            if (past > overshoot) overshoot = past;
            if (dir * (y[j] - prev[j]) < -1e-15) monotone = 0;
            prev[j] = y[j];
        }
        n++;
    }
    for (int j = 0; j < WAM_DOF; j++) max_err_end = fmax(max_err_end, fabs(y[j] - g[j]));
    CHECK(n == lround(t_end / DT) + 1, "n_steps %ld", n);
    CHECK(overshoot <= 1e-12, "overshoot %g rad", overshoot);
    CHECK(monotone, "each joint moves monotonically towards its goal");
    CHECK(max_err_end < 1e-4, "converged: max |y - g| = %g rad at t_end = 3 tau", max_err_end);
    /* Starts at rest at y0. */
    dmp_init_discrete(&d, &K, DT, y0, g, tau, t_end, NULL);
    dmp_step(&d, y, yd, ydd);
    for (int j = 0; j < WAM_DOF; j++) {
        CHECK_NEAR(y[j], y0[j], 1e-15, "y(0) = y0");
        CHECK_NEAR(yd[j], 0.0, 1e-15, "yd(0) = 0");
    }
    /* After the end it holds the last output at rest. */
    dmp_init_discrete(&d, &K, DT, y0, g, tau, 0.1, NULL);
    double last[WAM_DOF];
    while (dmp_step(&d, y, yd, ydd)) memcpy(last, y, sizeof last);
    CHECK(dmp_step(&d, y, yd, ydd) == 0, "finished");
    for (int j = 0; j < WAM_DOF; j++) {
        CHECK_NEAR(y[j], last[j], 0, "holds the last output");
        CHECK_NEAR(yd[j], 0, 0, "at rest");
    }
}

/* Zero weights: the strike is the moving goal itself, so it reaches (q_hit, qd_hit)
 * at t_hit exactly, for any dt on whose grid t_hit lies. */
static void test_strike_hits(void)
{
    double y0[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
    double g[WAM_DOF] = { 0.6, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
    double gd[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };
    const double dts[3] = { 0.002, 0.001, 0.0025 };
    for (int k = 0; k < 3; k++) {
        dmp d;
        double t_hit = 0.5;
        CHECK(dmp_init_strike(&d, &K, dts[k], y0, g, gd, t_hit, 0.8, NULL) == 0, "init");
        long k_hit = lround(t_hit / dts[k]);
        double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
        for (long i = 0; i <= k_hit; i++) dmp_step(&d, y, yd, ydd);
        for (int j = 0; j < WAM_DOF; j++) {
            CHECK_NEAR(y[j], g[j], 1e-9, "y(t_hit) = q_hit");
            CHECK_NEAR(yd[j], gd[j], 1e-9, "yd(t_hit) = qd_hit");
            CHECK_NEAR(ydd[j], 0.0, 1e-6, "ydd(t_hit) = 0");
        }
        /* Follow-through: the goal heads for g + gd tau_f with time constant tau_f. */
        while (dmp_step(&d, y, yd, ydd)) {}
        double decay = exp(-(d.t_end - t_hit) / K.follow_through);
        for (int j = 0; j < WAM_DOF; j++)
            CHECK_NEAR(y[j], g[j] + gd[j] * K.follow_through * (1 - decay), 1e-9,
                       "y(t_end) on the follow-through goal");
    }
    /* Starts at rest at y0. */
    dmp d;
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    dmp_init_strike(&d, &K, DT, y0, g, gd, 0.5, 0.8, NULL);
    dmp_step(&d, y, yd, ydd);
    for (int j = 0; j < WAM_DOF; j++) {
        CHECK_NEAR(y[j], y0[j], 1e-15, "y(0) = q_start");
        CHECK_NEAR(yd[j], 0, 1e-15, "yd(0) = 0");
        CHECK_NEAR(ydd[j], 0, 1e-12, "ydd(0) = 0 with zero weights");
    }
}

/* ---- an independent implementation of the contract, for comparison ---- */

static double ref_forcing(const double *w, int n, double ax, double x)
{
    double num = 0, den = 0;
    for (int i = 0; i < n; i++) {
        double ci = n == 1 ? 1.0 : exp(-ax * i / (n - 1.0));
        double cn = exp(-ax * (i + 1 < n ? i + 1 : i) / (n - 1.0));
        double cp = exp(-ax * (i - 1) / (n - 1.0));
        double dc = i + 1 < n ? cn - ci : ci - cp;   /* last width = previous one */
        double hi = 4.0 * log(2.0) / (dc * dc);
        double psi = exp(-hi * (x - ci) * (x - ci));
        num += psi * w[i];
        den += psi;
    }
    return x * num / den;
}

/* Moving goal of one joint (quintic then follow-through), written from the page. */
static void ref_goal(double t, double y0, double g, double gd, double T, double tf,
                     double *p, double *v, double *a)
{
    if (t > T) {
        double e = exp(-(t - T) / tf);
        *p = g + gd * tf * (1 - e); *v = gd * e; *a = -gd / tf * e;
        return;
    }
    /* Solve the quintic from its boundary conditions in normalised time s = t/T. */
    double s = t / T, h = g - y0, V = gd * T;
    double c3 = 10 * h - 4 * V, c4 = -15 * h + 7 * V, c5 = 6 * h - 3 * V;
    *p = y0 + c3 * pow(s, 3) + c4 * pow(s, 4) + c5 * pow(s, 5);
    *v = (3 * c3 * s * s + 4 * c4 * pow(s, 3) + 5 * c5 * pow(s, 4)) / T;
    *a = (6 * c3 * s + 12 * c4 * s * s + 20 * c5 * pow(s, 3)) / (T * T);
}

/* Continuous transformation system on y (not e), τ = T:
 * τ² ÿ = α(β(g_m − y) + τ(ġ_m − ẏ)) + τ² g̈_m + f(x). */
static double ref_accel(double t, double y, double yd, const double *w, int j,
                        const double *y0, const double *g, const double *gd, double T)
{
    double p, v, a;
    ref_goal(t, y0[j], g[j], gd[j], T, K.follow_through, &p, &v, &a);
    double f = ref_forcing(w + j * K.n_basis, K.n_basis, K.alpha_x, exp(-K.alpha_x * t / T));
    return (K.alpha_y * (K.beta_y * (p - y) + T * (v - yd)) + T * T * a + f) / (T * T);
}

static void test_weighted_matches_reference(void)
{
    double y0[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
    double g[WAM_DOF] = { 0.6, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
    double gd[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };
    double w[WAM_DOF * 5];
    for (int i = 0; i < WAM_DOF * 5; i++) w[i] = 0.8 * sin(1.7 * i + 0.3);   /* rad */
    const double T = 0.5, t_end = 0.8;

    /* (a) Same discrete scheme (semi-implicit Euler on e), independently written:
     * must agree to rounding. */
    dmp d;
    dmp_init_strike(&d, &K, DT, y0, g, gd, T, t_end, w);
    double e[WAM_DOF] = { 0 }, ed[WAM_DOF] = { 0 }, max_a = 0, max_ad = 0;
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    long n = lround(t_end / DT) + 1;
    for (long k = 0; k < n; k++) {
        double t = k * DT;
        CHECK(dmp_step(&d, y, yd, ydd) == 1, "step %ld", k);
        for (int j = 0; j < WAM_DOF; j++) {
            double p, v, a;
            ref_goal(t, y0[j], g[j], gd[j], T, K.follow_through, &p, &v, &a);
            double f = ref_forcing(w + j * 5, 5, K.alpha_x, exp(-K.alpha_x * t / T));
            double edd = (-K.alpha_y * K.beta_y * e[j] - K.alpha_y * T * ed[j] + f) / (T * T);
            max_a = fmax(max_a, fabs(y[j] - (p + e[j])));
            max_ad = fmax(max_ad, fabs(yd[j] - (v + ed[j])));
            ed[j] += edd * DT;
            e[j] += ed[j] * DT;
        }
    }
    CHECK(dmp_step(&d, y, yd, ydd) == 0, "finished after round(t_end/dt)+1 outputs");
    CHECK(max_a < 1e-12, "same scheme: max |y - y_ref| = %g rad", max_a);
    CHECK(max_ad < 1e-10, "same scheme: max |yd - yd_ref| = %g rad/s", max_ad);

    /* (b) The continuous system, RK4 on y at 1e-5 s: the control-rate Euler solution
     * stays within its discretisation error (measured 7.5e-5 rad at 2 ms, 3.7e-6 at 0.1 ms). */
    const double dtr = 1e-5;
    const double dts[2] = { DT, 1e-4 };
    const double tol[2] = { 3e-4, 1.5e-5 };
    for (int c = 0; c < 2; c++) {
        dmp_init_strike(&d, &K, dts[c], y0, g, gd, T, t_end, w);
        double Y[WAM_DOF], YD[WAM_DOF];
        memcpy(Y, y0, sizeof Y);
        memset(YD, 0, sizeof YD);
        long steps_per = lround(dts[c] / dtr);
        long nc = lround(t_end / dts[c]) + 1;
        double max_err = 0;
        for (long k = 0; k < nc; k++) {
            dmp_step(&d, y, yd, ydd);
            for (int j = 0; j < WAM_DOF; j++) max_err = fmax(max_err, fabs(y[j] - Y[j]));
            for (long s = 0; s < steps_per; s++) {
                double t = (k * steps_per + s) * dtr;
                for (int j = 0; j < WAM_DOF; j++) {
                    double p = Y[j], v = YD[j];
                    double k1p = v, k1v = ref_accel(t, p, v, w, j, y0, g, gd, T);
                    double k2p = v + 0.5 * dtr * k1v,
                           k2v = ref_accel(t + 0.5 * dtr, p + 0.5 * dtr * k1p, k2p, w, j, y0, g, gd, T);
                    double k3p = v + 0.5 * dtr * k2v,
                           k3v = ref_accel(t + 0.5 * dtr, p + 0.5 * dtr * k2p, k3p, w, j, y0, g, gd, T);
                    double k4p = v + dtr * k3v,
                           k4v = ref_accel(t + dtr, p + dtr * k3p, k4p, w, j, y0, g, gd, T);
                    Y[j] = p + dtr / 6 * (k1p + 2 * k2p + 2 * k3p + k4p);
                    YD[j] = v + dtr / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
                }
            }
        }
        printf("test_dmp: dt %.4f s: max |y_euler - y_rk4| = %.3g rad\n", dts[c], max_err);
        CHECK(max_err < tol[c], "dt %g: max |y - y_continuous| = %g rad (tol %g)", dts[c],
              max_err, tol[c]);
    }
}

int main(void)
{
    test_basis();
    test_discrete_zero_weights();
    test_strike_hits();
    test_weighted_matches_reference();
    return check_summary("test_dmp");
}
