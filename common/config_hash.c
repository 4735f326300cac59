/* SPDX-License-Identifier: MIT */
/* config_hash.c - FNV-1a-64 of the robot, tool and task files (config_hash.h). */
#include "config_hash.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FNV_OFFSET 0xcbf29ce484222325ULL
#define FNV_PRIME  0x100000001b3ULL

static void feed(config_hash *c, const unsigned char *p, size_t n)
{
    uint64_t h = c->h;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= FNV_PRIME;
    }
    c->h = h;
}

void config_hash_init(config_hash *c) { c->h = FNV_OFFSET; }

void config_hash_part(config_hash *c, const char *name, const void *data, size_t len)
{
    feed(c, (const unsigned char *)name, strlen(name) + 1);   /* with its NUL */
    unsigned char le[8];
    uint64_t n = (uint64_t)len;
    for (int i = 0; i < 8; i++) le[i] = (unsigned char)(n >> (8 * i));
    feed(c, le, sizeof le);
    if (len) feed(c, data, len);
}

void config_hash_hex(const config_hash *c, char out[CONFIG_HASH_HEX_LEN])
{
    snprintf(out, CONFIG_HASH_HEX_LEN, "%016llx", (unsigned long long)c->h);
}

/* The whole file into a fresh buffer (at most CONFIG_HASH_FILE_MAX bytes). */
static unsigned char *slurp(const char *path, size_t *len, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    unsigned char *buf = malloc(CONFIG_HASH_FILE_MAX + 1);
    size_t n = buf ? fread(buf, 1, CONFIG_HASH_FILE_MAX + 1, f) : 0;
    int bad = !buf || ferror(f);
    fclose(f);
    if (bad) {
        snprintf(err, errlen, "%s: cannot read", path);
        free(buf);
        return NULL;
    }
    if (n > CONFIG_HASH_FILE_MAX) {
        snprintf(err, errlen, "%s: more than %d bytes, too large for a config file", path,
                 CONFIG_HASH_FILE_MAX);
        free(buf);
        return NULL;
    }
    *len = n;
    return buf;
}

int config_hash_files(const char *robot, const char *tool, const char *task,
                      char out[CONFIG_HASH_HEX_LEN], char *err, size_t errlen)
{
    const char *names[3] = { "robot", "tool", "task" };
    const char *paths[3] = { robot, tool, task };
    config_hash c;
    config_hash_init(&c);
    for (int i = 0; i < 3; i++) {
        if (i == 1 && (!tool || strcmp(tool, "none") == 0)) {
            config_hash_part(&c, names[i], NULL, 0);
            continue;
        }
        size_t len = 0;
        unsigned char *buf = slurp(paths[i], &len, err, errlen);
        if (!buf) return -1;
        config_hash_part(&c, names[i], buf, len);
        free(buf);
    }
    config_hash_hex(&c, out);
    return 0;
}
