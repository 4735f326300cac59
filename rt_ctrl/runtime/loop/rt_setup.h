/* SPDX-License-Identifier: MIT */
/* rt_setup.h - real-time set-up helpers (realtime_tools style): each returns 0 on
 * success or -1 with a message saying what failed and what it means. Non-RT. */
#ifndef RT_SETUP_H
#define RT_SETUP_H

#include <pthread.h>
#include <stddef.h>

/* mlockall(MCL_CURRENT | MCL_FUTURE): no page faults once the loop runs. */
int rt_lock_memory(char *msg, size_t n);

/* Create a thread running fn(arg). With fifo_prio > 0 it is SCHED_FIFO at that
 * priority; if that is not permitted the thread is created with the default
 * policy, *is_fifo = 0, and msg says so (return 0: it runs, just not real time). */
int rt_thread_create(pthread_t *th, int fifo_prio, void *(*fn)(void *), void *arg,
                     int *is_fifo, char *msg, size_t n);

/* Touch size bytes of the calling thread's stack so later growth cannot fault. */
void rt_prefault_stack(size_t size);

#endif
