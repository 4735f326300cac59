/* SPDX-License-Identifier: MIT */
/* config_check.c - the range checks and messages of the config loaders (see
 * config_check.h). */
#include "config_check.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

int cfg_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (err && errlen) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, errlen, fmt, ap);
        va_end(ap);
    }
    return -1;
}

/* Range checks: the message names file, [table] key[index] and the limit. */
int cfg_check_range(const toml_doc *d, const char *table, const char *key, int idx,
                       double x, double lo, double hi, int lo_open, char *err, size_t errlen)
{
    int bad = !isfinite(x) || (lo_open ? !(x > lo) : !(x >= lo)) || !(x <= hi);
    if (!bad) return 0;
    char where[96];
    if (idx >= 0) snprintf(where, sizeof where, "[%s] %s[%d]", table, key, idx);
    else          snprintf(where, sizeof where, "[%s] %s", table, key);
    char range[96];
    if (isinf(hi)) snprintf(range, sizeof range, "%s %g", lo_open ? ">" : ">=", lo);
    else           snprintf(range, sizeof range, "in %s%g, %g]", lo_open ? "(" : "[", lo, hi);
    const toml_value *v = toml_get(d, table, key);
    if (v) return cfg_err(err, errlen, "%s:%d: %s = %g out of range (must be %s)", toml_name(d),
                       v->line, where, x, range);
    return cfg_err(err, errlen, "%s: %s = %g out of range (must be %s)", toml_name(d), where, x, range);
}

int cfg_in(const toml_doc *d, const char *t, const char *k, int i, double x, double lo,
              double hi, char *e, size_t n)
{ return cfg_check_range(d, t, k, i, x, lo, hi, 0, e, n); }
int cfg_in_open(const toml_doc *d, const char *t, const char *k, int i, double x, double lo,
                   double hi, char *e, size_t n)
{ return cfg_check_range(d, t, k, i, x, lo, hi, 1, e, n); }
