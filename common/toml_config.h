/* SPDX-License-Identifier: MIT */
/* toml_config.h - config files as full TOML 1.0 (read by toml++, common/toml_parse.cpp),
 * held as a flat list of (table, key, value) entries with typed getters that check
 * what the loaders need and name file:line, the [table] and the key when they refuse.
 *
 * Tables are named by their dotted path: the keys of [beta.gamma], of beta.gamma.k = 1
 * and of beta = { gamma = { k = 1 } } all live in table "beta.gamma"; keys before the
 * first header live in the root table "". Every other value is an entry: numbers
 * (is_integer for TOML integers), strings, booleans, date-times (kept as their ISO text,
 * refused by every getter), arrays, and tables inside arrays (arrays of tables and
 * inline tables in arrays, TOML_TABLE with keys[] beside items[]). A getter of a
 * number refuses inf and nan: no physical parameter is either.
 */
#ifndef TOML_CONFIG_H
#define TOML_CONFIG_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { TOML_NUMBER, TOML_STRING, TOML_BOOL, TOML_ARRAY, TOML_DATETIME, TOML_TABLE } toml_type;

typedef struct toml_value {
    toml_type type;
    int    line;               /* line where the value starts */
    int    is_integer;         /* TOML_NUMBER that is a TOML integer */
    long long integer;         /* its exact value (number holds it as a double) */
    double number;
    int    boolean;
    char  *string;             /* TOML_STRING (NUL-terminated), TOML_DATETIME (ISO 8601) */
    struct toml_value *items;  /* TOML_ARRAY elements; TOML_TABLE values */
    char **keys;               /* TOML_TABLE: keys[i] names items[i] */
    size_t n_items;
} toml_value;

typedef struct toml_doc toml_doc;

/* Largest config file accepted (bytes); ours are a few KiB. */
#define TOML_MAX_FILE (1 << 20)

/* Parse a file / a string (name is used in messages) as TOML 1.0. NULL on error,
 * with "name:line: what" in err. A file must be a regular file of at most
 * TOML_MAX_FILE bytes (a device such as /dev/zero, a pipe or a directory is
 * refused before anything is read). */
toml_doc *toml_parse_file(const char *path, char *err, size_t errlen);
toml_doc *toml_parse_string(const char *text, const char *name, char *err, size_t errlen);
void toml_free(toml_doc *doc);                   /* NULL-safe */

const char *toml_name(const toml_doc *doc);      /* file name given at parse */
int toml_has_table(const toml_doc *doc, const char *table);
/* Raw lookup: NULL if absent. */
const toml_value *toml_get(const toml_doc *doc, const char *table, const char *key);

/* Every key of the document in file order: entry i's table ("" = root), key and
 * value, and whether a lookup (toml_get or a typed getter) has used it. NULL past
 * the end. For tools that show what a loader read (tests/tools/config_dump.c). */
size_t toml_n_entries(const toml_doc *doc);
const toml_value *toml_entry_at(const toml_doc *doc, size_t i, const char **table,
                                const char **key, int *was_read);

/* Typed getters: 0 on success, -1 with a message in err. */
int toml_get_number(const toml_doc *doc, const char *table, const char *key,
                    double *out, char *err, size_t errlen);
int toml_get_int(const toml_doc *doc, const char *table, const char *key,
                 int *out, char *err, size_t errlen);
int toml_get_bool(const toml_doc *doc, const char *table, const char *key,
                  int *out, char *err, size_t errlen);
int toml_get_string(const toml_doc *doc, const char *table, const char *key,
                    char *out, size_t outlen, char *err, size_t errlen);
/* Array of exactly n numbers. */
int toml_get_vec(const toml_doc *doc, const char *table, const char *key,
                 double *out, size_t n, char *err, size_t errlen);
/* Array of exactly n integers. */
int toml_get_ivec(const toml_doc *doc, const char *table, const char *key,
                  int *out, size_t n, char *err, size_t errlen);
/* rows x cols matrix (array of rows arrays of cols numbers), row-major into out. */
int toml_get_mat(const toml_doc *doc, const char *table, const char *key,
                 double *out, size_t rows, size_t cols, char *err, size_t errlen);

/* Reject keys of [table] not in the NULL-terminated list `allowed` (catches
 * typos in the tables a loader owns). A missing table passes. */
int toml_check_keys(const toml_doc *doc, const char *table, const char *const *allowed,
                    char *err, size_t errlen);

#ifdef __cplusplus
}
#endif

#endif /* TOML_CONFIG_H */
