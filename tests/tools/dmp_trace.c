/* SPDX-License-Identifier: MIT */
/* dmp_trace.c - print the trajectory rt_ctrl's DMP code (rt_ctrl/core/dmp.c) plays, so a
 * test can compare it with the Python learner's (learner/dmp.py) number for number.
 *
 * Reads whitespace-separated numbers from stdin:
 *   kind (0 strike, 1 discrete) n_basis alpha_y beta_y alpha_x follow_through dt
 *   y0[7] g[7] gd[7] tau t_end weights[7*n_basis]
 * (tau is t_hit for a strike; gd is ignored for a discrete DMP) and prints one line
 * per control step: t y[7] yd[7] ydd[7], with %.17g. Exit 0, or 2 on bad input. */
#include <stdio.h>

#include "core/dmp.h"

static int read_n(double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (scanf("%lf", &v[i]) != 1) return -1;
    return 0;
}

int main(void)
{
    double head[7], y0[WAM_DOF], g[WAM_DOF], gd[WAM_DOF], times[2];
    static double w[WAM_DOF * DMP_MAX_BASIS];
    if (read_n(head, 7) || read_n(y0, WAM_DOF) || read_n(g, WAM_DOF) ||
        read_n(gd, WAM_DOF) || read_n(times, 2)) {
        fprintf(stderr, "dmp_trace: expected header, y0, g, gd, tau, t_end on stdin\n");
        return 2;
    }
    dmp_consts k = { .n_basis = (int)head[1], .alpha_y = head[2], .beta_y = head[3],
                     .alpha_x = head[4], .follow_through = head[5] };
    if (k.n_basis < 1 || k.n_basis > DMP_MAX_BASIS || read_n(w, WAM_DOF * k.n_basis)) {
        fprintf(stderr, "dmp_trace: n_basis out of 1..%d or missing weights\n", DMP_MAX_BASIS);
        return 2;
    }
    static dmp d;
    int r = head[0] == 0.0
        ? dmp_init_strike(&d, &k, head[6], y0, g, gd, times[0], times[1], w)
        : dmp_init_discrete(&d, &k, head[6], y0, g, times[0], times[1], w);
    if (r != 0) { fprintf(stderr, "dmp_trace: dmp_init rejected the arguments\n"); return 2; }
    double y[WAM_DOF], yd[WAM_DOF], ydd[WAM_DOF];
    for (;;) {
        double t = dmp_time(&d);
        if (!dmp_step(&d, y, yd, ydd)) break;
        printf("%.17g", t);
        for (int j = 0; j < WAM_DOF; j++) printf(" %.17g", y[j]);
        for (int j = 0; j < WAM_DOF; j++) printf(" %.17g", yd[j]);
        for (int j = 0; j < WAM_DOF; j++) printf(" %.17g", ydd[j]);
        putchar('\n');
    }
    return 0;
}
