/* SPDX-License-Identifier: MIT */
/* backend_url.h - the URL-like names that choose a hardware backend, the way
 * lcm_create chooses a provider:
 *
 *     SCHEME://[TARGET][?KEY=VALUE[&KEY=VALUE...]]
 *
 * SCHEME picks the backend in the registry (backends.c), TARGET is what it drives
 * (can: the SocketCAN interface), the options are the backend's own. Examples:
 *
 *     "sim://"                        -> scheme sim, no target, no options
 *     "can://can0"                    -> scheme can, target can0
 *     "can://vcan0?config=rig.toml"   -> scheme can, target vcan0, config=rig.toml
 *     "can0", "can://can0?config"     -> -1: no "://"; an option without '='
 *
 * hw_url_parse returns 0, or -1 with a message in err that quotes the name.
 * A key may appear once; values are not decoded (no %-escapes).
 */
#ifndef RT_BACKEND_URL_H
#define RT_BACKEND_URL_H

#include <stddef.h>

#define HW_URL_SCHEME_LEN 16
#define HW_URL_TARGET_LEN 64
#define HW_URL_KEY_LEN    32
#define HW_URL_VALUE_LEN  512
#define HW_URL_MAX_OPTS   4

typedef struct {
    char key[HW_URL_KEY_LEN];
    char value[HW_URL_VALUE_LEN];
} hw_url_opt;

typedef struct {
    char scheme[HW_URL_SCHEME_LEN];
    char target[HW_URL_TARGET_LEN];   /* "" when absent */
    int  n_opts;
    hw_url_opt opts[HW_URL_MAX_OPTS];
} hw_url;

int hw_url_parse(const char *s, hw_url *u, char *err, size_t n);

/* The value of option key, or NULL if absent. */
const char *hw_url_get(const hw_url *u, const char *key);

#endif
