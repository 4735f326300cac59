/* SPDX-License-Identifier: MIT */
/* rt_setup.c - mlockall, SCHED_FIFO thread creation, stack prefault. */
#include "runtime/loop/rt_setup.h"

#include <errno.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>

int rt_lock_memory(char *msg, size_t n)
{
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        int e = errno;
        snprintf(msg, n, "mlockall: %s (page faults may delay the control loop)", strerror(e));
        return -1;
    }
    if (n) msg[0] = '\0';
    return 0;
}

int rt_thread_create(pthread_t *th, int fifo_prio, void *(*fn)(void *), void *arg,
                     int *is_fifo, char *msg, size_t n)
{
    *is_fifo = 0;
    if (n) msg[0] = '\0';
    if (fifo_prio > 0) {
        pthread_attr_t a;
        struct sched_param sp = { .sched_priority = fifo_prio };
        int e = pthread_attr_init(&a);
        if (!e) e = pthread_attr_setinheritsched(&a, PTHREAD_EXPLICIT_SCHED);
        if (!e) e = pthread_attr_setschedpolicy(&a, SCHED_FIFO);
        if (!e) e = pthread_attr_setschedparam(&a, &sp);
        if (!e) e = pthread_create(th, &a, fn, arg);
        pthread_attr_destroy(&a);
        if (!e) { *is_fifo = 1; return 0; }
        snprintf(msg, n, "SCHED_FIFO priority %d not permitted (%s): the control loop "
                 "runs with the default scheduler and its timing is not real time",
                 fifo_prio, strerror(e));
    }
    int e = pthread_create(th, NULL, fn, arg);
    if (e) {
        snprintf(msg, n, "pthread_create: %s", strerror(e));
        return -1;
    }
    return 0;
}

void rt_prefault_stack(size_t size)
{
    unsigned char buf[size];
    /* volatile so the compiler cannot drop the writes. */
    volatile unsigned char *p = buf;
    for (size_t i = 0; i < size; i += 1024) p[i] = 0;
}
