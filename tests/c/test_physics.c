/* test_physics.c - the pure parts of the simulator: shuttle drag flight against
 * the analytic solutions, the swept racket contact (no tunnelling at 30 m/s,
 * near miss, grazing), the impact law, serve noise (reproducible, spread as
 * configured) and the outcome/reward classification of scripted flights.
 * Run from the repository root, or pass the config directory as argv[1]. */
#include "check.h"
#include "shuttle/contact.h"
#include "world/outcome.h"
#include "shuttle/serve.h"
#include "shuttle/shuttle.h"

#include <string.h>

static char task_path[512];

static void test_shuttle(void)
{
    const double g = 9.81, L = 4.6, U = sqrt(g * L);
    shuttle_model m;
    shuttle_model_init(&m, g, L);
    /* Vertical fall from rest: v(t) = U tanh(g t / U), drop = U²/g ln cosh(g t / U). */
    shuttle_state s = { { 0, 0, 100 }, { 0, 0, 0 } };
    const double h = 0.00025;
    for (int k = 1; k <= 8000; k++) {
        shuttle_rk4(&m, &s, h);
        if (k % 800 == 0) {
            double t = k * h;
            CHECK_NEAR(-s.v[2], U * tanh(g * t / U), 1e-9, "fall speed vs U tanh(g t/U)");
            CHECK_NEAR(100 - s.p[2], U * U / g * log(cosh(g * t / U)), 1e-9, "fall drop vs ln cosh");
        }
    }
    /* Terminal speed sqrt(g L) ~ 6.7 m/s, reached from above too. */
    shuttle_state f = { { 0, 0, 0 }, { 0, 0, -30 } };
    for (int k = 0; k < 40000; k++) shuttle_rk4(&m, &f, h);
    CHECK_NEAR(-f.v[2], U, 1e-9, "terminal speed from 30 m/s downward");
    CHECK_NEAR(U, 6.7175, 1e-3, "terminal speed for L = 4.6 m");
    /* Pure drag (g = 0): v(t) = v0 / (1 + v0 t / L), x(t) = L ln(1 + v0 t / L). */
    shuttle_model m0;
    shuttle_model_init(&m0, 0.0, L);
    shuttle_state d = { { 0, 0, 0 }, { 50, 0, 0 } };
    for (int k = 0; k < 4000; k++) shuttle_rk4(&m0, &d, h);
    CHECK_NEAR(d.v[0], 50 / (1 + 50 * 1.0 / L), 1e-8, "drag-only speed after 1 s");
    CHECK_NEAR(d.p[0], L * log(1 + 50 * 1.0 / L), 1e-8, "drag-only distance after 1 s");
}

static contact_disc disc(double cx, double cy, double cz, double nx, double ny, double nz, double r)
{
    contact_disc d = { { cx, cy, cz }, { nx, ny, nz }, r };
    double n = sqrt(nx * nx + ny * ny + nz * nz);
    for (int i = 0; i < 3; i++) d.normal[i] /= n;
    return d;
}

static void test_contact(void)
{
    const double R = 0.13, h = 0.00025, v = 30.0;
    /* A disc at 30 m/s along its normal through a resting shuttle, substep by
     * substep: exactly one substep reports the crossing, inside the disc. */
    double p[3] = { 0.0, 0.05, -0.04 };
    int hits = 0;
    contact_hit hit = { 0 };
    for (int k = 0; k < 40; k++) {
        double x0 = -0.1 + v * h * k, x1 = -0.1 + v * h * (k + 1);
        contact_disc d0 = disc(x0, 0, 0, 1, 0, 0, R), d1 = disc(x1, 0, 0, 1, 0, 0, R);
        contact_hit hk;
        if (contact_sweep(p, p, &d0, &d1, &hk)) { hits++; hit = hk; }
    }
    CHECK(hits == 1, "30 m/s disc through a resting point: %d hits (want 1)", hits);
    CHECK_NEAR(hit.point[1], 0.05, 1e-12, "hit point y");
    CHECK_NEAR(hit.center[0], 0.0, 1e-9, "disc centre at the crossing");
    CHECK(hit.side > 0, "the shuttle was on the +normal side of the approaching face (side %g)", hit.side);

    /* The same in one big step (7.5 mm per substep is small; 30 cm is not). */
    contact_disc a = disc(-0.15, 0, 0, 1, 0, 0, R), b = disc(0.15, 0, 0, 1, 0, 0, R);
    CHECK(contact_sweep(p, p, &a, &b, &hit) == 1, "one 30 cm sweep still hits");
    CHECK_NEAR(hit.s, 0.5, 1e-9, "crossing at half the sweep");

    /* Shuttle at 30 m/s into a resting disc, and both moving toward each other. */
    double q0[3] = { 0.004, 0.02, 0.01 }, q1[3] = { -0.0035, 0.02, 0.01 };
    contact_disc rest = disc(0, 0, 0, 1, 0, 0, R);
    CHECK(contact_sweep(q0, q1, &rest, &rest, &hit) == 1, "30 m/s shuttle into a resting disc");
    CHECK(hit.side > 0, "came from the +normal side");
    contact_disc m0 = disc(-0.0075, 0, 0, 1, 0, 0, R), m1 = disc(0.0, 0, 0, 1, 0, 0, R);
    double r0[3] = { 0.0076, 0.1, 0 }, r1[3] = { 0.0001 - 0.0075, 0.1, 0 };
    CHECK(contact_sweep(r0, r1, &m0, &m1, &hit) == 1, "closing at 60 m/s");

    /* Near miss: just outside the radius. */
    double o[3] = { 0.0, 0.0, R + 0.001 };
    CHECK(contact_sweep(o, o, &a, &b, NULL) == 0, "near miss 1 mm outside the rim");
    double in[3] = { 0.0, 0.0, R - 0.001 };
    CHECK(contact_sweep(in, in, &a, &b, NULL) == 1, "1 mm inside the rim hits");

    /* Grazing: parallel to the face, 1 mm off it and exactly in its plane. */
    double g0[3] = { 0.001, -0.2, 0 }, g1[3] = { 0.001, 0.2, 0 };
    CHECK(contact_sweep(g0, g1, &rest, &rest, NULL) == 0, "parallel 1 mm off the face: no hit");
    CHECK_NEAR(contact_disc_distance(&rest, g1), hypot(0.001, 0.2 - R), 1e-12, "off-rim distance");
    CHECK_NEAR(contact_disc_distance(&rest, (double[3]){ 0.001, 0.05, 0 }), 0.001, 1e-12, "face distance");
    double z0[3] = { 0.0, -0.05, 0 }, z1[3] = { 0.0, 0.05, 0 };
    CHECK(contact_sweep(z0, z1, &rest, &rest, NULL) == 0, "in-plane motion: no hit");

    /* Moving away from the face: no hit. */
    double w0[3] = { 0.001, 0, 0 }, w1[3] = { 0.01, 0, 0 };
    CHECK(contact_sweep(w0, w1, &rest, &rest, NULL) == 0, "leaving the face: no hit");

    /* A turning face (the racket swings about an axis 0.5 m away). */
    double th0 = -0.02, th1 = 0.02, arm = 0.5;
    contact_disc t0 = disc(arm * sin(th0), -arm * cos(th0) + arm, 0, cos(th0), sin(th0), 0, R);
    contact_disc t1 = disc(arm * sin(th1), -arm * cos(th1) + arm, 0, cos(th1), sin(th1), 0, R);
    double sp[3] = { 0.0, 0.01, 0.0 };
    CHECK(contact_sweep(sp, sp, &t0, &t1, &hit) == 1, "turning face sweeps the point");

    /* Impact law. */
    double n[3] = { 1, 0, 0 }, still[3] = { 0, 0, 0 }, out[3];
    contact_reflect((double[3]){ -10, 4, 0 }, still, n, 0.65, 0.7, out);
    CHECK_NEAR(out[0], 6.5, 1e-12, "normal part reversed x restitution");
    CHECK_NEAR(out[1], 2.8, 1e-12, "tangential part x keep");
    contact_reflect((double[3]){ -10, 0, 0 }, (double[3]){ 5, 1, 0 }, n, 0.65, 0.7, out);
    CHECK_NEAR(out[0], 5 + 0.65 * 15, 1e-12, "moving racket: relative normal speed reflected");
    CHECK_NEAR(out[1], 1 - 0.7, 1e-12, "moving racket: relative tangential speed kept");
}

static void test_serve(const wam_task_params *task)
{
    serve_launch a, b, c;
    serve_draw(task, 99, &a);
    serve_draw(task, 99, &b);
    serve_draw(task, 100, &c);
    CHECK(memcmp(&a, &b, sizeof a) == 0, "same seed, same serve");
    CHECK(memcmp(&a, &c, sizeof a) != 0, "other seed, other serve");
    double vs = sqrt(a.velocity[0] * a.velocity[0] + a.velocity[1] * a.velocity[1] +
                     a.velocity[2] * a.velocity[2]);
    CHECK_NEAR(vs, a.speed, 1e-12, "launch speed");
    CHECK_NEAR(asin(a.velocity[2] / vs), a.elevation, 1e-12, "launch elevation");

    /* Spread matches the configured 1-sigma values. */
    enum { M = 20000 };
    double sum[3] = { 0 }, sq[3] = { 0 };
    for (uint64_t s = 0; s < M; s++) {
        serve_launch l;
        serve_draw(task, s, &l);
        double x[3] = { l.speed - task->serve_speed, l.elevation - task->serve_elevation,
                        l.azimuth - task->serve_azimuth };
        for (int i = 0; i < 3; i++) { sum[i] += x[i]; sq[i] += x[i] * x[i]; }
    }
    const double sig[3] = { task->serve_speed_sigma, task->serve_elevation_sigma,
                            task->serve_azimuth_sigma };
    const char *names[3] = { "speed", "elevation", "azimuth" };
    for (int i = 0; i < 3; i++) {
        double mean = sum[i] / M, sd = sqrt(sq[i] / M - mean * mean);
        CHECK(fabs(mean) < 4 * sig[i] / sqrt(M), "%s noise mean %.3g", names[i], mean);
        CHECK(fabs(sd / sig[i] - 1) < 0.03, "%s noise sd %.4g vs sigma %.4g", names[i], sd, sig[i]);
    }
    /* Zero sigma: the nominal serve. */
    wam_task_params t0 = *task;
    t0.serve_speed_sigma = t0.serve_elevation_sigma = t0.serve_azimuth_sigma = 0;
    serve_draw(&t0, 5, &a);
    CHECK(a.speed == task->serve_speed && a.azimuth == task->serve_azimuth, "no noise, nominal serve");
    /* The varied serve machine: uniform offsets inside the ranges, drawn after
     * everything else, so that the noise of a seed is the same with and without them. */
    wam_task_params tv = *task;
    tv.serve_speed_range = 1.5;
    tv.serve_azimuth_range = 0.05;
    tv.serve_height_range = 0.1;
    tv.serve_launch_time_range = 0.02;
    double lo_az = 1e9, hi_az = -1e9;
    for (uint64_t s = 0; s < 4000; s++) {
        serve_launch plain, varied;
        serve_draw(task, s, &plain);
        serve_draw(&tv, s, &varied);
        double dv = varied.speed - plain.speed, da = varied.azimuth - plain.azimuth;
        double dh = varied.position[2] - plain.position[2];
        CHECK(fabs(dv) <= 1.5 && fabs(da) <= 0.05 && fabs(dh) <= 0.1 &&
              fabs(varied.launch_time - plain.launch_time) <= 0.02 + 1e-15,
              "seed %llu: offsets inside the ranges", (unsigned long long)s);
        CHECK(varied.aero_length == plain.aero_length && varied.restitution_scale == plain.restitution_scale &&
              varied.elevation == plain.elevation, "seed %llu: the other draws unchanged",
              (unsigned long long)s);
        if (da < lo_az) lo_az = da;
        if (da > hi_az) hi_az = da;
    }
    CHECK(lo_az < -0.049 && hi_az > 0.049, "azimuth offsets fill the range: [%.4f, %.4f]", lo_az, hi_az);
    /* Standard normal generator. */
    serve_rng r;
    serve_rng_seed(&r, 0);
    double s1 = 0, s2 = 0;
    for (int i = 0; i < 100000; i++) { double z = serve_rng_normal(&r); s1 += z; s2 += z * z; }
    CHECK(fabs(s1 / 1e5) < 0.015 && fabs(s2 / 1e5 - 1) < 0.02, "normal draws: mean %.4f var %.4f",
          s1 / 1e5, s2 / 1e5);
}

static sim_outcome_t fly(const wam_task_params *t, double x, double y, double z, double vx, double vy,
                         double vz, int hit, double dmin)
{
    sim_outcome_t o;
    double p[3] = { x, y, z }, v[3] = { vx, vy, vz };
    outcome_fly(t, p, v, 0.5, hit, dmin, &o);
    return o;
}

static void test_outcome(const wam_task_params *task)
{
    wam_task_params t = *task;
    t.reward_kind = WAM_REWARD_RETURN;
    t.miss_penalty = 1.0;
    t.miss_scale = 0.1;

    sim_outcome_t o = fly(&t, -1, 0, 1.8, 14, 0, 8, 1, 0);
    CHECK(o.done && o.hit && o.cleared_net && o.landed_in && o.returned, "good return classified");
    CHECK(o.landing_x > 0 && o.landing_x <= 6.7 && o.net_clearance > 0, "landing %.3f clearance %.3f",
          o.landing_x, o.net_clearance);
    CHECK(o.reward == 1.0, "return reward 1 (%.3f)", o.reward);
    CHECK(o.hit_time == 0.5, "hit time kept");

    o = fly(&t, -1, 0, 1.0, 10, 0, 0, 1, 0);
    CHECK(o.done && !o.cleared_net && !o.landed_in && !o.returned, "into the net");
    CHECK(o.landing_x == t.net_x, "drops at the net (x %.3f)", o.landing_x);
    CHECK(o.net_clearance < 0 && o.net_clearance > -1.0, "net clearance %.3f", o.net_clearance);
    CHECK_NEAR(o.reward, o.net_clearance, 1e-12, "net: reward = -deficit");

    o = fly(&t, -1, 0, 1.8, 18, 0, 9, 1, 0);
    CHECK(o.cleared_net && !o.landed_in && o.landing_x > 6.7, "long (%.3f)", o.landing_x);
    CHECK_NEAR(o.reward, -fmin(1.0, o.landing_x - 6.7), 1e-12, "long: reward = -overshoot");

    o = fly(&t, -1, 0, 1.8, 10, 10, 6, 1, 0);
    CHECK(o.cleared_net && !o.landed_in && fabs(o.landing_y) > t.half_width, "wide (y %.3f)", o.landing_y);
    CHECK_NEAR(o.reward, -fmin(1.0, fabs(o.landing_y) - t.half_width), 1e-12, "wide reward");

    o = fly(&t, -1, 0, 1.8, -5, 0, 2, 1, 0);
    CHECK(!o.cleared_net && !o.landed_in && o.landing_x < -1 && isinf(o.net_clearance),
          "hit backwards: lands on the robot side");
    CHECK_NEAR(o.reward, -1.0, 1e-12, "backwards: shortfall capped at miss_penalty");

    o = fly(&t, -1, 0, 1.8, 1.5, 0, 1, 1, 0);
    CHECK(!o.cleared_net && o.landing_x < 0 && o.landing_x > -1, "short of the net");
    CHECK_NEAR(o.reward, -fmin(1.0, t.net_x - o.landing_x), 1e-12, "short: reward = -distance");

    o = fly(&t, -1, 0, 1.8, -10, 0, -2, 0, 0.25);
    CHECK(!o.hit && o.done && o.hit_time == -1.0, "miss");
    CHECK_NEAR(o.reward, -1.0 - 0.25 / 0.1, 1e-12, "miss reward = -penalty - d/scale");

    /* A serve that flies into the net before reaching the robot. */
    o = fly(&t, 3, 0, 1.0, -10, 0, 0, 0, 0.5);
    CHECK(o.done && o.landing_x == t.net_x && !o.hit, "serve into the net");

    /* Time-out in flight: the landing point is the last position. */
    wam_task_params ts = t;
    ts.rollout_max_time = 0.6;
    o = fly(&ts, -1, 0, 3.0, 5, 0, 5, 1, 0);
    CHECK(o.done && !o.landed_in && o.landing_x > -1 && o.landing_x < 0, "time-out in flight");

    /* "distance" reward (seed eq. 6). */
    wam_task_params td = t;
    td.reward_kind = WAM_REWARD_DISTANCE;
    td.x_des = 4.0;
    o = fly(&td, -1, 0, 1.8, 14, 0, 8, 1, 0);
    CHECK_NEAR(o.reward, -fabs(4.0 - o.landing_x), 1e-12, "distance reward for a hit");
    o = fly(&td, -1, 0, 1.0, 10, 0, 0, 1, 0);
    CHECK_NEAR(o.reward, -fabs(4.0 - td.net_x) + o.net_clearance, 1e-12, "distance reward into the net");
    o = fly(&td, -1, 0, 1.8, -10, 0, -2, 0, 0.25);
    CHECK_NEAR(o.reward, -fabs(4.0 - td.net_x) - 1.0 - 2.5, 1e-12, "distance reward for a miss");

    /* "return_graded": a return scores 2 - |x_des - landing_x| / half_length, in (1, 2];
     * failures score as with "return". */
    wam_task_params tg = t;
    tg.reward_kind = WAM_REWARD_RETURN_GRADED;
    tg.x_des = 4.0;
    o = fly(&tg, -1, 0, 1.8, 14, 0, 8, 1, 0);
    CHECK(o.returned, "graded: the lob is returned");
    CHECK_NEAR(o.reward, 2.0 - fabs(4.0 - o.landing_x) / tg.half_length, 1e-12, "graded reward of a return");
    CHECK(o.reward > 1.0 && o.reward <= 2.0, "graded return in (1, 2]: %.3f", o.reward);
    sim_outcome_t o2 = fly(&tg, -1, 0, 1.8, 12, 0, 7, 1, 0);
    CHECK(o2.returned && o2.reward != o.reward, "two different returns score differently (%.4f, %.4f)",
          o.reward, o2.reward);
    sim_outcome_t of = fly(&tg, -1, 0, 1.0, 10, 0, 0, 1, 0), ofr = fly(&t, -1, 0, 1.0, 10, 0, 0, 1, 0);
    CHECK_NEAR(of.reward, ofr.reward, 1e-12, "graded: a failed hit scores as with \"return\"");

    /* No racket at all: the shaping stays finite. */
    o = fly(&t, -1, 0, 1.8, -10, 0, -2, 0, INFINITY);
    CHECK(isfinite(o.reward), "miss without a racket: finite reward %.3f", o.reward);
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "config";
    snprintf(task_path, sizeof task_path, "%s/tasks/wam_badminton.toml", dir);
    char err[512];
    wam_task_params task;
    int rc = wam_task_load(task_path, &task, err, sizeof err);
    CHECK(rc == 0, "task: %s", err);
    test_shuttle();
    test_contact();
    if (rc == 0) {
        test_serve(&task);
        test_outcome(&task);
    }
    return check_summary("test_physics");
}
