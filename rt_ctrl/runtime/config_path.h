/* SPDX-License-Identifier: MIT */
/* config_path.h - where rt_ctrl finds its default configs, independent of the
 * current directory. The first of these directories that holds the file wins:
 *   1. $WAM_RISK_CONFIG_DIR (when set, the only place looked in)
 *   2. <dir of the executable>/../share/wam-risk/config   (installed: PREFIX/bin/rt_ctrl)
 *   3. <dir of the executable>/../config                  (build tree: build/rt_ctrl)
 *   4. the install directory compiled in (PREFIX/share/wam-risk/config at build time)
 * Paths given on the command line are used as given. */
#ifndef RT_CONFIG_PATH_H
#define RT_CONFIG_PATH_H

#include <stddef.h>

/* Room for one resolved path, and for the list of directories (describe, errors). */
#define CONFIG_PATH_LEN 4200
#define CONFIG_PATH_LIST_LEN (4 * CONFIG_PATH_LEN)

/* The search order above as text for --help, one directory per line. */
void config_path_describe(char *out, size_t outlen);

/* Resolve a default config name (e.g. "tasks/wam_badminton.toml") to an existing
 * file. Returns 0 with the path in out, or -1 with every directory tried in err. */
int config_path_find(const char *name, char *out, size_t outlen, char *err, size_t errlen);

/* An option's value: *path as given, or when *path is NULL the default config
 * def found as above (written to buf, *path = buf). Returns 0, or -1 with err. */
int config_path_default(const char **path, const char *def, char *buf, size_t buflen,
                        char *err, size_t errlen);

#endif
