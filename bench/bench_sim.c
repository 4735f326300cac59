/* bench_sim.c - simulator throughput: full rollouts (arm + serve + shuttle +
 * contact) at the controller's rate on one core, reported as simulated
 * seconds per CPU second and per wall second.
 *
 * Built by `make bench` (or `make build/bench/bench_sim`); run from the
 * repository root:
 *   build/bench/bench_sim [rollouts] [rate_hz] [rollout_s] [config_dir]
 */
#include "world/sim.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>


static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    int rollouts = argc > 1 ? atoi(argv[1]) : 50;
    double rate = argc > 2 ? atof(argv[2]) : 500.0;
    double length = argc > 3 ? atof(argv[3]) : 2.0;
    const char *dir = argc > 4 ? argv[4] : "config";
    if (rollouts < 1 || !(rate > 0) || !(length > 0)) {
        fprintf(stderr, "usage: bench_sim [rollouts] [rate_hz] [rollout_s] [config_dir]\n");
        return 2;
    }
    char robot[512], tool[512], task[512], err[512];
    snprintf(robot, sizeof robot, "%s/wam7.toml", dir);
    snprintf(tool, sizeof tool, "%s/racket.toml", dir);
    snprintf(task, sizeof task, "%s/tasks/wam_badminton.toml", dir);
    wam_robot_params rp;
    if (wam_robot_load(robot, &rp, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 1; }
    sim_world *w = sim_create_from_files(robot, tool, task, 1.0 / rate, err, sizeof err);
    if (!w) { fprintf(stderr, "%s\n", err); return 1; }

    /* A ready pose in front of the body, well inside the joint limits (the
     * swing stays off the stops, as a strike does). */
    const double ready[WAM_DOF] = { 0.0, 0.9, 0.0, 1.0, 0.0, -1.0, 0.0 };
    long steps = 0, hits = 0;
    double sim_total = 0;
    int n_steps = (int)lround(length * rate);
    double t0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
    for (int r = 0; r < rollouts; r++) {
        sim_reset(w, ready, (uint64_t)r);
        double q[WAM_DOF], qd[WAM_DOF], tau[WAM_DOF];
        for (int k = 0; k < n_steps; k++) {
            /* A swing-like PD reference so that the arm actually moves. */
            double t = k / rate;
            sim_get_state(w, q, qd);
            for (int j = 0; j < WAM_DOF; j++) {
                double ref = ready[j] + 0.3 * sin(3.0 * t + j);
                tau[j] = rp.kp[j] * (ref - q[j]) - rp.kd[j] * qd[j];
                if (tau[j] > rp.torque_max[j]) tau[j] = rp.torque_max[j];
                if (tau[j] < -rp.torque_max[j]) tau[j] = -rp.torque_max[j];
            }
            if (sim_step(w, tau)) { fprintf(stderr, "sim_step failed\n"); sim_destroy(w); return 1; }
            steps++;
        }
        sim_outcome_t o;
        sim_outcome(w, &o);
        hits += o.hit;
        sim_total += sim_time(w);
    }
    double wall = clock_s(CLOCK_MONOTONIC) - t0, cpu = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0;
    /* CPU time is what one core delivers; wall time differs when the machine
     * is shared with other work. */
    printf("bench_sim: %d rollouts x %.2f s at %.0f Hz (%d physics substeps): %.3f s wall, %.3f s cpu\n",
           rollouts, length, rate, rp.sim_substeps, wall, cpu);
    printf("bench_sim: %.1f simulated s per cpu s (%.2f us per control step); %.1f per wall s; %ld hits\n",
           sim_total / cpu, 1e6 * cpu / steps, sim_total / wall, hits);
    sim_destroy(w);
    return 0;
}
