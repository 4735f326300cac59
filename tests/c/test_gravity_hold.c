/* test_gravity_hold.c - with the simulated plant equal to the model (sim damping
 * and friction zeroed, same racket) and PD gains zero, the KDL gravity compensation
 * alone holds the arm: drift below 1 mrad over 2 s at several poses. A control run
 * without compensation shows the arm does fall. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "core/controller.h"
#include "fixture.h"
#include "hw/sim/backend_sim.h"
#include "runtime/loop/ctrl_io.h"

#define DRIFT_TOL 1e-3   /* rad */

static wam_robot_params robot;
static wam_task_params task;
static wam_tool_params tool;

/* Max |q - q0| over 2 s of holding pose q0 with gravity compensation only. */
static double hold(const double q0[WAM_DOF], int compensate)
{
    char err[256];
    const double dt = 0.002;
    kdl_dyn *dyn = kdl_dyn_create(&robot, &tool, err, sizeof err);
    hw_backend *hw = backend_sim_create(&robot, &tool, NULL, dt, NULL, err, sizeof err);
    CHECK(dyn && hw, "create: %s", err);
    if (!dyn || !hw) return INFINITY;
    CHECK(hw->rollout_begin(hw, q0, 0) == HW_OK, "reset at the pose");
    static ctrl c;
    ctrl_config cfg = { .robot = &robot, .task = &task, .dyn = dyn, .dt = dt };
    ctrl_io_configure(&cfg, hw, NULL);
    const ctrl_io io = { .c = &c, .hw = hw, .obs = NULL };
    ctrl_init(&c, &cfg, err, sizeof err);
    memset(c.kp, 0, sizeof c.kp);
    memset(c.kd, 0, sizeof c.kd);
    double drift = 0;
    for (int k = 0; k < 1000; k++) {
        if (!compensate && k == 1) {
            /* Control run: the same loop, but the plant gets no torque. */
            for (int i = 0; i < 1000; i++) {
                double zero[WAM_DOF] = { 0 };
                hw_state s;
                hw->write(hw, zero, 1);
                hw->read(hw, 0, &s);
                for (int j = 0; j < WAM_DOF; j++) drift = fmax(drift, fabs(s.q[j] - q0[j]));
                if (drift > 0.1) break;
            }
            break;
        }
        unsigned ev = ctrl_io_cycle(&io, 0);
        CHECK(!(ev & CTRL_EV_FAULT), "no fault while holding");
        if (ev & CTRL_EV_FAULT) break;
        for (int j = 0; j < WAM_DOF; j++) drift = fmax(drift, fabs(c.st.q[j] - q0[j]));
    }
    hw_backend_destroy(hw);
    kdl_dyn_destroy(dyn);
    return drift;
}

int main(void)
{
    char err[256];
    CHECK(fixture_load(&robot, &task, &tool, NULL, err, sizeof err) == 0, "%s", err);
    /* Plant = model: no unmodelled damping or friction. */
    memset(robot.sim_damping, 0, sizeof robot.sim_damping);
    memset(robot.sim_friction, 0, sizeof robot.sim_friction);

    const double poses[4][WAM_DOF] = {
        { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 },
        { 0.0, 1.5707963, 0.0, 0.0, 0.0, 0.0, 0.0 },        /* arm horizontal */
        { 0.5, -0.8, 0.4, 2.0, -0.5, 0.6, 0.2 },
        { -1.0, 1.0, -1.2, 1.2, 0.8, -1.0, 1.5 },
    };
    for (int p = 0; p < 4; p++) {
        double d = hold(poses[p], 1);
        printf("test_gravity_hold: pose %d: drift %.3g rad over 2 s\n", p, d);
        CHECK(d < DRIFT_TOL, "pose %d: drift %.3g rad < %.0e", p, d, DRIFT_TOL);
    }
    double fall = hold(poses[1], 0);
    printf("test_gravity_hold: without compensation the arm moves %.3g rad\n", fall);
    CHECK(fall > 0.05, "without compensation the arm falls (%.3g rad)", fall);
    return check_summary("test_gravity_hold");
}
