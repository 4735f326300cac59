/* SPDX-License-Identifier: MIT */
/* json_lite.c - strict, bounded JSON tokeniser (json_lite.h). */
#include "json_lite.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    json_doc *d;
    size_t    pos;
    char     *err;
    size_t    errlen;
} parser;

static int fail(parser *p, const char *what)
{
    size_t line = 1, col = 1;
    for (size_t i = 0; i < p->pos && i < p->d->len; i++) {
        if (p->d->src[i] == '\n') { line++; col = 1; } else col++;
    }
    snprintf(p->err, p->errlen, "line %zu, column %zu: %s", line, col, what);
    return -1;
}

static void skip_ws(parser *p)
{
    while (p->pos < p->d->len) {
        char c = p->d->src[p->pos];
        if (c != ' ' && c != '\t' && c != '\n' && c != '\r') break;
        p->pos++;
    }
}

static int new_tok(parser *p, int type)
{
    json_doc *d = p->d;
    if (d->n >= d->cap) return fail(p, "too many values (token limit)"), -1;
    json_tok *t = &d->tok[d->n];
    t->type = type;
    t->start = t->end = p->pos;
    t->size = 0;
    t->first = t->next = -1;
    return d->n++;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int read_hex4(const char *s, size_t left, unsigned *out)
{
    if (left < 4) return -1;
    unsigned v = 0;
    for (int i = 0; i < 4; i++) {
        int h = hexval(s[i]);
        if (h < 0) return -1;
        v = v * 16 + (unsigned)h;
    }
    *out = v;
    return 0;
}

static int parse_string(parser *p)
{
    const char *s = p->d->src;
    size_t len = p->d->len;
    p->pos++;   /* opening quote */
    int t = new_tok(p, JSON_STRING);
    if (t < 0) return -1;
    while (p->pos < len) {
        unsigned char c = (unsigned char)s[p->pos];
        if (c == '"') {
            p->d->tok[t].end = p->pos;
            p->pos++;
            return t;
        }
        if (c < 0x20) return fail(p, "control character in a string");
        if (c == '\\') {
            if (p->pos + 1 >= len) break;
            char e = s[p->pos + 1];
            if (e == 'u') {
                unsigned u;
                if (read_hex4(s + p->pos + 2, len - p->pos - 2, &u) != 0)
                    return fail(p, "bad \\u escape (4 hex digits)");
                if (u >= 0xDC00 && u <= 0xDFFF) return fail(p, "lone low surrogate in \\u escape");
                if (u >= 0xD800 && u <= 0xDBFF) {
                    unsigned lo;
                    if (p->pos + 11 < len + 0 && s[p->pos + 6] == '\\' && s[p->pos + 7] == 'u'
                        && read_hex4(s + p->pos + 8, len - p->pos - 8, &lo) == 0
                        && lo >= 0xDC00 && lo <= 0xDFFF) {
                        p->pos += 12;
                        continue;
                    }
                    return fail(p, "high surrogate without its low half in \\u escape");
                }
                p->pos += 6;
                continue;
            }
            if (!strchr("\"\\/bfnrt", e) || e == '\0') return fail(p, "bad escape in a string");
            p->pos += 2;
            continue;
        }
        p->pos++;
    }
    return fail(p, "unterminated string");
}

static int is_digit(char c) { return c >= '0' && c <= '9'; }

static int parse_number(parser *p)
{
    const char *s = p->d->src;
    size_t len = p->d->len, i = p->pos;
    int t = new_tok(p, JSON_NUMBER);
    if (t < 0) return -1;
    if (i < len && s[i] == '-') i++;
    if (i >= len || !is_digit(s[i])) return fail(p, "bad number");
    if (s[i] == '0') {
        i++;
        if (i < len && is_digit(s[i])) return fail(p, "number with a leading zero");
    } else {
        while (i < len && is_digit(s[i])) i++;
    }
    if (i < len && s[i] == '.') {
        i++;
        if (i >= len || !is_digit(s[i])) return fail(p, "bad number: digits must follow '.'");
        while (i < len && is_digit(s[i])) i++;
    }
    if (i < len && (s[i] == 'e' || s[i] == 'E')) {
        i++;
        if (i < len && (s[i] == '+' || s[i] == '-')) i++;
        if (i >= len || !is_digit(s[i])) return fail(p, "bad number: digits must follow the exponent");
        while (i < len && is_digit(s[i])) i++;
    }
    if (i - p->pos > 64) return fail(p, "number longer than 64 characters");
    p->d->tok[t].end = i;
    p->pos = i;
    return t;
}

static int parse_value(parser *p, int depth);

static int parse_container(parser *p, int depth, int is_obj)
{
    if (depth >= JSON_MAX_DEPTH) return fail(p, "nested deeper than 16 levels");
    int t = new_tok(p, is_obj ? JSON_OBJECT : JSON_ARRAY);
    if (t < 0) return -1;
    char close = is_obj ? '}' : ']';
    p->pos++;
    skip_ws(p);
    int last = -1;
    if (p->pos < p->d->len && p->d->src[p->pos] == close) {
        p->pos++;
        p->d->tok[t].end = p->pos;
        return t;
    }
    for (;;) {
        skip_ws(p);
        int child;
        if (is_obj) {
            if (p->pos >= p->d->len || p->d->src[p->pos] != '"') return fail(p, "expected a key (a string)");
            child = parse_string(p);
            if (child < 0) return -1;
            skip_ws(p);
            if (p->pos >= p->d->len || p->d->src[p->pos] != ':') return fail(p, "expected ':' after the key");
            p->pos++;
            skip_ws(p);
            if (parse_value(p, depth + 1) < 0) return -1;
        } else {
            child = parse_value(p, depth + 1);
            if (child < 0) return -1;
        }
        if (last < 0) p->d->tok[t].first = child; else p->d->tok[last].next = child;
        last = child;
        p->d->tok[t].size++;
        skip_ws(p);
        if (p->pos >= p->d->len) return fail(p, is_obj ? "unterminated object" : "unterminated array");
        char c = p->d->src[p->pos];
        if (c == ',') { p->pos++; continue; }
        if (c == close) { p->pos++; p->d->tok[t].end = p->pos; return t; }
        return fail(p, is_obj ? "expected ',' or '}'" : "expected ',' or ']'");
    }
}

static int parse_literal(parser *p, const char *word, int type)
{
    size_t n = strlen(word);
    if (p->d->len - p->pos < n || memcmp(p->d->src + p->pos, word, n) != 0)
        return fail(p, "unexpected character (not a JSON value)");
    int t = new_tok(p, type);
    if (t < 0) return -1;
    p->pos += n;
    p->d->tok[t].end = p->pos;
    return t;
}

static int parse_value(parser *p, int depth)
{
    skip_ws(p);
    if (p->pos >= p->d->len) return fail(p, "expected a value, found the end");
    char c = p->d->src[p->pos];
    switch (c) {
    case '{': return parse_container(p, depth, 1);
    case '[': return parse_container(p, depth, 0);
    case '"': return parse_string(p);
    case 't': return parse_literal(p, "true", JSON_TRUE);
    case 'f': return parse_literal(p, "false", JSON_FALSE);
    case 'n': return parse_literal(p, "null", JSON_NULL);
    default:
        if (c == '-' || is_digit(c)) return parse_number(p);
        return fail(p, "unexpected character (not a JSON value)");
    }
}

int json_parse(json_doc *d, const char *src, size_t len, json_tok *toks, int cap,
               char *err, size_t errlen)
{
    *d = (json_doc){ .src = src, .len = len, .tok = toks, .n = 0, .cap = cap };
    parser p = { .d = d, .pos = 0, .err = err, .errlen = errlen };
    if (len > JSON_MAX_BYTES) {
        snprintf(err, errlen, "%zu bytes, more than the limit of %d", len, JSON_MAX_BYTES);
        return -1;
    }
    if (cap < 1) { snprintf(err, errlen, "no room for tokens"); return -1; }
    if (memchr(src, '\0', len)) {
        p.pos = (size_t)((const char *)memchr(src, '\0', len) - src);
        return fail(&p, "NUL byte in the text");
    }
    if (parse_value(&p, 0) < 0) return -1;
    skip_ws(&p);
    if (p.pos != len) return fail(&p, "text after the value");
    return 0;
}

/* Compare the raw (escaped) key text: keys we look up are plain ASCII without
 * escapes, so a key written with escapes never matches, which is safe. */
static int raw_eq(const json_doc *d, int t, const char *s)
{
    const json_tok *k = &d->tok[t];
    size_t n = strlen(s);
    return k->type == JSON_STRING && k->end - k->start == n && memcmp(d->src + k->start, s, n) == 0;
}

int json_get(const json_doc *d, int obj, const char *key)
{
    if (obj < 0 || obj >= d->n || d->tok[obj].type != JSON_OBJECT) return -1;
    int found = -1;
    for (int k = d->tok[obj].first; k >= 0; k = d->tok[k].next) {
        if (raw_eq(d, k, key)) {
            if (found >= 0) return -2;
            found = json_value(k);
        }
    }
    return found;
}

int json_number(const json_doc *d, int t, double *out)
{
    if (t < 0 || t >= d->n || d->tok[t].type != JSON_NUMBER) return -1;
    char buf[72];
    size_t n = d->tok[t].end - d->tok[t].start;
    if (n >= sizeof buf) return -1;
    memcpy(buf, d->src + d->tok[t].start, n);
    buf[n] = '\0';
    errno = 0;
    char *end;
    double v = strtod(buf, &end);
    if (*end || !isfinite(v)) return -1;   /* 1e999 overflows to inf: refused */
    *out = v;
    return 0;
}

int json_int64(const json_doc *d, int t, int64_t *out)
{
    if (t < 0 || t >= d->n || d->tok[t].type != JSON_NUMBER) return -1;
    char buf[72];
    size_t n = d->tok[t].end - d->tok[t].start;
    if (n >= sizeof buf) return -1;
    memcpy(buf, d->src + d->tok[t].start, n);
    buf[n] = '\0';
    if (strpbrk(buf, ".eE")) return -1;
    errno = 0;
    char *end;
    long long v = strtoll(buf, &end, 10);
    if (errno || *end) return -1;
    *out = (int64_t)v;
    return 0;
}

static size_t put_utf8(char *o, unsigned cp)
{
    if (cp < 0x80) { o[0] = (char)cp; return 1; }
    if (cp < 0x800) { o[0] = (char)(0xC0 | (cp >> 6)); o[1] = (char)(0x80 | (cp & 0x3F)); return 2; }
    if (cp < 0x10000) {
        o[0] = (char)(0xE0 | (cp >> 12)); o[1] = (char)(0x80 | ((cp >> 6) & 0x3F));
        o[2] = (char)(0x80 | (cp & 0x3F)); return 3;
    }
    o[0] = (char)(0xF0 | (cp >> 18)); o[1] = (char)(0x80 | ((cp >> 12) & 0x3F));
    o[2] = (char)(0x80 | ((cp >> 6) & 0x3F)); o[3] = (char)(0x80 | (cp & 0x3F));
    return 4;
}

int json_string(const json_doc *d, int t, char *out, size_t n)
{
    if (t < 0 || t >= d->n || d->tok[t].type != JSON_STRING || n == 0) return -1;
    const char *s = d->src;
    size_t i = d->tok[t].start, end = d->tok[t].end, o = 0;
    while (i < end) {
        char tmp[4];
        size_t k = 1;
        if (s[i] != '\\') { tmp[0] = s[i]; i++; }
        else {
            char e = s[i + 1];
            if (e == 'u') {
                unsigned u = 0, lo = 0;
                read_hex4(s + i + 2, end - i - 2, &u);   /* checked by the tokeniser */
                i += 6;
                if (u >= 0xD800 && u <= 0xDBFF) {
                    read_hex4(s + i + 2, end - i - 2, &lo);
                    i += 6;
                    u = 0x10000 + ((u - 0xD800) << 10) + (lo - 0xDC00);
                }
                if (u == 0) return -1;
                k = put_utf8(tmp, u);
            } else {
                tmp[0] = e == 'b' ? '\b' : e == 'f' ? '\f' : e == 'n' ? '\n' : e == 'r' ? '\r'
                         : e == 't' ? '\t' : e;
                i += 2;
            }
        }
        if (o + k >= n) return -1;
        memcpy(out + o, tmp, k);
        o += k;
    }
    out[o] = '\0';
    return 0;
}

int json_string_eq(const json_doc *d, int t, const char *s)
{
    char buf[256];
    return json_string(d, t, buf, sizeof buf) == 0 && strcmp(buf, s) == 0;
}

const char *json_type_name(int type)
{
    switch (type) {
    case JSON_OBJECT: return "an object";
    case JSON_ARRAY: return "an array";
    case JSON_STRING: return "a string";
    case JSON_NUMBER: return "a number";
    case JSON_TRUE: case JSON_FALSE: return "a boolean";
    case JSON_NULL: return "null";
    default: return "nothing";
    }
}
