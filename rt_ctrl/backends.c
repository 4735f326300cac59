/* SPDX-License-Identifier: MIT */
/* backends.c - the name -> constructor table of the hardware backends. */
#include "backend.h"

#include <stdio.h>
#include <string.h>

static hw_backend *open_sim(const hw_backend_config *c, rollout_observer **obs,
                            char *err, size_t n)
{
    return backend_sim_create(c->robot, c->tool, c->task, c->dt, obs, err, n);
}

/* The CAN backend: the Barrett pucks over SocketCAN (rt_ctrl/backend_can.c). */
static hw_backend *open_can(const hw_backend_config *c, rollout_observer **obs,
                            char *err, size_t n)
{
    *obs = NULL;   /* the outcome is external (vision system, HIL stand-in) */
    return backend_can_create(c->ifname, c->robot_path, c->robot, c->dt, err, n);
}

typedef struct {
    const char *name;
    hw_backend *(*open)(const hw_backend_config *c, rollout_observer **obs, char *err, size_t n);
} backend_entry;

static const backend_entry table[] = {
    { "sim", open_sim },
    { "can", open_can },
};

/* Known names that this build may lack, for a clearer error. */
static const char *const known[] = { "sim", "can" };

hw_backend *hw_backend_open(const char *name, const hw_backend_config *cfg,
                            rollout_observer **observer, char *err, size_t n)
{
    *observer = NULL;
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++)
        if (strcmp(table[i].name, name) == 0) return table[i].open(cfg, observer, err, n);
    char names[128];
    hw_backend_names(names, sizeof names);
    for (size_t i = 0; i < sizeof known / sizeof known[0]; i++)
        if (strcmp(known[i], name) == 0) {
            snprintf(err, n, "%s backend not available in this build (built in: %s)",
                     strcmp(name, "can") == 0 ? "CAN" : name, names);
            return NULL;
        }
    snprintf(err, n, "unknown backend '%s' (built in: %s)", name, names);
    return NULL;
}

void hw_backend_names(char *buf, size_t n)
{
    size_t k = 0;
    if (n) buf[0] = '\0';
    for (size_t i = 0; i < sizeof table / sizeof table[0] && k < n; i++)
        k += (size_t)snprintf(buf + k, n - k, "%s%s", i ? ", " : "", table[i].name);
}
