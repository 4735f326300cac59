/* SPDX-License-Identifier: MIT */
/* can_socket.c - SocketCAN raw socket behind the can_transport interface. */
#include "hw/can/bus/can_socket.h"

#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "hw/can/bus/wam_can.h"   /* WAM_CAN_HOST_ID, WAM_CAN_ID_FROM */

/* Back-off while the transmit queue is full (ENOBUFS does not wake POLLOUT). */
#define CAN_SOCK_TX_BACKOFF_NS 50000

int64_t can_monotonic_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static struct timespec ns_to_ts(int64_t ns)
{
    if (ns < 0) ns = 0;
    struct timespec ts = { .tv_sec = (time_t)(ns / 1000000000), .tv_nsec = (long)(ns % 1000000000) };
    return ts;
}

int can_socket_open(can_socket *s, const char *ifname, char *err, size_t n)
{
    s->fd = -1;
    s->saved_errno = 0;
    s->rx_bad_size = 0;
    if (!ifname || !*ifname || strlen(ifname) >= IFNAMSIZ) {
        snprintf(err, n, "CAN interface name '%s' is empty or too long", ifname ? ifname : "");
        return -1;
    }
    snprintf(s->ifname, sizeof s->ifname, "%s", ifname);

    int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        s->saved_errno = errno;
        snprintf(err, n, "socket(PF_CAN, SOCK_RAW, CAN_RAW): %s%s", strerror(s->saved_errno),
                 s->saved_errno == EAFNOSUPPORT ? " (this kernel has no CAN support)" : "");
        return -1;
    }

    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        s->saved_errno = errno;
        snprintf(err, n, "ioctl(SIOCGIFINDEX, %s): %s", ifname, strerror(s->saved_errno));
        close(fd);
        return -1;
    }

    /* Accept every frame whose FROM field is not the host: our own traffic, and
     * any other host-originated frame, never reaches the receive queue. */
    struct can_filter filt = {
        .can_id = ((canid_t)WAM_CAN_HOST_ID << 5) | CAN_INV_FILTER,
        .can_mask = WAM_CAN_ID_FROM,
    };
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &filt, sizeof filt) < 0) {
        s->saved_errno = errno;
        snprintf(err, n, "setsockopt(CAN_RAW_FILTER): %s", strerror(s->saved_errno));
        close(fd);
        return -1;
    }
    /* All error classes: the backend decides which ones are faults (bus-off is). */
    can_err_mask_t emask = CAN_ERR_MASK;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &emask, sizeof emask) < 0) {
        s->saved_errno = errno;
        snprintf(err, n, "setsockopt(CAN_RAW_ERR_FILTER): %s", strerror(s->saved_errno));
        close(fd);
        return -1;
    }

    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        s->saved_errno = errno;
        snprintf(err, n, "bind(%s): %s", ifname, strerror(s->saved_errno));
        close(fd);
        return -1;
    }
    s->fd = fd;
    return 0;
}

void can_socket_close(can_socket *s)
{
    if (s->fd >= 0)
        close(s->fd);
    s->fd = -1;
}

int can_socket_send(can_socket *s, const struct can_frame *f, int64_t timeout_ns)
{
    int64_t deadline = can_monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
    for (;;) {
        ssize_t r = write(s->fd, f, sizeof *f);
        if (r == (ssize_t)sizeof *f)
            return CAN_SOCK_OK;
        if (r >= 0) {              /* a short write of a CAN frame cannot be completed */
            s->saved_errno = EIO;
            return CAN_SOCK_ERROR;
        }
        int e = errno;
        if (e == EINTR)
            continue;
        if (e != EAGAIN && e != EWOULDBLOCK && e != ENOBUFS) {
            s->saved_errno = e;
            return CAN_SOCK_ERROR;
        }
        int64_t left = deadline - can_monotonic_ns();
        if (left <= 0) {
            s->saved_errno = e;
            return CAN_SOCK_NODATA;
        }
        /* EAGAIN wakes POLLOUT when the socket buffer drains; ENOBUFS (full
         * qdisc) does not, so wait a short, bounded back-off instead. */
        struct pollfd p = { .fd = s->fd, .events = POLLOUT };
        struct timespec ts = ns_to_ts(left < CAN_SOCK_TX_BACKOFF_NS || e != ENOBUFS
                                      ? left : CAN_SOCK_TX_BACKOFF_NS);
        if (e == ENOBUFS)
            ppoll(NULL, 0, &ts, NULL);
        else if (ppoll(&p, 1, &ts, NULL) < 0 && errno != EINTR) {
            s->saved_errno = errno;
            return CAN_SOCK_ERROR;
        }
    }
}

int can_socket_recv(can_socket *s, struct can_frame *f, int64_t timeout_ns)
{
    int64_t deadline = can_monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
    for (;;) {
        ssize_t r = read(s->fd, f, sizeof *f);
        if (r == (ssize_t)sizeof *f) {
            if (f->can_id & CAN_ERR_FLAG)
                return CAN_SOCK_ERRFRAME;
            if (f->len > CAN_MAX_DLEN) {   /* can-utils habit: never trust a length */
                s->rx_bad_size++;
                s->saved_errno = EPROTO;
                return CAN_SOCK_ERROR;
            }
            return CAN_SOCK_OK;
        }
        if (r >= 0) {              /* incomplete (or CAN FD sized) frame */
            s->rx_bad_size++;
            s->saved_errno = EPROTO;
            return CAN_SOCK_ERROR;
        }
        int e = errno;
        if (e == EINTR)
            continue;
        if (e != EAGAIN && e != EWOULDBLOCK) {
            s->saved_errno = e;
            return CAN_SOCK_ERROR;
        }
        int64_t left = deadline - can_monotonic_ns();
        if (left <= 0)
            return CAN_SOCK_NODATA;
        struct pollfd p = { .fd = s->fd, .events = POLLIN };
        struct timespec ts = ns_to_ts(left);
        int pr = ppoll(&p, 1, &ts, NULL);
        if (pr < 0 && errno != EINTR) {
            s->saved_errno = errno;
            return CAN_SOCK_ERROR;
        }
        if (pr > 0 && (p.revents & (POLLERR | POLLNVAL)) && !(p.revents & POLLIN)) {
            s->saved_errno = (p.revents & POLLNVAL) ? EBADF : EIO;
            return CAN_SOCK_ERROR;
        }
    }
}

/* ---- transport adapter ------------------------------------------------------------ */

static int t_send(void *ctx, const struct can_frame *f, int64_t timeout_ns)
{
    return can_socket_send(ctx, f, timeout_ns);
}

static int t_recv(void *ctx, struct can_frame *f, int64_t timeout_ns)
{
    return can_socket_recv(ctx, f, timeout_ns);
}

static int64_t t_now(void *ctx)
{
    (void)ctx;
    return can_monotonic_ns();
}

static void t_sleep(void *ctx, int64_t ns)
{
    (void)ctx;
    struct timespec ts = ns_to_ts(can_monotonic_ns() + ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR)
        ;
}

static int t_errno(void *ctx)
{
    return ((can_socket *)ctx)->saved_errno;
}

void can_socket_transport(can_socket *s, can_transport *t)
{
    t->ctx = s;
    t->send = t_send;
    t->recv = t_recv;
    t->now_ns = t_now;
    t->sleep_ns = t_sleep;
    t->last_errno = t_errno;
}
