/* SPDX-License-Identifier: MIT */
/* config_check.h - what the config loaders (wam_config.c) check values with: a
 * message into err, and range checks that name file, [table] key[index] and limit. */
#ifndef CONFIG_CHECK_H
#define CONFIG_CHECK_H

#include <stddef.h>

#include "toml_config.h"

/* Format the message into err (may be NULL); returns -1. */
int cfg_err(char *err, size_t errlen, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

/* x finite and in [lo, hi] (lo_open: (lo, hi]); idx < 0: not an element. 0, or -1
 * with the message. */
int cfg_check_range(const toml_doc *d, const char *table, const char *key, int idx,
                    double x, double lo, double hi, int lo_open, char *err, size_t errlen);
/* The closed and the left-open range. */
int cfg_in(const toml_doc *d, const char *t, const char *k, int i, double x, double lo,
           double hi, char *e, size_t n);
int cfg_in_open(const toml_doc *d, const char *t, const char *k, int i, double x, double lo,
                double hi, char *e, size_t n);

#endif
