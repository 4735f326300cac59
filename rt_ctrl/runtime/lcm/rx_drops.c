/* SPDX-License-Identifier: MIT */
/* rx_drops.c - kernel UDP receive drops of this process (see rx_drops.h). */
#include "runtime/lcm/rx_drops.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static void find_sockets(rx_drops *r)
{
    r->n = 0;
    DIR *d = opendir("/proc/self/fd");
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d)) != NULL && r->n < RX_DROPS_MAX_SOCK) {
        char path[64], link[64];
        snprintf(path, sizeof path, "/proc/self/fd/%.32s", e->d_name);
        ssize_t k = readlink(path, link, sizeof link - 1);
        if (k <= 0) continue;
        link[k] = '\0';
        unsigned long ino;
        if (sscanf(link, "socket:[%lu]", &ino) == 1) r->inode[r->n++] = ino;
    }
    closedir(d);
}

static long sum_file(const rx_drops *r, const char *file)
{
    FILE *f = fopen(file, "r");
    if (!f) return -1;
    char line[512];
    long total = 0;
    if (!fgets(line, sizeof line, f)) { fclose(f); return -1; }   /* header */
    while (fgets(line, sizeof line, f)) {
        /* sl local rem st tx:rx tr:when retrnsmt uid timeout inode ref pointer drops */
        unsigned long ino = 0, drops = 0;
        char skip[8][64];
        if (sscanf(line, "%63s %63s %63s %63s %63s %63s %63s %63s %*s %lu %*s %*s %lu",
                   skip[0], skip[1], skip[2], skip[3], skip[4], skip[5], skip[6], skip[7],
                   &ino, &drops) != 10)
            continue;
        for (int i = 0; i < r->n; i++)
            if (r->inode[i] == ino) { total += (long)drops; break; }
    }
    fclose(f);
    return total;
}

long rx_drops_read(rx_drops *r)
{
    /* LCM opens its receive socket lazily: look again each time (a few fds). */
    find_sockets(r);
    long a = sum_file(r, "/proc/self/net/udp");
    if (a < 0) return -1;
    long b = sum_file(r, "/proc/self/net/udp6");
    return a + (b > 0 ? b : 0);
}
