/* SPDX-License-Identifier: MIT */
/* backend_url.c - parse SCHEME://[TARGET][?K=V&...] (backend_url.h). */
#include "hw/api/backend_url.h"

#include <stdio.h>
#include <string.h>

/* Copy [p, p+len) into dst of size cap; -1 if it does not fit. */
static int copy_part(char *dst, size_t cap, const char *p, size_t len)
{
    if (len >= cap) return -1;
    memcpy(dst, p, len);
    dst[len] = '\0';
    return 0;
}

int hw_url_parse(const char *s, hw_url *u, char *err, size_t n)
{
    memset(u, 0, sizeof *u);
    if (!s) s = "";
    const char *sep = strstr(s, "://");
    if (!sep || sep == s) {
        snprintf(err, n, "backend '%s': expected SCHEME://[TARGET][?KEY=VALUE&...], e.g. sim:// or can://can0", s);
        return -1;
    }
    if (copy_part(u->scheme, sizeof u->scheme, s, (size_t)(sep - s)) != 0) {
        snprintf(err, n, "backend '%s': scheme longer than %d characters", s, HW_URL_SCHEME_LEN - 1);
        return -1;
    }
    const char *t = sep + 3;
    const char *q = strchr(t, '?');
    size_t tlen = q ? (size_t)(q - t) : strlen(t);
    if (copy_part(u->target, sizeof u->target, t, tlen) != 0) {
        snprintf(err, n, "backend '%s': target longer than %d characters", s, HW_URL_TARGET_LEN - 1);
        return -1;
    }
    if (!q) return 0;
    const char *p = q + 1;
    for (;;) {
        const char *amp = strchr(p, '&');
        size_t len = amp ? (size_t)(amp - p) : strlen(p);
        const char *eq = memchr(p, '=', len);
        if (!eq || eq == p) {
            snprintf(err, n, "backend '%s': option '%.*s' is not KEY=VALUE", s, (int)len, p);
            return -1;
        }
        if (u->n_opts == HW_URL_MAX_OPTS) {
            snprintf(err, n, "backend '%s': more than %d options", s, HW_URL_MAX_OPTS);
            return -1;
        }
        hw_url_opt *o = &u->opts[u->n_opts];
        if (copy_part(o->key, sizeof o->key, p, (size_t)(eq - p)) != 0
            || copy_part(o->value, sizeof o->value, eq + 1, len - (size_t)(eq + 1 - p)) != 0) {
            snprintf(err, n, "backend '%s': option '%.*s' too long (key < %d, value < %d characters)",
                     s, (int)len, p, HW_URL_KEY_LEN, HW_URL_VALUE_LEN);
            return -1;
        }
        if (!o->value[0]) {
            snprintf(err, n, "backend '%s': option '%s' has an empty value", s, o->key);
            return -1;
        }
        if (hw_url_get(u, o->key)) {
            snprintf(err, n, "backend '%s': option '%s' given twice", s, o->key);
            return -1;
        }
        u->n_opts++;
        if (!amp) return 0;
        p = amp + 1;
    }
}

const char *hw_url_get(const hw_url *u, const char *key)
{
    for (int i = 0; i < u->n_opts; i++)
        if (strcmp(u->opts[i].key, key) == 0) return u->opts[i].value;
    return NULL;
}
