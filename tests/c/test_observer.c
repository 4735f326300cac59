/* test_observer.c - the rollout observer boundary (rt_ctrl/observer/observer.h): the sim
 * observer copies every outcome field, the sim backend yields one and the CAN
 * backend none (the outcome is external there). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hw/api/backend.h"
#include "hw/backends.h"
#include "check.h"
#include "observer/observer_sim.h"

static void test_convert(void)
{
    sim_outcome_t in = { .done = 1, .hit = 2, .cleared_net = 3, .landed_in = 4, .returned = 5,
                         .landing_x = 6.5, .landing_y = -7.25, .net_clearance = 0.125,
                         .min_racket_distance = 0.0625, .hit_time = 0.75, .reward = -3.5 };
    rollout_outcome out;
    memset(&out, 0xff, sizeof out);
    observer_sim_convert(&in, &out);
    CHECK(out.done == 1 && out.hit == 2 && out.cleared_net == 3 && out.landed_in == 4
          && out.returned == 5, "flags copied");
    CHECK(out.landing_x == 6.5 && out.landing_y == -7.25, "landing point copied");
    CHECK(out.net_clearance == 0.125 && out.min_racket_distance == 0.0625, "distances copied");
    CHECK(out.hit_time == 0.75 && out.reward == -3.5, "hit time and reward copied");
}

static void test_backends(void)
{
    char err[256] = "";
    wam_robot_params robot;
    wam_tool_params tool;
    wam_task_params task;
    CHECK(wam_robot_load("config/wam7.toml", &robot, err, sizeof err) == 0, "%s", err);
    CHECK(wam_tool_load("config/racket.toml", &tool, err, sizeof err) == 0, "%s", err);
    CHECK(wam_task_load("config/tasks/wam_badminton.toml", &task, err, sizeof err) == 0, "%s", err);

    hw_backend_config hc = { .robot = &robot, .tool = &tool,
                             .task = &task, .dt = 0.002 };
    rollout_observer *obs = (rollout_observer *)&hc;   /* must be overwritten */
    hw_backend *hw = hw_backend_open("sim://", &hc, &obs, err, sizeof err);
    CHECK(hw != NULL, "sim opens: %s", err);
    CHECK(obs != NULL && obs->outcome != NULL, "sim yields its observer");
    if (hw && obs) {
        const double q[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
        CHECK(hw->rollout_begin(hw, q, 1) == HW_OK, "reset");
        rollout_outcome o;
        CHECK(rollout_observer_get(obs, &o) == 0, "outcome available");
        CHECK(!o.done && !o.hit, "fresh rollout: not done, no hit");
    }
    hw_backend_destroy(hw);

    obs = (rollout_observer *)&hc;
    hw = hw_backend_open("can://wamnone0", &hc, &obs, err, sizeof err);
    CHECK(hw == NULL, "no such CAN interface");
    CHECK(obs == NULL, "can: no observer of its own");
    hw_backend_destroy(hw);

    rollout_outcome o;
    CHECK(rollout_observer_get(NULL, &o) == -1, "no observer: no outcome");
}

int main(void)
{
    test_convert();
    test_backends();
    return check_summary("test_observer");
}
