/* SPDX-License-Identifier: MIT */
/* lcm_wire.c - bounds check of a raw LCM packet against its layout (see lcm_wire.h). */
#include "runtime/wire/lcm_wire.h"

#include <stdio.h>
#include <string.h>

static uint64_t be(const uint8_t *p, int bytes)
{
    uint64_t v = 0;
    for (int i = 0; i < bytes; i++) v = (v << 8) | p[i];
    return v;
}

static int64_t sval(const uint8_t *p, lcm_wire_kind k)
{
    switch (k) {
    case LCM_WIRE_I8:  return (int8_t)p[0];
    case LCM_WIRE_U8:  return p[0];
    case LCM_WIRE_I16: return (int16_t)be(p, 2);
    case LCM_WIRE_I32: return (int32_t)be(p, 4);
    case LCM_WIRE_I64: return (int64_t)be(p, 8);
    default:           return 0;
    }
}

static size_t elem_size(lcm_wire_kind k)
{
    static const size_t sz[] = { [LCM_WIRE_I8] = 1, [LCM_WIRE_U8] = 1, [LCM_WIRE_I16] = 2,
                                 [LCM_WIRE_I32] = 4, [LCM_WIRE_I64] = 8, [LCM_WIRE_F32] = 4,
                                 [LCM_WIRE_F64] = 8, [LCM_WIRE_STR] = 0 };
    return sz[k];
}

/* A string at b[pos..]: 0 with *next past it, 1 a bad content (the walk goes on), -1
 * a bad length (it stops). */
static int walk_string(const lcm_wire_field *f, const uint8_t *b, size_t len, size_t pos,
                       size_t *next, char *reason, size_t n, int first)
{
    if (!first) n = 0;                   /* an earlier field's reason stands */
    if (len - pos < 4) {
        snprintf(reason, n, "truncated: %zu bytes, %s needs %zu", len, f->name, pos + 4);
        return -1;
    }
    int32_t sl = (int32_t)be(b + pos, 4);
    size_t left = len - pos - 4;
    if (sl < 1 || (size_t)sl > left) {
        snprintf(reason, n, "%s: length field %d outside 1..%zu (bytes left)", f->name, (int)sl, left);
        return -1;
    }
    const uint8_t *str = b + pos + 4;
    size_t chars = (size_t)sl - 1;
    *next = pos + 4 + (size_t)sl;
    int bad = 0;
    const void *nul = memchr(str, 0, chars);
    if (str[chars] != 0) {
        snprintf(reason, n, "%s: not NUL-terminated (byte %zu of %d is 0x%02x)", f->name,
                            chars + 1, (int)sl, str[chars]);
        bad = 1;
    } else if (nul) {
        snprintf(reason, n, "%s: embedded NUL at byte %zu of %zu characters", f->name,
                            (size_t)((const uint8_t *)nul - str) + 1, chars);
        bad = 1;
    } else if (chars > (size_t)f->str_max) {
        snprintf(reason, n, "%s: length %zu exceeds %d", f->name, chars, (int)f->str_max);
        bad = 1;
    }
    return bad;
}

int lcm_wire_check(const lcm_wire_type *t, const void *buf, size_t len, lcm_wire_walk *w,
                   char *reason, size_t n)
{
    lcm_wire_walk local;
    if (!w) w = &local;
    w->walked = 0;
    if (n) reason[0] = '\0';
    const uint8_t *b = buf;
    if (!b || len < 8) {
        snprintf(reason, n, "truncated: %zu bytes, the fingerprint needs 8", len);
        return -1;
    }
    uint64_t fp = be(b, 8), want = (uint64_t)t->hash();
    if (fp != want) {
        snprintf(reason, n, "fingerprint 0x%016llx is not %s's 0x%016llx", (unsigned long long)fp,
                 t->name, (unsigned long long)want);
        return -1;
    }
    if (t->n_fields > LCM_WIRE_FIELDS_MAX) {
        snprintf(reason, n, "%s: %d fields, the walk holds %d", t->name, t->n_fields, LCM_WIRE_FIELDS_MAX);
        return -1;
    }
    size_t pos = 8;
    int bad = 0;                         /* a content error is recorded, the walk goes on */
    for (int i = 0; i < t->n_fields; i++) {
        const lcm_wire_field *f = &t->fields[i];
        w->off[i] = pos;
        w->ival[i] = 0;
        if (f->kind == LCM_WIRE_STR) {
            size_t next;
            int rc = walk_string(f, b, len, pos, &next, reason, n, !bad);
            if (rc < 0) return -1;
            bad |= rc;
            pos = next;
            w->walked = i + 1;
            continue;
        }
        size_t rn = bad ? 0 : n;         /* the first reason stands */
        uint64_t count = (uint64_t)f->fixed;
        if (f->var_index >= 0) {
            int64_t d = w->ival[f->var_index];
            if (d < 0 || d > f->var_max) {
                snprintf(reason, rn, "%s: %lld outside 0..%lld", t->fields[f->var_index].name,
                         (long long)d, (long long)f->var_max);
                return -1;
            }
            count *= (uint64_t)d;        /* <= 2^31 * cap: no overflow for caps < 2^32 */
        }
        uint64_t bytes = count * elem_size(f->kind);
        if (bytes > len - pos) {
            snprintf(reason, rn, "truncated: %zu bytes, %s needs %llu", len, f->name,
                     (unsigned long long)(pos + bytes));
            return -1;
        }
        if (count == 1 && f->var_index < 0) w->ival[i] = sval(b + pos, f->kind);
        pos += (size_t)bytes;
        w->walked = i + 1;
    }
    if (bad) return -1;
    if (pos != len) {
        snprintf(reason, n, "size: %zu bytes, expected %zu", len, pos);
        return -1;
    }
    return 0;
}

const char *lcm_wire_string(const void *buf, const lcm_wire_walk *w, int i, size_t *chars)
{
    const uint8_t *p = (const uint8_t *)buf + w->off[i];
    *chars = (size_t)(int32_t)be(p, 4) - 1;
    return (const char *)p + 4;
}
