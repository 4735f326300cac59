/* SPDX-License-Identifier: MIT */
/* serve_file.c - read and check a serve estimate file (serve_file.h). */
#include "strike/serve_file.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <jansson.h>

static int bad(char *err, size_t n, const char *field, const char *why)
{
    snprintf(err, n, "%s: %s", field, why);
    return -1;
}

static int numbers(const json_t *a, const char *field, double *out, size_t want, char *err, size_t n)
{
    char why[64];
    if (!json_is_array(a)) return bad(err, n, field, "not an array of numbers");
    if (json_array_size(a) != want) {
        snprintf(why, sizeof why, "%zu numbers, expected %zu", json_array_size(a), want);
        return bad(err, n, field, why);
    }
    for (size_t i = 0; i < want; i++) {
        const json_t *v = json_array_get(a, i);
        if (!json_is_number(v) || !isfinite(json_number_value(v))) {
            char f[48];
            snprintf(f, sizeof f, "%s[%zu]", field, i + 1);   /* from 1, as serve_estimate_check */
            return bad(err, n, f, "not a finite number");
        }
        out[i] = json_number_value(v);
    }
    return 0;
}

static int parse_obj(const json_t *root, serve_estimate *e, char *err, size_t n)
{
    static const char *const keys[] = { "t_obs", "position", "velocity", "covariance", "source", "utime",
                                        "sample_id", NULL };
    if (!json_is_object(root)) return bad(err, n, "file", "top level is not an object");
    const char *key;
    json_t *v;
    json_object_foreach((json_t *)root, key, v) {
        int ok = 0;
        for (const char *const *k = keys; *k; k++) ok |= strcmp(key, *k) == 0;
        if (!ok) {
            char f[64];
            snprintf(f, sizeof f, "%.47s", key);
            return bad(err, n, f, "unknown key");
        }
    }
    const json_t *t = json_object_get(root, "t_obs");
    if (!t) return bad(err, n, "t_obs", "missing");
    if (!json_is_number(t)) return bad(err, n, "t_obs", "not a number");
    e->t_obs = json_number_value(t);
    const char *vec[] = { "position", "velocity" };
    for (int i = 0; i < 2; i++) {
        t = json_object_get(root, vec[i]);
        if (!t) return bad(err, n, vec[i], "missing");
        if (numbers(t, vec[i], e->x + 3 * i, 3, err, n) != 0) return -1;
    }
    t = json_object_get(root, "covariance");
    if (t && numbers(t, "covariance", e->cov, SERVE_STATE_DIM * SERVE_STATE_DIM, err, n) != 0) return -1;
    t = json_object_get(root, "source");
    if (t && (!json_is_string(t) || json_string_length(t) > 31)) return bad(err, n, "source", "not a string of at most 31 bytes");
    const char *ints[] = { "utime", "sample_id" };
    for (int i = 0; i < 2; i++) {
        t = json_object_get(root, ints[i]);
        if (t && (!json_is_integer(t) || json_integer_value(t) < 0)) return bad(err, n, ints[i], "not an integer >= 0");
    }
    return serve_estimate_check(e, err, n);
}

int serve_file_parse(const char *buf, size_t len, serve_estimate *e, char *err, size_t errlen)
{
    memset(e, 0, sizeof *e);
    if (len > SERVE_FILE_MAX) return bad(err, errlen, "file", "larger than 65536 bytes");
    json_error_t je;
    json_t *root = json_loadb(buf, len, JSON_REJECT_DUPLICATES, &je);
    if (!root) {
        char d[200];
        snprintf(d, sizeof d, "line %d, column %d: %.150s", je.line, je.column, je.text);
        return bad(err, errlen, "not valid JSON", d);
    }
    int rc = parse_obj(root, e, err, errlen);
    json_decref(root);
    return rc;
}

int serve_file_load(const char *path, serve_estimate *e, char *err, size_t errlen)
{
    struct stat st;
    if (stat(path, &st) != 0) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    if (!S_ISREG(st.st_mode) || st.st_size > SERVE_FILE_MAX) {
        snprintf(err, errlen, "%s: file: not a regular file of at most %d bytes", path, SERVE_FILE_MAX);
        return -1;
    }
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    char *buf = malloc(SERVE_FILE_MAX + 1);
    size_t len = buf ? fread(buf, 1, SERVE_FILE_MAX + 1, f) : 0;
    fclose(f);
    char why[256] = "cannot read";
    int rc = buf ? serve_file_parse(buf, len, e, why, sizeof why) : -1;
    free(buf);
    if (rc != 0) snprintf(err, errlen, "%s: %s", path, why);
    return rc;
}
