/* SPDX-License-Identifier: MIT */
/* backends.c - the registry of hardware backends, chosen by a URL-like name
 * (backend.h, backend_url.h) as lcm_create chooses a provider. */
#include "hw/backends.h"

#include "hw/can/backend_can.h"
#include "hw/sim/backend_sim.h"

#include <stdio.h>
#include <string.h>

#include "wamlcm_controller_status_t.h"

static const hw_backend_kind *const registry[] = {
    &hw_backend_sim_kind,
    &hw_backend_can_kind,
};
#define N_KINDS (sizeof registry / sizeof registry[0])

static int takes_option(const hw_backend_kind *k, const char *key)
{
    for (const char *const *o = k->options; o && *o; o++)
        if (strcmp(*o, key) == 0) return 1;
    return 0;
}

const hw_backend_kind *hw_backend_lookup(const char *url, hw_url *out, char *err, size_t n)
{
    hw_url tmp, *up = out ? out : &tmp;
    hw_url u;
    if (hw_url_parse(url, &u, err, n) != 0) return NULL;
    const hw_backend_kind *k = NULL;
    for (size_t i = 0; i < N_KINDS; i++)
        if (strcmp(registry[i]->scheme, u.scheme) == 0) k = registry[i];
    if (!k) {
        char forms[256];
        hw_backend_usage(forms, sizeof forms);
        snprintf(err, n, "backend '%s': unknown scheme '%s' (known: %s)", url, u.scheme, forms);
        return NULL;
    }
    if (k->needs_target && !u.target[0]) {
        snprintf(err, n, "backend '%s': needs a target: %s", url, k->usage);
        return NULL;
    }
    if (!k->needs_target && u.target[0]) {
        snprintf(err, n, "backend '%s': takes no target ('%s'): %s", url, u.target, k->usage);
        return NULL;
    }
    for (int i = 0; i < u.n_opts; i++)
        if (!takes_option(k, u.opts[i].key)) {
            snprintf(err, n, "backend '%s': unknown option '%s': %s", url, u.opts[i].key, k->usage);
            return NULL;
        }
    *up = u;
    return k;
}

hw_backend *hw_backend_open(const char *url, const hw_backend_config *cfg,
                            rollout_observer **observer, char *err, size_t n)
{
    *observer = NULL;
    hw_url u;
    const hw_backend_kind *k = hw_backend_lookup(url, &u, err, n);
    return k ? k->open(&u, cfg, observer, err, n) : NULL;
}

void hw_backend_usage(char *buf, size_t n)
{
    size_t k = 0;
    if (n) buf[0] = '\0';
    for (size_t i = 0; i < N_KINDS && k < n; i++)
        k += (size_t)snprintf(buf + k, n - k, "%s%s", i ? ", " : "", registry[i]->usage);
}

int32_t hw_backend_capabilities(const hw_backend *hw, const rollout_observer *obs)
{
    int32_t caps = 0;
    if (hw->flags & HW_LOCKSTEP) caps |= WAMLCM_CONTROLLER_STATUS_T_CAP_LOCKSTEP;
    if (hw->rollout_begin) caps |= WAMLCM_CONTROLLER_STATUS_T_CAP_RESET;
    if (obs) caps |= WAMLCM_CONTROLLER_STATUS_T_CAP_OUTCOME;
    if (hw->flags & HW_SAFE_TORQUE_OFF) caps |= WAMLCM_CONTROLLER_STATUS_T_CAP_SAFE_TORQUE_OFF;
    if (hw->reactivate) caps |= WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE;
    return caps;
}
