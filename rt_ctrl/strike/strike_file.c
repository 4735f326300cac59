/* SPDX-License-Identifier: MIT */
/* strike_file.c - read and check a strike file (strike_file.h). */
#include "strike/strike_file.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

/* Nesting and value bounds of a strike file (jansson's own depth limit is 2048). */
#define STRIKE_MAX_DEPTH 16

typedef struct {
    char  *err;
    size_t errlen;
} ctx;

static int bad(ctx *c, const char *field, const char *fmt, const char *detail)
{
    char why[256];
    snprintf(why, sizeof why, fmt, detail);
    snprintf(c->err, c->errlen, "%s: %s", field, why);
    return -1;
}

static const char *type_name(const json_t *v)
{
    switch (json_typeof(v)) {
    case JSON_OBJECT: return "an object";
    case JSON_ARRAY: return "an array";
    case JSON_STRING: return "a string";
    case JSON_INTEGER: case JSON_REAL: return "a number";
    case JSON_TRUE: case JSON_FALSE: return "a boolean";
    case JSON_NULL: return "null";
    }
    return "nothing";
}

/* The member `key` of obj, required or optional: *out, or NULL when absent and
 * optional. Duplicate keys never get here (JSON_REJECT_DUPLICATES). */
static int member(ctx *c, const json_t *obj, const char *key, const char *field, int required, json_t **out)
{
    *out = json_object_get(obj, key);
    if (!*out && required) return bad(c, field, "%s", "missing");
    return 0;
}

static int number(ctx *c, const json_t *v, const char *field, double *out)
{
    if (!json_is_number(v)) return bad(c, field, "is %s, expected a number", type_name(v));
    *out = json_number_value(v);
    if (!isfinite(*out)) return bad(c, field, "%s", "not a finite number");
    return 0;
}

/* An integer written without fraction or exponent (jansson: JSON_INTEGER). */
static int integer(const json_t *v, int64_t *out)
{
    if (!json_is_integer(v)) return -1;
    *out = (int64_t)json_integer_value(v);
    return 0;
}

static int array_n(ctx *c, const json_t *arr, const char *field, int n, double *out)
{
    if (!json_is_array(arr)) return bad(c, field, "is %s, expected an array", type_name(arr));
    if (json_array_size(arr) != (size_t)n) {
        char d[64];
        snprintf(d, sizeof d, "%zu numbers, expected %d", json_array_size(arr), n);
        return bad(c, field, "%s", d);
    }
    for (int i = 0; i < n; i++) {
        char f[64];
        snprintf(f, sizeof f, "%s[%d]", field, i);
        if (number(c, json_array_get(arr, (size_t)i), f, &out[i]) != 0) return -1;
    }
    return 0;
}

static int check_keys(ctx *c, const json_t *obj, const char *where, const char *const *allowed)
{
    const char *key;
    json_t *v;
    json_object_foreach((json_t *)obj, key, v) {
        int ok = 0;
        for (const char *const *a = allowed; *a; a++)
            if (strcmp(key, *a) == 0) ok = 1;
        if (!ok) {
            char f[96];
            snprintf(f, sizeof f, "%s%.47s", where, key);
            return bad(c, f, "%s", "unknown key");
        }
    }
    return 0;
}

/* Depth and value count of the whole document: bounds of this reader, tighter than jansson's. */
static int walk(const json_t *v, int depth, long *count)
{
    if (++*count > STRIKE_MAX_TOKENS) return -1;
    if (depth > STRIKE_MAX_DEPTH) return -2;
    if (json_is_array(v)) {
        size_t i;
        json_t *e;
        json_array_foreach((json_t *)v, i, e) {
            int r = walk(e, depth + 1, count);
            if (r) return r;
        }
    } else if (json_is_object(v)) {
        const char *k;
        json_t *e;
        json_object_foreach((json_t *)v, k, e) {
            ++*count;   /* the key */
            int r = walk(e, depth + 1, count);
            if (r) return r;
        }
    }
    return 0;
}

static int parse_dmp(ctx *c, const json_t *dmp, strike_file *s)
{
    static const char *const keys[] = { "n_basis", "q_start", "q_hit", "qd_hit", "t_hit", "t_end", "weights", NULL };
    if (check_keys(c, dmp, "dmp.", keys) != 0) return -1;
    json_t *t;
    int64_t nb;
    if (member(c, dmp, "n_basis", "dmp.n_basis", 1, &t) != 0) return -1;
    if (integer(t, &nb) != 0 || nb < 1 || nb > DMP_MAX_BASIS)
        return bad(c, "dmp.n_basis", "%s", "not an integer in 1..64");
    s->n_basis = (int32_t)nb;
    if (member(c, dmp, "q_start", "dmp.q_start", 1, &t) != 0 || array_n(c, t, "dmp.q_start", WAM_DOF, s->q_start) != 0) return -1;
    if (member(c, dmp, "q_hit", "dmp.q_hit", 1, &t) != 0 || array_n(c, t, "dmp.q_hit", WAM_DOF, s->q_hit) != 0) return -1;
    if (member(c, dmp, "qd_hit", "dmp.qd_hit", 1, &t) != 0 || array_n(c, t, "dmp.qd_hit", WAM_DOF, s->qd_hit) != 0) return -1;
    if (member(c, dmp, "t_hit", "dmp.t_hit", 1, &t) != 0 || number(c, t, "dmp.t_hit", &s->t_hit) != 0) return -1;
    if (member(c, dmp, "t_end", "dmp.t_end", 1, &t) != 0 || number(c, t, "dmp.t_end", &s->t_end) != 0) return -1;
    json_t *w;
    if (member(c, dmp, "weights", "dmp.weights", 1, &w) != 0) return -1;
    if (!json_is_array(w)) return bad(c, "dmp.weights", "is %s", type_name(w));
    if (json_array_size(w) != WAM_DOF) {
        char d[64];
        snprintf(d, sizeof d, "%zu rows, expected %d (one per joint)", json_array_size(w), WAM_DOF);
        return bad(c, "dmp.weights", "%s", d);
    }
    for (int j = 0; j < WAM_DOF; j++) {
        char f[48];
        snprintf(f, sizeof f, "dmp.weights[%d]", j);
        if (array_n(c, json_array_get(w, (size_t)j), f, s->n_basis, &s->weights[j * s->n_basis]) != 0) return -1;
    }
    return 0;
}

/* The contextual fields: shapes here, limits by validate_sample (strike_play.c). */
static int parse_context(ctx *c, const json_t *root, strike_file *s)
{
    static const char *const keys[] = { "n_context", "context_mean", "context_scale", "gain",
                                        "estimate_deadline", "fallback" };
    int given = 0;
    for (size_t i = 0; i < sizeof keys / sizeof *keys; i++) given += json_object_get(root, keys[i]) != NULL;
    if (given == 0) return 0;
    json_t *t;
    for (size_t i = 0; i < sizeof keys / sizeof *keys; i++)
        if (member(c, root, keys[i], keys[i], 1, &t) != 0) return -1;
    int64_t v;
    t = json_object_get(root, "n_context");
    if (integer(t, &v) != 0 || v != JOB_CONTEXT_MAX)
        return bad(c, "n_context", "%s", "not 6 (the serve estimate's position, velocity)");
    s->n_context = (int32_t)v;
    if (array_n(c, json_object_get(root, "context_mean"), "context_mean", s->n_context, s->context_mean) != 0
        || array_n(c, json_object_get(root, "context_scale"), "context_scale", s->n_context, s->context_scale) != 0)
        return -1;
    int np = 2 * WAM_DOF + 1 + WAM_DOF * s->n_basis;
    if (array_n(c, json_object_get(root, "gain"), "gain", np * s->n_context, s->gain) != 0) return -1;
    if (number(c, json_object_get(root, "estimate_deadline"), "estimate_deadline", &s->estimate_deadline) != 0)
        return -1;
    t = json_object_get(root, "fallback");
    if (integer(t, &v) != 0 || (v != JOB_FALLBACK_NOMINAL && v != JOB_FALLBACK_ABORT))
        return bad(c, "fallback", "%s", "not 0 (nominal) or 1 (abort)");
    s->fallback = (int32_t)v;
    return 0;
}

static int parse_doc(ctx *c, const json_t *root, strike_file *s)
{
    if (!json_is_object(root)) return bad(c, "file", "top level is %s, expected an object", type_name(root));
    static const char *const keys[] = { "format", "version", "config_hash", "rate_hz", "noise_seed", "dmp",
                                        "configs", "source", "units", "theta", "outcome", "n_context",
                                        "context_mean", "context_scale", "gain", "estimate_deadline",
                                        "fallback", NULL };
    if (check_keys(c, root, "", keys) != 0) return -1;
    json_t *t;
    if (member(c, root, "format", "format", 1, &t) != 0) return -1;
    if (!json_is_string(t)) return bad(c, "format", "is %s", type_name(t));
    if (strcmp(json_string_value(t), STRIKE_FORMAT) != 0) return bad(c, "format", "%s", "not \"" STRIKE_FORMAT "\"");
    int64_t v;
    if (member(c, root, "version", "version", 1, &t) != 0) return -1;
    if (!json_is_number(t)) return bad(c, "version", "is %s", type_name(t));
    if (integer(t, &v) != 0 || v != STRIKE_VERSION)
        return bad(c, "version", "%s", "unsupported (this rt_ctrl reads version 1)");
    if (member(c, root, "config_hash", "config_hash", 1, &t) != 0) return -1;
    if (!json_is_string(t)) return bad(c, "config_hash", "is %s", type_name(t));
    const char *h = json_string_value(t);
    if (json_string_length(t) != 16 || strspn(h, "0123456789abcdef") != 16)
        return bad(c, "config_hash", "%s", "not 16 lower-case hex digits");
    memcpy(s->config_hash, h, 17);
    if (member(c, root, "rate_hz", "rate_hz", 1, &t) != 0 || number(c, t, "rate_hz", &s->rate_hz) != 0) return -1;
    if (!(s->rate_hz >= 50.0 && s->rate_hz <= 2000.0)) {
        char d[64];
        snprintf(d, sizeof d, "%g outside 50..2000 Hz", s->rate_hz);
        return bad(c, "rate_hz", "%s", d);
    }
    if (member(c, root, "noise_seed", "noise_seed", 1, &t) != 0) return -1;
    if (!json_is_number(t)) return bad(c, "noise_seed", "is %s", type_name(t));
    if (integer(t, &s->noise_seed) != 0 || s->noise_seed < 0)
        return bad(c, "noise_seed", "%s", "not an integer in 0..2^63-1");
    if (member(c, root, "dmp", "dmp", 1, &t) != 0) return -1;
    if (!json_is_object(t)) return bad(c, "dmp", "is %s", type_name(t));
    if (parse_dmp(c, t, s) != 0) return -1;
    if (parse_context(c, root, s) != 0) return -1;
    static const char *const objs[] = { "configs", "source", "units", "outcome" };
    for (size_t i = 0; i < sizeof objs / sizeof *objs; i++) {
        t = json_object_get(root, objs[i]);
        if (t && !json_is_object(t)) return bad(c, objs[i], "is %s", type_name(t));
    }
    t = json_object_get(root, "theta");
    if (t && !json_is_array(t)) return bad(c, "theta", "is %s", type_name(t));
    json_t *src = json_object_get(root, "source"), *d = src ? json_object_get(src, "description") : NULL;
    if (json_is_string(d) && json_string_length(d) < sizeof s->source)
        memcpy(s->source, json_string_value(d), json_string_length(d) + 1);
    return 0;
}

long strike_utf8_invalid(const char *buf, size_t len)
{
    const unsigned char *p = (const unsigned char *)buf;
    size_t i = 0;
    while (i < len) {
        unsigned c = p[i];
        size_t k;
        unsigned cp, min;
        if (c < 0x80) { i++; continue; }
        if (c >= 0xC2 && c <= 0xDF) { k = 1; cp = c & 0x1F; min = 0x80; }
        else if (c >= 0xE0 && c <= 0xEF) { k = 2; cp = c & 0x0F; min = 0x800; }
        else if (c >= 0xF0 && c <= 0xF4) { k = 3; cp = c & 0x07; min = 0x10000; }
        else return (long)i;
        if (len - i <= k) return (long)i;
        for (size_t j = 1; j <= k; j++) {
            if ((p[i + j] & 0xC0) != 0x80) return (long)i;
            cp = (cp << 6) | (p[i + j] & 0x3F);
        }
        if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return (long)i;
        i += k + 1;
    }
    return -1;
}

void strike_text_safe(const char *in, char *out, size_t n)
{
    static const char hex[] = "0123456789abcdef";
    if (n == 0) return;
    size_t o = 0;
    const unsigned char *p = (const unsigned char *)in;
    for (size_t i = 0; p[i]; i++) {
        unsigned c = p[i];
        /* C0 controls, DEL, and the C1 controls U+0080..U+009F (UTF-8 C2 80..C2 9F),
         * which a terminal may also act on, become \xHH; bytes that are not UTF-8
         * (never in a parsed file) likewise. */
        int ctl = c < 0x20 || c == 0x7F;
        int c1 = c == 0xC2 && p[i + 1] >= 0x80 && p[i + 1] <= 0x9F;
        int bad = c >= 0x80 && strike_utf8_invalid((const char *)p + i, strnlen((const char *)p + i, 4)) == 0;
        if (ctl || c1 || bad) {
            if (c1) c = p[++i];
            if (o + 4 >= n) break;
            out[o++] = '\\'; out[o++] = 'x'; out[o++] = hex[c >> 4]; out[o++] = hex[c & 15];
            continue;
        }
        size_t k = c < 0x80 ? 1 : c < 0xE0 ? 2 : c < 0xF0 ? 3 : 4;   /* valid: whole sequence */
        if (o + k >= n) break;
        memcpy(out + o, p + i, k);
        o += k;
        i += k - 1;
    }
    out[o] = '\0';
}

int strike_file_parse(const char *buf, size_t len, strike_file *s, char *err, size_t errlen)
{
    ctx c = { .err = err, .errlen = errlen };
    memset(s, 0, sizeof *s);
    if (len > STRIKE_FILE_MAX) {
        char d[64];
        snprintf(d, sizeof d, "%zu bytes, more than the limit of %d", len, STRIKE_FILE_MAX);
        return bad(&c, "file", "%s", d);
    }
    long bad_at = strike_utf8_invalid(buf, len);
    if (bad_at >= 0) {
        char d[64];
        snprintf(d, sizeof d, "not valid UTF-8 (byte %ld)", bad_at + 1);
        return bad(&c, "file", "%s", d);
    }
    const char *nul = memchr(buf, '\0', len);
    if (nul) {
        char d[64];
        snprintf(d, sizeof d, "NUL byte in the text (byte %zu)", (size_t)(nul - buf) + 1);
        return bad(&c, "not valid JSON", "%s", d);
    }
    /* RFC 8259 only (jansson refuses comments, trailing commas, NaN, leading zeros,
     * lone surrogates, \u0000, text after the value); a key given twice is refused. */
    json_error_t je;
    json_t *root = json_loadb(buf, len, JSON_REJECT_DUPLICATES, &je);
    if (!root) {
        char d[200];
        snprintf(d, sizeof d, "line %d, column %d: %.150s", je.line, je.column, je.text);
        return bad(&c, "not valid JSON", "%s", d);
    }
    long count = 0;
    int w = walk(root, 1, &count);
    int rc;
    if (w == -1) rc = bad(&c, "file", "%s", "too many values (limit " STRIKE_MAX_TOKENS_STR ")");
    else if (w == -2) rc = bad(&c, "file", "%s", "nested deeper than 16 levels");
    else rc = parse_doc(&c, root, s);
    json_decref(root);
    if (rc != 0) memset(s, 0, sizeof *s);
    return rc;
}

int strike_file_load(const char *path, strike_file *s, char *err, size_t errlen)
{
    /* O_NONBLOCK: opening a FIFO (or a device) must not wait for a writer; only a
     * regular file is read at all. */
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "%s: file: not a regular file", path);
        close(fd);
        return -1;
    }
    if (st.st_size > STRIKE_FILE_MAX) {
        snprintf(err, errlen, "%s: file: %lld bytes, more than the limit of %d", path, (long long)st.st_size,
                 STRIKE_FILE_MAX);
        close(fd);
        return -1;
    }
    char *buf = malloc(STRIKE_FILE_MAX + 1);
    size_t n = 0;
    int rd_err = !buf;
    while (buf && n <= STRIKE_FILE_MAX) {
        ssize_t r = read(fd, buf + n, STRIKE_FILE_MAX + 1 - n);
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) { rd_err = 1; break; }
        if (r == 0) break;
        n += (size_t)r;
    }
    close(fd);
    if (rd_err) {
        snprintf(err, errlen, "%s: cannot read", path);
        free(buf);
        return -1;
    }
    char why[256];
    int rc = strike_file_parse(buf, n, s, why, sizeof why);
    free(buf);
    if (rc != 0) snprintf(err, errlen, "%s: %s", path, why);
    return rc;
}
