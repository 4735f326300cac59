/* SPDX-License-Identifier: MIT */
/* rate_log.c - rate-limited lines for a stream of events (rate_log.h). */
#include "runtime/lcm/rate_log.h"

void rate_log_init(rate_log *r, const char *what, double period)
{
    r->what = what;
    r->period = period;
    r->last = -1.0;
    r->pending = 0;
    r->total = 0;
}

int rate_log_note(rate_log *r, FILE *out, double now, const char *detail)
{
    r->total++;
    r->pending++;
    if (r->last >= 0.0 && now - r->last < r->period) return 0;
    if (r->pending > 1)
        fprintf(out, "rt_ctrl: %s: %s (%ld since the last line, %ld in all)\n", r->what, detail,
                r->pending, r->total);
    else
        fprintf(out, "rt_ctrl: %s: %s (%ld in all)\n", r->what, detail, r->total);
    r->last = now;
    r->pending = 0;
    return 1;
}
