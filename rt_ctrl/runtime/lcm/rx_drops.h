/* SPDX-License-Identifier: MIT */
/* rx_drops.h - datagrams the kernel dropped at this process's UDP sockets because
 * their receive buffer was full (non-RT).
 *
 * LCM's udpm provider owns its socket and does not report losses, so the count is
 * read from /proc/self/net/udp (and udp6), column "drops", for the sockets whose
 * inodes appear among /proc/self/fd. It covers every channel on the LCM group, not
 * only samples: a flood answered in part shows up here as the rest. */
#ifndef RT_RX_DROPS_H
#define RT_RX_DROPS_H

#define RX_DROPS_MAX_SOCK 16

typedef struct {
    unsigned long inode[RX_DROPS_MAX_SOCK];
    int n;
} rx_drops;

/* Sum of drops over this process's UDP sockets, or -1 if /proc cannot be read. */
long rx_drops_read(rx_drops *r);

#endif
