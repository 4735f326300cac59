/* SPDX-License-Identifier: MIT */
/* toml_config.c - bounded file reading and the typed getters of toml_config.h. The
 * document's storage is toml_doc.c, parsing toml++'s (toml_parse.cpp). */
#include "toml_config.h"
#include "toml_doc.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

toml_doc *toml_parse_file(const char *path, char *err, size_t errlen)
{
    /* open + fstat on the descriptor: the checked file is the one read. */
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) {
        if (err && errlen) snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        if (err && errlen) snprintf(err, errlen, "%s: cannot stat: %s", path, strerror(errno));
        close(fd);
        return NULL;
    }
    if (!S_ISREG(st.st_mode)) {
        if (err && errlen)
            snprintf(err, errlen, "%s: not a regular file (%s): a config must be a file",
                     path, S_ISDIR(st.st_mode) ? "a directory" : S_ISCHR(st.st_mode) ? "a device"
                     : S_ISFIFO(st.st_mode) ? "a pipe" : "special");
        close(fd);
        return NULL;
    }
    if (st.st_size > TOML_MAX_FILE) {
        if (err && errlen) snprintf(err, errlen, "%s: %lld bytes, larger than the %d-byte limit "
                                    "for a config file", path, (long long)st.st_size, TOML_MAX_FILE);
        close(fd);
        return NULL;
    }
    FILE *f = fdopen(fd, "rb");
    if (!f) {
        if (err && errlen) snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        close(fd);
        return NULL;
    }
    size_t cap = (size_t)st.st_size + 2, n = 0;
    char *buf = malloc(cap);
    if (!buf) { fclose(f); if (err && errlen) snprintf(err, errlen, "%s: out of memory", path); return NULL; }
    /* Read at most TOML_MAX_FILE + 1 bytes: a file that grew past the limit is refused. */
    for (;;) {
        if (n + 1 >= cap) {
            if (cap > (size_t)TOML_MAX_FILE + 1) break;
            size_t nc = cap * 2 > (size_t)TOML_MAX_FILE + 2 ? (size_t)TOML_MAX_FILE + 2 : cap * 2;
            char *nb = realloc(buf, nc);
            if (!nb) { free(buf); fclose(f); if (err && errlen) snprintf(err, errlen, "%s: out of memory", path); return NULL; }
            buf = nb;
            cap = nc;
        }
        size_t got = fread(buf + n, 1, cap - 1 - n, f);
        n += got;
        if (got == 0) break;
    }
    if (n > (size_t)TOML_MAX_FILE) {
        free(buf);
        fclose(f);
        if (err && errlen) snprintf(err, errlen, "%s: larger than the %d-byte limit for a config "
                                    "file", path, TOML_MAX_FILE);
        return NULL;
    }
    int rd_err = ferror(f);
    fclose(f);
    if (rd_err) {
        free(buf);
        if (err && errlen) snprintf(err, errlen, "%s: read error", path);
        return NULL;
    }
    buf[n] = '\0';
    if (strlen(buf) != n) {
        /* An embedded NUL would silently truncate the text. */
        size_t at = strlen(buf);
        int line = 1;
        for (size_t i = 0; i < at; i++) line += buf[i] == '\n';
        free(buf);
        if (err && errlen) snprintf(err, errlen, "%s:%d: NUL byte in file", path, line);
        return NULL;
    }
    toml_doc *d = toml_parse_string(buf, path, err, errlen);
    free(buf);
    return d;
}

/* ---- typed getters --------------------------------------------------------- */

static int kerr(const toml_doc *d, const toml_value *v, const char *table, const char *key,
                char *err, size_t errlen, const char *fmt, ...)
{
    if (err && errlen) {
        int n;
        if (v) n = snprintf(err, errlen, "%s:%d: [%s] %s: ", toml_name(d), v->line, table, key);
        else   n = snprintf(err, errlen, "%s: [%s] %s: ", toml_name(d), table, key);
        if (n >= 0 && (size_t)n < errlen) {
            va_list ap;
            va_start(ap, fmt);
            vsnprintf(err + n, errlen - (size_t)n, fmt, ap);
            va_end(ap);
        }
    }
    return -1;
}

static const char *type_name(const toml_value *v)
{
    switch (v->type) {
    case TOML_NUMBER: return "number";
    case TOML_STRING: return "string";
    case TOML_BOOL: return "bool";
    case TOML_ARRAY: return "array";
    case TOML_DATETIME: return "date-time";
    case TOML_TABLE: return "table";
    }
    return "?";
}

static const toml_value *need(const toml_doc *d, const char *table, const char *key,
                              const char *expected, char *err, size_t errlen)
{
    const toml_value *v = toml_get(d, table, key);
    if (!v) {
        if (!toml_has_table(d, table))
            kerr(d, NULL, table, key, err, errlen, "missing (no table [%s]; expected %s)", table, expected);
        else
            kerr(d, NULL, table, key, err, errlen, "missing key (expected %s)", expected);
    }
    return v;
}

int toml_get_number(const toml_doc *d, const char *table, const char *key,
                    double *out, char *err, size_t errlen)
{
    const toml_value *v = need(d, table, key, "a number", err, errlen);
    if (!v) return -1;
    if (v->type != TOML_NUMBER)
        return kerr(d, v, table, key, err, errlen, "expected a number, got %s", type_name(v));
    if (!isfinite(v->number))
        return kerr(d, v, table, key, err, errlen, "expected a finite number, got %g", v->number);
    *out = v->number;
    return 0;
}

int toml_get_int(const toml_doc *d, const char *table, const char *key,
                 int *out, char *err, size_t errlen)
{
    const toml_value *v = need(d, table, key, "an integer", err, errlen);
    if (!v) return -1;
    if (v->type != TOML_NUMBER || !v->is_integer)
        return kerr(d, v, table, key, err, errlen, "expected an integer, got %s",
                    v->type == TOML_NUMBER ? "a non-integer number" : type_name(v));
    if (v->integer < -2147483647LL - 1 || v->integer > 2147483647LL)
        return kerr(d, v, table, key, err, errlen, "integer %lld outside the 32-bit range", v->integer);
    *out = (int)v->integer;
    return 0;
}

int toml_get_bool(const toml_doc *d, const char *table, const char *key,
                  int *out, char *err, size_t errlen)
{
    const toml_value *v = need(d, table, key, "true or false", err, errlen);
    if (!v) return -1;
    if (v->type != TOML_BOOL)
        return kerr(d, v, table, key, err, errlen, "expected true or false, got %s", type_name(v));
    *out = v->boolean;
    return 0;
}

int toml_get_string(const toml_doc *d, const char *table, const char *key,
                    char *out, size_t outlen, char *err, size_t errlen)
{
    const toml_value *v = need(d, table, key, "a string", err, errlen);
    if (!v) return -1;
    if (v->type != TOML_STRING)
        return kerr(d, v, table, key, err, errlen, "expected a string, got %s", type_name(v));
    if (strlen(v->string) >= outlen)
        return kerr(d, v, table, key, err, errlen, "string longer than %zu characters", outlen - 1);
    memcpy(out, v->string, strlen(v->string) + 1);
    return 0;
}

/* Fill out[n] from an array value; what describes the array for messages. */
static int fill_vec(const toml_doc *d, const toml_value *v, const char *table, const char *key,
                    double *out, size_t n, int want_int, const char *what, char *err, size_t errlen)
{
    if (v->type != TOML_ARRAY)
        return kerr(d, v, table, key, err, errlen, "expected %s, got %s", what, type_name(v));
    if (v->n_items != n)
        return kerr(d, v, table, key, err, errlen, "expected %s, got %zu elements", what, v->n_items);
    for (size_t i = 0; i < n; i++) {
        const toml_value *it = &v->items[i];
        if (it->type != TOML_NUMBER || (want_int && !it->is_integer))
            return kerr(d, it, table, key, err, errlen, "expected %s, element %zu is %s", what, i,
                        it->type == TOML_NUMBER ? "not an integer" : type_name(it));
        if (!isfinite(it->number))
            return kerr(d, it, table, key, err, errlen, "expected %s, element %zu is %g", what, i,
                        it->number);
        out[i] = it->number;
    }
    return 0;
}

int toml_get_vec(const toml_doc *d, const char *table, const char *key,
                 double *out, size_t n, char *err, size_t errlen)
{
    char what[64];
    snprintf(what, sizeof what, "an array of %zu numbers", n);
    const toml_value *v = need(d, table, key, what, err, errlen);
    if (!v) return -1;
    return fill_vec(d, v, table, key, out, n, 0, what, err, errlen);
}

int toml_get_ivec(const toml_doc *d, const char *table, const char *key,
                  int *out, size_t n, char *err, size_t errlen)
{
    char what[64];
    snprintf(what, sizeof what, "an array of %zu integers", n);
    const toml_value *v = need(d, table, key, what, err, errlen);
    if (!v) return -1;
    if (v->type != TOML_ARRAY || v->n_items != n)
        return fill_vec(d, v, table, key, NULL, n, 1, what, err, errlen);
    for (size_t i = 0; i < n; i++) {
        const toml_value *it = &v->items[i];
        if (it->type != TOML_NUMBER || !it->is_integer || it->integer < -2147483647LL - 1 ||
            it->integer > 2147483647LL)
            return kerr(d, it, table, key, err, errlen, "expected %s, element %zu is %s", what, i,
                        it->type == TOML_NUMBER ? "not a 32-bit integer" : type_name(it));
        out[i] = (int)it->integer;
    }
    return 0;
}

int toml_get_mat(const toml_doc *d, const char *table, const char *key,
                 double *out, size_t rows, size_t cols, char *err, size_t errlen)
{
    char what[80];
    snprintf(what, sizeof what, "a %zux%zu matrix (%zu arrays of %zu numbers)", rows, cols, rows, cols);
    const toml_value *v = need(d, table, key, what, err, errlen);
    if (!v) return -1;
    if (v->type != TOML_ARRAY)
        return kerr(d, v, table, key, err, errlen, "expected %s, got %s", what, type_name(v));
    if (v->n_items != rows)
        return kerr(d, v, table, key, err, errlen, "expected %s, got %zu rows", what, v->n_items);
    for (size_t r = 0; r < rows; r++) {
        const toml_value *row = &v->items[r];
        if (row->type != TOML_ARRAY || row->n_items != cols)
            return kerr(d, row, table, key, err, errlen, "expected %s, row %zu is %s of %zu", what, r,
                        type_name(row), row->type == TOML_ARRAY ? row->n_items : (size_t)1);
        if (fill_vec(d, row, table, key, out + r * cols, cols, 0, what, err, errlen)) return -1;
    }
    return 0;
}

int toml_check_keys(const toml_doc *d, const char *table, const char *const *allowed,
                    char *err, size_t errlen)
{
    for (size_t i = 0; i < toml_n_entries(d); i++) {
        const char *t, *key;
        const toml_value *v = toml_entry_at(d, i, &t, &key, NULL);
        if (strcmp(t, table)) continue;
        int ok = 0;
        for (const char *const *a = allowed; *a; a++)
            if (!strcmp(*a, key)) { ok = 1; break; }
        if (!ok)
            return kerr(d, v, table, key, err, errlen, "unknown key");
    }
    return 0;
}
