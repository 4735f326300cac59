/* fake_can_bus.h - the scripted fake CAN bus of the CAN backend's tests: a
 * virtual clock plus C models of pucks 1-7 and the safety board that answer the
 * host's frames the way docs/references.md describes; every frame the backend
 * sends is logged with its time. Header-only (static), like fake_backend.h.
 *
 * With in_order set the bus answers like can_mock in [can] lockstep: in the order
 * of the requests, lag_ns late.
 *
 * Fixture: fixture_init (healthy bus, the WAM's units, quick test settings; edit
 * fx.cfg or fx.b after it), fixture_active (start-up plus Shift-Idle/-Activate:
 * torque enabled), fixture_end. */
#ifndef FAKE_CAN_BUS_H
#define FAKE_CAN_BUS_H

#include <stdlib.h>
#include <string.h>
#include <linux/can/error.h>

#include "hw/can/backend_can.h"
#include "hw/can/can_config.h"
#include "check.h"
#include "hw/can/bus/wam_can.h"

#define MS 1000000LL
#define US 1000LL
#define DT 0.002
#define MAXQ 1024
#define MAXLOG 40000
#define ALL_PUCKS_MASK 0x7Fu

typedef struct { int64_t t; struct can_frame f; int err; } qent;

typedef struct {
    int64_t now;
    qent q[MAXQ];
    int qn;
    struct { int64_t t; struct can_frame f; } log[MAXLOG];
    int nlog;

    /* nodes 1..7 motor, 10 safety */
    int present[11], stat[11], vers[11];
    int32_t cts[8], ipnm[8], grp[8][3], pidx[8], mode[8], pos[8];
    int16_t torque[8];          /* last packed torque per puck (by PIDX) */
    int torque_frames;
    int safety_mode, zero, ifault, tl1, tl2;
    uint32_t pen;
    int safety_silent;          /* safety board ignores GETs */
    unsigned drop_mask;         /* pucks that do not answer GET P */
    unsigned late_mask;         /* pucks that answer GET P late */
    int64_t late_ns;
    int64_t reply_ns;           /* per reply on the bus */
    int set_p_count;
    unsigned hold_mask;         /* pucks whose every reply waits for the next GET P */
    struct can_frame held[64];
    int nheld;
    /* A simulated bus (can_mock): every frame is answered in the order it was sent,
     * lag_ns late (a slow host), never one node's reply before an earlier request's. */
    int in_order;
    int64_t lag_ns;
    int64_t last_t;
} fakebus;

static void push(fakebus *b, int64_t t, const struct can_frame *f, int err)
{
    if (b->qn >= MAXQ) return;
    if (b->in_order) {
        t += b->lag_ns;
        if (t < b->last_t) t = b->last_t;
        b->last_t = t;
    }
    int i = b->qn++;
    while (i > 0 && b->q[i - 1].t > t) { b->q[i] = b->q[i - 1]; i--; }
    b->q[i] = (qent){ t, *f, err };
}

static void reply_prop(fakebus *b, int node, int prop, int32_t v, int wide, int64_t t)
{
    struct can_frame f;
    wam_can_encode_set(&f, wam_can_id_reply(node, WAM_CAN_GRP_PROPERTY), prop, v, wide ? 4 : 2);
    if (node >= 1 && node <= 7 && (b->hold_mask & (1u << (node - 1)))) {
        if (b->nheld < 64) b->held[b->nheld++] = f;
        return;
    }
    push(b, t, &f, 0);
}

static void motor_get(fakebus *b, int p, int prop)
{
    int64_t t = b->now + b->reply_ns;
    if (b->stat[p] == WAM_STAT_RESET && prop != WAM_PROP_STAT && prop != WAM_PROP_VERS) return;
    switch (prop) {
    case WAM_PROP_STAT: reply_prop(b, p, prop, b->stat[p], 0, t); break;
    case WAM_PROP_VERS: reply_prop(b, p, prop, b->vers[p], 0, t); break;
    case 8:  reply_prop(b, p, prop, b->mode[p], 0, t); break;
    case 68: reply_prop(b, p, prop, b->cts[p], 1, t); break;
    case 86: reply_prop(b, p, prop, b->ipnm[p], 0, t); break;
    case 26: case 27: case 28: reply_prop(b, p, prop, b->grp[p][prop - 26], 0, t); break;
    case 70: reply_prop(b, p, prop, b->pidx[p], 0, t); break;
    case 48: reply_prop(b, p, prop, b->pos[p], 1, t); break;
    default: break;
    }
}

static void safety_get(fakebus *b, int prop)
{
    int64_t t = b->now + b->reply_ns;
    if (b->safety_silent) return;
    if (b->stat[10] == WAM_STAT_RESET && prop != WAM_PROP_STAT && prop != WAM_PROP_VERS) return;
    switch (prop) {
    case WAM_PROP_STAT: reply_prop(b, 10, prop, b->stat[10], 0, t); break;
    case WAM_PROP_VERS: reply_prop(b, 10, prop, b->vers[10], 0, t); break;
    case 8:  reply_prop(b, 10, prop, b->safety_mode, 0, t); break;
    case 42: reply_prop(b, 10, prop, b->zero, 0, t); break;
    case 43: reply_prop(b, 10, prop, (int32_t)b->pen, 1, t); break;
    default: break;
    }
}

static int f_send(void *ctx, const struct can_frame *f, int64_t timeout_ns)
{
    (void)timeout_ns;
    fakebus *b = ctx;
    if (b->nlog < MAXLOG) { b->log[b->nlog].t = b->now; b->log[b->nlog].f = *f; b->nlog++; }
    wam_can_id_fields id;
    if (wam_can_id_parse(f->can_id, &id) != 0 || f->len < 1) return CAN_SOCK_OK;
    int set = f->data[0] & 0x80, prop = f->data[0] & 0x7F;
    int32_t v = 0;
    if (set) wam_can_parse_property(f, prop, NULL, &v);
    if (!id.is_group) {
        int n = id.to;
        if (n > 10 || !b->present[n]) return CAN_SOCK_OK;
        if (!set) { if (n == 10) safety_get(b, prop); else motor_get(b, n, prop); return CAN_SOCK_OK; }
        if (prop == WAM_PROP_STAT) { b->stat[n] = v; return CAN_SOCK_OK; }
        if (n == 10) {
            if (prop == 42) b->zero = v;
            if (prop == 55) b->ifault = v;
            if (prop == 47) b->tl1 = v;
            if (prop == 48) b->tl2 = v;
        } else {
            if (prop >= 26 && prop <= 28) b->grp[n][prop - 26] = v;
            if (prop == 70) b->pidx[n] = v;
            if (prop == 48) { b->pos[n] = v; b->set_p_count++; }
        }
        return CAN_SOCK_OK;
    }
    if (id.to == WAM_CAN_GRP_WAM && !set && prop == 48) {
        int k = 0;
        /* Held replies go out after this request's others, like can_mock's "delay". */
        struct can_frame rel[64];
        int nrel = b->nheld;
        memcpy(rel, b->held, sizeof(struct can_frame) * (size_t)nrel);
        b->nheld = 0;
        for (int p = 7; p >= 1; p--) {   /* any order: answer from puck 7 down */
            if (!b->present[p] || (b->drop_mask & (1u << (p - 1)))) continue;
            struct can_frame r = { .can_id = wam_can_id_reply(p, WAM_CAN_GRP_POSITION), .len = 3 };
            wam_can_pos22_encode(b->pos[p], r.data);
            int64_t t = b->now + b->reply_ns * (++k);
            if (b->late_mask & (1u << (p - 1))) t += b->late_ns;
            if (b->hold_mask & (1u << (p - 1))) { if (b->nheld < 64) b->held[b->nheld++] = r; continue; }
            push(b, t, &r, 0);
        }
        for (int i = 0; i < nrel; i++) push(b, b->now + b->reply_ns * (++k), &rel[i], 0);
    } else if (id.to == WAM_CAN_GRP_WAM && set && prop == 8) {
        for (int p = 1; p <= 7; p++) b->mode[p] = v;
    } else if ((id.to == 1 || id.to == 2) && f->len == 8) {
        int16_t vals[4];
        wam_can_decode_torques(f, NULL, vals);
        for (int p = (id.to == 1 ? 1 : 5); p <= (id.to == 1 ? 4 : 7); p++)
            if (b->pidx[p] >= 1 && b->pidx[p] <= 4) b->torque[p] = vals[b->pidx[p] - 1];
        b->torque_frames++;
    }
    return CAN_SOCK_OK;
}

static int f_recv(void *ctx, struct can_frame *f, int64_t timeout_ns)
{
    fakebus *b = ctx;
    if (b->qn > 0 && b->q[0].t <= b->now + timeout_ns) {
        if (b->q[0].t > b->now) b->now = b->q[0].t;
        *f = b->q[0].f;
        int err = b->q[0].err;
        memmove(&b->q[0], &b->q[1], sizeof(qent) * (size_t)(b->qn - 1));
        b->qn--;
        return err ? CAN_SOCK_ERRFRAME : CAN_SOCK_OK;
    }
    b->now += timeout_ns > 0 ? timeout_ns : 0;
    return CAN_SOCK_NODATA;
}

static int64_t f_now(void *ctx) { return ((fakebus *)ctx)->now; }
static void f_sleep(void *ctx, int64_t ns) { ((fakebus *)ctx)->now += ns; }

static can_transport fake_transport(fakebus *b)
{
    return (can_transport){ .ctx = b, .send = f_send, .recv = f_recv, .now_ns = f_now,
                            .sleep_ns = f_sleep, .last_errno = NULL };
}

static void fake_init(fakebus *b)
{
    memset(b, 0, sizeof *b);
    b->reply_ns = 75 * US;
    b->late_ns = 5 * MS;
    for (int p = 1; p <= 7; p++) {
        b->present[p] = 1; b->stat[p] = WAM_STAT_READY; b->vers[p] = 190;
        b->cts[p] = 4096;
        b->grp[p][0] = 0; b->grp[p][1] = p <= 4 ? 1 : 2; b->grp[p][2] = 4;
        b->pidx[p] = p <= 4 ? p : p - 4;
        b->mode[p] = WAM_MODE_IDLE;
    }
    const int32_t ip[8] = {0, 2700, 2562, 2562, 2700, 4961, 4961, 17900};
    memcpy(b->ipnm, ip, sizeof ip);
    b->present[10] = 1; b->stat[10] = WAM_STAT_READY; b->vers[10] = 64;
    b->safety_mode = WAM_SAFETY_IDLE; b->zero = 1;
    b->pen = 3u << 26 | 1u << 24 | 0x38u << 16 | 0x1249;  /* no button, idle, all safe */
}

/* The WAM's motor units, as config/wam7.toml's [can] gives them. */
static const double J2MP[WAM_DOF][WAM_DOF] = {
    {-42, 0, 0, 0, 0, 0, 0}, {0, 28.25, -16.8155, 0, 0, 0, 0}, {0, -28.25, -16.8155, 0, 0, 0, 0},
    {0, 0, 0, -18, 0, 0, 0}, {0, 0, 0, 0, 9.7, -9.7, 0}, {0, 0, 0, 0, 9.7, 9.7, 0},
    {0, 0, 0, 0, 0, 0, -14.93},
};
static const double IPNM[WAM_DOF] = {2700, 2562, 2562, 2700, 4961, 4961, 17900};
static const int CTS[WAM_DOF] = {4096, 4096, 4096, 4096, 4096, 4096, 4096};

static void robot_init(wam_robot_params *r)
{
    memset(r, 0, sizeof *r);
    static const double H[WAM_DOF] = {0, -2, 0, 3.13, 0, 0, 0};
    memcpy(r->home_q, H, sizeof H);
}

static void test_config(can_config *c)
{
    can_config_defaults(c);
    memcpy(c->j2mp, J2MP, sizeof J2MP);
    memcpy(c->ipnm, IPNM, sizeof IPNM);
    memcpy(c->cts, CTS, sizeof CTS);
    c->units = CAN_UNITS_ALL;
    c->quiet = 1;
    c->wake_wait = 0.2;     /* keep virtual time short; the logic is the same */
}

/* Put the fake arm at joint pose q. */
static void set_pose(fakebus *b, const wam_robot_params *r, const double q[WAM_DOF])
{
    (void)r;
    wam_can_xform x; char err[64];
    wam_can_xform_init(&x, J2MP, CTS, IPNM, err, sizeof err);
    int32_t c[WAM_DOF];
    wam_can_joint_to_counts(&x, q, c);
    for (int p = 1; p <= 7; p++) b->pos[p] = c[p - 1];
}

typedef struct { int rr, rw; int first_log; } cyc;

/* One control cycle: read, write, then sleep to the next period boundary. */
static cyc run_cycle(fakebus *b, hw_backend *hw, const double tau[WAM_DOF], int enabled)
{
    cyc c;
    int64_t start = b->now;
    c.first_log = b->nlog;
    hw_state s;
    c.rr = hw->read(hw, 0.0, &s);
    c.rw = hw->write(hw, tau, enabled);
    if (b->now < start + (int64_t)(DT * 1e9)) b->now = start + (int64_t)(DT * 1e9);
    return c;
}

static int count_ids(const fakebus *b, int from, uint32_t id)
{
    int n = 0;
    for (int i = from; i < b->nlog; i++) if (b->log[i].f.can_id == id) n++;
    return n;
}

static int count_torque(const fakebus *b, int from)
{
    return count_ids(b, from, 0x401) + count_ids(b, from, 0x402);
}

static hw_backend *make(fakebus *b, can_transport *t, const wam_robot_params *r,
                        const can_config *cfg, char *err, size_t n)
{
    *t = fake_transport(b);
    return backend_can_create_transport(t, "fake0", r, cfg, DT, err, n);
}

static hw_backend *ready(fakebus *b, can_transport *t, wam_robot_params *r, can_config *cfg)
{
    fake_init(b); robot_init(r);
    char err[256] = "";
    hw_backend *hw = make(b, t, r, cfg, err, sizeof err);
    CHECK(hw != NULL, "ready: %s", err);
    return hw;
}

static hw_backend *active(fakebus *b, can_transport *t, wam_robot_params *r, can_config *cfg)
{
    hw_backend *hw = ready(b, t, r, cfg);
    if (!hw) return NULL;
    double z[WAM_DOF] = {0};
    run_cycle(b, hw, z, 1);
    b->safety_mode = WAM_SAFETY_ACTIVE;
    for (int k = 0; k < 25; k++) run_cycle(b, hw, z, 1);
    backend_can_stats st;
    backend_can_get_stats(hw, &st);
    CHECK(st.torque_enabled && st.safety_mode == WAM_SAFETY_ACTIVE, "active");
    return hw;
}

typedef struct {
    fakebus *b;
    wam_robot_params r;
    can_config cfg;
    can_transport t;
} can_fixture;

static void fixture_init(can_fixture *fx)
{
    memset(fx, 0, sizeof *fx);
    fx->b = calloc(1, sizeof *fx->b);
    fake_init(fx->b);
    robot_init(&fx->r);
    test_config(&fx->cfg);
}

/* Start on the fixture's bus and activate (torque enabled); NULL on failure
 * (counted as a failed check). */
static hw_backend *fixture_active(can_fixture *fx)
{
    return active(fx->b, &fx->t, &fx->r, &fx->cfg);
}

static void fixture_end(can_fixture *fx, hw_backend *hw)
{
    hw_backend_destroy(hw);
    free(fx->b);
    fx->b = NULL;
}

#endif
