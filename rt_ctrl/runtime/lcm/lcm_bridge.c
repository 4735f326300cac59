/* SPDX-License-Identifier: MIT */
/* lcm_bridge.c - LCM receive/validate/queue and the hand-off to and from the RT
 * thread; what goes out is lcm_publish.c. */
#include "runtime/lcm/lcm_bridge.h"
#include "runtime/lcm/lcm_publish.h"

#include <errno.h>
#include <inttypes.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>
#include <sys/random.h>

#include "wamlcm_controller_command_t.h"
#include "wamlcm_controller_status_t.h"
#include "wamlcm_policy_sample_t.h"
#include "runtime/wire/command_check.h"
#include "runtime/lcm/rx_drops.h"
#include "wam_channels.h"
#include "runtime/wire/command_intake.h"
#include "runtime/wire/sample_wire.h"
#include "runtime/serve/estimate_wire.h"

#define DEFAULT_URL "udpm://239.255.76.67:7667?ttl=0"
#define STATUS_PERIOD 0.1   /* s */
#define MALFORMED_LOG_PERIOD 1.0   /* s: at most one line per channel (rate_log.h) */

/* The fault reason buffer holds what the status's cap allows (lcmtypes/controller_status_t.lcm). */
_Static_assert(BRIDGE_REASON_LEN == WAMLCM_CONTROLLER_STATUS_T_FAULT_REASON_MAX + 1, "fault_reason cap");
#define LOG_LINES_MAX 20        /* stderr lines about dropped (unauthenticated) packets and refused commands */

/* A log line about a dropped packet or a refused command: the first LOG_LINES_MAX, then
 * one saying the rest are only counted (a flood must not flood stderr). */
static int may_log(lcm_bridge *b)
{
    if (b->logged > LOG_LINES_MAX) return 0;
    if (++b->logged > LOG_LINES_MAX) {
        fprintf(stderr, "rt_ctrl: further dropped packets and refused commands are counted in the status, "
                        "not logged\n");
        return 0;
    }
    return 1;
}

/* The LCM bytes of a packet in: without a key all of it; with one, verified and without
 * its trailer. 0 and *len, or -1: dropped and counted (auth_dropped). */
static int rx_open(lcm_bridge *b, const lcm_recv_buf_t *rbuf, const char *channel, size_t *len)
{
    int rc = msg_auth_open(b->auth, channel, rbuf->data, rbuf->data_size, bridge_utime(), len);
    if (rc == MSG_AUTH_OK) return 0;
    b->auth_dropped++;
    if (may_log(b))
        fprintf(stderr, "rt_ctrl: packet on %s dropped: not authenticated (%s, %u bytes)\n", channel,
                msg_auth_rc_name(rc), (unsigned)rbuf->data_size);
    return -1;
}

static int same_id(const job_id *a, const job_id *b)
{
    return a->sample_id == b->sample_id && a->attempt == b->attempt
           && strcmp(a->session, b->session) == 0;
}

static void reject_id(lcm_bridge *b, const job_id *id, const char *reason)
{
    b->rejected++;
    if (b->verbose)
        fprintf(stderr, "rt_ctrl: sample %" PRId64 " rejected: %s\n", id->sample_id, reason);
    bridge_publish_result(b, id, JOB_REJECTED, reason, NULL);
}

static int is_duplicate(const lcm_bridge *b, const job_id *id)
{
    for (int i = 0; i < RT_MAX_INFLIGHT; i++)
        if (b->inflight[i].active && same_id(&b->inflight[i].id, id)) return 1;
    for (int i = 0; i < b->n_recent; i++)
        if (same_id(&b->recent[i], id)) return 1;
    return 0;
}

/* Raw handler: the packet is bound-checked (sample_wire.h) before any decoder runs.
 * Every packet ends in exactly one of: dropped and counted (ids unreadable, or
 * older than BRIDGE_SHED_AGE), ignored as a duplicate, one REJECTED result
 * (malformed, busy, invalid), or queued (its result comes from the RT thread). */
static void on_sample_raw(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    lcm_bridge *b = user;
    size_t len;
    if (rx_open(b, rbuf, channel, &len) != 0) return;
    char reason[BRIDGE_REASON_LEN];
    job_id id;
    int rc = sample_wire_check(rbuf->data, len, &id, reason, sizeof reason);
    if (rc != SAMPLE_WIRE_OK) {
        b->malformed_samples++;
        rate_log_note(&b->log_sample, stderr, rt_now(), reason);
    }
    if (rc == SAMPLE_WIRE_DROP) {
        b->dropped++;
        return;
    }
    /* A backlog this old (a flood) is shed, counted, so the queue drains fast. */
    if (rbuf->recv_utime > 0 && bridge_utime() - rbuf->recv_utime > BRIDGE_SHED_AGE_US) {
        b->dropped++;
        b->shed++;
        return;
    }
    if (rc == SAMPLE_WIRE_REJECT) {
        reject_id(b, &id, reason);
        return;
    }
    if (is_duplicate(b, &id)) {
        b->duplicates++;
        if (b->verbose)
            fprintf(stderr, "rt_ctrl: duplicate sample %" PRId64 " attempt %d ignored\n",
                    id.sample_id, id.attempt);
        return;
    }
    /* Busy before validation: under a flood every answer stays cheap. */
    int slot = -1;
    for (int i = 0; i < RT_MAX_INFLIGHT; i++)
        if (!b->inflight[i].active) { slot = i; break; }
    if (slot < 0) {
        snprintf(reason, sizeof reason, "busy: queue full, %d samples in flight (limit %d)",
                 bridge_n_inflight(b), RT_MAX_INFLIGHT);
        reject_id(b, &id, reason);
        return;
    }
    ctrl_job *job = &b->scratch_job;   /* large (weights): preallocated */
    if (validate_packet(&b->vctx, rbuf->data, len, job, &id, reason,
                        sizeof reason) != SAMPLE_WIRE_OK) {
        reject_id(b, &id, reason);
        return;
    }
    if (spsc_push(&b->rt->jobs, job) != 0) {
        snprintf(reason, sizeof reason, "busy: queue full, %d samples in flight (limit %d)",
                 bridge_n_inflight(b), RT_MAX_INFLIGHT);
        reject_id(b, &id, reason);
        return;
    }
    b->inflight[slot].id = job->id;
    b->inflight[slot].active = 1;
    b->accepted++;
    bridge_publish_status(b);   /* busy changes now, not at the next heartbeat */
}

static void retire(lcm_bridge *b, const job_id *id)
{
    for (int i = 0; i < RT_MAX_INFLIGHT; i++)
        if (b->inflight[i].active && same_id(&b->inflight[i].id, id)) {
            b->inflight[i].active = 0;
            break;
        }
    b->recent[b->recent_head] = *id;
    b->recent_head = (b->recent_head + 1) % BRIDGE_RECENT;
    if (b->n_recent < BRIDGE_RECENT) b->n_recent++;
    b->finished++;
}

static void handle_result(lcm_bridge *b, const ctrl_result *r)
{
    char reason[BRIDGE_REASON_LEN + 64] = "";
    char fault[BRIDGE_REASON_LEN];
    fault_format(&r->fault, fault, sizeof fault);
    if (r->status == JOB_FAULT && r->abort_why == ABORT_IN_FAULT)
        snprintf(reason, sizeof reason, "controller in fault (latched; reactivate or restart): %s", fault);
    else if (r->status == JOB_FAULT)
        snprintf(reason, sizeof reason, "%s", fault);
    else if (r->status == JOB_ABORTED && r->abort_why == ABORT_NO_ESTIMATE)
        snprintf(reason, sizeof reason, "no serve estimate by estimate_deadline (fallback abort)");
    else if (r->status == JOB_ABORTED && r->abort_why == ABORT_ADAPTED_REJECTED)
        snprintf(reason, sizeof reason, "the strike adapted to the serve estimate failed validation (fallback abort)");
    else if (r->status == JOB_ABORTED)
        snprintf(reason, sizeof reason, "controller shutting down");
    if (r->context_status == JOB_CONTEXT_APPLIED) b->estimates_applied++;
    else if (r->context_status != JOB_CONTEXT_NONE) b->context_fallbacks++;
    bridge_publish_trace(b, &r->id);
    if (r->status != JOB_OK || b->publish_ok)
        bridge_publish_result(b, &r->id, r->status, reason, r);
    retire(b, &r->id);
    bridge_publish_status(b);
}

/* WAM_COMMAND_<id>: an operator's command. Authenticated (with a key), then checked
 * before any decoder and judged (command_intake.h, command_check.h): done, or refused
 * and counted in commands_refused, never queued. A malformed one is also counted in
 * malformed_commands and logged at most once a second; another controller's is refused
 * without a line; the other refusals get a line on stderr (capped). */
static void on_command(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    lcm_bridge *b = user;
    size_t len;
    if (rx_open(b, rbuf, channel, &len) != 0) return;
    command_ctx ctx = { .controller_id = b->controller_id, .instance = b->instance,
                        .command_seq = b->command_seq, .capabilities = b->capabilities,
                        .now_us = bridge_utime() };
    char reason[BRIDGE_REASON_LEN];
    int64_t seq = 0;
    int v = command_intake(rbuf->data, len, &ctx, &seq, reason, sizeof reason);
    if (v == COMMAND_DO) {
        b->command_seq++;
        fprintf(stderr, "rt_ctrl: command %" PRId64 " (reactivate) accepted\n", seq);
        atomic_store(&b->rt->reactivate_req, 1);   /* done by the RT thread between cycles */
        bridge_publish_status(b);                          /* the new command_seq at once */
        return;
    }
    b->commands_refused++;
    if (v == COMMAND_MALFORMED) {
        b->malformed_commands++;
        rate_log_note(&b->log_command, stderr, rt_now(), reason);
    } else if (v != COMMAND_NOT_OURS && may_log(b)) {
        fprintf(stderr, "rt_ctrl: command refused: %s\n", reason);
    }
}

/* WAM_SERVE_<id>: a serve estimate, checked (estimate_wire.h) and queued for the RT
 * thread, which matches it to its current sample. Refused ones are counted
 * (estimates_ignored) and logged at most once a second; this controller's own
 * publications (the sim's camera, for logging) come back here and are skipped. */
static void on_estimate(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    lcm_bridge *b = user;
    size_t len;
    if (rx_open(b, rbuf, channel, &len) != 0) return;
    char reason[BRIDGE_REASON_LEN];
    serve_estimate e;
    if (estimate_wire_check(rbuf->data, len, &e, reason, sizeof reason) != 0) {
        b->estimates_ignored++;
        rate_log_note(&b->log_serve, stderr, rt_now(), reason);
        return;
    }
    for (int i = 0; i < BRIDGE_OWN_ESTIMATES; i++)
        if (b->own_est[i].sample_id == e.sample_id && b->own_est[i].t_obs == e.t_obs && e.t_obs > 0.0) return;
    if (spsc_push(&b->rt->estimates_in, &e) != 0) b->estimates_ignored++;
}

static void drain(lcm_bridge *b)
{
    rt_event *ev = &b->scratch_ev;
    while (spsc_pop(&b->rt->events, ev) == 0) {
        if (ev->type == RT_EV_FAULT) {
            fault_format(&ev->fault, b->fault_reason, sizeof b->fault_reason);
            fprintf(stderr, "rt_ctrl: fault: %s\n", b->fault_reason);
        } else if (ev->type == RT_EV_RESULT) {
            handle_result(b, &ev->result);
        } else if (ev->type == RT_EV_REACTIVATE) {
            if (ev->ok) {
                b->reactivations++;
                fprintf(stderr, "rt_ctrl: reactivated: fault cleared (was: %s)\n", b->fault_reason);
                b->fault_reason[0] = '\0';
            } else {
                b->commands_refused++;
                fprintf(stderr, "rt_ctrl: reactivate failed: %s\n", ev->reason);
            }
            bridge_publish_status(b);
        }
    }
    rt_telem s;
    while (spsc_pop(&b->rt->telem, &s) == 0) bridge_publish_state(b, &s);
    serve_estimate e;
    while (spsc_pop(&b->rt->estimates_out, &e) == 0) bridge_publish_estimate(b, &e);
}

int bridge_init(lcm_bridge *b, const char *url, rt_loop *rt, const validate_ctx *v,
                const char *controller_id, const char *backend_name,
                long max_rollouts, char *err, size_t n)
{
    memset(b, 0, sizeof *b);
    static const msg_auth no_key;   /* all zero: disabled */
    b->auth = &no_key;
    uint64_t inst = 0;
    if (getrandom(&inst, sizeof inst, 0) != (ssize_t)sizeof inst) {
        snprintf(err, n, "getrandom: %s (the controller instance)", strerror(errno));
        return -1;
    }
    b->instance = (int64_t)(inst & INT64_MAX);
    if (!url || !*url) url = getenv("LCM_DEFAULT_URL");
    if (!url || !*url) url = DEFAULT_URL;
    b->lcm = lcm_create(url);
    if (!b->lcm) {
        snprintf(err, n, "lcm_create(%s) failed (is there a multicast route? see "
                 "scripts/netns_run.sh)", url);
        return -1;
    }
    b->rt = rt;
    b->vctx = *v;
    b->controller_id = controller_id;
    b->backend_name = backend_name;
    b->max_rollouts = max_rollouts;
    b->publish_ok = 1;
    snprintf(b->ch_sample, sizeof b->ch_sample, WAM_CH_SAMPLE_PREFIX "%s", controller_id);
    snprintf(b->ch_state, sizeof b->ch_state, WAM_CH_STATE_PREFIX "%s", controller_id);
    snprintf(b->ch_command, sizeof b->ch_command, WAM_CH_COMMAND_PREFIX "%s", controller_id);
    snprintf(b->ch_trace, sizeof b->ch_trace, WAM_CH_TRACE_PREFIX "%s", controller_id);
    snprintf(b->ch_serve, sizeof b->ch_serve, WAM_CH_SERVE_PREFIX "%s", controller_id);
    snprintf(b->what_serve, sizeof b->what_serve, "%s: refused estimate", b->ch_serve);
    rate_log_init(&b->log_serve, b->what_serve, MALFORMED_LOG_PERIOD);
    for (int i = 0; i < BRIDGE_OWN_ESTIMATES; i++) b->own_est[i].sample_id = -1;
    snprintf(b->what_sample, sizeof b->what_sample, "%s: malformed packet", b->ch_sample);
    snprintf(b->what_command, sizeof b->what_command, "%s: malformed packet", b->ch_command);
    rate_log_init(&b->log_sample, b->what_sample, MALFORMED_LOG_PERIOD);
    rate_log_init(&b->log_command, b->what_command, MALFORMED_LOG_PERIOD);
    b->sub = lcm_subscribe(b->lcm, b->ch_sample, on_sample_raw, b);
    /* Unbounded: LCM's default (30) drops a burst silently. A flood is shed by age
     * in on_sample_raw instead, which is counted. */
    if (b->sub) lcm_subscription_set_queue_capacity(b->sub, 0);
    if (!b->sub) {
        snprintf(err, n, "lcm subscribe %s failed", b->ch_sample);
        lcm_destroy(b->lcm);
        b->lcm = NULL;
        return -1;
    }
    b->sub_serve = lcm_subscribe(b->lcm, b->ch_serve, on_estimate, b);
    b->sub_command = lcm_subscribe(b->lcm, b->ch_command, on_command, b);
    if (!b->sub_command || !b->sub_serve) {
        snprintf(err, n, "lcm subscribe %s or %s failed", b->ch_command, b->ch_serve);
        if (b->sub_command) lcm_unsubscribe(b->lcm, b->sub_command);
        if (b->sub_serve) lcm_unsubscribe(b->lcm, b->sub_serve);
        lcm_unsubscribe(b->lcm, b->sub);
        lcm_destroy(b->lcm);
        b->lcm = NULL;
        return -1;
    }
    return 0;
}

int bridge_run(lcm_bridge *b, volatile sig_atomic_t *stop)
{
    while (!*stop) {
        int r = lcm_handle_timeout(b->lcm, 5);
        if (r < 0) {
            if (*stop) break;             /* a signal interrupted the wait */
            if (errno == EINTR) continue;
            fprintf(stderr, "rt_ctrl: lcm_handle_timeout failed: %s\n", strerror(errno));
            return -1;
        }
        drain(b);
        double now = rt_now();
        if (now - b->last_status >= STATUS_PERIOD) {
            long d = rx_drops_read(&b->rx);
            if (d >= 0) b->rx_dropped = d;
            bridge_publish_status(b);
            b->last_status = now;
        }
        if (b->max_rollouts > 0 && b->finished >= b->max_rollouts) break;
    }
    return 0;
}

void bridge_finish(lcm_bridge *b)
{
    drain(b);
    /* The RT thread is gone: this thread may now consume the jobs ring too. */
    while (spsc_pop(&b->rt->jobs, &b->scratch_job) == 0) {
        ctrl_result r;
        memset(&r, 0, sizeof r);
        r.id = b->scratch_job.id;
        r.status = JOB_ABORTED;
        r.abort_why = ABORT_SHUTDOWN;
        handle_result(b, &r);
    }
    bridge_publish_status(b);
}

void bridge_destroy(lcm_bridge *b)
{
    if (!b->lcm) return;
    if (b->sub) lcm_unsubscribe(b->lcm, b->sub);
    if (b->sub_command) lcm_unsubscribe(b->lcm, b->sub_command);
    if (b->sub_serve) lcm_unsubscribe(b->lcm, b->sub_serve);
    lcm_destroy(b->lcm);
    b->lcm = NULL;
    free(b->tx);
    b->tx = NULL;
    b->tx_cap = 0;
}
