/* SPDX-License-Identifier: MIT */
/* kdl_dyn_eval.c - rt_ctrl's gravity and inverse dynamics (rt_ctrl/core/kdl_dyn.h, KDL) at
 * given states, at full precision, so a test can compare them with another library's
 * reading of the same robot (tests/learner/test_robot_urdf.py: Pinocchio on the URDF).
 *
 * Usage: kdl_dyn_eval ROBOT TOOL|none < STATES
 *   STATES: one state per line, 21 numbers separated by blanks: q (7, rad), qd (7, rad/s),
 *   qdd (7, rad/s²). Prints one line per state: G(q) (7) then M(q) qdd + C(q, qd) qd + G(q)
 *   (7), N·m, with %.17g (they round-trip). Exit 0; 1 if a config is refused or KDL fails
 *   (the message on stderr); 2 on bad arguments or a bad line.
 */
#include <stdio.h>
#include <string.h>

#include "core/kdl_dyn.h"
#include "wam_config.h"

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: kdl_dyn_eval ROBOT TOOL|none < STATES\n");
        return 2;
    }
    static wam_robot_params robot;
    static wam_tool_params tool;
    char err[512] = "";
    if (wam_robot_load(argv[1], &robot, err, sizeof err) != 0) {
        fprintf(stderr, "kdl_dyn_eval: %s\n", err);
        return 1;
    }
    int with_tool = strcmp(argv[2], "none") != 0;
    if (with_tool && wam_tool_load(argv[2], &tool, err, sizeof err) != 0) {
        fprintf(stderr, "kdl_dyn_eval: %s\n", err);
        return 1;
    }
    kdl_dyn *d = kdl_dyn_create(&robot, with_tool ? &tool : NULL, err, sizeof err);
    if (!d) {
        fprintf(stderr, "kdl_dyn_eval: %s\n", err);
        return 1;
    }
    int rc = 0;
    for (long line = 1;; line++) {
        double x[3 * WAM_DOF], g[WAM_DOF], tau[WAM_DOF];
        int n = 0;
        for (; n < 3 * WAM_DOF; n++)
            if (scanf("%lf", &x[n]) != 1) break;
        if (n == 0 && feof(stdin)) break;
        if (n != 3 * WAM_DOF) {
            fprintf(stderr, "kdl_dyn_eval: state %ld: %d numbers, expected %d (q, qd, qdd)\n", line, n, 3 * WAM_DOF);
            rc = 2;
            break;
        }
        if (kdl_dyn_gravity(d, x, g) != 0 || kdl_dyn_inverse(d, x, x + WAM_DOF, x + 2 * WAM_DOF, 1, tau) != 0) {
            fprintf(stderr, "kdl_dyn_eval: state %ld: KDL solver failed\n", line);
            rc = 1;
            break;
        }
        for (int j = 0; j < WAM_DOF; j++) printf("%.17g ", g[j]);
        for (int j = 0; j < WAM_DOF; j++) printf("%.17g%s", tau[j], j + 1 < WAM_DOF ? " " : "\n");
    }
    kdl_dyn_destroy(d);
    return rc;
}
