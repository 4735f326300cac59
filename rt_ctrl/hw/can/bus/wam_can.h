/* SPDX-License-Identifier: MIT */
/* wam_can.h - the Barrett puck protocol as pure functions: CAN identifiers,
 * property GET/SET frames, property replies, 22-bit packed positions, packed
 * 14-bit torques, property-number tables by firmware version, the safety
 * board's pendant word, and the joint <-> motor <-> puck unit transforms.
 *
 * Nothing here touches a socket or a clock, so everything is unit-tested on a
 * host without CAN (tests/c/test_wam_can.c). Facts and worked examples: sources
 * and examples in docs/references.md; docs/can.md says what we chose where the
 * sources are silent or disagree. All multi-byte payload values are little-endian except
 * the packed torque word, which is bit-packed MSB first.
 *
 * Frames are the kernel's struct can_frame (linux/can.h) so the socket layer
 * moves them without copying; only can_id (11-bit), len and data[] are used.
 */
#ifndef WAM_CAN_H
#define WAM_CAN_H

#include <stddef.h>
#include <stdint.h>
#include <linux/can.h>

#include "wam_config.h"   /* WAM_DOF */

/* ---- node IDs and groups -------------------------------------------------- */

#define WAM_CAN_HOST_ID      0
#define WAM_CAN_FIRST_MOTOR  1     /* pucks 1..7 drive joints 1..7 (via j2mp) */
#define WAM_CAN_SAFETY_ID    10
#define WAM_CAN_MAX_NODE     31

enum wam_can_group {
    WAM_CAN_GRP_WHOLE_BUS = 0,   /* every actuator, not the safety puck */
    WAM_CAN_GRP_LOWER     = 1,   /* packed torques, pucks 1-4 */
    WAM_CAN_GRP_UPPER     = 2,   /* packed torques, pucks 5-7 */
    WAM_CAN_GRP_POSITION  = 3,   /* replies carrying motor position */
    WAM_CAN_GRP_WAM       = 4,   /* pucks 1-7: GET P and MODE broadcasts */
    WAM_CAN_GRP_PROPERTY  = 6,   /* replies to ordinary property GETs */
    WAM_CAN_GRP_SECONDARY = 7,   /* joint-encoder position replies */
};

/* Identifier layout [G:1][FROM:5][TO:5]. */
#define WAM_CAN_ID_GROUP  0x400u
#define WAM_CAN_ID_FROM   0x3E0u
#define WAM_CAN_ID_TO     0x01Fu

/* Directed frame host -> node (0x000 | node), e.g. safety = 0x00A. */
uint32_t wam_can_id_node(int node);
/* Group broadcast host -> group (0x400 | group), e.g. group 4 = 0x404. */
uint32_t wam_can_id_group(int group);
/* Frame sent by node `from` to group `group`, e.g. (5, 3) = 0x4A3. */
uint32_t wam_can_id_reply(int from, int group);

typedef struct {
    int is_group;     /* G bit */
    int from;         /* 0..31 */
    int to;           /* node or group number, 0..31 */
} wam_can_id_fields;

/* Split a standard 11-bit identifier. Returns 0, or -1 if id has bits above 0x7FF
 * or an EFF/RTR/ERR flag. Example: 0x4A3 -> {1, 5, 3}; 0x00A -> {0, 0, 10}. */
int wam_can_id_parse(uint32_t id, wam_can_id_fields *out);

/* ---- property frames ------------------------------------------------------ */

/* Property IDs that are the same in every firmware, Monitor/RESET included. */
enum wam_can_common_prop {
    WAM_PROP_VERS = 0, WAM_PROP_ROLE = 1, WAM_PROP_SN = 2, WAM_PROP_ID = 3,
    WAM_PROP_ERROR = 4, WAM_PROP_STAT = 5, WAM_PROP_ADDR = 6, WAM_PROP_VALUE = 7,
};

enum wam_can_stat { WAM_STAT_RESET = 0, WAM_STAT_ERR = 1, WAM_STAT_READY = 2 };
enum wam_can_motor_mode {
    WAM_MODE_IDLE = 0, WAM_MODE_DUTY = 1, WAM_MODE_TORQUE = 2, WAM_MODE_PID = 3,
    WAM_MODE_VELOCITY = 4, WAM_MODE_TRAPEZOIDAL = 5,
};
enum wam_can_safety_mode { WAM_SAFETY_ESTOP = 0, WAM_SAFETY_IDLE = 1, WAM_SAFETY_ACTIVE = 2 };

/* GET request, DLC 1, payload [prop] (bit 7 clear). Example: GET P (48) to group 4
 * -> id 0x404, 30. Returns 0, or -1 if prop is outside 0..127. */
int wam_can_encode_get(struct can_frame *f, uint32_t id, int prop);

/* SET request [0x80|prop][0][value LE]: nbytes = 2 (DLC 4) or 4 (DLC 6); the
 * value is truncated to nbytes. Examples: MODE(8)=2 -> 88 00 02 00;
 * STAT(5)=2 -> 85 00 02 00. Returns 0, or -1 on a bad prop or nbytes. */
int wam_can_encode_set(struct can_frame *f, uint32_t id, int prop, int32_t value, int nbytes);

/* Property reply (SET layout, DLC 4 or 6, to group 6). Applies libbarrett's checks:
 * DLC in {4, 6}, byte0 bit 7 set, byte0 & 0x7F == expect_prop (skip the check with
 * expect_prop < 0), byte1 == 0. The value is bytes 2..DLC-1 little-endian,
 * sign-extended from the top bit of the last byte. Writes the property to *prop
 * if non-NULL. Returns 0, or one of the negative codes below. */
enum {
    WAM_CAN_EBADLEN = -1, WAM_CAN_ENOTSET = -2, WAM_CAN_EWRONGPROP = -3,
    WAM_CAN_EBADPAD = -4, WAM_CAN_EBADID = -5,
};
int wam_can_parse_property(const struct can_frame *f, int expect_prop, int *prop, int32_t *value);
const char *wam_can_strerror(int code);

/* ---- 22-bit packed positions ---------------------------------------------- */

#define WAM_CAN_POS_MAX  2097151    /*  2^21 - 1 counts */
#define WAM_CAN_POS_MIN (-2097152)  /* -2^21 counts */

/* Decode 3 bytes [xxMMMMMM][mmmmmmmm][LLLLLLLL] into signed counts. Bits 7..6 of
 * byte 0 are ignored (real firmware sets bit 7). BF FF FE -> -2, 80 00 02 -> 2. */
int32_t wam_can_pos22_decode(const uint8_t b[3]);
/* Encode counts (saturated to the 22-bit range) with bit 7 set, as a puck does;
 * for the mock and the tests. -2 -> BF FF FE; 2097151 -> 9F FF FF. */
void wam_can_pos22_encode(int32_t counts, uint8_t b[3]);

/* A group-3 position reply from a motor puck: id 0x400|from<<5|3, DLC 3 or 6
 * (DLC 6 carries the joint encoder in bytes 3..5, ignored here). Writes the
 * sender's node ID and the motor counts. Returns 0, or WAM_CAN_EBADID /
 * WAM_CAN_EBADLEN. */
int wam_can_parse_position(const struct can_frame *f, int *from, int32_t *counts);

/* ---- packed 14-bit torques -------------------------------------------------- */

#define WAM_CAN_TORQUE_MAX 8191
#define WAM_CAN_PUCKS_PER_TORQUE_GROUP 4

/* Puck units -> the integer a puck receives: saturate to +-8191, then floor()
 * (libbarrett's order, so -0.5 -> -1). NaN maps to 0. */
int wam_can_torque_quantize(double puck_units);

/* Packed torque frame to `group` (DLC 8): byte0 = 0x80 | torque_prop, then four
 * 14-bit two's complement values MSB first. v[] must already be in +-8191.
 * Example: prop 42, [100, -100, 8191, -8191] -> AA 01 93 F9 C7 FF E0 01. */
void wam_can_encode_torques(struct can_frame *f, int group, int torque_prop, const int16_t v[4]);
/* Inverse, for the tests and mock-side tools. Returns 0, or WAM_CAN_EBADLEN /
 * WAM_CAN_ENOTSET. */
int wam_can_decode_torques(const struct can_frame *f, int *torque_prop, int16_t v[4]);

/* ---- property tables by firmware -------------------------------------------- */

/* Motor puck property numbers for firmware VERS >= 175 (libbarrett PL_Motor[20]). */
typedef struct {
    int vers_min;
    int mode, t, mt, p, cts, pidx, ipnm, grpa, grpb, grpc, mech, poles;
} wam_can_motor_props;

/* Safety puck property numbers for firmware VERS >= 61 (libbarrett PL_Safety[8]). */
typedef struct {
    int vers_min;
    int mode, grpa, grpb, grpc, zero, pen, safe, vl1, vl2, tl1, tl2, ifault;
} wam_can_safety_props;

/* Table for a firmware version, or NULL with a message naming the puck, its
 * version and the supported range (only the newest tables are carried: older
 * firmware renumbers almost everything). */
const wam_can_motor_props  *wam_can_motor_props_for(int node, int vers, char *err, size_t n);
const wam_can_safety_props *wam_can_safety_props_for(int vers, char *err, size_t n);

/* ---- pendant (safety PEN, 32-bit) -------------------------------------------- */

enum wam_pendant_button {
    WAM_PEN_ESTOP = 0,            /* bits 27..26 = 00: E-stop latched */
    WAM_PEN_SHIFT_ACTIVATE = 1,   /* 01 */
    WAM_PEN_SHIFT_IDLE = 2,       /* 10 */
    WAM_PEN_NONE = 3,             /* 11 */
};
enum wam_pendant_level { WAM_PEN_SAFE = 0, WAM_PEN_WARNING = 1, WAM_PEN_FAULT = 2,
                         WAM_PEN_INVALID = -1 /* field not one-hot */ };

typedef struct {
    int     button;               /* enum wam_pendant_button */
    int     activate_light, idle_light;
    uint8_t segments;             /* 7-segment byte */
    char    display;              /* decoded character, '?' if unknown */
    /* enum wam_pendant_level each */
    int     velocity, torque, voltage, heartbeat, other;
} wam_pendant;

void wam_pendant_decode(uint32_t pen, wam_pendant *out);
/* One line such as "E-stop latched; faults: heartbeat torque; display 'E'".
 * Returns the number of characters written (snprintf semantics). */
int wam_pendant_describe(const wam_pendant *p, char *out, size_t n);

/* ---- unit transforms ------------------------------------------------------------ */

/* Joint space <-> motor space <-> puck units. motor angle = j2mp * joint angle;
 * joint torque = j2mp^T * motor torque, so motor torque = m2jp^T * joint torque;
 * puck current = IPNM * motor torque; motor angle = 2*pi*counts/CTS. */
typedef struct {
    double j2mp[WAM_DOF][WAM_DOF];
    double m2jp[WAM_DOF][WAM_DOF];
    int    cts[WAM_DOF];          /* counts per motor revolution */
    double ipnm[WAM_DOF];         /* puck units per motor N·m */
} wam_can_xform;

/* Copy j2mp/cts/ipnm and invert j2mp (partial pivoting). Returns 0, or -1 with
 * a message if j2mp is singular or cts/ipnm are not positive. */
int wam_can_xform_init(wam_can_xform *x, const double j2mp[WAM_DOF][WAM_DOF],
                       const int cts[WAM_DOF], const double ipnm[WAM_DOF],
                       char *err, size_t n);

void wam_can_counts_to_joint(const wam_can_xform *x, const int32_t counts[WAM_DOF],
                             double q[WAM_DOF]);
/* floor(j2mp * q * CTS / 2pi), as libbarrett's definePosition. */
void wam_can_joint_to_counts(const wam_can_xform *x, const double q[WAM_DOF],
                             int32_t counts[WAM_DOF]);
void wam_can_joint_to_motor_torque(const wam_can_xform *x, const double tau[WAM_DOF],
                                   double motor_nm[WAM_DOF]);
void wam_can_joint_to_puck_torque(const wam_can_xform *x, const double tau[WAM_DOF],
                                  double puck_units[WAM_DOF]);
void wam_can_puck_to_joint_torque(const wam_can_xform *x, const double puck_units[WAM_DOF],
                                  double tau[WAM_DOF]);

/* ---- velocity estimate ------------------------------------------------------------ */

/* omega = dq/dt, then libbarrett's first-order low-pass H(s) = w/(s + w)
 * discretised backward-Euler: y = (y1 + w*dt*x) / (1 + w*dt). */
typedef struct {
    double omega_p;               /* rad/s cut-off (180 in libbarrett's wam7w config) */
    double q_prev[WAM_DOF];
    double qd[WAM_DOF];
    int    primed;
} wam_can_velfilt;

void wam_can_velfilt_init(wam_can_velfilt *v, double omega_p);
/* Feed a fresh position sampled dt seconds after the previous one; dt <= 0 only
 * re-primes (no velocity update). */
void wam_can_velfilt_update(wam_can_velfilt *v, const double q[WAM_DOF], double dt);

#endif
