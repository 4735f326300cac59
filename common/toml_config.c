/* SPDX-License-Identifier: MIT */
/* toml_config.c - the storage of a parsed config document, bounded file reading, and
 * the typed getters of toml_config.h. Parsing is toml++'s (toml_parse.cpp). */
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

typedef struct {
    char *table;
    char *key;
    toml_value value;
    int  read;                 /* looked up by toml_get (a loader used it) */
} toml_entry;

typedef struct {
    char *name;
    int  line;
} toml_table;

struct toml_doc {
    char name[256];
    toml_entry *entries;
    size_t n_entries, cap_entries;
    toml_table *tables;
    size_t n_tables, cap_tables;
};

void toml_value_free(toml_value *v)
{
    if (!v) return;
    free(v->string);
    for (size_t i = 0; i < v->n_items; i++) {
        toml_value_free(&v->items[i]);
        if (v->keys) free(v->keys[i]);
    }
    free(v->items);
    free(v->keys);
    memset(v, 0, sizeof *v);
}

void toml_free(toml_doc *doc)
{
    if (!doc) return;
    for (size_t i = 0; i < doc->n_entries; i++) {
        toml_value_free(&doc->entries[i].value);
        free(doc->entries[i].table);
        free(doc->entries[i].key);
    }
    for (size_t i = 0; i < doc->n_tables; i++) free(doc->tables[i].name);
    free(doc->entries);
    free(doc->tables);
    free(doc);
}

toml_doc *toml_doc_new(const char *name)
{
    toml_doc *d = calloc(1, sizeof *d);
    if (d) snprintf(d->name, sizeof d->name, "%s", name ? name : "<string>");
    return d;
}

static toml_entry *find_entry(const toml_doc *d, const char *table, const char *key)
{
    for (size_t i = 0; i < d->n_entries; i++)
        if (!strcmp(d->entries[i].table, table) && !strcmp(d->entries[i].key, key))
            return &d->entries[i];
    return NULL;
}

int toml_doc_add_table(toml_doc *d, const char *table, int line)
{
    if (toml_has_table(d, table)) return 0;
    if (d->n_tables == d->cap_tables) {
        size_t nc = d->cap_tables ? d->cap_tables * 2 : 16;
        toml_table *nt = realloc(d->tables, nc * sizeof *nt);
        if (!nt) return -1;
        d->tables = nt;
        d->cap_tables = nc;
    }
    char *name = strdup(table);
    if (!name) return -1;
    d->tables[d->n_tables].name = name;
    d->tables[d->n_tables].line = line;
    d->n_tables++;
    return 0;
}

toml_value *toml_doc_add_entry(toml_doc *d, const char *table, const char *key, int *dup)
{
    *dup = find_entry(d, table, key) != NULL;
    if (*dup) return NULL;
    if (d->n_entries == d->cap_entries) {
        size_t nc = d->cap_entries ? d->cap_entries * 2 : 64;
        toml_entry *ne = realloc(d->entries, nc * sizeof *ne);
        if (!ne) return NULL;
        d->entries = ne;
        d->cap_entries = nc;
    }
    toml_entry *e = &d->entries[d->n_entries];
    memset(e, 0, sizeof *e);
    e->table = strdup(table);
    e->key = strdup(key);
    if (!e->table || !e->key) {
        free(e->table);
        free(e->key);
        return NULL;
    }
    d->n_entries++;
    return &e->value;
}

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

const char *toml_name(const toml_doc *doc) { return doc ? doc->name : ""; }

int toml_has_table(const toml_doc *doc, const char *table)
{
    for (size_t i = 0; i < doc->n_tables; i++)
        if (!strcmp(doc->tables[i].name, table)) return 1;
    return 0;
}

const toml_value *toml_get(const toml_doc *doc, const char *table, const char *key)
{
    /* The entries are the doc's own storage, not const: marking one as read is
     * bookkeeping (toml_entry_at), not a change of the document. */
    toml_entry *e = find_entry(doc, table, key);
    if (!e) return NULL;
    e->read = 1;
    return &e->value;
}

size_t toml_n_entries(const toml_doc *doc) { return doc ? doc->n_entries : 0; }

const toml_value *toml_entry_at(const toml_doc *doc, size_t i, const char **table,
                                const char **key, int *was_read)
{
    if (!doc || i >= doc->n_entries) return NULL;
    const toml_entry *e = &doc->entries[i];
    if (table) *table = e->table;
    if (key) *key = e->key;
    if (was_read) *was_read = e->read;
    return &e->value;
}

/* ---- typed getters --------------------------------------------------------- */

static int kerr(const toml_doc *d, const toml_value *v, const char *table, const char *key,
                char *err, size_t errlen, const char *fmt, ...)
{
    if (err && errlen) {
        int n;
        if (v) n = snprintf(err, errlen, "%s:%d: [%s] %s: ", d->name, v->line, table, key);
        else   n = snprintf(err, errlen, "%s: [%s] %s: ", d->name, table, key);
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
    for (size_t i = 0; i < d->n_entries; i++) {
        const toml_entry *e = &d->entries[i];
        if (strcmp(e->table, table)) continue;
        int ok = 0;
        for (const char *const *a = allowed; *a; a++)
            if (!strcmp(*a, e->key)) { ok = 1; break; }
        if (!ok)
            return kerr(d, &e->value, table, e->key, err, errlen, "unknown key");
    }
    return 0;
}
