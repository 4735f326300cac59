/* test_vision_model.c - the simulated camera (observer/vision_model.h): no estimate
 * before min_frames frames and the latency; frames on the camera's grid; the fit's
 * velocity close to the truth on a decelerating flight; the same seed gives the same
 * noise; no frames after the flight; none without a [vision] table. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "observer/vision_model.h"

/* A flight with constant deceleration (the shuttle's drag, roughly): p = p0 + v0 t + a t^2 / 2. */
static const double P0[3] = { 4.0, 0.6, 1.6 }, V0[3] = { -13.0, 0.1, 6.0 }, A[3] = { 25.0, 0.0, -20.0 };

static void truth(double t, double p[3], double v[3])
{
    for (int i = 0; i < 3; i++) { p[i] = P0[i] + V0[i] * t + 0.5 * A[i] * t * t; v[i] = V0[i] + A[i] * t; }
}

/* Run 0.5 s at 2 ms; the first estimate, the count, and the worst velocity error. */
static int run(vision_model *v, uint64_t seed, serve_estimate *first, double *vel_err, double t_stop)
{
    vision_reset(v, seed);
    int n = 0;
    *vel_err = 0.0;
    for (int k = 0; k <= 250; k++) {
        double t = k * 0.002, p[3], vt[3];
        truth(t, p, vt);
        serve_estimate e;
        if (vision_step(v, t, t < t_stop, p, &e)) {
            if (n++ == 0) *first = e;
            double pt[3], vv[3];
            truth(e.t_obs, pt, vv);
            CHECK(t + 1e-9 >= e.t_obs + 0.02, "delivered %.3f s >= t_obs %.3f + latency", t, e.t_obs);
            for (int i = 0; i < 3; i++) *vel_err = fmax(*vel_err, fabs(e.x[i + 3] - vv[i]));
        }
    }
    return n;
}

int main(void)
{
    wam_task_params task;
    memset(&task, 0, sizeof task);
    task.vision_enabled = 1;
    task.vision_rate_hz = 200.0;
    task.vision_latency_s = 0.02;
    task.vision_position_sigma_m = 0.0;
    task.vision_velocity_fit = 1;
    task.vision_min_frames = 5;
    task.vision_fit_frames = 10;
    static vision_model v;
    vision_init(&v, &task);
    serve_estimate f;
    double err;
    int n = run(&v, 1, &f, &err, 10.0);
    CHECK(fabs(f.t_obs - 0.02) < 1e-9, "first estimate at the 5th frame (t = 0.020 s): %.4f", f.t_obs);
    CHECK(n > 50 && n <= 97, "one estimate a frame: %d", n);
    CHECK(err < 1e-6, "noise-free quadratic fit: velocity exact (%.3g m/s)", err);

    task.vision_velocity_fit = 0;
    vision_init(&v, &task);
    run(&v, 1, &f, &err, 10.0);
    CHECK(err > 0.05 && err < 0.2, "difference: lags the deceleration by a/2 * 5 ms (%.3f m/s)", err);

    task.vision_velocity_fit = 1;
    task.vision_position_sigma_m = 0.005;
    vision_init(&v, &task);
    serve_estimate f1, f2, f3;
    run(&v, 42, &f1, &err, 10.0);
    run(&v, 42, &f2, &err, 10.0);
    run(&v, 43, &f3, &err, 10.0);
    CHECK(memcmp(f1.x, f2.x, sizeof f1.x) == 0, "same seed, same estimate");
    CHECK(memcmp(f1.x, f3.x, sizeof f1.x) != 0, "another seed, another draw");
    double pt[3], vt[3];
    truth(f1.t_obs, pt, vt);
    CHECK(fabs(f1.x[0] - pt[0]) < 0.03 && f1.cov[0] > 0.0 && f1.cov[21] > f1.cov[0],
          "noisy: position within 3 cm, covariance set (%.2g, %.2g)", f1.cov[0], f1.cov[21]);

    int m = run(&v, 1, &f, &err, 0.1);
    CHECK(m > 0 && m <= 17, "no frames after the flight ends (0.1 s): %d estimates", m);

    task.vision_enabled = 0;
    vision_init(&v, &task);
    CHECK(run(&v, 1, &f, &err, 10.0) == 0, "no [vision] table: no estimates");
    vision_init(&v, NULL);
    CHECK(run(&v, 1, &f, &err, 10.0) == 0, "no task: no estimates");
    return check_summary("test_vision_model");
}
