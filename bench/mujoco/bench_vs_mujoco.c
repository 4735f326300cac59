/* bench_vs_mujoco.c - the project's simulator and MuJoCo side by side on the same
 * arm (MJCF from bench/wam_mjcf.py), the same 1 ms step and the same control, in
 * one process, paired and repeated: simulated seconds per CPU second and ratios.
 *
 * Built and run by bench/bench_mujoco.sh against the libmujoco of the bench-only
 * venv (never a dependency of the project). Three cases:
 *   arm with joint friction, arm without friction (damping kept), whole world
 *   (arm, serve, shuttle with drag, racket contact, floor).
 * The project runs with [sim] step = "ode" (dWorldStep every step, the model
 * before the joint-space step) and "reduced" (the default).
 *
 * Control (identical code on both sides, counted on both): one control period per
 * 1 ms physics step, tau = G(q_ref(t)) + Kp (q_ref - q) - Kd qd, saturated at
 * torque_max, q_ref = ready + 0.3 sin(3 t + j). The gravity feedforward G(q_ref)
 * is tabulated once (KDL, the controller's model) before timing, so both sides
 * only pay the PD arithmetic. Project: sim_step with torques; MuJoCo: qfrc_applied
 * then mj_step (Euler, default Newton solver), and in the world case the shuttle's
 * drag -m |v| v / L written to xfrc_applied each step.
 *
 * Usage: bench_vs_mujoco ARM_FRICTION.xml ARM_NOFRICTION.xml WORLD.xml [reps] [rollouts] [seconds]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mujoco/mujoco.h>

#include "core/kdl_dyn.h"
#include "shuttle/serve.h"
#include "world/sim.h"

#define RATE 1000.0                   /* control = physics rate, Hz */

static const double READY[WAM_DOF] = { 0.0, 0.9, 0.0, 1.0, 0.0, -1.0, 0.0 };

typedef struct {
    wam_robot_params robot;
    wam_tool_params tool;
    wam_task_params task;
    int n_steps, rollouts;
    double *qref, *gff;                /* [n_steps][WAM_DOF] */
} bench;

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void control(const bench *b, int k, const double *q, const double *qd, double tau[WAM_DOF])
{
    const double *ref = b->qref + (size_t)k * WAM_DOF, *g = b->gff + (size_t)k * WAM_DOF;
    for (int j = 0; j < WAM_DOF; j++) {
        double t = g[j] + b->robot.kp[j] * (ref[j] - q[j]) - b->robot.kd[j] * qd[j];
        double lim = b->robot.torque_max[j];
        tau[j] = t > lim ? lim : (t < -lim ? -lim : t);
    }
}

/* Project: simulated s per CPU s; q_end (may be NULL) gets the last rollout's final q. */
static double run_project(const bench *b, int step, int friction, int world, double *q_end)
{
    wam_robot_params r = b->robot;
    r.sim_step = step;
    r.sim_substeps = 1;
    if (!friction) memset(r.sim_friction, 0, sizeof r.sim_friction);
    char err[256];
    sim_world *w = sim_create(&r, &b->tool, world ? &b->task : NULL, 1.0 / RATE, err, sizeof err);
    if (!w) { fprintf(stderr, "bench_vs_mujoco: %s\n", err); exit(1); }
    double sim_total = 0, c0 = cpu_s();
    for (int n = 0; n < b->rollouts; n++) {
        sim_reset(w, READY, (uint64_t)n);
        double q[WAM_DOF], qd[WAM_DOF], tau[WAM_DOF];
        for (int k = 0; k < b->n_steps; k++) {
            sim_get_state(w, q, qd);
            control(b, k, q, qd, tau);
            if (sim_step(w, tau)) { fprintf(stderr, "bench_vs_mujoco: sim_step failed\n"); exit(1); }
        }
        sim_total += sim_time(w);
    }
    double cpu = cpu_s() - c0;
    if (q_end) sim_get_state(w, q_end, NULL);
    sim_destroy(w);
    return sim_total / cpu;
}

static double run_mujoco(const bench *b, const mjModel *m, mjData *d, int world, double *q_end)
{
    int shuttle = world ? mj_name2id(m, mjOBJ_BODY, "shuttle") : -1;
    int sq = shuttle >= 0 ? m->jnt_qposadr[m->body_jntadr[shuttle]] : 0;
    int sv = shuttle >= 0 ? m->jnt_dofadr[m->body_jntadr[shuttle]] : 0;
    double ms = shuttle >= 0 ? m->body_mass[shuttle] : 0, L = b->task.aero_length;
    double sim_total = 0, c0 = cpu_s();
    for (int n = 0; n < b->rollouts; n++) {
        mj_resetData(m, d);
        for (int j = 0; j < WAM_DOF; j++) d->qpos[j] = READY[j];
        if (shuttle >= 0) {
            serve_launch l;
            serve_draw(&b->task, (uint64_t)n, &l);
            for (int i = 0; i < 3; i++) { d->qpos[sq + i] = l.position[i]; d->qvel[sv + i] = l.velocity[i]; }
            d->qpos[sq + 3] = 1; d->qpos[sq + 4] = d->qpos[sq + 5] = d->qpos[sq + 6] = 0;
        }
        double tau[WAM_DOF];
        for (int k = 0; k < b->n_steps; k++) {
            control(b, k, d->qpos, d->qvel, tau);
            for (int j = 0; j < WAM_DOF; j++) d->qfrc_applied[j] = tau[j];
            if (shuttle >= 0) {
                const double *v = d->qvel + sv;
                double s = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                for (int i = 0; i < 3; i++) d->xfrc_applied[6 * shuttle + i] = -ms * s * v[i] / L;
            }
            mj_step(m, d);
        }
        sim_total += d->time;
    }
    double cpu = cpu_s() - c0;
    if (q_end) for (int j = 0; j < WAM_DOF; j++) q_end[j] = d->qpos[j];
    return sim_total / cpu;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static mjModel *load(const char *path)
{
    char err[1000] = "";
    mjModel *m = mj_loadXML(path, NULL, err, sizeof err);
    if (!m) { fprintf(stderr, "bench_vs_mujoco: %s: %s\n", path, err); exit(1); }
    return m;
}

/* Same arm? MuJoCo's bias (gravity) at rest vs KDL's gravity at a few poses. */
static double model_check(const bench *b, const mjModel *m, mjData *d, kdl_dyn *dyn)
{
    const double poses[3][WAM_DOF] = { { 0, 0.9, 0, 1.0, 0, -1.0, 0 },
                                       { 0.3, 0.6, -0.2, 1.6, 0.4, 0.3, 0.5 },
                                       { -1.0, -1.2, 1.5, 2.0, -3.0, 1.2, 2.0 } };
    double worst = 0;
    for (int p = 0; p < 3; p++) {
        mj_resetData(m, d);
        for (int j = 0; j < WAM_DOF; j++) d->qpos[j] = poses[p][j];
        mj_forward(m, d);
        double g[WAM_DOF];
        kdl_dyn_gravity(dyn, poses[p], g);
        for (int j = 0; j < WAM_DOF; j++) worst = fmax(worst, fabs(g[j] - d->qfrc_bias[j]));
    }
    (void)b;
    return worst;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: bench_vs_mujoco ARM_FRICTION.xml ARM_NOFRICTION.xml WORLD.xml [reps] [rollouts] [seconds]\n");
        return 2;
    }
    int reps = argc > 4 ? atoi(argv[4]) : 7;
    static bench b;
    b.rollouts = argc > 5 ? atoi(argv[5]) : 5;
    double seconds = argc > 6 ? atof(argv[6]) : 2.0;
    if (reps < 1 || reps > 100 || b.rollouts < 1 || !(seconds > 0)) { fprintf(stderr, "bad arguments\n"); return 2; }
    char err[512];
    if (wam_robot_load("config/wam7.toml", &b.robot, err, sizeof err)
        || wam_tool_load("config/racket.toml", &b.tool, err, sizeof err)
        || wam_task_load("config/tasks/wam_badminton.toml", &b.task, err, sizeof err)) {
        fprintf(stderr, "bench_vs_mujoco: %s\n", err);
        return 1;
    }
    b.n_steps = (int)lround(seconds * RATE);
    b.qref = malloc(sizeof(double) * WAM_DOF * (size_t)b.n_steps);
    b.gff = malloc(sizeof(double) * WAM_DOF * (size_t)b.n_steps);
    kdl_dyn *dyn = kdl_dyn_create(&b.robot, &b.tool, err, sizeof err);
    if (!b.qref || !b.gff || !dyn) { fprintf(stderr, "bench_vs_mujoco: set-up: %s\n", err); return 1; }
    for (int k = 0; k < b.n_steps; k++) {
        double *ref = b.qref + (size_t)k * WAM_DOF;
        for (int j = 0; j < WAM_DOF; j++) ref[j] = READY[j] + 0.3 * sin(3.0 * k / RATE + j);
        kdl_dyn_gravity(dyn, ref, b.gff + (size_t)k * WAM_DOF);
    }
    const char *names[3] = { "arm with joint friction", "arm without friction", "whole world (arm, shuttle, contact)" };
    mjModel *models[3] = { load(argv[1]), load(argv[2]), load(argv[3]) };
    mjData *datas[3] = { mj_makeData(models[0]), mj_makeData(models[1]), mj_makeData(models[2]) };
    printf("bench_vs_mujoco: MuJoCo %s; %d rollouts x %.1f s per run, 1 ms step, %d paired repeats, medians\n",
           mj_versionString(), b.rollouts, seconds, reps);
    printf("bench_vs_mujoco: model check: MuJoCo gravity vs KDL at 3 poses: max |diff| %.1e N·m\n",
           model_check(&b, models[1], datas[1], dyn));
    printf("%-38s %12s %12s %12s %10s %10s\n", "sim-s per CPU-s", "ODE step", "reduced", "MuJoCo",
           "ODE/MJ", "reduced/MJ");
    for (int c = 0; c < 3; c++) {
        double ode[100], red[100], mj[100];
        int friction = c != 1, world = c == 2;
        for (int r = 0; r < reps; r++) {
            /* Rotate the order so that no side always runs first after a pause. */
            for (int s = 0; s < 3; s++) {
                int which = (s + r) % 3;
                if (which == 0) ode[r] = run_project(&b, WAM_SIM_STEP_ODE, friction, world, NULL);
                if (which == 1) red[r] = run_project(&b, WAM_SIM_STEP_REDUCED, friction, world, NULL);
                if (which == 2) mj[r] = run_mujoco(&b, models[c], datas[c], world, NULL);
            }
        }
        double o = median(ode, reps), e = median(red, reps), m = median(mj, reps);
        printf("%-38s %12.1f %12.1f %12.1f %10.2f %10.2f\n", names[c], o, e, m, o / m, e / m);
    }
    /* Same motion? Final pose after one rollout, project vs MuJoCo. */
    double qp[WAM_DOF], qm[WAM_DOF], dq = 0;
    int saved = b.rollouts;
    b.rollouts = 1;
    run_project(&b, WAM_SIM_STEP_REDUCED, 0, 0, qp);
    run_mujoco(&b, models[1], datas[1], 0, qm);
    for (int j = 0; j < WAM_DOF; j++) dq = fmax(dq, fabs(qp[j] - qm[j]));
    b.rollouts = saved;
    printf("bench_vs_mujoco: same motion: final q after %.1f s without friction, project vs MuJoCo: max |diff| %.1e rad\n",
           seconds, dq);
    for (int c = 0; c < 3; c++) { mj_deleteData(datas[c]); mj_deleteModel(models[c]); }
    kdl_dyn_destroy(dyn);
    free(b.qref);
    free(b.gff);
    return 0;
}
