/* SPDX-License-Identifier: MIT */
/* strike_file.c - read and check a strike file (strike_file.h). */
#include "strike_file.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "json_lite.h"

typedef struct {
    json_doc d;
    char    *err;
    size_t   errlen;
} ctx;

static int bad(ctx *c, const char *field, const char *fmt, const char *detail)
{
    char why[192];
    snprintf(why, sizeof why, fmt, detail);
    snprintf(c->err, c->errlen, "%s: %s", field, why);
    return -1;
}

/* The member `key` of obj, required or optional, of one JSON type (0: any). */
static int member(ctx *c, int obj, const char *key, const char *field, int type, int required, int *out)
{
    int v = json_get(&c->d, obj, key);
    if (v == -2) return bad(c, field, "%s", "given twice");
    if (v == -1) {
        if (required) return bad(c, field, "%s", "missing");
        *out = -1;
        return 0;
    }
    if (type && c->d.tok[v].type != type)
        return bad(c, field, "is %s", json_type_name(c->d.tok[v].type));
    *out = v;
    return 0;
}

static int number(ctx *c, int t, const char *field, double *out)
{
    if (c->d.tok[t].type != JSON_NUMBER) return bad(c, field, "is %s, expected a number", json_type_name(c->d.tok[t].type));
    if (json_number(&c->d, t, out) != 0) return bad(c, field, "%s", "not a finite number");
    return 0;
}

static int array_n(ctx *c, int arr, const char *field, int n, double *out)
{
    if (c->d.tok[arr].type != JSON_ARRAY) return bad(c, field, "is %s, expected an array", json_type_name(c->d.tok[arr].type));
    if (c->d.tok[arr].size != n) {
        char d[64];
        snprintf(d, sizeof d, "%d numbers, expected %d", c->d.tok[arr].size, n);
        return bad(c, field, "%s", d);
    }
    int i = 0;
    for (int t = c->d.tok[arr].first; t >= 0; t = c->d.tok[t].next, i++) {
        char f[64];
        snprintf(f, sizeof f, "%s[%d]", field, i);
        if (number(c, t, f, &out[i]) != 0) return -1;
    }
    return 0;
}

static int check_keys(ctx *c, int obj, const char *where, const char *const *allowed)
{
    for (int k = c->d.tok[obj].first; k >= 0; k = c->d.tok[k].next) {
        int ok = 0;
        for (const char *const *a = allowed; *a; a++) {
            size_t n = strlen(*a);
            if (c->d.tok[k].end - c->d.tok[k].start == n && memcmp(c->d.src + c->d.tok[k].start, *a, n) == 0) ok = 1;
        }
        if (!ok) {
            char key[48];
            if (json_string(&c->d, k, key, sizeof key) != 0) snprintf(key, sizeof key, "(unprintable)");
            char f[96];
            snprintf(f, sizeof f, "%s%s", where, key);
            return bad(c, f, "%s", "unknown key");
        }
    }
    return 0;
}

static int parse_dmp(ctx *c, int dmp, strike_file *s)
{
    static const char *const keys[] = { "n_basis", "q_start", "q_hit", "qd_hit", "t_hit", "t_end", "weights", NULL };
    if (check_keys(c, dmp, "dmp.", keys) != 0) return -1;
    int t;
    int64_t nb;
    if (member(c, dmp, "n_basis", "dmp.n_basis", JSON_NUMBER, 1, &t) != 0) return -1;
    if (json_int64(&c->d, t, &nb) != 0 || nb < 1 || nb > DMP_MAX_BASIS)
        return bad(c, "dmp.n_basis", "%s", "not an integer in 1..64");
    s->n_basis = (int32_t)nb;
    if (member(c, dmp, "q_start", "dmp.q_start", 0, 1, &t) != 0 || array_n(c, t, "dmp.q_start", WAM_DOF, s->q_start) != 0) return -1;
    if (member(c, dmp, "q_hit", "dmp.q_hit", 0, 1, &t) != 0 || array_n(c, t, "dmp.q_hit", WAM_DOF, s->q_hit) != 0) return -1;
    if (member(c, dmp, "qd_hit", "dmp.qd_hit", 0, 1, &t) != 0 || array_n(c, t, "dmp.qd_hit", WAM_DOF, s->qd_hit) != 0) return -1;
    if (member(c, dmp, "t_hit", "dmp.t_hit", 0, 1, &t) != 0 || number(c, t, "dmp.t_hit", &s->t_hit) != 0) return -1;
    if (member(c, dmp, "t_end", "dmp.t_end", 0, 1, &t) != 0 || number(c, t, "dmp.t_end", &s->t_end) != 0) return -1;
    int w;
    if (member(c, dmp, "weights", "dmp.weights", JSON_ARRAY, 1, &w) != 0) return -1;
    if (c->d.tok[w].size != WAM_DOF) {
        char d[64];
        snprintf(d, sizeof d, "%d rows, expected %d (one per joint)", c->d.tok[w].size, WAM_DOF);
        return bad(c, "dmp.weights", "%s", d);
    }
    int j = 0;
    for (int row = c->d.tok[w].first; row >= 0; row = c->d.tok[row].next, j++) {
        char f[48];
        snprintf(f, sizeof f, "dmp.weights[%d]", j);
        if (array_n(c, row, f, s->n_basis, &s->weights[j * s->n_basis]) != 0) return -1;
    }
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
    static json_tok toks[STRIKE_MAX_TOKENS];   /* non-RT, one parse at a time */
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
    char jerr[160];
    if (json_parse(&c.d, buf, len, toks, STRIKE_MAX_TOKENS, jerr, sizeof jerr) != 0)
        return bad(&c, "not valid JSON", "%s", jerr);
    if (c.d.tok[0].type != JSON_OBJECT) return bad(&c, "file", "top level is %s, expected an object", json_type_name(c.d.tok[0].type));
    static const char *const keys[] = { "format", "version", "config_hash", "rate_hz", "noise_seed", "dmp",
                                        "configs", "source", "units", "theta", "outcome", NULL };
    if (check_keys(&c, 0, "", keys) != 0) return -1;
    int t;
    if (member(&c, 0, "format", "format", JSON_STRING, 1, &t) != 0) return -1;
    if (!json_string_eq(&c.d, t, STRIKE_FORMAT)) return bad(&c, "format", "%s", "not \"" STRIKE_FORMAT "\"");
    int64_t v;
    if (member(&c, 0, "version", "version", JSON_NUMBER, 1, &t) != 0) return -1;
    if (json_int64(&c.d, t, &v) != 0 || v != STRIKE_VERSION)
        return bad(&c, "version", "%s", "unsupported (this rt_ctrl reads version 1)");
    if (member(&c, 0, "config_hash", "config_hash", JSON_STRING, 1, &t) != 0) return -1;
    if (json_string(&c.d, t, s->config_hash, sizeof s->config_hash) != 0 || strlen(s->config_hash) != 16
        || strspn(s->config_hash, "0123456789abcdef") != 16)
        return bad(&c, "config_hash", "%s", "not 16 lower-case hex digits");
    if (member(&c, 0, "rate_hz", "rate_hz", 0, 1, &t) != 0 || number(&c, t, "rate_hz", &s->rate_hz) != 0) return -1;
    if (!(s->rate_hz >= 50.0 && s->rate_hz <= 2000.0)) {
        char d[64];
        snprintf(d, sizeof d, "%g outside 50..2000 Hz", s->rate_hz);
        return bad(&c, "rate_hz", "%s", d);
    }
    if (member(&c, 0, "noise_seed", "noise_seed", JSON_NUMBER, 1, &t) != 0) return -1;
    if (json_int64(&c.d, t, &s->noise_seed) != 0 || s->noise_seed < 0)
        return bad(&c, "noise_seed", "%s", "not an integer in 0..2^63-1");
    if (member(&c, 0, "dmp", "dmp", JSON_OBJECT, 1, &t) != 0 || parse_dmp(&c, t, s) != 0) return -1;
    static const char *const objs[] = { "configs", "source", "units", "outcome" };
    for (size_t i = 0; i < sizeof objs / sizeof *objs; i++)
        if (member(&c, 0, objs[i], objs[i], JSON_OBJECT, 0, &t) != 0) return -1;
    if (member(&c, 0, "theta", "theta", JSON_ARRAY, 0, &t) != 0) return -1;
    int src;
    if (member(&c, 0, "source", "source", JSON_OBJECT, 0, &src) == 0 && src >= 0) {
        int d = json_get(&c.d, src, "description");
        if (d >= 0 && json_string(&c.d, d, s->source, sizeof s->source) != 0) s->source[0] = '\0';
    }
    return 0;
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
