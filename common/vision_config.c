/* SPDX-License-Identifier: MIT */
/* vision_config.c - the task's optional [vision] table: the simulated camera that
 * estimates the serve (rt_ctrl/observer/vision_model.h; docs/tasks.md "Vision model").
 * Absent: no vision model (vision_enabled = 0). Present: every key is required. */
#include <string.h>

#include "config_check.h"
#include "wam_config.h"

#define TRY(x) do { if ((x)) return -1; } while (0)

int wam_vision_from_doc(const toml_doc *d, wam_task_params *t, char *err, size_t errlen)
{
    static const char *const keys[] = { "rate_hz", "latency_s", "position_sigma_m", "velocity",
                                        "min_frames", "fit_frames", NULL };
    TRY(toml_check_keys(d, "vision", keys, err, errlen));
    t->vision_enabled = 0;
    if (!toml_get(d, "vision", "rate_hz")) {
        for (int i = 1; keys[i]; i++)
            if (toml_get(d, "vision", keys[i]))
                return cfg_err(err, errlen, "%s: [vision] %s without rate_hz: the table needs every key",
                               toml_name(d), keys[i]);
        return 0;
    }
    char how[32];
    TRY(toml_get_number(d, "vision", "rate_hz", &t->vision_rate_hz, err, errlen));
    TRY(toml_get_number(d, "vision", "latency_s", &t->vision_latency_s, err, errlen));
    TRY(toml_get_number(d, "vision", "position_sigma_m", &t->vision_position_sigma_m, err, errlen));
    TRY(toml_get_string(d, "vision", "velocity", how, sizeof how, err, errlen));
    TRY(toml_get_int(d, "vision", "min_frames", &t->vision_min_frames, err, errlen));
    TRY(toml_get_int(d, "vision", "fit_frames", &t->vision_fit_frames, err, errlen));
    if (!strcmp(how, "difference")) t->vision_velocity_fit = 0;
    else if (!strcmp(how, "fit")) t->vision_velocity_fit = 1;
    else
        return cfg_err(err, errlen, "%s:%d: [vision] velocity = \"%s\": expected \"difference\" or \"fit\"",
                       toml_name(d), toml_get(d, "vision", "velocity")->line, how);
    TRY(cfg_in(d, "vision", "rate_hz", -1, t->vision_rate_hz, 1.0, 2000.0, err, errlen));
    TRY(cfg_in(d, "vision", "latency_s", -1, t->vision_latency_s, 0.0, 1.0, err, errlen));
    TRY(cfg_in(d, "vision", "position_sigma_m", -1, t->vision_position_sigma_m, 0.0, 1.0, err, errlen));
    /* 64 = VISION_FRAMES_MAX of rt_ctrl/observer/vision_model.h (its fixed buffers). */
    TRY(cfg_in(d, "vision", "min_frames", -1, (double)t->vision_min_frames, 2.0, 64.0, err, errlen));
    TRY(cfg_in(d, "vision", "fit_frames", -1, (double)t->vision_fit_frames, 2.0, 64.0, err, errlen));
    t->vision_enabled = 1;
    return 0;
}
