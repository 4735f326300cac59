/* SPDX-License-Identifier: MIT */
/* backends.h - the backend registry (backends.c): every backend's registry entry,
 * opened by a URL-like name, and what a backend can do as capability bits. */
#ifndef RT_BACKENDS_H
#define RT_BACKENDS_H

#include "hw/api/backend.h"

/* Create the backend a URL-like name chooses (backend_url.h):
 *     sim://                      the ODE plant in lockstep
 *     can://IFNAME[?config=FILE]  the arm over SocketCAN; [can] keys from the robot
 *                                 file, then from FILE, which wins (docs/can.md)
 * *observer receives the backend's own rollout observer (sim), or NULL when the
 * outcome is external (can); owned by the backend. Returns NULL with a message in
 * err if the name does not parse, names no registered backend, has a target or an
 * option the backend does not take, or the backend failed to start. */
hw_backend *hw_backend_open(const char *url, const hw_backend_config *cfg,
                            rollout_observer **observer, char *err, size_t n);

/* Check a name without opening anything: the registry entry it chooses, with the
 * parsed name in *out (may be NULL), or NULL with the same message hw_backend_open
 * would give. */
const hw_backend_kind *hw_backend_lookup(const char *url, hw_url *out, char *err, size_t n);

/* Write the registered names' forms, comma-separated ("sim://, can://IFNAME[...]"). */
void hw_backend_usage(char *buf, size_t n);

/* What hw (with its observer, may be NULL) can do, as controller_status_t CAP_*
 * bits, so that nothing downstream decides by the backend's name. */
int32_t hw_backend_capabilities(const hw_backend *hw, const rollout_observer *obs);

#endif
