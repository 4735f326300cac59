/* SPDX-License-Identifier: MIT */
/* backend_sim.c - the ODE plant (sim/world/sim.h) behind the hw_backend vtable, in
 * lockstep: write() applies the torque for one control period and steps the world,
 * so the controller may run faster than real time. The plant starts at rest at the
 * robot's home pose moved just inside the soft limits; rollout_begin resets it at
 * q_start and arms the serve. The world's shuttle outcome leaves through the
 * sim observer (observer_sim.c), which this backend owns. */
#include "hw/sim/backend_sim.h"
#include "observer/observer_sim.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    hw_backend base;
    sim_world *w;
    rollout_observer obs;
    observer_sim_ctx obs_ctx;
    double tau_applied[WAM_DOF];
} sim_backend;

static int sim_read(hw_backend *hw, double t, hw_state *out)
{
    (void)t;
    sim_backend *b = hw->impl;
    sim_get_state(b->w, out->q, out->qd);
    memcpy(out->tau_meas, b->tau_applied, sizeof b->tau_applied);
    return HW_OK;
}

static int sim_write(hw_backend *hw, const double tau[WAM_DOF], int torque_enabled)
{
    sim_backend *b = hw->impl;
    for (int j = 0; j < WAM_DOF; j++) b->tau_applied[j] = torque_enabled ? tau[j] : 0.0;
    if (sim_step(b->w, b->tau_applied) != 0) {
        snprintf(hw->reason, sizeof hw->reason, "plant state became non-finite (sim_step)");
        return HW_ERROR;
    }
    return HW_OK;
}

static int sim_begin(hw_backend *hw, const double q_start[WAM_DOF], uint64_t noise_seed)
{
    sim_backend *b = hw->impl;
    memset(b->tau_applied, 0, sizeof b->tau_applied);
    if (sim_reset(b->w, q_start, noise_seed) != 0) {
        snprintf(hw->reason, sizeof hw->reason, "sim_reset at q_start failed");
        return HW_ERROR;
    }
    observer_sim_begin(&b->obs_ctx, noise_seed);
    return HW_OK;
}

static int sim_safety(hw_backend *hw, char *reason, size_t n)
{
    (void)hw;
    if (n) reason[0] = '\0';
    return HW_OK;
}

static void sim_destroy_backend(hw_backend *hw)
{
    if (!hw) return;
    sim_backend *b = hw->impl;
    sim_destroy(b->w);
    free(b);
}

hw_backend *backend_sim_create(const wam_robot_params *robot, const wam_tool_params *tool,
                               const wam_task_params *task, double dt,
                               rollout_observer **observer, char *err, size_t n)
{
    if (observer) *observer = NULL;
    sim_backend *b = calloc(1, sizeof *b);
    if (!b) { snprintf(err, n, "backend sim: out of memory"); return NULL; }
    char why[256] = "";
    b->w = sim_create(robot, tool && tool->present ? tool : NULL, task, dt, why, sizeof why);
    if (!b->w) {
        snprintf(err, n, "backend sim: %s", why);
        free(b);
        return NULL;
    }
    /* The config's home (the zero-calibration rest pose) lies past the soft range
     * and q4 = 3.13 even past the 3.1 stop, where the simulated stop would kick the
     * arm: the plant starts at home moved into the soft range instead, START_MARGIN
     * inside it so that holding there never grazes a limit. */
    const double START_MARGIN = 0.05;   /* rad */
    double q0[WAM_DOF];
    for (int j = 0; j < WAM_DOF; j++) {
        q0[j] = robot->home_q[j];
        if (q0[j] < robot->soft_pos_min[j] + START_MARGIN) q0[j] = robot->soft_pos_min[j] + START_MARGIN;
        if (q0[j] > robot->soft_pos_max[j] - START_MARGIN) q0[j] = robot->soft_pos_max[j] - START_MARGIN;
    }
    if (sim_reset(b->w, q0, 0) != 0) {
        snprintf(err, n, "backend sim: sim_reset at the home pose failed");
        sim_destroy(b->w);
        free(b);
        return NULL;
    }
    hw_backend *hw = &b->base;
    hw->kind = &hw_backend_sim_kind;
    hw->name = "sim";
    hw->flags = HW_LOCKSTEP;
    hw->read = sim_read;
    hw->write = sim_write;
    hw->rollout_begin = sim_begin;
    hw->safety_ok = sim_safety;
    hw->destroy = sim_destroy_backend;
    hw->impl = b;
    observer_sim_init(&b->obs, &b->obs_ctx, b->w, task);
    if (observer) *observer = &b->obs;
    return hw;
}

/* sim:// (no target, no options). */
static hw_backend *sim_open(const hw_url *url, const hw_backend_config *c,
                            rollout_observer **observer, char *err, size_t n)
{
    (void)url;
    return backend_sim_create(c->robot, c->tool, c->task, c->dt, observer, err, n);
}

const hw_backend_kind hw_backend_sim_kind = {
    .scheme = "sim",
    .usage = "sim://",
    .needs_target = 0,
    .options = NULL,
    .open = sim_open,
};
