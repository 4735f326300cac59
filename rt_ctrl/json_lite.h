/* SPDX-License-Identifier: MIT */
/* json_lite.h - a strict, bounded JSON reader for files rt_ctrl is handed (strike
 * files, rt_ctrl --strike). The input is hostile: it is never trusted beyond the
 * grammar of RFC 8259 and the limits below, and it has a libFuzzer target
 * (tests/fuzz/fuzz_strike.c).
 *
 * json_parse tokenises the whole text into a caller-provided token array (no
 * allocation): objects, arrays, strings, numbers, true, false, null. Refused, with
 * "line L, column C: ..." in err: anything outside the grammar (comments, trailing
 * commas, single quotes, NaN/Infinity, leading zeros, control characters in
 * strings, bad escapes, lone surrogates), nesting deeper than JSON_MAX_DEPTH, more
 * tokens than the array holds, text after the value, inputs over JSON_MAX_BYTES.
 * Duplicate keys are reported by json_get (a file saying two things is refused).
 */
#ifndef RT_JSON_LITE_H
#define RT_JSON_LITE_H

#include <stddef.h>
#include <stdint.h>

#define JSON_MAX_DEPTH 16
#define JSON_MAX_BYTES (1 << 20)

enum json_type { JSON_OBJECT = 1, JSON_ARRAY, JSON_STRING, JSON_NUMBER, JSON_TRUE, JSON_FALSE, JSON_NULL };

typedef struct {
    int    type;            /* enum json_type */
    size_t start, end;      /* bytes of the value in the text (a string: inside the quotes) */
    int    size;            /* children: array elements, object members */
    int    first;           /* first child (object: first key), -1 if none */
    int    next;            /* next sibling (object: next key), -1 if last */
} json_tok;

typedef struct {
    const char *src;
    size_t      len;
    json_tok   *tok;
    int         n, cap;
} json_doc;

/* Parse src[0..len). Returns 0 (token 0 is the root), or -1 with err. */
int json_parse(json_doc *d, const char *src, size_t len, json_tok *toks, int cap,
               char *err, size_t errlen);

/* The value of key in object obj: its token index; -1 missing, -2 given twice. */
int json_get(const json_doc *d, int obj, const char *key);

/* A key token's value (the token after it). */
static inline int json_value(int key) { return key + 1; }

/* Number token -> double (finite). Returns 0 or -1. */
int json_number(const json_doc *d, int t, double *out);
/* Number token written as an integer (no fraction, no exponent) in int64 range. */
int json_int64(const json_doc *d, int t, int64_t *out);
/* String token, escapes decoded (UTF-8), into out[0..n) NUL-terminated. Returns
 * 0, or -1 if it does not fit or holds a NUL. */
int json_string(const json_doc *d, int t, char *out, size_t n);
/* Does string token t equal s exactly? */
int json_string_eq(const json_doc *d, int t, const char *s);

const char *json_type_name(int type);

#endif
