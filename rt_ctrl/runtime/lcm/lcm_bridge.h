/* SPDX-License-Identifier: MIT */
/* lcm_bridge.h - the non-RT thread: LCM in and out (docs/references.md, "LCM in a real-time program").
 *
 * Subscribes "WAM_SAMPLE_<id>" (policy_sample_t) with a raw handler. Each packet is, in order:
 *   0. bound-checked before decoding (sample_wire.h, the layout generated from
 *      lcmtypes/): unreadable ids -> dropped and counted (status samples_dropped);
 *      malformed with ids -> REJECTED; either counted in malformed_samples and
 *      logged at most once a second;
 *   1. ignored if the same (session, sample_id, attempt) is queued, running, or among
 *      the last BRIDGE_RECENT finished ones (a resend must not run or answer twice);
 *   2. rejected (rollout_result_t STATUS_REJECTED, reason naming field and limit) if
 *      RT_MAX_INFLIGHT samples are already in flight ("busy: queue full ...", checked
 *      first so a flood is answered cheaply) or validate_packet() refuses it;
 *   3. otherwise queued for the RT thread; it yields exactly one result (OK, FAULT or
 *      ABORTED on shutdown).
 * Publishes "WAM_RESULT" (rollout_result_t), "WAM_STATUS" (controller_status_t, 10 Hz
 * and at once whenever busy/free changes: after accepting a sample and after a result)
 * and "WAM_STATE_<id>" (arm_state_t, the RT thread's decimated telemetry, ~50 Hz).
 * Subscribes "WAM_COMMAND_<id>" (controller_command_t), checked before decoding
 * (command_intake.h; malformed: counted in malformed_commands, logged at most once a
 * second): COMMAND_REACTIVATE asks the
 * RT thread to clear a latched fault (ctrl_io_reactivate) on a backend with
 * CAP_REACTIVATE; the outcome is a line on stderr and a status at once. A command is
 * done only if it names this controller, its instance and its command_seq (both in
 * the status) and is fresh (command_check); each done command advances command_seq,
 * so the same command cannot be done twice.
 * With a lab key (auth->enabled, msg_auth.h) every packet in is verified and stripped
 * of its trailer before anything else reads it (unauthenticated: dropped, counted in
 * the status auth_dropped), and every message out is sealed.
 * All LCM calls happen on this one thread.
 */
#ifndef RT_LCM_BRIDGE_H
#define RT_LCM_BRIDGE_H

#include <signal.h>
#include <lcm/lcm.h>

#include "runtime/loop/loop.h"
#include "runtime/lcm/rate_log.h"
#include "runtime/wire/msg_auth.h"
#include "runtime/lcm/rx_drops.h"
#include "runtime/wire/validate.h"

#define BRIDGE_RECENT 64
#define BRIDGE_REASON_LEN 512
/* A sample that waited this long in LCM's queue (a flood) is dropped and counted
 * (samples_dropped) instead of answered: its sender has moved on, and shedding is
 * what keeps the unbounded queue from growing. */
#define BRIDGE_SHED_AGE_US 1000000

typedef struct {
    job_id id;
    int    active;
} bridge_slot;

/* The source of the estimates this controller publishes itself (the sim's camera). */
#define BRIDGE_SIM_SOURCE "rt_ctrl-sim-vision"
#define BRIDGE_OWN_ESTIMATES 16
typedef struct {
    int64_t sample_id;
    double  t_obs;
} bridge_own_estimate;

typedef struct {
    lcm_t       *lcm;
    rt_loop     *rt;
    validate_ctx vctx;
    const char  *controller_id;
    const char  *backend_name;
    long         max_rollouts;     /* 0: no limit */
    int          verbose;
    /* Publish OK rollout results (default 1). 0 for a backend without its own
     * shuttle outcome (can): the external observer (vision system, or the HIL
     * outcome stand-in) publishes the OK result with the outcome, so the learner
     * gets one result per sample; REJECTED / FAULT / ABORTED still come from here. */
    int          publish_ok;
    /* controller_status_t.capabilities (CAP_* bits); default 0, set by main. */
    int32_t      capabilities;
    /* controller_status_t.config_hash (common/config_hash.h); "" until main sets it. */
    char         config_hash[24];
    /* The lab key (msg_auth.h); msg_auth_none until main sets one. Not owned. */
    const msg_auth *auth;
    /* controller_status_t.instance: random, drawn by bridge_init. */
    int64_t      instance;
    int64_t      command_seq;      /* commands done so far (controller_status_t.command_seq) */
    long         auth_dropped;     /* packets in without a valid trailer (with a key) */
    long         logged;           /* stderr lines about dropped packets and commands (capped) */
    uint8_t     *tx;               /* encode buffer of the messages out (+ the trailer) */
    size_t       tx_cap;

    char ch_sample[96], ch_state[96], ch_command[96], ch_trace[96], ch_serve[96];
    void        *sub_serve;        /* WAM_SERVE_<id> */
    bridge_own_estimate own_est[BRIDGE_OWN_ESTIMATES];   /* the last published, to skip their echo */
    int          own_head;
    long         malformed_estimates;
    rate_log     log_serve;
    char         what_serve[128];
    bridge_slot  inflight[RT_MAX_INFLIGHT];
    job_id       recent[BRIDGE_RECENT];
    int          n_recent, recent_head;
    long         accepted, finished, rejected, duplicates;
    long         dropped;          /* unanswered sample packets: ids unreadable, or shed */
    long         shed;             /* of which shed by age */
    long         rx_dropped;       /* kernel receive-buffer drops at our LCM socket */
    rx_drops     rx;
    char         fault_reason[BRIDGE_REASON_LEN];
    double       last_status;
    void        *sub;
    void        *sub_command;      /* WAM_COMMAND_<id> */
    /* Serve estimates (controller_status_t estimates_applied, context_fallbacks,
     * estimates_ignored): from the results' context_status, and the intake's refusals. */
    long         estimates_applied, context_fallbacks, estimates_ignored;
    long         reactivations;    /* latched faults cleared by COMMAND_REACTIVATE */
    long         commands_refused; /* commands not done (not ours, unknown, cannot, failed, malformed) */
    /* Packets that failed their check before any decoder, per channel (status
     * malformed_samples / malformed_commands), each logged at most once a second. */
    long         malformed_samples, malformed_commands;
    rate_log     log_sample, log_command;
    char         what_sample[128], what_command[128];
    ctrl_job     scratch_job;      /* preallocated: a job is large (weights) */
    rt_event     scratch_ev;
} lcm_bridge;

/* Connect to url (NULL: LCM_DEFAULT_URL or the udpm default) and subscribe.
 * Returns 0 or -1 with err. */
int bridge_init(lcm_bridge *b, const char *url, rt_loop *rt, const validate_ctx *v,
                const char *controller_id, const char *backend_name,
                long max_rollouts, char *err, size_t n);

/* Serve until *stop is set (signal) or max_rollouts results of accepted samples have
 * been published. Returns 0, or -1 on an LCM error. */
int bridge_run(lcm_bridge *b, volatile sig_atomic_t *stop);

/* After rt_loop_stop: publish what the RT thread left (results, then ABORTED for any
 * sample still queued) and a last status. */
void bridge_finish(lcm_bridge *b);

void bridge_destroy(lcm_bridge *b);

#endif
