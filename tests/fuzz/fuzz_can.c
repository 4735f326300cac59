/* fuzz_can.c - libFuzzer target: the CAN reply path of rt_ctrl.
 *
 * The bytes are a list of 12-byte frame records:
 *   [0] flags: bit 0 error frame, bit 1 end of cycle, bit 2 also answer this
 *       cycle's GET P with 7 well-formed replies (counts from the data), bits 4-7
 *       arrival delay in 100 us steps
 *   [1..2] identifier, little-endian (11 bits; error class bits for error frames)
 *   [3] DLC (mod 9)   [4..11] data
 * Each record goes through the codec (rt_ctrl/hw/can/bus/wam_can.c: identifier, property
 * reply, 22-bit position, packed torques, pendant word). Then a CAN backend is
 * started against a well-behaved responder and the same records are delivered as
 * the bus traffic of up to 64 control cycles. Checked beyond the sanitizers: a
 * torque frame only ever goes out in a cycle whose read returned HW_OK. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <linux/can/error.h>

#include "hw/can/backend_can.h"
#include "hw/can/bus/wam_can.h"

#define REC 12
#define QMAX 256

typedef struct { int64_t t; struct can_frame f; int err; } ent;

typedef struct {
    int64_t now;
    ent q[QMAX];
    int qn;
    const uint8_t *data;
    size_t size, pos;
    int started;
    int torque_frames;
} bus;

static void push(bus *b, int64_t t, const struct can_frame *f, int err)
{
    if (b->qn >= QMAX) return;
    int i = b->qn++;
    while (i > 0 && b->q[i - 1].t > t) { b->q[i] = b->q[i - 1]; i--; }
    b->q[i] = (ent){ t, *f, err };
}

static void reply(bus *b, int node, int prop, int32_t v)
{
    struct can_frame f;
    wam_can_encode_set(&f, wam_can_id_reply(node, WAM_CAN_GRP_PROPERTY), prop, v, 4);
    push(b, b->now + 75000, &f, 0);
}

/* Start-up: answer like a healthy arm (READY, current firmware, groups set, zeroed,
 * safety IDLE). */
static void startup_answer(bus *b, const struct can_frame *f)
{
    wam_can_id_fields id;
    if (wam_can_id_parse(f->can_id, &id) || id.is_group || f->len != 1) return;
    int n = id.to, prop = f->data[0];
    if (n == WAM_CAN_SAFETY_ID) {
        int32_t v = prop == WAM_PROP_STAT ? 2 : prop == WAM_PROP_VERS ? 64 : prop == 42 ? 1
                  : prop == 8 ? WAM_SAFETY_IDLE : 0;
        reply(b, n, prop, v);
        return;
    }
    if (n < 1 || n > 7) return;
    int32_t v = 0;
    switch (prop) {
    case WAM_PROP_STAT: v = 2; break;
    case WAM_PROP_VERS: v = 190; break;
    case 68: v = 4096; break;
    case 86: v = 2700; break;
    case 26: v = 0; break;
    case 27: v = n <= 4 ? 1 : 2; break;
    case 28: v = 4; break;
    case 70: v = n <= 4 ? n : n - 4; break;
    default: break;
    }
    reply(b, n, prop, v);
}

static void deliver_cycle(bus *b)
{
    while (b->pos + REC <= b->size) {
        const uint8_t *r = b->data + b->pos;
        b->pos += REC;
        struct can_frame f;
        memset(&f, 0, sizeof f);
        uint32_t id = (uint32_t)r[1] | (uint32_t)r[2] << 8;
        int err = r[0] & 1;
        f.can_id = err ? (CAN_ERR_FLAG | (id & CAN_ERR_MASK)) : (id & CAN_SFF_MASK);
        f.len = (uint8_t)(r[3] % 9);
        memcpy(f.data, r + 4, 8);
        int64_t t = b->now + (int64_t)(r[0] >> 4) * 100000;
        if (r[0] & 4)
            for (int p = 1; p <= 7; p++) {
                struct can_frame g = { .can_id = wam_can_id_reply(p, WAM_CAN_GRP_POSITION), .len = 3 };
                wam_can_pos22_encode((int32_t)r[4 + p] * 16, g.data);
                push(b, b->now + 75000 * p, &g, 0);
            }
        push(b, t, &f, err);
        if (r[0] & 2) break;
    }
}

static int t_send(void *ctx, const struct can_frame *f, int64_t timeout_ns)
{
    (void)timeout_ns;
    bus *b = ctx;
    if (!b->started) {
        startup_answer(b, f);
        return CAN_SOCK_OK;
    }
    if (f->can_id == 0x404 && f->len == 1 && f->data[0] == 48)
        deliver_cycle(b);
    if (f->can_id == 0x401 || f->can_id == 0x402)
        b->torque_frames++;
    return CAN_SOCK_OK;
}

static int t_recv(void *ctx, struct can_frame *f, int64_t timeout_ns)
{
    bus *b = ctx;
    if (b->qn > 0 && b->q[0].t <= b->now + timeout_ns) {
        if (b->q[0].t > b->now) b->now = b->q[0].t;
        *f = b->q[0].f;
        int err = b->q[0].err;
        memmove(&b->q[0], &b->q[1], sizeof(ent) * (size_t)(b->qn - 1));
        b->qn--;
        return err ? CAN_SOCK_ERRFRAME : CAN_SOCK_OK;
    }
    b->now += timeout_ns > 0 ? timeout_ns : 0;
    return CAN_SOCK_NODATA;
}

static int64_t t_now(void *ctx) { return ((bus *)ctx)->now; }
static void t_sleep(void *ctx, int64_t ns) { ((bus *)ctx)->now += ns; }

static void codec(const uint8_t *r)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = (uint32_t)r[1] | (uint32_t)r[2] << 8 | (r[0] & 1 ? CAN_ERR_FLAG : 0);
    f.len = (uint8_t)(r[3] % 9);
    memcpy(f.data, r + 4, 8);
    wam_can_id_fields id;
    (void)wam_can_id_parse(f.can_id, &id);
    int prop, from;
    int32_t v;
    (void)wam_can_parse_property(&f, r[11] & 0x80 ? -1 : (r[11] & 0x7F), &prop, &v);
    if (wam_can_parse_position(&f, &from, &v) == 0 && (from < 1 || from > 31)) abort();
    int16_t tq[4];
    if (wam_can_decode_torques(&f, &prop, tq) == 0)
        for (int i = 0; i < 4; i++)
            if (tq[i] < -8192 || tq[i] > 8191) abort();
    int32_t c = wam_can_pos22_decode(f.data);
    if (c < WAM_CAN_POS_MIN || c > WAM_CAN_POS_MAX) abort();
    wam_pendant p;
    uint32_t pen;
    memcpy(&pen, f.data, 4);
    wam_pendant_decode(pen, &p);
    char text[128];
    if (wam_pendant_describe(&p, text, sizeof text) < 0) abort();
}

static const double J2MP[WAM_DOF][WAM_DOF] = {
    {-42, 0, 0, 0, 0, 0, 0}, {0, 28.25, -16.8155, 0, 0, 0, 0}, {0, -28.25, -16.8155, 0, 0, 0, 0},
    {0, 0, 0, -18, 0, 0, 0}, {0, 0, 0, 0, 9.7, -9.7, 0}, {0, 0, 0, 0, 9.7, 9.7, 0},
    {0, 0, 0, 0, 0, 0, -14.93},
};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    for (size_t i = 0; i + REC <= size; i += REC) codec(data + i);

    static bus b;
    memset(&b, 0, sizeof b);
    b.data = data;
    b.size = size;
    static wam_robot_params r;
    memset(&r, 0, sizeof r);
    can_config cfg;
    can_config_defaults(&cfg);
    memcpy(cfg.j2mp, J2MP, sizeof J2MP);
    for (int i = 0; i < WAM_DOF; i++) { cfg.cts[i] = 4096; cfg.ipnm[i] = 2700; }
    cfg.units = CAN_UNITS_ALL;
    cfg.quiet = 1;
    cfg.wake_wait = 0.0;
    can_transport t = { .ctx = &b, .send = t_send, .recv = t_recv, .now_ns = t_now,
                        .sleep_ns = t_sleep, .last_errno = NULL };
    char err[256];
    hw_backend *hw = backend_can_create_transport(&t, "fuzz0", &r, &cfg, 0.002, err, sizeof err);
    if (!hw) abort();      /* the responder is healthy: start-up must succeed */
    b.started = 1;
    double tau[WAM_DOF] = { 0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.01 };
    for (int k = 0; k < 64 && b.pos + REC <= size; k++) {
        int64_t start = b.now;
        hw_state s;
        int before = b.torque_frames;
        int rr = hw->read(hw, 0.0, &s);
        (void)hw->write(hw, tau, 1);
        if (b.torque_frames != before && rr != HW_OK) abort();   /* torque from stale data */
        for (int i = 0; i < WAM_DOF; i++)
            if (s.q[i] != s.q[i]) abort();                        /* NaN state */
        if (b.now < start + 2000000) b.now = start + 2000000;
    }
    hw_backend_destroy(hw);
    return 0;
}
