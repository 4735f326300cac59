/* SPDX-License-Identifier: MIT */
/* lcm_wire.h - the bounds check of a raw LCM packet against its type's layout, run by
 * every receiver before the lcm-gen decoder sees a byte (non-RT).
 *
 * The decoders lcm-gen 1.3.1 writes trust the length fields of the wire format: a
 * negative string length becomes a memcpy of (size_t)-1 bytes, a positive one a malloc
 * of that size, an array count >= 2^28 overflows an `int` byte count. The layouts come
 * from lcmtypes/<type>.lcm (lcmtypes/gen_wire.py writes build/gen/wam_wire.h, one
 * `lcm_wire_type` per type, with the caps the .lcm files declare as consts).
 *
 * The walk, in order: the fingerprint; then field by field, every field within the
 * bytes left; a string's length field in 1..the bytes left, its last byte NUL and no
 * other, at most <FIELD>_MAX characters; a variable array's count (an earlier integer
 * field) in 0..<DIM>_MAX; and the total size, which must match the fields exactly.
 * Wire format: big-endian; a string is int32 length (counting its NUL), then the bytes.
 *
 * A bad string (unterminated, embedded NUL, too long) does not stop the walk: its
 * length still says where the next field is. Whatever else fails stops it. The walk
 * records where every field it reached lies (`off`, `walked`), and the values of the
 * integer scalars among them, so a receiver can still read ids from a packet that
 * fails later (rt_ctrl answers a malformed sample with a REJECTED result).
 */
#ifndef RT_LCM_WIRE_H
#define RT_LCM_WIRE_H

#include <stddef.h>
#include <stdint.h>

#define LCM_WIRE_FIELDS_MAX 64

typedef enum {
    LCM_WIRE_I8, LCM_WIRE_U8, LCM_WIRE_I16, LCM_WIRE_I32, LCM_WIRE_I64,
    LCM_WIRE_F32, LCM_WIRE_F64, LCM_WIRE_STR
} lcm_wire_kind;

typedef struct {
    const char   *name;
    lcm_wire_kind kind;
    int32_t       fixed;      /* product of the constant dimensions (1: scalar) */
    int32_t       var_index;  /* field index of the variable dimension, -1: none */
    int64_t       var_max;    /* its cap */
    int32_t       str_max;    /* a string's cap, characters without the NUL */
} lcm_wire_field;

typedef struct {
    const char           *name;
    int64_t             (*hash)(void);   /* lcm-gen's __wamlcm_<type>_get_hash */
    int                   n_fields;
    const lcm_wire_field *fields;
} lcm_wire_type;

typedef struct {
    int     walked;                      /* fields that lie wholly inside the packet */
    size_t  off[LCM_WIRE_FIELDS_MAX];    /* byte offset of each (a string: its length field) */
    int64_t ival[LCM_WIRE_FIELDS_MAX];   /* the value of each integer scalar walked */
} lcm_wire_walk;

/* 0: buf[0..len) is a well-formed packet of type t, safe for its lcm-gen decoder.
 * -1: not, with the reason naming the field and the limit ("controller_id: length
 * field -7 outside 1..9 (bytes left)", "n_weights: 268435456 outside 0..448", "size:
 * 61 bytes, expected 60"). w (may be NULL) gets how far the walk got. */
int lcm_wire_check(const lcm_wire_type *t, const void *buf, size_t len, lcm_wire_walk *w,
                   char *reason, size_t n);

/* The string field at index i of a walk (which reached it): its characters (not
 * terminated when the packet's is not) and their number, the NUL excluded. */
const char *lcm_wire_string(const void *buf, const lcm_wire_walk *w, int i, size_t *chars);

#endif
