/* test_strike_limits.c - the derived ranges of rt_ctrl --strike (strike_limits.h):
 * λ_max(M⁻¹ Kd) against an independent power iteration on M⁻¹ Kd (M from the same
 * KDL model, solved by Gaussian elimination) and the Rayleigh bound kd_j/M_jj; the
 * rate bound of the corpus strike; the speed bound of the task. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "fixture.h"
#include "strike/strike_limits.h"

static void mass_matrix(kdl_dyn *d, const double q[WAM_DOF], double m[WAM_DOF][WAM_DOF])
{
    double zero[WAM_DOF] = { 0 };
    for (int j = 0; j < WAM_DOF; j++) {
        double e[WAM_DOF] = { 0 }, col[WAM_DOF];
        e[j] = 1.0;
        kdl_dyn_inverse(d, q, zero, e, 0, col);
        for (int i = 0; i < WAM_DOF; i++) m[i][j] = col[i];
    }
}

/* x = M⁻¹ b by Gaussian elimination with partial pivoting. */
static void solve(double m[WAM_DOF][WAM_DOF], const double b[WAM_DOF], double x[WAM_DOF])
{
    double a[WAM_DOF][WAM_DOF + 1];
    for (int i = 0; i < WAM_DOF; i++) {
        memcpy(a[i], m[i], sizeof m[i]);
        a[i][WAM_DOF] = b[i];
    }
    for (int c = 0; c < WAM_DOF; c++) {
        int p = c;
        for (int r = c + 1; r < WAM_DOF; r++) if (fabs(a[r][c]) > fabs(a[p][c])) p = r;
        for (int k = 0; k <= WAM_DOF; k++) { double t = a[c][k]; a[c][k] = a[p][k]; a[p][k] = t; }
        for (int r = c + 1; r < WAM_DOF; r++) {
            double f = a[r][c] / a[c][c];
            for (int k = c; k <= WAM_DOF; k++) a[r][k] -= f * a[c][k];
        }
    }
    for (int i = WAM_DOF - 1; i >= 0; i--) {
        double t = a[i][WAM_DOF];
        for (int k = i + 1; k < WAM_DOF; k++) t -= a[i][k] * x[k];
        x[i] = t / a[i][i];
    }
}

/* Largest eigenvalue of M⁻¹ Kd by power iteration (its eigenvalues are real, > 0). */
static double power_lambda(double m[WAM_DOF][WAM_DOF], const double kd[WAM_DOF])
{
    double v[WAM_DOF], w[WAM_DOF], lam = 0.0;
    for (int i = 0; i < WAM_DOF; i++) v[i] = 1.0 + 0.1 * i;
    for (int it = 0; it < 20000; it++) {
        double kv[WAM_DOF], n = 0.0;
        for (int i = 0; i < WAM_DOF; i++) kv[i] = kd[i] * v[i];
        solve(m, kv, w);
        for (int i = 0; i < WAM_DOF; i++) n += w[i] * w[i];
        n = sqrt(n);
        double vn = 0.0;
        for (int i = 0; i < WAM_DOF; i++) vn += v[i] * v[i];
        lam = n / sqrt(vn);
        for (int i = 0; i < WAM_DOF; i++) v[i] = w[i] / n;
    }
    return lam;
}

int main(void)
{
    static wam_robot_params r;
    static wam_tool_params t;
    static wam_task_params k;
    char err[512];
    kdl_dyn *d = NULL;
    CHECK(fixture_load(&r, &k, &t, &d, err, sizeof err) == 0, "%s", err);
    if (!d) return check_summary("test_strike_limits");

    const double poses[][WAM_DOF] = {
        { 0, 0, 0, 0, 0, 0, 0 },
        { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 },
        { 0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 },
        { -1.0, 1.2, 1.5, 2.0, -2.0, 1.2, 2.0 },
    };
    for (size_t p = 0; p < sizeof poses / sizeof *poses; p++) {
        double lam, m[WAM_DOF][WAM_DOF];
        CHECK(strike_damp_rate(d, r.kd, poses[p], &lam) == 0, "lambda at pose %zu", p);
        mass_matrix(d, poses[p], m);
        double ref = power_lambda(m, r.kd);
        CHECK(fabs(lam - ref) <= 1e-6 * ref, "pose %zu: lambda_max %.9g, power iteration %.9g", p, lam, ref);
        for (int j = 0; j < WAM_DOF; j++)
            CHECK(lam >= r.kd[j] / m[j][j] * (1 - 1e-12), "pose %zu: lambda %.6g >= kd/M_jj of joint %d (%.6g)", p,
                  lam, j + 1, r.kd[j] / m[j][j]);
    }

    /* The corpus strike (tests/fuzz/corpus/strike/valid): 411 Hz, the wrist mode binds. */
    static strike_file s;
    CHECK(strike_file_load("tests/fuzz/corpus/strike/valid", &s, err, sizeof err) == 0, "corpus: %s", err);
    double rate_min, lambda;
    int joint;
    CHECK(strike_rate_min(d, &r, &k, &s, &rate_min, &joint, &lambda, err, sizeof err) == 0, "rate_min: %s", err);
    CHECK(joint == 0 && fabs(lambda - 821.9) < 1.0 && fabs(rate_min - lambda / 2) < 1e-9,
          "corpus strike: rate_min %.3f Hz, lambda %.3f, joint %d", rate_min, lambda, joint);
    CHECK(rate_min < 500.0, "the learned rate (500 Hz) is above the bound");
    /* Without the coupling (stiff, light-damped gains) kp/(2 kd) binds and names its joint. */
    wam_robot_params stiff = r;
    for (int j = 0; j < WAM_DOF; j++) { stiff.kd[j] = 1e-3; stiff.kp[j] = 1.0; }
    stiff.kp[3] = 10.0;
    CHECK(strike_rate_min(d, &stiff, &k, &s, &rate_min, &joint, &lambda, err, sizeof err) == 0
          && joint == 4 && fabs(rate_min - 10.0 / (2 * 1e-3)) < 1e-9, "kp/kd bound: %g Hz joint %d", rate_min, joint);

    CHECK(fabs(strike_speed_min(&k) - k.rollout_max_time / STRIKE_PLAY_MAX_S) < 1e-15
          && fabs(strike_speed_min(&k) - 5.0 / 600.0) < 1e-12, "speed_min %g", strike_speed_min(&k));
    fixture_free(d);
    return check_summary("test_strike_limits");
}
