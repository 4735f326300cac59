/* test_wam_can.c - table-driven checks of the puck protocol codec against the
 * protocol worked examples of docs/references.md (identifiers, payloads, property
 * IDs, units, safety board). */
#include <math.h>
#include <string.h>

#include "check.h"
#include "hw/can/bus/wam_can.h"

static int bytes_eq(const uint8_t *a, const uint8_t *b, size_t n) { return memcmp(a, b, n) == 0; }

static void test_ids(void)
{
    CHECK(wam_can_id_node(3) == 0x003, "puck 3");
    CHECK(wam_can_id_node(WAM_CAN_SAFETY_ID) == 0x00A, "safety");
    CHECK(wam_can_id_group(1) == 0x401 && wam_can_id_group(2) == 0x402
          && wam_can_id_group(4) == 0x404, "groups");
    CHECK(wam_can_id_reply(5, 3) == 0x4A3, "puck 5 position reply");
    CHECK(wam_can_id_reply(5, 6) == 0x4A6, "puck 5 property reply");
    CHECK(wam_can_id_reply(1, 3) == 0x423 && wam_can_id_reply(7, 3) == 0x4E3, "1..7");
    CHECK(wam_can_id_reply(10, 6) == 0x546, "safety property reply");
    CHECK(wam_can_id_reply(10, 0) == 0x540, "safety broadcast");

    static const struct { uint32_t id; int rc, g, from, to; } t[] = {
        {0x4A3, 0, 1, 5, 3}, {0x00A, 0, 0, 0, 10}, {0x546, 0, 1, 10, 6}, {0x7FF, 0, 1, 31, 31},
        {0x800, -1, 0, 0, 0}, {CAN_ERR_FLAG | 0x40, -1, 0, 0, 0}, {CAN_RTR_FLAG | 0x423, -1, 0, 0, 0},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        wam_can_id_fields f;
        int rc = wam_can_id_parse(t[i].id, &f);
        CHECK(rc == t[i].rc, "parse 0x%x rc %d", (unsigned)t[i].id, rc);
        if (rc == 0)
            CHECK(f.is_group == t[i].g && f.from == t[i].from && f.to == t[i].to,
                  "parse 0x%x -> %d %d %d", (unsigned)t[i].id, f.is_group, f.from, f.to);
    }
}

static void test_get_set(void)
{
    struct can_frame f;
    CHECK(wam_can_encode_get(&f, wam_can_id_group(4), 48) == 0, "get");
    CHECK(f.can_id == 0x404 && f.len == 1 && f.data[0] == 0x30, "GET P to group 4");
    CHECK(wam_can_encode_get(&f, 0x00A, 43) == 0 && f.data[0] == 0x2B, "GET PEN (cansend 00A#2B)");
    CHECK(wam_can_encode_get(&f, 1, 128) == -1 && wam_can_encode_get(&f, 1, -1) == -1, "bad prop");

    static const struct { int prop; int32_t v; int nb; uint8_t len; uint8_t b[6]; } t[] = {
        {8, 2, 2, 4, {0x88, 0x00, 0x02, 0x00}},            /* SET MODE=2 */
        {5, 2, 2, 4, {0x85, 0x00, 0x02, 0x00}},            /* SET STAT=2 */
        {8, 0, 2, 4, {0x88, 0x00, 0x00, 0x00}},            /* MODE=IDLE */
        {48, -2, 4, 6, {0xB0, 0x00, 0xFE, 0xFF, 0xFF, 0xFF}},  /* P=-2, 32-bit */
        {48, 0x12345678, 4, 6, {0xB0, 0x00, 0x78, 0x56, 0x34, 0x12}},
        {55, 8, 2, 4, {0xB7, 0x00, 0x08, 0x00}},           /* IFAULT=8 */
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        CHECK(wam_can_encode_set(&f, 0x003, t[i].prop, t[i].v, t[i].nb) == 0, "set %zu", i);
        CHECK(f.can_id == 0x003 && f.len == t[i].len && bytes_eq(f.data, t[i].b, t[i].len),
              "set %zu bytes %02X %02X %02X %02X", i, f.data[0], f.data[1], f.data[2], f.data[3]);
        /* A reply uses the SET layout: the encoder output parses back. */
        int prop; int32_t v;
        CHECK(wam_can_parse_property(&f, t[i].prop, &prop, &v) == 0 && prop == t[i].prop
              && v == (t[i].nb == 2 ? (int16_t)t[i].v : t[i].v), "round trip %zu: %d", i, v);
    }
    CHECK(wam_can_encode_set(&f, 1, 8, 0, 3) == -1, "bad width");
}

static void test_property_reply(void)
{
    static const struct { uint8_t len; uint8_t b[8]; int expect; int rc; int32_t v; } t[] = {
        {4, {0x85, 0, 0x02, 0x00}, 5, 0, 2},                        /* STAT = READY */
        {4, {0xC4, 0, 0xFF, 0xFF}, 68, 0, -1},                      /* 16-bit sign extension */
        {6, {0xC4, 0, 0x00, 0x10, 0x00, 0x00}, 68, 0, 4096},        /* CTS = 4096 */
        {6, {0xC4, 0, 0x00, 0xA0, 0x00, 0x00}, 68, 0, 40960},
        {6, {0xAB, 0, 0x49, 0x12, 0x3F, 0x0D}, 43, 0, 0x0D3F1249},   /* PEN */
        {6, {0xAB, 0, 0, 0, 0, 0x80}, 43, 0, INT32_MIN},
        {4, {0x56, 0, 0x8C, 0x0A}, 86, WAM_CAN_ENOTSET, 0},          /* bit 7 clear */
        {4, {0xD6, 1, 0x8C, 0x0A}, 86, WAM_CAN_EBADPAD, 0},
        {4, {0xD6, 0, 0x8C, 0x0A}, 68, WAM_CAN_EWRONGPROP, 0},
        {5, {0xD6, 0, 0x8C, 0x0A, 0}, 86, WAM_CAN_EBADLEN, 0},
        {3, {0xD6, 0, 0x8C}, 86, WAM_CAN_EBADLEN, 0},
        {8, {0xD6, 0, 0x8C, 0x0A}, 86, WAM_CAN_EBADLEN, 0},
        {4, {0xD6, 0, 0x8C, 0x0A}, -1, 0, 2700},                     /* any prop: IPNM 2700 */
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        struct can_frame f = { .can_id = 0x426, .len = t[i].len };
        memcpy(f.data, t[i].b, 8);
        int32_t v = 12345; int prop = -7;
        int rc = wam_can_parse_property(&f, t[i].expect, &prop, &v);
        CHECK(rc == t[i].rc, "reply %zu rc %d (%s)", i, rc, wam_can_strerror(rc));
        if (rc == 0)
            CHECK(v == t[i].v && prop == (t[i].b[0] & 0x7F), "reply %zu value %d", i, v);
    }
}

static void test_positions(void)
{
    static const struct { int32_t c; uint8_t b[3]; } t[] = {
        {-2, {0xBF, 0xFF, 0xFE}}, {2, {0x80, 0x00, 0x02}}, {0, {0x80, 0x00, 0x00}},
        {WAM_CAN_POS_MAX, {0x9F, 0xFF, 0xFF}}, {WAM_CAN_POS_MIN, {0xA0, 0x00, 0x00}},
        {-1, {0xBF, 0xFF, 0xFF}}, {65536, {0x81, 0x00, 0x00}},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        uint8_t b[3];
        wam_can_pos22_encode(t[i].c, b);
        CHECK(bytes_eq(b, t[i].b, 3), "encode %d -> %02X %02X %02X", t[i].c, b[0], b[1], b[2]);
        CHECK(wam_can_pos22_decode(t[i].b) == t[i].c, "decode %d", t[i].c);
        /* The host ignores bits 7..6 of byte 0 (the manual shows 00, firmware sets bit 7). */
        uint8_t m[3] = { (uint8_t)(t[i].b[0] & 0x3F), t[i].b[1], t[i].b[2] };
        CHECK(wam_can_pos22_decode(m) == t[i].c, "decode %d without bit 7", t[i].c);
        m[0] |= 0xC0;
        CHECK(wam_can_pos22_decode(m) == t[i].c, "decode %d with bits 7,6", t[i].c);
    }
    uint8_t b[3];
    wam_can_pos22_encode(WAM_CAN_POS_MAX + 10, b);
    CHECK(wam_can_pos22_decode(b) == WAM_CAN_POS_MAX, "encode saturates high");
    wam_can_pos22_encode(WAM_CAN_POS_MIN - 10, b);
    CHECK(wam_can_pos22_decode(b) == WAM_CAN_POS_MIN, "encode saturates low");

    struct can_frame f = { .can_id = 0x4A3, .len = 3, .data = {0xBF, 0xFF, 0xFE} };
    int from; int32_t c;
    CHECK(wam_can_parse_position(&f, &from, &c) == 0 && from == 5 && c == -2, "0x4A3 reply");
    f.len = 6;
    CHECK(wam_can_parse_position(&f, &from, &c) == 0 && c == -2, "DLC 6 (joint encoder) accepted");
    f.len = 4;
    CHECK(wam_can_parse_position(&f, &from, &c) == WAM_CAN_EBADLEN, "DLC 4 rejected");
    f.len = 3; f.can_id = 0x4A6;
    CHECK(wam_can_parse_position(&f, &from, &c) == WAM_CAN_EBADID, "group 6 is not a position");
    f.can_id = 0x0A3;
    CHECK(wam_can_parse_position(&f, &from, &c) == WAM_CAN_EBADID, "directed frame rejected");
}

static void test_torques(void)
{
    static const struct { double in; int out; } q[] = {
        {100.0, 100}, {-100.0, -100}, {8191.0, 8191}, {9000.0, 8191}, {-9000.0, -8191},
        {-8191.0, -8191}, {0.5, 0}, {-0.5, -1}, {1e300, 8191}, {-INFINITY, -8191}, {NAN, 0},
        {-1261.3, -1262},
    };
    for (size_t i = 0; i < sizeof q / sizeof q[0]; i++)
        CHECK(wam_can_torque_quantize(q[i].in) == q[i].out, "quantize %g -> %d", q[i].in,
              wam_can_torque_quantize(q[i].in));

    static const struct { int16_t v[4]; uint8_t b[8]; } t[] = {
        {{100, -100, 8191, -8191}, {0xAA, 0x01, 0x93, 0xF9, 0xC7, 0xFF, 0xE0, 0x01}},
        {{0, 0, 0, 0}, {0xAA, 0, 0, 0, 0, 0, 0, 0}},
        {{-1, -1, -1, -1}, {0xAA, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}},
        {{1, 0, 0, 0}, {0xAA, 0x00, 0x04, 0, 0, 0, 0, 0}},
        {{0, 0, 0, 1}, {0xAA, 0, 0, 0, 0, 0, 0, 0x01}},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        struct can_frame f;
        wam_can_encode_torques(&f, WAM_CAN_GRP_LOWER, 42, t[i].v);
        CHECK(f.can_id == 0x401 && f.len == 8 && bytes_eq(f.data, t[i].b, 8),
              "torque %zu: %02X %02X %02X %02X %02X %02X %02X %02X", i, f.data[0], f.data[1],
              f.data[2], f.data[3], f.data[4], f.data[5], f.data[6], f.data[7]);
        int16_t v[4]; int prop;
        CHECK(wam_can_decode_torques(&f, &prop, v) == 0 && prop == 42
              && memcmp(v, t[i].v, sizeof v) == 0, "decode %zu", i);
    }
    struct can_frame f;
    int16_t wrist[4] = {5, -6, 7, 0};
    wam_can_encode_torques(&f, WAM_CAN_GRP_UPPER, 42, wrist);
    CHECK(f.can_id == 0x402 && f.len == 8, "wrist frame is DLC 8 to 0x402");
}

static void test_tables(void)
{
    char err[200];
    const wam_can_motor_props *m = wam_can_motor_props_for(3, 175, err, sizeof err);
    CHECK(m && m->mode == 8 && m->t == 42 && m->mt == 43 && m->p == 48 && m->cts == 68
          && m->pidx == 70 && m->ipnm == 86 && m->grpa == 26 && m->grpb == 27 && m->grpc == 28,
          "motor table");
    CHECK(wam_can_motor_props_for(3, 300, err, sizeof err) == m, "newer firmware ok");
    err[0] = 0;
    CHECK(wam_can_motor_props_for(3, 174, err, sizeof err) == NULL, "VERS 174 refused");
    CHECK(strstr(err, "puck 3") && strstr(err, "174") && strstr(err, "175"), "message: %s", err);
    const wam_can_safety_props *s = wam_can_safety_props_for(61, err, sizeof err);
    CHECK(s && s->mode == 8 && s->zero == 42 && s->pen == 43 && s->vl1 == 45 && s->vl2 == 46
          && s->tl1 == 47 && s->tl2 == 48 && s->ifault == 55, "safety table");
    CHECK(wam_can_safety_props_for(60, err, sizeof err) == NULL && strstr(err, "60")
          && strstr(err, "safety"), "safety 60 refused: %s", err);
}

static void test_pendant(void)
{
    wam_pendant p;
    /* No button, Idle light, display 'L', all five fields safe. */
    uint32_t safe5 = 0x1 | 0x1 << 3 | 0x1 << 6 | 0x1 << 9 | 0x1 << 12;
    wam_pendant_decode(3u << 26 | 1u << 24 | 0x38u << 16 | safe5, &p);
    CHECK(p.button == WAM_PEN_NONE && p.idle_light == 1 && p.activate_light == 0
          && p.display == 'L' && p.velocity == WAM_PEN_SAFE && p.other == WAM_PEN_SAFE, "idle");
    /* E-stop latched, heartbeat fault, torque warning, display 'E'. */
    uint32_t w = 0u << 26 | 0x79u << 16 | 0x1 | 0x2 << 3 | 0x1 << 6 | 0x4 << 9 | 0x1 << 12;
    wam_pendant_decode(w, &p);
    CHECK(p.button == WAM_PEN_ESTOP && p.display == 'E' && p.heartbeat == WAM_PEN_FAULT
          && p.torque == WAM_PEN_WARNING && p.voltage == WAM_PEN_SAFE, "estop");
    char s[160];
    wam_pendant_describe(&p, s, sizeof s);
    CHECK(strstr(s, "E-stop") && strstr(s, "heartbeat") && strstr(s, "torque"), "describe: %s", s);
    wam_pendant_decode(1u << 26 | 1u << 25 | 0x77u << 16 | 0x3, &p);
    CHECK(p.button == WAM_PEN_SHIFT_ACTIVATE && p.activate_light && p.display == 'A'
          && p.velocity == WAM_PEN_INVALID, "activate, invalid field");
}

static void load_wam7(double j2mp[WAM_DOF][WAM_DOF], int cts[WAM_DOF], double ipnm[WAM_DOF])
{
    static const double J[WAM_DOF][WAM_DOF] = {
        {-42, 0, 0, 0, 0, 0, 0}, {0, 28.25, -16.8155, 0, 0, 0, 0}, {0, -28.25, -16.8155, 0, 0, 0, 0},
        {0, 0, 0, -18, 0, 0, 0}, {0, 0, 0, 0, 9.7, -9.7, 0}, {0, 0, 0, 0, 9.7, 9.7, 0},
        {0, 0, 0, 0, 0, 0, -14.93},
    };
    static const double I[WAM_DOF] = {2700, 2562, 2562, 2700, 4961, 4961, 17900};
    memcpy(j2mp, J, sizeof J);
    memcpy(ipnm, I, sizeof I);
    for (int i = 0; i < WAM_DOF; i++) cts[i] = 4096;
}

static void test_transforms(void)
{
    double j2mp[WAM_DOF][WAM_DOF], ipnm[WAM_DOF]; int cts[WAM_DOF];
    load_wam7(j2mp, cts, ipnm);
    wam_can_xform x; char err[128];
    CHECK(wam_can_xform_init(&x, j2mp, cts, ipnm, err, sizeof err) == 0, "init: %s", err);
    /* m2jp entries (docs/references.md, units). */
    CHECK_NEAR(x.m2jp[0][0], -0.0238095, 1e-7, "m2jp J1");
    CHECK_NEAR(x.m2jp[1][1], 0.0176991, 1e-7, "m2jp J2/J3 a");
    CHECK_NEAR(x.m2jp[1][2], -0.0176991, 1e-7, "m2jp J2/J3 b");
    CHECK_NEAR(x.m2jp[2][1], -0.0297345, 1e-7, "m2jp J2/J3 c");
    CHECK_NEAR(x.m2jp[2][2], -0.0297345, 1e-7, "m2jp J2/J3 d");
    CHECK_NEAR(x.m2jp[3][3], -0.0555556, 1e-7, "m2jp J4");
    CHECK_NEAR(x.m2jp[4][4], 0.0515464, 1e-7, "m2jp J5/J6 a");
    CHECK_NEAR(x.m2jp[5][4], -0.0515464, 1e-7, "m2jp J5/J6 c");
    CHECK_NEAR(x.m2jp[6][6], -0.0669792, 1e-7, "m2jp J7");

    /* worked example (docs/references.md, units): "upper arm horizontal" gravity torques -> puck units. */
    const double tau[WAM_DOF] = {0, -27.05, 0.454, -5.430, -0.060, -0.254, -0.001};
    const double motor_ref[WAM_DOF] = {0, -0.492, 0.465, 0.302, 0.010, -0.016, 0};
    const double puck_ref[WAM_DOF] = {0, -1262, 1192, 814, 49, -81, 0};
    double motor[WAM_DOF], puck[WAM_DOF], back[WAM_DOF];
    wam_can_joint_to_motor_torque(&x, tau, motor);
    wam_can_joint_to_puck_torque(&x, tau, puck);
    for (int i = 0; i < WAM_DOF; i++) {
        CHECK_NEAR(motor[i], motor_ref[i], 0.0015, "motor torque");
        CHECK_NEAR(puck[i], puck_ref[i], 1.5, "puck units");
    }
    CHECK(puck[6] > -2.0 && puck[6] < 2.0, "J7 ~0: %g", puck[6]);
    wam_can_puck_to_joint_torque(&x, puck, back);
    for (int i = 0; i < WAM_DOF; i++)
        CHECK_NEAR(back[i], tau[i], 1e-9, "torque round trip");

    /* Positions: joint -> counts -> joint within one count of resolution. */
    const double qs[][WAM_DOF] = {
        {0, -2, 0, 3.13, 0, 0, 0}, {0.3, -1.0, 0.5, 1.2, -2.0, 0.7, 2.5},
        {-2.6, 2.0, -2.8, -0.9, 1.24, -1.6, -3.0}, {0},
    };
    for (size_t k = 0; k < sizeof qs / sizeof qs[0]; k++) {
        int32_t c[WAM_DOF]; double q[WAM_DOF];
        wam_can_joint_to_counts(&x, qs[k], c);
        wam_can_counts_to_joint(&x, c, q);
        for (int i = 0; i < WAM_DOF; i++)
            CHECK_NEAR(q[i], qs[k][i], 2.0 * 2.0 * M_PI / 4096 * 0.06, "position round trip");
    }
    /* Home in counts (J1 0, J4 = -18 * 3.13 rev/2pi * 4096). */
    int32_t c[WAM_DOF];
    wam_can_joint_to_counts(&x, qs[0], c);
    CHECK(c[0] == 0 && c[3] == (int32_t)floor(-18 * 3.13 * 4096 / (2 * M_PI)), "home J4 %d", c[3]);
    CHECK(c[1] == (int32_t)floor(28.25 * -2 * 4096 / (2 * M_PI)), "home J2 motor %d", c[1]);

    double singular[WAM_DOF][WAM_DOF] = {{0}};
    CHECK(wam_can_xform_init(&x, singular, cts, ipnm, err, sizeof err) == -1
          && strstr(err, "singular"), "singular j2mp refused");
    cts[2] = 0;
    CHECK(wam_can_xform_init(&x, j2mp, cts, ipnm, err, sizeof err) == -1, "CTS 0 refused");
}

static void test_velfilt(void)
{
    wam_can_velfilt v;
    wam_can_velfilt_init(&v, 180.0);
    double q[WAM_DOF] = {0};
    wam_can_velfilt_update(&v, q, 0.002);
    CHECK(v.qd[0] == 0.0, "first sample primes only");
    /* Constant 1 rad/s ramp: the filtered velocity converges to 1. */
    for (int k = 1; k <= 200; k++) {
        for (int i = 0; i < WAM_DOF; i++) q[i] = 0.002 * k;
        wam_can_velfilt_update(&v, q, 0.002);
        if (k == 1)   /* one backward-Euler step: w*dt/(1+w*dt) */
            CHECK_NEAR(v.qd[0], 0.36 / 1.36, 1e-12, "first step");
    }
    CHECK_NEAR(v.qd[3], 1.0, 1e-9, "steady state");
    wam_can_velfilt_init(&v, 0.0);
    wam_can_velfilt_update(&v, q, 0.002);
    q[0] += 0.01;
    wam_can_velfilt_update(&v, q, 0.002);
    CHECK_NEAR(v.qd[0], 5.0, 1e-9, "unfiltered");
}

int main(void)
{
    test_ids();
    test_get_set();
    test_property_reply();
    test_positions();
    test_torques();
    test_tables();
    test_pendant();
    test_transforms();
    test_velfilt();
    return check_summary("test_wam_can");
}
