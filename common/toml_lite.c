/* SPDX-License-Identifier: MIT */
/* toml_lite.c - strict reader for the TOML subset described in toml_lite.h.
 * A recursive-descent parser over the whole text; values are kept in a flat
 * list of (table, key, value) entries, which is plenty for config files of a
 * few hundred keys. */
#include "toml_lite.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define TOML_MAX_DEPTH 8       /* array nesting; matrices need 2 */
#define TOML_NAME_MAX 64

typedef struct {
    char table[TOML_NAME_MAX];
    char key[TOML_NAME_MAX];
    toml_value value;
    int  read;                 /* looked up by toml_get (a loader used it) */
} toml_entry;

typedef struct {
    char name[TOML_NAME_MAX];
    int  line;
} toml_table;

struct toml_doc {
    char name[256];
    toml_entry *entries;
    size_t n_entries, cap_entries;
    toml_table *tables;
    size_t n_tables, cap_tables;
};

typedef struct {
    const char *s;     /* text */
    size_t pos;
    int line;
    const char *name;
    char *err;
    size_t errlen;
} parser;

static int perr(parser *p, const char *fmt, ...)
{
    if (p->err && p->errlen) {
        int n = snprintf(p->err, p->errlen, "%s:%d: ", p->name, p->line);
        if (n >= 0 && (size_t)n < p->errlen) {
            va_list ap;
            va_start(ap, fmt);
            vsnprintf(p->err + n, p->errlen - (size_t)n, fmt, ap);
            va_end(ap);
        }
    }
    return -1;
}

static void value_free(toml_value *v)
{
    if (!v) return;
    free(v->string);
    for (size_t i = 0; i < v->n_items; i++) value_free(&v->items[i]);
    free(v->items);
    memset(v, 0, sizeof *v);
}

void toml_free(toml_doc *doc)
{
    if (!doc) return;
    for (size_t i = 0; i < doc->n_entries; i++) value_free(&doc->entries[i].value);
    free(doc->entries);
    free(doc->tables);
    free(doc);
}

static char peek(const parser *p) { return p->s[p->pos]; }

/* Skip spaces and tabs (not newlines). */
static void skip_ws(parser *p)
{
    while (peek(p) == ' ' || peek(p) == '\t') p->pos++;
}

static void skip_comment(parser *p)
{
    if (peek(p) == '#')
        while (peek(p) && peek(p) != '\n') p->pos++;
}

/* Skip whitespace, newlines and comments (inside arrays). */
static void skip_ws_nl(parser *p)
{
    for (;;) {
        skip_ws(p);
        skip_comment(p);
        if (peek(p) == '\r' && p->s[p->pos + 1] == '\n') p->pos++;
        if (peek(p) == '\n') { p->pos++; p->line++; continue; }
        break;
    }
}

/* After a statement only a comment and the end of the line may follow. */
static int expect_eol(parser *p)
{
    skip_ws(p);
    skip_comment(p);
    if (peek(p) == '\r' && p->s[p->pos + 1] == '\n') p->pos++;
    if (peek(p) == '\n') { p->pos++; p->line++; return 0; }
    if (peek(p) == '\0') return 0;
    return perr(p, "unexpected '%c' after value (expected end of line)", peek(p));
}

static int is_bare(char c) { return isalnum((unsigned char)c) || c == '_' || c == '-'; }

static int parse_name(parser *p, char *out, int allow_dot, const char *what)
{
    size_t n = 0;
    while (is_bare(peek(p)) || (allow_dot && peek(p) == '.')) {
        if (n + 1 >= TOML_NAME_MAX) return perr(p, "%s too long", what);
        out[n++] = p->s[p->pos++];
    }
    out[n] = '\0';
    if (n == 0) {
        if (peek(p) == '"' || peek(p) == '\'')
            return perr(p, "quoted %ss are not supported", what);
        return perr(p, "expected a %s, found '%c'", what, peek(p) ? peek(p) : '?');
    }
    return 0;
}

static int parse_value(parser *p, toml_value *v, int depth);

static int parse_string(parser *p, toml_value *v)
{
    char quote = p->s[p->pos++];
    if (peek(p) == quote && p->s[p->pos + 1] == quote)
        return perr(p, "multi-line strings are not supported");
    size_t cap = 32, n = 0;
    char *buf = malloc(cap);
    if (!buf) return perr(p, "out of memory");
    for (;;) {
        char c = peek(p);
        if (c == '\0' || c == '\n') { free(buf); return perr(p, "unterminated string"); }
        p->pos++;
        if (c == quote) break;
        if (c == '\\' && quote == '"') {
            char e = peek(p);
            p->pos++;
            switch (e) {
            case '"': c = '"'; break;
            case '\\': c = '\\'; break;
            case 'n': c = '\n'; break;
            case 't': c = '\t'; break;
            case 'r': c = '\r'; break;
            default: free(buf); return perr(p, "unsupported escape '\\%c' in string", e ? e : '?');
            }
        }
        if (n + 2 > cap) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb) { free(buf); return perr(p, "out of memory"); }
            buf = nb;
        }
        buf[n++] = c;
    }
    buf[n] = '\0';
    v->type = TOML_STRING;
    v->string = buf;
    return 0;
}

static int parse_number(parser *p, toml_value *v)
{
    char buf[64];
    size_t n = 0, start = p->pos;
    int is_int = 1, digits = 0, prev_digit = 0;
    /* Validate the token against the grammar before handing it to strtod, which
     * would also accept hex, inf, nan and other things TOML spells differently. */
    if (peek(p) == '+' || peek(p) == '-') buf[n++] = p->s[p->pos++];
    enum { INT, FRAC, EXP } part = INT;
    int exp_digits = 0, frac_digits = 0;
    for (;;) {
        char c = peek(p);
        if (isdigit((unsigned char)c)) {
            digits++;
            if (part == FRAC) frac_digits++;
            if (part == EXP) exp_digits++;
            prev_digit = 1;
        } else if (c == '_') {
            if (!prev_digit || !isdigit((unsigned char)p->s[p->pos + 1]))
                return perr(p, "misplaced '_' in number");
            p->pos++;
            continue;
        } else if (c == '.' && part == INT) {
            if (!prev_digit) return perr(p, "malformed number");
            part = FRAC; is_int = 0; prev_digit = 0;
        } else if ((c == 'e' || c == 'E') && part != EXP) {
            if (!prev_digit) return perr(p, "malformed number");
            part = EXP; is_int = 0; prev_digit = 0;
            if (n + 1 >= sizeof buf) return perr(p, "number too long");
            buf[n++] = p->s[p->pos++];
            if (peek(p) == '+' || peek(p) == '-') {
                if (n + 1 >= sizeof buf) return perr(p, "number too long");
                buf[n++] = p->s[p->pos++];
            }
            continue;
        } else {
            break;
        }
        if (n + 1 >= sizeof buf) return perr(p, "number too long");
        buf[n++] = p->s[p->pos++];
    }
    buf[n] = '\0';
    if (digits == 0 || (part == FRAC && frac_digits == 0) || (part == EXP && exp_digits == 0))
        return perr(p, "malformed number '%.*s'", (int)(p->pos - start + 1), p->s + start);
    if (is_bare(peek(p)) || peek(p) == '.' || peek(p) == ':')
        return perr(p, "unsupported value '%.*s...' (expected number, string, bool or array)",
                    (int)(p->pos - start + 1), p->s + start);
    errno = 0;
    char *end = NULL;
    double x = strtod(buf, &end);
    if (!end || *end != '\0' || !isfinite(x) || errno == ERANGE)
        return perr(p, "number '%s' out of range", buf);
    v->type = TOML_NUMBER;
    v->number = x;
    v->is_integer = is_int;
    return 0;
}

static int parse_array(parser *p, toml_value *v, int depth)
{
    if (depth >= TOML_MAX_DEPTH) return perr(p, "arrays nested too deeply");
    p->pos++;   /* '[' */
    v->type = TOML_ARRAY;
    size_t cap = 0;
    for (;;) {
        skip_ws_nl(p);
        if (peek(p) == ']') { p->pos++; return 0; }
        if (peek(p) == '\0') return perr(p, "unterminated array");
        if (v->n_items == cap) {
            size_t nc = cap ? cap * 2 : 8;
            toml_value *ni = realloc(v->items, nc * sizeof *ni);
            if (!ni) return perr(p, "out of memory");
            v->items = ni;
            cap = nc;
        }
        toml_value *item = &v->items[v->n_items];
        memset(item, 0, sizeof *item);
        v->n_items++;   /* counted now so that value_free releases partial items */
        if (parse_value(p, item, depth + 1)) return -1;
        skip_ws_nl(p);
        if (peek(p) == ',') { p->pos++; continue; }
        if (peek(p) == ']') { p->pos++; return 0; }
        if (peek(p) == '\0') return perr(p, "unterminated array");
        return perr(p, "expected ',' or ']' in array, found '%c'", peek(p) ? peek(p) : '?');
    }
}

static int parse_value(parser *p, toml_value *v, int depth)
{
    v->line = p->line;
    char c = peek(p);
    if (c == '"' || c == '\'') return parse_string(p, v);
    if (c == '[') return parse_array(p, v, depth);
    if (c == '{') return perr(p, "inline tables are not supported");
    if (!strncmp(p->s + p->pos, "true", 4) && !is_bare(p->s[p->pos + 4])) {
        p->pos += 4; v->type = TOML_BOOL; v->boolean = 1; return 0;
    }
    if (!strncmp(p->s + p->pos, "false", 5) && !is_bare(p->s[p->pos + 5])) {
        p->pos += 5; v->type = TOML_BOOL; v->boolean = 0; return 0;
    }
    if (isdigit((unsigned char)c) || c == '+' || c == '-') return parse_number(p, v);
    if (c == '\0' || c == '\n' || c == '#') return perr(p, "missing value");
    return perr(p, "unsupported value starting with '%c' (expected number, string, bool or array)", c);
}

static int add_table(toml_doc *d, parser *p, const char *name)
{
    for (size_t i = 0; i < d->n_tables; i++)
        if (!strcmp(d->tables[i].name, name))
            return perr(p, "table [%s] defined twice (first at line %d)", name, d->tables[i].line);
    if (d->n_tables == d->cap_tables) {
        size_t nc = d->cap_tables ? d->cap_tables * 2 : 16;
        toml_table *nt = realloc(d->tables, nc * sizeof *nt);
        if (!nt) return perr(p, "out of memory");
        d->tables = nt;
        d->cap_tables = nc;
    }
    snprintf(d->tables[d->n_tables].name, TOML_NAME_MAX, "%s", name);
    d->tables[d->n_tables].line = p->line;
    d->n_tables++;
    return 0;
}

static toml_entry *find_entry(const toml_doc *d, const char *table, const char *key)
{
    for (size_t i = 0; i < d->n_entries; i++)
        if (!strcmp(d->entries[i].table, table) && !strcmp(d->entries[i].key, key))
            return &d->entries[i];
    return NULL;
}

static int parse_doc(toml_doc *d, parser *p)
{
    char table[TOML_NAME_MAX] = "";
    for (;;) {
        skip_ws_nl(p);
        char c = peek(p);
        if (c == '\0') return 0;
        if (c == '[') {
            p->pos++;
            if (peek(p) == '[') return perr(p, "arrays of tables ([[...]]) are not supported");
            skip_ws(p);
            if (parse_name(p, table, 1, "table name")) return -1;
            skip_ws(p);
            if (peek(p) != ']') return perr(p, "expected ']' after table name");
            p->pos++;
            if (add_table(d, p, table)) return -1;
            if (expect_eol(p)) return -1;
            continue;
        }
        char key[TOML_NAME_MAX];
        if (parse_name(p, key, 0, "key")) return -1;
        if (peek(p) == '.') return perr(p, "dotted keys are not supported");
        skip_ws(p);
        if (peek(p) != '=') return perr(p, "expected '=' after key '%s'", key);
        p->pos++;
        skip_ws(p);
        const toml_entry *dup = find_entry(d, table, key);
        if (dup) return perr(p, "key '%s' in [%s] defined twice (first at line %d)",
                             key, table, dup->value.line);
        if (d->n_entries == d->cap_entries) {
            size_t nc = d->cap_entries ? d->cap_entries * 2 : 64;
            toml_entry *ne = realloc(d->entries, nc * sizeof *ne);
            if (!ne) return perr(p, "out of memory");
            d->entries = ne;
            d->cap_entries = nc;
        }
        toml_entry *e = &d->entries[d->n_entries];
        memset(e, 0, sizeof *e);
        snprintf(e->table, TOML_NAME_MAX, "%s", table);
        snprintf(e->key, TOML_NAME_MAX, "%s", key);
        d->n_entries++;
        if (parse_value(p, &e->value, 0)) return -1;
        if (expect_eol(p)) return -1;
    }
}

toml_doc *toml_parse_string(const char *text, const char *name, char *err, size_t errlen)
{
    if (err && errlen) err[0] = '\0';
    toml_doc *d = calloc(1, sizeof *d);
    if (!d) {
        if (err && errlen) snprintf(err, errlen, "%s: out of memory", name);
        return NULL;
    }
    snprintf(d->name, sizeof d->name, "%s", name ? name : "<string>");
    parser p = { text ? text : "", 0, 1, d->name, err, errlen };
    if (parse_doc(d, &p)) { toml_free(d); return NULL; }
    return d;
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
    *out = v->number;
    return 0;
}

int toml_get_int(const toml_doc *d, const char *table, const char *key,
                 int *out, char *err, size_t errlen)
{
    const toml_value *v = need(d, table, key, "an integer", err, errlen);
    if (!v) return -1;
    if (v->type != TOML_NUMBER || !v->is_integer || fabs(v->number) > 2147483647.0)
        return kerr(d, v, table, key, err, errlen, "expected an integer, got %s",
                    v->type == TOML_NUMBER ? "a non-integer number" : type_name(v));
    *out = (int)v->number;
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
        if (it->type != TOML_NUMBER || !it->is_integer || fabs(it->number) > 2147483647.0)
            return kerr(d, it, table, key, err, errlen, "expected %s, element %zu is %s", what, i,
                        it->type == TOML_NUMBER ? "not an integer" : type_name(it));
        out[i] = (int)it->number;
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
