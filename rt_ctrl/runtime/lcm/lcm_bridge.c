/* SPDX-License-Identifier: MIT */
/* lcm_bridge.c - LCM receive/validate/queue, result/status/state publishing. */
#include "runtime/lcm/lcm_bridge.h"

#include <errno.h>
#include <inttypes.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>
#include <sys/random.h>
#include <sys/time.h>

#include "wamlcm_arm_state_t.h"
#include "wamlcm_controller_command_t.h"
#include "wamlcm_controller_status_t.h"
#include "wamlcm_policy_sample_t.h"
#include "wamlcm_rollout_result_t.h"
#include "wamlcm_rollout_trace_t.h"
#include "runtime/wire/command_check.h"
#include "runtime/lcm/rx_drops.h"
#include "wam_channels.h"
#include "runtime/wire/command_intake.h"
#include "runtime/wire/sample_wire.h"

#define DEFAULT_URL "udpm://239.255.76.67:7667?ttl=0"
#define STATUS_PERIOD 0.1   /* s */
#define MALFORMED_LOG_PERIOD 1.0   /* s: at most one line per channel (rate_log.h) */

/* The fault reason buffer holds what the status's cap allows (lcmtypes/controller_status_t.lcm). */
_Static_assert(BRIDGE_REASON_LEN == WAMLCM_CONTROLLER_STATUS_T_FAULT_REASON_MAX + 1, "fault_reason cap");
#define LOG_LINES_MAX 20        /* stderr lines about dropped (unauthenticated) packets and refused commands */

static int64_t utime_now(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
}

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

/* Room for an encoded message of size bytes and its trailer, or NULL. */
static uint8_t *tx_buf(lcm_bridge *b, int size)
{
    if (size < 0) return NULL;
    size_t need = (size_t)size + MSG_AUTH_TRAILER;
    if (need > b->tx_cap) {
        uint8_t *p = realloc(b->tx, need);
        if (!p) return NULL;
        b->tx = p;
        b->tx_cap = need;
    }
    return b->tx;
}

/* Publish the len encoded bytes in b->tx on channel, sealed with the lab key if any.
 * len < 0 (the encoder failed) or a sealing failure: -1. */
static int tx_send(lcm_bridge *b, const char *channel, int len)
{
    if (len < 0 || !b->tx) return -1;
    size_t n = msg_auth_seal(b->auth, channel, b->tx, (size_t)len, utime_now());
    if (n == 0 && len > 0) return -1;
    return lcm_publish(b->lcm, channel, b->tx, (unsigned int)n);
}

/* The LCM bytes of a packet in: without a key all of it; with one, verified and without
 * its trailer. 0 and *len, or -1: dropped and counted (auth_dropped). */
static int rx_open(lcm_bridge *b, const lcm_recv_buf_t *rbuf, const char *channel, size_t *len)
{
    int rc = msg_auth_open(b->auth, channel, rbuf->data, rbuf->data_size, utime_now(), len);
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

static void publish_status(lcm_bridge *b);

static void publish_result(lcm_bridge *b, const job_id *id, int status, const char *reason,
                           const ctrl_result *r)
{
    wamlcm_rollout_result_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime_now();
    m.session = (char *)id->session;
    m.iteration = id->iteration;
    m.sample_index = id->sample_index;
    m.sample_id = id->sample_id;
    m.attempt = id->attempt;
    memcpy(m.token, id->token, sizeof m.token);
    m.controller_id = (char *)b->controller_id;
    m.status = (int8_t)status;
    /* Within the cap of lcmtypes/rollout_result_t.lcm, or every receiver drops it. */
    char cut[WAMLCM_ROLLOUT_RESULT_T_REASON_MAX + 1];
    snprintf(cut, sizeof cut, "%s", reason ? reason : "");
    m.reason = cut;
    m.net_clearance = 0.0;
    if (r) {
        if (r->has_outcome) {
            const rollout_outcome *o = &r->outcome;
            m.hit = o->hit;
            m.cleared_net = o->cleared_net;
            m.landed_in = o->landed_in;
            m.returned = o->returned;
            m.landing_x = o->landing_x;
            m.landing_y = o->landing_y;
            m.net_clearance = o->net_clearance;
            m.min_racket_distance = o->min_racket_distance;
            m.reward = o->reward;
            m.impact_speed = o->impact_speed;
        }
        m.safety_events = r->safety_events;
        m.max_tracking_error = r->max_tracking_error;
        m.sim_time = r->sim_time;
        m.wall_time = r->wall_time;
    }
    int sz = wamlcm_rollout_result_t_encoded_size(&m);
    uint8_t *buf = tx_buf(b, sz);
    if (!buf || tx_send(b, WAM_CH_RESULT, wamlcm_rollout_result_t_encode(buf, 0, sz, &m)) != 0)
        fprintf(stderr, "rt_ctrl: lcm publish " WAM_CH_RESULT " failed (sample %" PRId64 ")\n",
                id->sample_id);
}

static void reject_id(lcm_bridge *b, const job_id *id, const char *reason)
{
    b->rejected++;
    if (b->verbose)
        fprintf(stderr, "rt_ctrl: sample %" PRId64 " rejected: %s\n", id->sample_id, reason);
    publish_result(b, id, JOB_REJECTED, reason, NULL);
}

static int n_inflight(const lcm_bridge *b)
{
    int k = 0;
    for (int i = 0; i < RT_MAX_INFLIGHT; i++) k += b->inflight[i].active;
    return k;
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
    if (rbuf->recv_utime > 0 && utime_now() - rbuf->recv_utime > BRIDGE_SHED_AGE_US) {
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
                 n_inflight(b), RT_MAX_INFLIGHT);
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
                 n_inflight(b), RT_MAX_INFLIGHT);
        reject_id(b, &id, reason);
        return;
    }
    b->inflight[slot].id = job->id;
    b->inflight[slot].active = 1;
    b->accepted++;
    publish_status(b);   /* busy changes now, not at the next heartbeat */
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

/* The rollout's full-rate trace (rt_ctrl --trace), once, before its result. */
static void publish_trace(lcm_bridge *b, const job_id *id)
{
    if (!b->rt->trace) return;
    rollout_trace *t = trace_ready(b->rt->trace, id);
    if (!t) return;
    wamlcm_rollout_trace_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime_now();
    m.session = (char *)id->session;
    m.iteration = id->iteration;
    m.sample_index = id->sample_index;
    m.sample_id = id->sample_id;
    m.attempt = id->attempt;
    m.controller_id = (char *)b->controller_id;
    m.status = (int8_t)t->status;
    m.dt = b->rt->trace->dt;
    m.truncated = t->truncated;
    m.has_scene = t->has_scene;
    m.n = (int32_t)t->n;
    m.t = t->t;
    m.mode = (int8_t *)t->mode;
    m.q = t->rows[0];
    m.qd = t->rows[1];
    m.q_des = t->rows[2];
    m.qd_des = t->rows[3];
    m.tau_cmd = t->rows[4];
    m.tau_meas = t->rows[5];
    m.racket_pos = t->rows[6];
    m.racket_vel = t->rows[7];
    m.racket_normal = t->rows[8];
    m.shuttle_pos = t->rows[9];
    m.hit = t->outcome.hit;
    m.contact_index = t->contact_index;
    m.returned = t->outcome.returned;
    m.landing_x = t->outcome.landing_x;
    m.landing_y = t->outcome.landing_y;
    int sz = wamlcm_rollout_trace_t_encoded_size(&m);
    uint8_t *buf = tx_buf(b, sz);
    if (!buf || tx_send(b, b->ch_trace, wamlcm_rollout_trace_t_encode(buf, 0, sz, &m)) != 0)
        fprintf(stderr, "rt_ctrl: lcm publish %s failed (sample %" PRId64 ", %ld samples)\n", b->ch_trace,
                id->sample_id, t->n);
    trace_release(t);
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
    else if (r->status == JOB_ABORTED)
        snprintf(reason, sizeof reason, "controller shutting down");
    publish_trace(b, &r->id);
    if (r->status != JOB_OK || b->publish_ok)
        publish_result(b, &r->id, r->status, reason, r);
    retire(b, &r->id);
    publish_status(b);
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
                        .now_us = utime_now() };
    char reason[BRIDGE_REASON_LEN];
    int64_t seq = 0;
    int v = command_intake(rbuf->data, len, &ctx, &seq, reason, sizeof reason);
    if (v == COMMAND_DO) {
        b->command_seq++;
        fprintf(stderr, "rt_ctrl: command %" PRId64 " (reactivate) accepted\n", seq);
        atomic_store(&b->rt->reactivate_req, 1);   /* done by the RT thread between cycles */
        publish_status(b);                          /* the new command_seq at once */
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
            publish_status(b);
        }
    }
    rt_telem s;
    while (spsc_pop(&b->rt->telem, &s) == 0) {
        wamlcm_arm_state_t m;
        m.utime = utime_now();
        m.controller_id = (char *)b->controller_id;
        m.t = s.t;
        m.mode = (int8_t)s.mode;
        memcpy(m.q, s.q, sizeof m.q);
        memcpy(m.qd, s.qd, sizeof m.qd);
        memcpy(m.q_des, s.q_des, sizeof m.q_des);
        memcpy(m.tau_cmd, s.tau_cmd, sizeof m.tau_cmd);
        memcpy(m.tau_meas, s.tau_meas, sizeof m.tau_meas);
        int sz = wamlcm_arm_state_t_encoded_size(&m);
        uint8_t *buf = tx_buf(b, sz);
        if (buf) tx_send(b, b->ch_state, wamlcm_arm_state_t_encode(buf, 0, sz, &m));
    }
}

static void publish_status(lcm_bridge *b)
{
    rt_loop *rt = b->rt;
    wamlcm_controller_status_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime_now();
    m.controller_id = (char *)b->controller_id;
    m.backend = (char *)b->backend_name;
    m.capabilities = b->capabilities;
    m.mode = (int8_t)atomic_load(&rt->mode);
    m.busy = n_inflight(b) > 0;
    m.current_sample_id = atomic_load(&rt->current_sample_id);
    m.fault_reason = m.mode == CTRL_FAULT ? b->fault_reason : (char *)"";
    m.cycles = atomic_load(&rt->cycles);
    m.overruns = atomic_load(&rt->overruns);
    m.rate_hz = rt->rate_hz;
    m.compute_median_us = stats_quantile_us(&rt->compute, 0.5);
    m.compute_p99_us = stats_quantile_us(&rt->compute, 0.99);
    if (rt->realtime) {
        m.wake_latency_median_us = stats_quantile_us(&rt->wake, 0.5);
        m.wake_latency_p99_us = stats_quantile_us(&rt->wake, 0.99);
        m.wake_latency_max_us = stats_max_us(&rt->wake);
    }
    m.rollouts_done = atomic_load(&rt->rollouts_done);
    m.samples_rejected = b->rejected;
    m.samples_dropped = b->dropped;
    m.rx_dropped = b->rx_dropped;
    m.malformed_samples = b->malformed_samples;
    m.malformed_commands = b->malformed_commands;
    m.config_hash = b->config_hash;
    m.instance = b->instance;
    m.command_seq = b->command_seq;
    m.commands_refused = b->commands_refused;
    m.auth_dropped = b->auth_dropped;
    int sz = wamlcm_controller_status_t_encoded_size(&m);
    uint8_t *buf = tx_buf(b, sz);
    if (buf) tx_send(b, WAM_CH_STATUS, wamlcm_controller_status_t_encode(buf, 0, sz, &m));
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
    b->sub_command = lcm_subscribe(b->lcm, b->ch_command, on_command, b);
    if (!b->sub_command) {
        snprintf(err, n, "lcm subscribe %s failed", b->ch_command);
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
            publish_status(b);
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
    publish_status(b);
}

void bridge_destroy(lcm_bridge *b)
{
    if (!b->lcm) return;
    if (b->sub) lcm_unsubscribe(b->lcm, b->sub);
    if (b->sub_command) lcm_unsubscribe(b->lcm, b->sub_command);
    lcm_destroy(b->lcm);
    b->lcm = NULL;
    free(b->tx);
    b->tx = NULL;
    b->tx_cap = 0;
}
