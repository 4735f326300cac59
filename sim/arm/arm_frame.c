/* SPDX-License-Identifier: MIT */
/* arm_frame.c - the DH chain's frames (see arm_frame.h). */
#include "arm/arm_frame.h"

#include <math.h>

static void frame_mul(const arm_frame *a, const arm_frame *b, arm_frame *out)
{
    arm_frame r;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            r.R[i][j] = a->R[i][0] * b->R[0][j] + a->R[i][1] * b->R[1][j] + a->R[i][2] * b->R[2][j];
        r.p[i] = a->p[i] + a->R[i][0] * b->p[0] + a->R[i][1] * b->p[1] + a->R[i][2] * b->p[2];
    }
    *out = r;
}

void arm_fk(const wam_robot_params *r, const double q[WAM_DOF], arm_frame f[WAM_DOF + 1])
{
    double cy = cos(r->base_yaw), sy = sin(r->base_yaw);
    arm_frame base = { { { cy, -sy, 0 }, { sy, cy, 0 }, { 0, 0, 1 } },
                       { r->base_position[0], r->base_position[1], r->base_position[2] } };
    f[0] = base;
    for (int i = 0; i < WAM_DOF; i++) {
        double th = q[i] + r->dh_theta[i];
        double ct = cos(th), st = sin(th), ca = cos(r->dh_alpha[i]), sa = sin(r->dh_alpha[i]);
        arm_frame t = { { { ct, -st * ca, st * sa }, { st, ct * ca, -ct * sa }, { 0, sa, ca } },
                        { r->dh_a[i] * ct, r->dh_a[i] * st, r->dh_d[i] } };
        frame_mul(&f[i], &t, &f[i + 1]);
    }
}

void arm_frame_point(const arm_frame *f, const double l[3], double w[3])
{
    for (int i = 0; i < 3; i++)
        w[i] = f->p[i] + f->R[i][0] * l[0] + f->R[i][1] * l[1] + f->R[i][2] * l[2];
}

void arm_frame_dir(const arm_frame *f, const double l[3], double w[3])
{
    for (int i = 0; i < 3; i++)
        w[i] = f->R[i][0] * l[0] + f->R[i][1] * l[1] + f->R[i][2] * l[2];
}
