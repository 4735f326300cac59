/* test_sim_step.c - the joint-space arm step ([sim] step = "reduced") against
 * the reference model ([sim] step = "ode", dWorldStep on every step):
 *
 *  0. "ode" still is the model from before the joint-space step (a final state
 *     recorded from that code);
 *  1. the joint-space model (sim/arm/arm_dyn.c) against KDL's inverse dynamics
 *     (rt_ctrl/core/kdl_dyn.cpp) at random states: tau = M qdd + C qd + G;
 *  2. DMP strikes played through the controller on both models: joint
 *     trajectories, racket face centre and rim over the whole rollout, the
 *     shuttle outcome, within the tolerances below;
 *  3. a racket swung at ~35 m/s through a resting shuttle: the same hit;
 *  4. open loop: the arm falling under gravity onto its stops (the steps at a
 *     stop go to ODE and come back).
 *
 * Tolerances. dWorldStep and the joint-space step are both semi-implicit Euler
 * steps of 1 ms; they differ in how the velocity-product terms enter the step
 * (ODE: maximal coordinates, explicit gyroscopic torque, constraint
 * stabilisation; here: C qd at the start of the step), an O(dt) difference of
 * the same order as either model's own discretisation error. Under the
 * controller's feedback the joint trajectories then agree to 1e-3 rad (a tenth
 * of the tracking tolerance, docs/rt_ctrl.md) and the racket to 1 mm (the
 * shuttle's cork is 25 mm across, the face 0.13 m in radius), and the printed
 * dWorldStep-vs-itself figure (1 ms vs 0.25 ms) shows that this is below the
 * reference model's own step error. Without feedback (the fall, with impacts on
 * the stops) trajectories separate quickly, and the criterion is that the
 * joint-space model stays closer to dWorldStep at 1 ms than dWorldStep at
 * 0.25 ms does: within the reference's own step error. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "arm/arm.h"
#include "arm/arm_dyn.h"
#include "check.h"
#include "core/controller.h"
#include "fixture.h"
#include "hw/sim/backend_sim.h"
#include "runtime/loop/ctrl_io.h"
#include "world/sim.h"

#define Q_TOL      1e-3   /* rad, max over joints and cycles, strike */
#define RACKET_TOL 1e-3   /* m, face centre and rim, max over the strike */
#define HIT_T_TOL  0.004  /* s, two control periods */
#define MODEL_TOL  1e-9   /* relative, M qdd + b vs KDL */

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;

#define MAX_CYCLES 3000

typedef struct {
    long   n;
    double q[MAX_CYCLES][WAM_DOF];
    rollout_outcome out;
    int    has_outcome;
    int    status;
} trace;

static const double Q_START[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
static const double Q_HIT[WAM_DOF] = { 0.6, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
static const double QD_HIT[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };

/* One DMP strike through the controller (as test_tracking), q per cycle. */
static void strike(int step, int substeps, const double *weights, const double *q_hit,
                   double t_hit, uint64_t seed, trace *tr)
{
    char err[256];
    memset(tr, 0, sizeof *tr);
    tr->status = -1;
    wam_robot_params r = robot;
    r.sim_step = step;
    r.sim_substeps = substeps;
    double dt = 0.002;
    kdl_dyn *dyn = kdl_dyn_create(&r, &tool, err, sizeof err);
    rollout_observer *obs = NULL;
    hw_backend *hw = backend_sim_create(&r, &tool, &task, dt, &obs, err, sizeof err);
    CHECK(dyn && hw, "create: %s", err);
    if (!dyn || !hw) return;
    static ctrl c;
    ctrl_config cfg = { .robot = &r, .task = &task, .dyn = dyn, .dt = dt, .feedforward = 1 };
    ctrl_io_configure(&cfg, hw, obs);
    const ctrl_io io = { .c = &c, .hw = hw, .obs = obs };
    CHECK(ctrl_init(&c, &cfg, err, sizeof err) == 0, "%s", err);
    for (int i = 0; i < 5; i++) ctrl_io_cycle(&io, 0);
    ctrl_job j;
    memset(&j, 0, sizeof j);
    strcpy(j.id.session, "step");
    j.id.sample_id = 1;
    j.noise_seed = seed;
    memcpy(j.q_start, Q_START, sizeof j.q_start);
    memcpy(j.q_hit, q_hit, sizeof j.q_hit);
    memcpy(j.qd_hit, QD_HIT, sizeof j.qd_hit);
    j.t_hit = t_hit;
    j.t_end = t_hit + 0.3;
    j.n_basis = task.dmp_n_basis;
    if (weights) memcpy(j.weights, weights, sizeof(double) * WAM_DOF * (size_t)j.n_basis);
    CHECK(ctrl_start(&c, &j, 0) == 0, "start");
    long results = 0;
    for (long k = 0; k < MAX_CYCLES; k++) {
        unsigned ev = ctrl_io_cycle(&io, 0);
        memcpy(tr->q[tr->n++], c.st.q, sizeof c.st.q);
        if (ev & CTRL_EV_RESULT) {
            results++;
            tr->status = c.result.status;
            tr->out = c.result.outcome;
            tr->has_outcome = c.result.has_outcome;
        }
        if (ev & CTRL_EV_FAULT) {
            char why[256];
            fault_format(&c.fault, why, sizeof why);
            CHECK(0, "unexpected fault: %s", why);
            break;
        }
        if (!ctrl_busy(&c) && results) break;
    }
    CHECK(results == 1, "one result");
    hw_backend_destroy(hw);
    kdl_dyn_destroy(dyn);
}

/* Racket face centre and the rim point farthest from the flange, from FK. */
static void racket_points(const double q[WAM_DOF], double centre[3], double rim[3])
{
    arm_frame f[WAM_DOF + 1];
    arm_fk(&robot, q, f);
    arm_frame_point(&f[WAM_DOF], tool.head_center, centre);
    /* Rim: from the centre, away from the flange axis, in the face plane. */
    double n[3], out[3], d = 0;
    arm_frame_dir(&f[WAM_DOF], tool.head_normal, n);
    for (int i = 0; i < 3; i++) out[i] = centre[i] - f[WAM_DOF].p[i];
    for (int i = 0; i < 3; i++) d += out[i] * n[i];
    double len = 0;
    for (int i = 0; i < 3; i++) { out[i] -= d * n[i]; len += out[i] * out[i]; }
    len = sqrt(len);
    for (int i = 0; i < 3; i++) rim[i] = centre[i] + (len > 1e-9 ? tool.head_radius * out[i] / len : 0);
}

static double dist3(const double a[3], const double b[3])
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

typedef struct { double dq, dracket; long n; } diff;

static diff compare(const trace *a, const trace *b)
{
    diff d = { 0, 0, a->n < b->n ? a->n : b->n };
    for (long k = 0; k < d.n; k++) {
        for (int j = 0; j < WAM_DOF; j++) d.dq = fmax(d.dq, fabs(a->q[k][j] - b->q[k][j]));
        double ca[3], ra[3], cb[3], rb[3];
        racket_points(a->q[k], ca, ra);
        racket_points(b->q[k], cb, rb);
        d.dracket = fmax(d.dracket, fmax(dist3(ca, cb), dist3(ra, rb)));
    }
    return d;
}

static trace ref, fast, fine;

static void strike_case(const char *name, const double *weights, const double *q_hit,
                        double t_hit, uint64_t seed)
{
    strike(WAM_SIM_STEP_ODE, 2, weights, q_hit, t_hit, seed, &ref);
    strike(WAM_SIM_STEP_REDUCED, 2, weights, q_hit, t_hit, seed, &fast);
    strike(WAM_SIM_STEP_ODE, 8, weights, q_hit, t_hit, seed, &fine);
    diff d = compare(&ref, &fast), e = compare(&ref, &fine);
    printf("test_sim_step: %s: reduced vs dWorldStep: max |dq| %.2e rad, racket %.2e m over %ld cycles;"
           " dWorldStep 1 ms vs 0.25 ms: %.2e rad, %.2e m; hit %d/%d at %.4f/%.4f s\n",
           name, d.dq, d.dracket, d.n, e.dq, e.dracket, ref.out.hit, fast.out.hit,
           ref.out.hit_time, fast.out.hit_time);
    CHECK(ref.status == JOB_OK && fast.status == JOB_OK, "%s: both results OK", name);
    CHECK(ref.n == fast.n, "%s: same number of cycles (%ld vs %ld)", name, ref.n, fast.n);
    CHECK(d.n > 400, "%s: the strike was played (%ld cycles)", name, d.n);
    CHECK(d.dq <= Q_TOL, "%s: max |dq| %.2e <= %.0e rad", name, d.dq, Q_TOL);
    CHECK(d.dracket <= RACKET_TOL, "%s: racket %.2e <= %.0e m", name, d.dracket, RACKET_TOL);
    CHECK(ref.has_outcome && fast.has_outcome, "%s: outcomes", name);
    CHECK(ref.out.hit == fast.out.hit, "%s: same hit (%d vs %d)", name, ref.out.hit, fast.out.hit);
    if (ref.out.hit && fast.out.hit)
        CHECK_NEAR(fast.out.hit_time, ref.out.hit_time, HIT_T_TOL, "hit time");
}

/* Tool merged into link 7 as arm.c does (independently, by the parallel-axis rule). */
static void dyn_params(arm_dyn_params *p)
{
    for (int i = 0; i < WAM_DOF; i++) {
        const double *I = robot.link_inertia[i];
        double J[3][3] = { { I[0], I[3], I[4] }, { I[3], I[1], I[5] }, { I[4], I[5], I[2] } };
        p->mass[i] = robot.link_mass[i];
        memcpy(p->com[i], robot.link_com[i], sizeof p->com[i]);
        memcpy(p->inertia[i], J, sizeof J);
    }
    const double *T = tool.inertia;
    double m1 = robot.link_mass[6], m2 = tool.mass, m = m1 + m2, c[3];
    const double *c1 = robot.link_com[6], *c2 = tool.com;
    for (int k = 0; k < 3; k++) c[k] = (m1 * c1[k] + m2 * c2[k]) / m;
    double It[3][3] = { { T[0], T[3], T[4] }, { T[3], T[1], T[5] }, { T[4], T[5], T[2] } };
    double d1[3], d2[3];
    for (int k = 0; k < 3; k++) { d1[k] = c1[k] - c[k]; d2[k] = c2[k] - c[k]; }
    double s1 = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2], s2 = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            p->inertia[6][a][b] += It[a][b] + m1 * ((a == b ? s1 : 0) - d1[a] * d1[b])
                                 + m2 * ((a == b ? s2 : 0) - d2[a] * d2[b]);
    p->mass[6] = m;
    memcpy(p->com[6], c, sizeof c);
    memcpy(p->gravity, robot.gravity, sizeof p->gravity);
}

static void model_vs_kdl(void)
{
    char err[256];
    kdl_dyn *dyn = kdl_dyn_create(&robot, &tool, err, sizeof err);
    CHECK(dyn != NULL, "kdl: %s", err);
    if (!dyn) return;
    arm_dyn_params p;
    dyn_params(&p);
    double worst = 0;
    uint64_t s = 12345;
    for (int n = 0; n < 50; n++) {
        double q[WAM_DOF], qd[WAM_DOF], qdd[WAM_DOF], tk[WAM_DOF];
        for (int j = 0; j < WAM_DOF; j++) {
            /* LCG draws in [-1, 1). */
            s = s * 6364136223846793005ULL + 1442695040888963407ULL;
            double u1 = (double)(s >> 11) / 9007199254740992.0 * 2 - 1;
            s = s * 6364136223846793005ULL + 1442695040888963407ULL;
            double u2 = (double)(s >> 11) / 9007199254740992.0 * 2 - 1;
            s = s * 6364136223846793005ULL + 1442695040888963407ULL;
            double u3 = (double)(s >> 11) / 9007199254740992.0 * 2 - 1;
            q[j] = 0.5 * (robot.pos_min[j] + robot.pos_max[j]) + 0.5 * (robot.pos_max[j] - robot.pos_min[j]) * u1;
            qd[j] = 3.0 * u2;
            qdd[j] = 20.0 * u3;
        }
        CHECK(kdl_dyn_inverse(dyn, q, qd, qdd, 1, tk) == 0, "kdl inverse");
        arm_dyn_kin k;
        double M[WAM_DOF][WAM_DOF], b[WAM_DOF];
        arm_dyn_fk(&robot, &p, q, &k);
        arm_dyn_terms(&p, &k, qd, M, b);
        double scale = 1;
        for (int j = 0; j < WAM_DOF; j++) scale = fmax(scale, fabs(tk[j]));
        for (int i = 0; i < WAM_DOF; i++) {
            double t = b[i];
            for (int j = 0; j < WAM_DOF; j++) t += M[i][j] * qdd[j];
            worst = fmax(worst, fabs(t - tk[i]) / scale);
        }
        /* The solve inverts M qdd = tau - b. */
        double rhs[WAM_DOF], x[WAM_DOF];
        for (int i = 0; i < WAM_DOF; i++) rhs[i] = tk[i] - b[i];
        CHECK(arm_dyn_solve(M, rhs, x) == 0, "M positive definite");
        for (int i = 0; i < WAM_DOF; i++) worst = fmax(worst, fabs(x[i] - qdd[i]) / 20.0);
    }
    printf("test_sim_step: joint-space model vs KDL: max relative difference %.2e\n", worst);
    CHECK(worst < MODEL_TOL, "M qdd + b = KDL inverse dynamics (%.2e)", worst);
    kdl_dyn_destroy(dyn);
}

/* Open loop from q0 under a torque law tau(t) (no feedback): max |dq| between
 * the two models, and whether any joint reached a stop. */
static double open_loop(const double q0[WAM_DOF], double seconds, int *stopped, double *self)
{
    char err[256];
    wam_robot_params ra = robot, rb = robot, rc = robot;
    ra.sim_step = WAM_SIM_STEP_ODE;
    rb.sim_step = WAM_SIM_STEP_REDUCED;
    rc.sim_step = WAM_SIM_STEP_ODE;
    rc.sim_substeps = 8;
    sim_world *a = sim_create(&ra, &tool, NULL, 0.002, err, sizeof err);
    sim_world *b = sim_create(&rb, &tool, NULL, 0.002, err, sizeof err);
    sim_world *c = sim_create(&rc, &tool, NULL, 0.002, err, sizeof err);
    CHECK(a && b && c, "sim_create: %s", err);
    double worst = INFINITY;
    *stopped = 0;
    *self = 0;
    if (a && b && c) {
        sim_reset(a, q0, 0);
        sim_reset(b, q0, 0);
        sim_reset(c, q0, 0);
        worst = 0;
        const double tau[WAM_DOF] = { 0 };
        for (int k = 0; k < (int)lround(seconds / 0.002); k++) {
            double qa[WAM_DOF], qb[WAM_DOF], qc[WAM_DOF];
            CHECK(sim_step(a, tau) == 0 && sim_step(b, tau) == 0 && sim_step(c, tau) == 0, "step");
            sim_get_state(a, qa, NULL);
            sim_get_state(b, qb, NULL);
            sim_get_state(c, qc, NULL);
            for (int j = 0; j < WAM_DOF; j++) {
                worst = fmax(worst, fabs(qa[j] - qb[j]));
                *self = fmax(*self, fabs(qa[j] - qc[j]));
                if (qb[j] <= robot.pos_min[j] || qb[j] >= robot.pos_max[j]) *stopped = 1;
            }
        }
    }
    sim_destroy(a);
    sim_destroy(b);
    sim_destroy(c);
    return worst;
}

/* A racket swung by J1 at ~35 m/s (others held by PD + KDL gravity) through a
 * resting shuttle, in one model: racket centre where q1 crosses 0, then the
 * outcome of the same swing with the shuttle released there. */
static void swing(int step, int substeps, const double *release, double *t_cross, double c[3],
                  sim_outcome_t *o, double v_after[3])
{
    char err[256];
    wam_robot_params r = robot;
    r.sim_step = step;
    r.sim_substeps = substeps;
    wam_task_params k = task;
    if (release) {
        memcpy(k.serve_position, release, sizeof k.serve_position);
        k.serve_speed = 1e-3;
        k.serve_speed_sigma = k.serve_elevation_sigma = k.serve_azimuth_sigma = 0;
        k.serve_launch_time = *t_cross - 0.01;
    }
    kdl_dyn *dyn = kdl_dyn_create(&r, &tool, err, sizeof err);
    sim_world *w = sim_create(&r, &tool, release ? &k : NULL, 0.002, err, sizeof err);
    CHECK(dyn && w, "swing: %s", err);
    if (dyn && w) {
        const double q0[WAM_DOF] = { -1.2, 1.2, 0, 0.3, 0, 0, 1.5708 };
        sim_reset(w, q0, 0);
        double q[WAM_DOF], qd[WAM_DOF], tau[WAM_DOF], n[3], pos[3];
        for (int i = 0; i < 400; i++) {
            sim_get_state(w, q, qd);
            kdl_dyn_gravity(dyn, q, tau);
            for (int j = 0; j < WAM_DOF; j++) tau[j] += robot.kp[j] * (q0[j] - q[j]) - robot.kd[j] * qd[j];
            tau[0] = 700.0;
            sim_step(w, tau);
            sim_get_state(w, q, qd);
            if (!release && q[0] >= 0.0) { *t_cross = sim_time(w); sim_get_racket(w, c, n); break; }
            if (q[0] > 0.6) break;
        }
        if (o) sim_outcome(w, o);
        if (v_after) sim_get_shuttle(w, pos, v_after);
    }
    sim_destroy(w);
    kdl_dyn_destroy(dyn);
}

static void swing_case(void)
{
    /* 700 N·m on J1 is ten times its torque limit, far outside any strike the
     * controller plays: the criterion is the reference's own step error. */
    double tc = NAN, c[3] = { 0 }, tc2 = NAN, c2[3] = { 0 }, tc3 = NAN, c3[3] = { 0 };
    swing(WAM_SIM_STEP_ODE, 2, NULL, &tc, c, NULL, NULL);
    swing(WAM_SIM_STEP_REDUCED, 2, NULL, &tc2, c2, NULL, NULL);
    swing(WAM_SIM_STEP_ODE, 8, NULL, &tc3, c3, NULL, NULL);
    CHECK(tc == tc2, "q1 crosses 0 on the same control cycle (%.4f vs %.4f s)", tc, tc2);
    double dc = dist3(c, c2), dself = dist3(c, c3);
    printf("test_sim_step: swing: racket centre at the crossing: reduced vs dWorldStep %.2e m;"
           " dWorldStep 1 ms vs 0.25 ms %.2e m\n", dc, dself);
    CHECK(dc <= dself, "racket centre at the crossing %.2e m within the reference's step error %.2e m", dc, dself);
    sim_outcome_t oa, ob, oc;
    double va[3], vb[3], vc[3];
    swing(WAM_SIM_STEP_ODE, 2, c, &tc, NULL, &oa, va);
    swing(WAM_SIM_STEP_REDUCED, 2, c, &tc, NULL, &ob, vb);
    swing(WAM_SIM_STEP_ODE, 8, c, &tc, NULL, &oc, vc);
    double dv = dist3(va, vb), dvself = dist3(va, vc), speed = sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2]);
    printf("test_sim_step: swing: hit %d/%d at %.5f/%.5f s, shuttle %.2f m/s after; velocity: reduced vs"
           " dWorldStep %.2e m/s, dWorldStep 1 ms vs 0.25 ms %.2e m/s, reduced vs dWorldStep 0.25 ms %.2e\n",
           oa.hit, ob.hit, oa.hit_time, ob.hit_time, speed, dv, dvself, dist3(vb, vc));
    CHECK(oa.hit && ob.hit, "both swings hit the shuttle");
    CHECK_NEAR(ob.hit_time, oa.hit_time, 1e-3, "swing hit time");
    /* The shuttle leaves at ~50 m/s; the racket point velocity that sets it is
     * evaluated at the end of the physics step in both models (ODE: body
     * velocities; here: joint rates through the Jacobian), which differ by
     * O(dt): 1 % of the exit speed is a 2-3 cm change of a 5 m flight. */
    CHECK(dv <= 0.01 * speed, "shuttle velocity after the hit within 1 %% (%.2e of %.2f m/s)", dv, speed);
}

/* step = "ode" is the model as it was before the joint-space step: the final
 * state of a PD swing recorded from that code (1 s at 500 Hz, racket, default
 * damping and friction) is reproduced to rounding. */
static void reference_unchanged(void)
{
    static const double Q_REF[WAM_DOF] = { 0.049705122586659378, 0.38458873518411707, -0.29119711248579799,
        1.5247477012753148, 0.18805723785439721, 0.50612134086676441, 0.1304006421777677 };
    static const double QD_REF[WAM_DOF] = { -0.98555691271181822, -0.55919507183746076, 0.1723668899601184,
        0.94171511903316718, 0.64508887012360983, 0.049414365173720165, -0.80987004634644311 };
    char err[256];
    wam_robot_params r = robot;
    r.sim_step = WAM_SIM_STEP_ODE;
    sim_world *w = sim_create(&r, &tool, NULL, 0.002, err, sizeof err);
    CHECK(w != NULL, "sim_create: %s", err);
    if (!w) return;
    sim_reset(w, Q_START, 0);
    double q[WAM_DOF], qd[WAM_DOF], tau[WAM_DOF];
    for (int k = 0; k < 500; k++) {
        sim_get_state(w, q, qd);
        for (int j = 0; j < WAM_DOF; j++) {
            double ref = Q_START[j] + 0.3 * sin(3.0 * k * 0.002 + j);
            tau[j] = robot.kp[j] * (ref - q[j]) - robot.kd[j] * qd[j];
        }
        sim_step(w, tau);
    }
    sim_get_state(w, q, qd);
    double dq = 0, dqd = 0;
    for (int j = 0; j < WAM_DOF; j++) {
        dq = fmax(dq, fabs(q[j] - Q_REF[j]));
        dqd = fmax(dqd, fabs(qd[j] - QD_REF[j]));
    }
    CHECK(dq <= 1e-12 && dqd <= 1e-10, "step = \"ode\" reproduces the recorded reference (|dq| %.1e, |dqd| %.1e)",
          dq, dqd);
    sim_destroy(w);
}

/* [sim] step: the two names load, anything else is an error naming the key. */
static void config_key(void)
{
    FILE *f = fopen("config/wam7.toml", "rb");
    CHECK(f != NULL, "open config/wam7.toml");
    if (!f) return;
    static char text[65536];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = '\0';
    char *at = strstr(text, "step = \"reduced\"");
    CHECK(at != NULL, "config/wam7.toml sets [sim] step = \"reduced\"");
    if (!at) return;
    const char *values[3] = { "\"ode\"", "\"reduced\"", "\"quick\"" };
    for (int v = 0; v < 3; v++) {
        char path[] = "/tmp/wam7_step_XXXXXX";
        int fd = mkstemp(path);
        CHECK(fd >= 0, "mkstemp");
        if (fd < 0) return;
        FILE *o = fdopen(fd, "wb");
        fprintf(o, "%.*sstep = %s%s", (int)(at - text), text, values[v], at + strlen("step = \"reduced\""));
        fclose(o);
        wam_robot_params r;
        char err[512] = "";
        int rc = wam_robot_load(path, &r, err, sizeof err);
        unlink(path);
        if (v < 2) {
            CHECK(rc == 0 && r.sim_step == (v == 0 ? WAM_SIM_STEP_ODE : WAM_SIM_STEP_REDUCED),
                  "step = %s loads (%s)", values[v], err);
        } else {
            CHECK(rc != 0 && strstr(err, "[sim] step") && strstr(err, "quick"),
                  "step = \"quick\" is rejected naming the key: %s", err);
        }
    }
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, NULL, err, sizeof err) == 0, "%s", err);

    CHECK(robot.sim_step == WAM_SIM_STEP_REDUCED, "the shipped config steps in joint space");
    config_key();
    reference_unchanged();
    model_vs_kdl();

    strike_case("strike", NULL, Q_HIT, 0.5, 1);
    double w[WAM_DOF * DMP_MAX_BASIS];
    for (int i = 0; i < WAM_DOF * task.dmp_n_basis; i++) w[i] = 0.3 * sin(1.3 * i);
    strike_case("weighted strike", w, Q_HIT, 0.5, 2);
    const double q_fast[WAM_DOF] = { 0.5, 1.1, 0.4, 0.6, 0.6, -0.5, 0.9 };
    strike_case("fast strike", NULL, q_fast, 0.4, 3);

    swing_case();

    /* Falling from a bent pose with zero torque: J2 and J4 reach their stops. */
    const double q_fall[WAM_DOF] = { 0.0, 1.2, 0.0, 1.0, 0.0, 0.0, 0.0 };
    int stopped = 0;
    double self = 0, dfall = open_loop(q_fall, 0.6, &stopped, &self);
    printf("test_sim_step: open-loop fall onto the stops, 0.6 s: reduced vs dWorldStep max |dq| %.2e rad;"
           " dWorldStep 1 ms vs 0.25 ms %.2e rad (stop reached %d)\n", dfall, self, stopped);
    CHECK(stopped, "the fall reaches a stop (the reduced model hands those steps to ODE)");
    CHECK(dfall <= self, "fall: %.2e rad within the reference's own step error %.2e rad", dfall, self);
    return check_summary("test_sim_step");
}
