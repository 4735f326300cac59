/* SPDX-License-Identifier: MIT */
/* wam_can.c - Barrett puck protocol codec and unit transforms (see wam_can.h). */
#include "hw/can/bus/wam_can.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---- identifiers ------------------------------------------------------------ */

uint32_t wam_can_id_node(int node)
{
    return (uint32_t)node & WAM_CAN_ID_TO;
}

uint32_t wam_can_id_group(int group)
{
    return WAM_CAN_ID_GROUP | ((uint32_t)group & WAM_CAN_ID_TO);
}

uint32_t wam_can_id_reply(int from, int group)
{
    return WAM_CAN_ID_GROUP | (((uint32_t)from << 5) & WAM_CAN_ID_FROM)
         | ((uint32_t)group & WAM_CAN_ID_TO);
}

int wam_can_id_parse(uint32_t id, wam_can_id_fields *out)
{
    /* Flags live in the top bits of can_id; a Barrett frame never carries any. */
    if (id & ~(uint32_t)CAN_SFF_MASK)
        return -1;
    out->is_group = (id & WAM_CAN_ID_GROUP) != 0;
    out->from = (int)((id & WAM_CAN_ID_FROM) >> 5);
    out->to = (int)(id & WAM_CAN_ID_TO);
    return 0;
}

/* ---- property frames ----------------------------------------------------------- */

int wam_can_encode_get(struct can_frame *f, uint32_t id, int prop)
{
    if (prop < 0 || prop > 0x7F)
        return -1;
    memset(f, 0, sizeof *f);
    f->can_id = id & CAN_SFF_MASK;
    f->len = 1;
    f->data[0] = (uint8_t)prop;
    return 0;
}

int wam_can_encode_set(struct can_frame *f, uint32_t id, int prop, int32_t value, int nbytes)
{
    if (prop < 0 || prop > 0x7F || (nbytes != 2 && nbytes != 4))
        return -1;
    memset(f, 0, sizeof *f);
    f->can_id = id & CAN_SFF_MASK;
    f->len = (uint8_t)(2 + nbytes);
    f->data[0] = (uint8_t)(0x80 | prop);
    f->data[1] = 0;   /* always 0: aligns the value for the puck's DSP */
    uint32_t u = (uint32_t)value;
    for (int i = 0; i < nbytes; i++)
        f->data[2 + i] = (uint8_t)(u >> (8 * i));
    return 0;
}

int wam_can_parse_property(const struct can_frame *f, int expect_prop, int *prop, int32_t *value)
{
    if (f->len != 4 && f->len != 6)
        return WAM_CAN_EBADLEN;
    if (!(f->data[0] & 0x80))
        return WAM_CAN_ENOTSET;
    int p = f->data[0] & 0x7F;
    if (expect_prop >= 0 && p != expect_prop)
        return WAM_CAN_EWRONGPROP;
    if (f->data[1] != 0)
        return WAM_CAN_EBADPAD;
    int nbytes = f->len - 2;
    uint32_t u = 0;
    for (int i = 0; i < nbytes; i++)
        u |= (uint32_t)f->data[2 + i] << (8 * i);
    /* Sign-extend from the top bit of the last byte sent. */
    if (nbytes == 2 && (u & 0x8000u))
        u |= 0xFFFF0000u;
    if (prop)
        *prop = p;
    if (value)
        *value = (int32_t)u;
    return 0;
}

const char *wam_can_strerror(int code)
{
    switch (code) {
    case 0: return "ok";
    case WAM_CAN_EBADLEN: return "unexpected DLC";
    case WAM_CAN_ENOTSET: return "byte 0 bit 7 clear (not a SET-layout reply)";
    case WAM_CAN_EWRONGPROP: return "reply for another property";
    case WAM_CAN_EBADPAD: return "byte 1 not zero";
    case WAM_CAN_EBADID: return "unexpected CAN identifier";
    default: return "unknown error";
    }
}

/* ---- positions --------------------------------------------------------------------- */

int32_t wam_can_pos22_decode(const uint8_t b[3])
{
    uint32_t u = ((uint32_t)(b[0] & 0x3F) << 16) | ((uint32_t)b[1] << 8) | b[2];
    if (u & 0x200000u)
        u |= 0xFFC00000u;   /* sign-extend bit 21 */
    return (int32_t)u;
}

void wam_can_pos22_encode(int32_t counts, uint8_t b[3])
{
    if (counts > WAM_CAN_POS_MAX) counts = WAM_CAN_POS_MAX;
    if (counts < WAM_CAN_POS_MIN) counts = WAM_CAN_POS_MIN;
    uint32_t u = (uint32_t)counts & 0x3FFFFFu;
    b[0] = (uint8_t)(0x80 | (u >> 16));
    b[1] = (uint8_t)(u >> 8);
    b[2] = (uint8_t)u;
}

int wam_can_parse_position(const struct can_frame *f, int *from, int32_t *counts)
{
    wam_can_id_fields id;
    if (wam_can_id_parse(f->can_id, &id) != 0 || !id.is_group
        || id.to != WAM_CAN_GRP_POSITION || id.from < 1 || id.from > WAM_CAN_MAX_NODE)
        return WAM_CAN_EBADID;
    if (f->len != 3 && f->len != 6)
        return WAM_CAN_EBADLEN;
    *from = id.from;
    *counts = wam_can_pos22_decode(f->data);
    return 0;
}

/* ---- torques ------------------------------------------------------------------------ */

int wam_can_torque_quantize(double puck_units)
{
    if (isnan(puck_units))
        return 0;
    if (puck_units > WAM_CAN_TORQUE_MAX) puck_units = WAM_CAN_TORQUE_MAX;
    if (puck_units < -WAM_CAN_TORQUE_MAX) puck_units = -WAM_CAN_TORQUE_MAX;
    return (int)floor(puck_units);
}

void wam_can_encode_torques(struct can_frame *f, int group, int torque_prop, const int16_t v[4])
{
    uint64_t w = (uint64_t)(0x80 | (torque_prop & 0x7F)) << 56;
    for (int i = 0; i < 4; i++)
        w |= ((uint64_t)(uint16_t)v[i] & 0x3FFFu) << (42 - 14 * i);
    memset(f, 0, sizeof *f);
    f->can_id = wam_can_id_group(group);
    f->len = 8;
    for (int i = 0; i < 8; i++)
        f->data[i] = (uint8_t)(w >> (56 - 8 * i));
}

int wam_can_decode_torques(const struct can_frame *f, int *torque_prop, int16_t v[4])
{
    if (f->len != 8)
        return WAM_CAN_EBADLEN;
    if (!(f->data[0] & 0x80))
        return WAM_CAN_ENOTSET;
    uint64_t w = 0;
    for (int i = 0; i < 8; i++)
        w = (w << 8) | f->data[i];
    for (int i = 0; i < 4; i++) {
        uint32_t u = (uint32_t)(w >> (42 - 14 * i)) & 0x3FFFu;
        if (u & 0x2000u)
            u |= 0xFFFFC000u;
        v[i] = (int16_t)(int32_t)u;
    }
    if (torque_prop)
        *torque_prop = f->data[0] & 0x7F;
    return 0;
}

/* ---- property tables ------------------------------------------------------------------ */

static const wam_can_motor_props motor_175 = {
    .vers_min = 175, .mode = 8, .t = 42, .mt = 43, .p = 48, .cts = 68, .pidx = 70,
    .ipnm = 86, .grpa = 26, .grpb = 27, .grpc = 28, .mech = 66, .poles = 90,
};

static const wam_can_safety_props safety_61 = {
    .vers_min = 61, .mode = 8, .grpa = 26, .grpb = 27, .grpc = 28, .zero = 42, .pen = 43,
    .safe = 44, .vl1 = 45, .vl2 = 46, .tl1 = 47, .tl2 = 48, .ifault = 55,
};

const wam_can_motor_props *wam_can_motor_props_for(int node, int vers, char *err, size_t n)
{
    if (vers >= motor_175.vers_min)
        return &motor_175;
    snprintf(err, n, "puck %d: motor firmware VERS %d is not supported (need VERS >= %d; "
             "older firmware numbers its properties differently)", node, vers, motor_175.vers_min);
    return NULL;
}

const wam_can_safety_props *wam_can_safety_props_for(int vers, char *err, size_t n)
{
    if (vers >= safety_61.vers_min)
        return &safety_61;
    snprintf(err, n, "puck %d (safety board): firmware VERS %d is not supported (need VERS >= %d)",
             WAM_CAN_SAFETY_ID, vers, safety_61.vers_min);
    return NULL;
}

/* ---- pendant ---------------------------------------------------------------------------- */

static int one_hot_level(uint32_t bits)
{
    switch (bits & 7u) {
    case 1: return WAM_PEN_SAFE;
    case 2: return WAM_PEN_WARNING;
    case 4: return WAM_PEN_FAULT;
    default: return WAM_PEN_INVALID;
    }
}

static char seven_segment_char(uint8_t s)
{
    static const struct { uint8_t seg; char c; } tab[] = {
        {0x3F, '0'}, {0x06, '1'}, {0x5B, '2'}, {0x4F, '3'}, {0x66, '4'}, {0x6D, '5'},
        {0x7D, '6'}, {0x07, '7'}, {0x77, 'A'}, {0x79, 'E'}, {0x76, 'H'}, {0x38, 'L'},
        {0x00, ' '},
    };
    for (size_t i = 0; i < sizeof tab / sizeof tab[0]; i++)
        if (tab[i].seg == s)
            return tab[i].c;
    return '?';
}

void wam_pendant_decode(uint32_t pen, wam_pendant *out)
{
    out->button = (int)((pen >> 26) & 3u);
    out->activate_light = (int)((pen >> 25) & 1u);
    out->idle_light = (int)((pen >> 24) & 1u);
    out->segments = (uint8_t)(pen >> 16);
    out->display = seven_segment_char(out->segments);
    out->velocity = one_hot_level(pen >> 0);
    out->torque = one_hot_level(pen >> 3);
    out->voltage = one_hot_level(pen >> 6);
    out->heartbeat = one_hot_level(pen >> 9);
    out->other = one_hot_level(pen >> 12);
}

int wam_pendant_describe(const wam_pendant *p, char *out, size_t n)
{
    static const char *const buttons[] = {
        "E-stop latched", "Shift-Activate held", "Shift-Idle held", "no button",
    };
    const struct { const char *name; int level; } f[] = {
        {"velocity", p->velocity}, {"torque", p->torque}, {"voltage", p->voltage},
        {"heartbeat", p->heartbeat}, {"other", p->other},
    };
    char faults[64] = "", warns[64] = "";
    for (size_t i = 0; i < sizeof f / sizeof f[0]; i++) {
        char *dst = f[i].level == WAM_PEN_FAULT ? faults
                  : f[i].level == WAM_PEN_WARNING ? warns : NULL;
        if (dst) {
            size_t len = strlen(dst);
            snprintf(dst + len, 64 - len, "%s%s", len ? " " : "", f[i].name);
        }
    }
    return snprintf(out, n, "%s; faults: %s; warnings: %s; display '%c'",
                    buttons[p->button & 3], faults[0] ? faults : "none",
                    warns[0] ? warns : "none", p->display);
}

/* ---- unit transforms ----------------------------------------------------------------------- */

int wam_can_xform_init(wam_can_xform *x, const double j2mp[WAM_DOF][WAM_DOF],
                       const int cts[WAM_DOF], const double ipnm[WAM_DOF],
                       char *err, size_t n)
{
    enum { N = WAM_DOF };
    double a[N][2 * N];
    for (int i = 0; i < N; i++) {
        if (cts[i] <= 0 || !(ipnm[i] > 0.0) || !isfinite(ipnm[i])) {
            snprintf(err, n, "joint %d: CTS %d / IPNM %g must be positive", i + 1, cts[i], ipnm[i]);
            return -1;
        }
        x->cts[i] = cts[i];
        x->ipnm[i] = ipnm[i];
        for (int k = 0; k < N; k++) {
            x->j2mp[i][k] = j2mp[i][k];
            a[i][k] = j2mp[i][k];
            a[i][N + k] = (i == k);
        }
    }
    /* Gauss-Jordan with partial pivoting: 7x7 once at start-up. */
    for (int c = 0; c < N; c++) {
        int piv = c;
        for (int r = c + 1; r < N; r++)
            if (fabs(a[r][c]) > fabs(a[piv][c]))
                piv = r;
        if (fabs(a[piv][c]) < 1e-9) {
            snprintf(err, n, "j2mp is singular (column %d)", c + 1);
            return -1;
        }
        if (piv != c)
            for (int k = 0; k < 2 * N; k++) {
                double t = a[c][k]; a[c][k] = a[piv][k]; a[piv][k] = t;
            }
        double d = a[c][c];
        for (int k = 0; k < 2 * N; k++)
            a[c][k] /= d;
        for (int r = 0; r < N; r++) {
            if (r == c || a[r][c] == 0.0)
                continue;
            double m = a[r][c];
            for (int k = 0; k < 2 * N; k++)
                a[r][k] -= m * a[c][k];
        }
    }
    for (int i = 0; i < N; i++)
        for (int k = 0; k < N; k++)
            x->m2jp[i][k] = a[i][N + k];
    return 0;
}

void wam_can_counts_to_joint(const wam_can_xform *x, const int32_t counts[WAM_DOF],
                             double q[WAM_DOF])
{
    double motor[WAM_DOF];
    for (int i = 0; i < WAM_DOF; i++)
        motor[i] = 2.0 * M_PI * (double)counts[i] / (double)x->cts[i];
    for (int i = 0; i < WAM_DOF; i++) {
        double s = 0.0;
        for (int k = 0; k < WAM_DOF; k++)
            s += x->m2jp[i][k] * motor[k];
        q[i] = s;
    }
}

void wam_can_joint_to_counts(const wam_can_xform *x, const double q[WAM_DOF],
                             int32_t counts[WAM_DOF])
{
    for (int i = 0; i < WAM_DOF; i++) {
        double m = 0.0;
        for (int k = 0; k < WAM_DOF; k++)
            m += x->j2mp[i][k] * q[k];
        double c = floor(m * (double)x->cts[i] / (2.0 * M_PI));
        if (c > WAM_CAN_POS_MAX) c = WAM_CAN_POS_MAX;
        if (c < WAM_CAN_POS_MIN) c = WAM_CAN_POS_MIN;
        counts[i] = (int32_t)c;
    }
}

void wam_can_joint_to_motor_torque(const wam_can_xform *x, const double tau[WAM_DOF],
                                   double motor_nm[WAM_DOF])
{
    /* j2mt = m2jp^T: row i of j2mt is column i of m2jp. */
    for (int i = 0; i < WAM_DOF; i++) {
        double s = 0.0;
        for (int k = 0; k < WAM_DOF; k++)
            s += x->m2jp[k][i] * tau[k];
        motor_nm[i] = s;
    }
}

void wam_can_joint_to_puck_torque(const wam_can_xform *x, const double tau[WAM_DOF],
                                  double puck_units[WAM_DOF])
{
    wam_can_joint_to_motor_torque(x, tau, puck_units);
    for (int i = 0; i < WAM_DOF; i++)
        puck_units[i] *= x->ipnm[i];
}

void wam_can_puck_to_joint_torque(const wam_can_xform *x, const double puck_units[WAM_DOF],
                                  double tau[WAM_DOF])
{
    /* joint torque = j2mp^T * motor torque */
    for (int i = 0; i < WAM_DOF; i++) {
        double s = 0.0;
        for (int k = 0; k < WAM_DOF; k++)
            s += x->j2mp[k][i] * (puck_units[k] / x->ipnm[k]);
        tau[i] = s;
    }
}

/* ---- velocity estimate ------------------------------------------------------------------------ */

void wam_can_velfilt_init(wam_can_velfilt *v, double omega_p)
{
    memset(v, 0, sizeof *v);
    v->omega_p = omega_p;
}

void wam_can_velfilt_update(wam_can_velfilt *v, const double q[WAM_DOF], double dt)
{
    if (v->primed && dt > 0.0) {
        double wdt = v->omega_p * dt;
        for (int i = 0; i < WAM_DOF; i++) {
            double raw = (q[i] - v->q_prev[i]) / dt;
            /* omega_p <= 0 disables the filter (raw finite difference). */
            v->qd[i] = v->omega_p > 0.0 ? (v->qd[i] + wdt * raw) / (1.0 + wdt) : raw;
        }
    }
    for (int i = 0; i < WAM_DOF; i++)
        v->q_prev[i] = q[i];
    v->primed = 1;
}
