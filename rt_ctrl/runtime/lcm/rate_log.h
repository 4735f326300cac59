/* SPDX-License-Identifier: MIT */
/* rate_log.h - at most one stderr line per period for a stream of like events (one
 * per channel of malformed packets): the first line at once, later ones at most every
 * period with the number of events since the last line. A flood costs a counter. */
#ifndef RT_RATE_LOG_H
#define RT_RATE_LOG_H

#include <stdio.h>

typedef struct {
    const char *what;     /* e.g. "<channel>: malformed packet" */
    double period;        /* s between lines */
    double last;          /* time of the last line, < 0: none yet */
    long   pending;       /* events since the last line, not yet told */
    long   total;
} rate_log;

void rate_log_init(rate_log *r, const char *what, double period);
/* One event at time now (s, monotonic) with its detail; returns 1 if a line was written. */
int  rate_log_note(rate_log *r, FILE *out, double now, const char *detail);

#endif
