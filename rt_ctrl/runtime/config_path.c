/* SPDX-License-Identifier: MIT */
/* config_path.c - the default config directories, in search order. */
#include "runtime/config_path.h"

#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "wam_version.h"

#define N_DIRS 4

/* Fills dirs[] (each PATH_MAX) and why[]; returns how many candidates there are. */
static int candidates(char dirs[N_DIRS][PATH_MAX], const char *why[N_DIRS])
{
    const char *env = getenv("WAM_RISK_CONFIG_DIR");
    if (env && *env) {
        snprintf(dirs[0], PATH_MAX, "%s", env);
        why[0] = "$WAM_RISK_CONFIG_DIR";
        return 1;
    }
    int n = 0;
    char exe[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (len > 0) {
        exe[len] = '\0';
        char *slash = strrchr(exe, '/');
        if (slash) {
            *slash = '\0';   /* exe is now the executable's directory */
            if (snprintf(dirs[n], PATH_MAX, "%s/../share/wam-risk/config", exe) < PATH_MAX)
                why[n++] = "installed, next to the executable";
            if (snprintf(dirs[n], PATH_MAX, "%s/../config", exe) < PATH_MAX)
                why[n++] = "build tree, next to the executable";
        }
    }
    snprintf(dirs[n], PATH_MAX, "%s", WAM_RISK_CONFIG_DIR_INSTALLED);
    why[n++] = "install directory of this build";
    return n;
}

void config_path_describe(char *out, size_t outlen)
{
    char dirs[N_DIRS][PATH_MAX];
    const char *why[N_DIRS];
    int n = candidates(dirs, why);
    size_t used = 0;
    if (outlen) out[0] = '\0';
    for (int i = 0; i < n && used < outlen; i++) {
        int w = snprintf(out + used, outlen - used, "  %d. %s (%s)\n", i + 1, dirs[i], why[i]);
        if (w < 0) break;
        used += (size_t)w;
    }
}

int config_path_find(const char *name, char *out, size_t outlen, char *err, size_t errlen)
{
    char dirs[N_DIRS][PATH_MAX];
    const char *why[N_DIRS];
    int n = candidates(dirs, why);
    for (int i = 0; i < n; i++) {
        int w = snprintf(out, outlen, "%s/%s", dirs[i], name);
        if (w > 0 && (size_t)w < outlen && access(out, R_OK) == 0) return 0;
    }
    size_t used = (size_t)snprintf(err, errlen, "default config %s not found in", name);
    for (int i = 0; i < n && used < errlen; i++)
        used += (size_t)snprintf(err + used, errlen - used, "%s %s", i ? "," : "", dirs[i]);
    if (used < errlen)
        snprintf(err + used, errlen - used, " (set $WAM_RISK_CONFIG_DIR or pass the file)");
    return -1;
}

int config_path_default(const char **path, const char *def, char *buf, size_t buflen,
                        char *err, size_t errlen)
{
    if (*path) return 0;
    if (config_path_find(def, buf, buflen, err, errlen) != 0) return -1;
    *path = buf;
    return 0;
}
