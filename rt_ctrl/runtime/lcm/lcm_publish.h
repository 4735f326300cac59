/* SPDX-License-Identifier: MIT */
/* lcm_publish.h - private to the LCM bridge: its outgoing messages (lcm_publish.c),
 * used by the receive side (lcm_bridge.c). Non-RT thread only. */
#ifndef RT_LCM_PUBLISH_H
#define RT_LCM_PUBLISH_H

#include <stdint.h>

#include "runtime/lcm/lcm_bridge.h"

/* Wall clock in µs (message utime, the auth trailer's time). */
int64_t bridge_utime(void);

/* Room for an encoded message of size bytes and its trailer in b->tx, or NULL. */
uint8_t *bridge_tx_buf(lcm_bridge *b, int size);
/* Publish the len encoded bytes in b->tx on channel, sealed with the lab key if any.
 * len < 0 (the encoder failed) or a sealing failure: -1. */
int bridge_tx_send(lcm_bridge *b, const char *channel, int len);

/* Jobs handed to the RT thread whose result has not come back. */
int bridge_n_inflight(const lcm_bridge *b);

/* A rollout_result_t for id (r: the controller's result, NULL for a rejection). */
void bridge_publish_result(lcm_bridge *b, const job_id *id, int status, const char *reason,
                           const ctrl_result *r);
/* The rollout's full-rate trace (rt_ctrl --trace), once, before its result. */
void bridge_publish_trace(lcm_bridge *b, const job_id *id);
void bridge_publish_status(lcm_bridge *b);
/* One telemetry record on WAM_STATE_<id>. */
void bridge_publish_state(lcm_bridge *b, const rt_telem *s);
/* serve_estimate_t on WAM_SERVE_<id> (the sim's vision model, for logging). */
void bridge_publish_estimate(lcm_bridge *b, const serve_estimate *e);

#endif
