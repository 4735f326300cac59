/* SPDX-License-Identifier: MIT */
/* can_socket.h - a thin SocketCAN raw socket and the frame transport interface
 * the CAN backend talks through.
 *
 * The backend (backend_can.c) never calls a socket directly: it uses a
 * can_transport, a struct of function pointers (send, receive with a timeout,
 * clock, sleep). can_socket_transport() fills one for a real socket; the unit
 * tests (tests/c/test_backend_can.c) fill one with a scripted fake puck
 * responder and a virtual clock, so start-up and per-cycle logic run on a host
 * whose kernel has no CAN at all.
 *
 * The socket follows libbarrett and can-utils: one raw socket bound to a named
 * interface, one inverted receive filter that drops every frame whose FROM field
 * is the host (node 0), all error classes delivered (CAN_RAW_ERR_FILTER =
 * CAN_ERR_MASK) so bus-off is seen, non-blocking I/O with waits bounded by
 * ppoll(), every frame length checked, errno saved at once, EINTR retried.
 *
 * Return codes of send/recv (small and boring on purpose):
 *   CAN_SOCK_OK        a frame was sent / received
 *   CAN_SOCK_NODATA    nothing arrived before the timeout (recv), or the transmit
 *                      queue stayed full for the whole timeout (send)
 *   CAN_SOCK_ERROR     a system call failed (errno in saved_errno) or a frame of
 *                      the wrong size arrived
 *   CAN_SOCK_ERRFRAME  recv only: an error frame (CAN_ERR_FLAG set in can_id; the
 *                      class bits, e.g. CAN_ERR_BUSOFF, are in can_id)
 */
#ifndef CAN_SOCKET_H
#define CAN_SOCKET_H

#include <stddef.h>
#include <stdint.h>
#include <net/if.h>
#include <linux/can.h>

enum can_sock_rc {
    CAN_SOCK_OK = 0,
    CAN_SOCK_NODATA = 1,
    CAN_SOCK_ERROR = 2,
    CAN_SOCK_ERRFRAME = 3,
};

/* ---- transport interface ----------------------------------------------------- */

typedef struct can_transport {
    void *ctx;
    /* Send one frame, waiting at most timeout_ns for room in the queue. */
    int (*send)(void *ctx, const struct can_frame *f, int64_t timeout_ns);
    /* Receive one frame, waiting at most timeout_ns (0: do not wait). */
    int (*recv)(void *ctx, struct can_frame *f, int64_t timeout_ns);
    /* Monotonic time in ns (CLOCK_MONOTONIC for the socket). */
    int64_t (*now_ns)(void *ctx);
    /* Sleep ns nanoseconds (start-up only: wake-up waits, pacing of SETs). */
    void (*sleep_ns)(void *ctx, int64_t ns);
    /* errno of the last CAN_SOCK_ERROR, 0 if none (may be NULL). */
    int (*last_errno)(void *ctx);
} can_transport;

/* ---- raw socket -------------------------------------------------------------------- */

typedef struct {
    int  fd;                   /* -1 when closed */
    int  saved_errno;          /* errno of the last failed call */
    char ifname[IFNAMSIZ];
    unsigned long rx_bad_size; /* frames of unexpected length dropped */
} can_socket;

/* Open a raw CAN socket on ifname (e.g. "can0", "vcan0"), bound, filtered and
 * non-blocking. Returns 0, or -1 with a message naming the failing call and the
 * interface in err (e.g. EAFNOSUPPORT on a kernel without CAN). */
int  can_socket_open(can_socket *s, const char *ifname, char *err, size_t n);
void can_socket_close(can_socket *s);   /* safe on a closed socket */

int  can_socket_send(can_socket *s, const struct can_frame *f, int64_t timeout_ns);
int  can_socket_recv(can_socket *s, struct can_frame *f, int64_t timeout_ns);

/* CLOCK_MONOTONIC in ns. */
int64_t can_monotonic_ns(void);

/* Fill t so that it drives s (the socket must outlive t). */
void can_socket_transport(can_socket *s, can_transport *t);

#endif
