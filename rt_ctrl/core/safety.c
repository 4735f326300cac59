/* SPDX-License-Identifier: MIT */
/* safety.c - limit checks, saturation and fault reasons. */
#include "core/safety.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void safety_limits_soft(safety_limits *l, const wam_robot_params *r)
{
    for (int j = 0; j < WAM_DOF; j++) {
        l->pos_lo[j] = r->soft_pos_min[j];
        l->pos_hi[j] = r->soft_pos_max[j];
        l->vel_max[j] = r->vel_max[j];
        l->torque_max[j] = r->torque_max[j];
    }
    l->widened = 0;
}

int safety_limits_widen(safety_limits *l, const wam_robot_params *r,
                        const double q[WAM_DOF], double margin)
{
    int n = 0;
    for (int j = 0; j < WAM_DOF; j++) {
        if (!isfinite(q[j])) continue;
        /* Outward only by the margin past a pose that lies outside the soft range;
         * not clamped to the stops: the measured pose is where the arm is (home,
         * q4 = 3.13, is past the rounded 3.1 stop of the config). */
        if (q[j] < r->soft_pos_min[j] && q[j] - margin < l->pos_lo[j]) {
            l->pos_lo[j] = q[j] - margin;
            n++;
        }
        if (q[j] > r->soft_pos_max[j] && q[j] + margin > l->pos_hi[j]) {
            l->pos_hi[j] = q[j] + margin;
            n++;
        }
    }
    if (n) l->widened = 1;
    return n;
}

static void fault_set(fault_info *f, int kind, int joint, double v, double lo, double hi)
{
    f->kind = kind;
    f->joint = joint;
    f->value = v;
    f->lo = lo;
    f->hi = hi;
    f->backend[0] = '\0';
}

int safety_check_state(const safety_limits *l, const hw_state *s, fault_info *f)
{
    for (int j = 0; j < WAM_DOF; j++) {
        if (!isfinite(s->q[j])) { fault_set(f, FAULT_NONFINITE_Q, j, s->q[j], 0, 0); return -1; }
        if (!isfinite(s->qd[j])) { fault_set(f, FAULT_NONFINITE_QD, j, s->qd[j], 0, 0); return -1; }
        if (!isfinite(s->tau_meas[j])) {
            fault_set(f, FAULT_NONFINITE_TAU_MEAS, j, s->tau_meas[j], 0, 0);
            return -1;
        }
    }
    for (int j = 0; j < WAM_DOF; j++) {
        if (s->q[j] < l->pos_lo[j] || s->q[j] > l->pos_hi[j]) {
            fault_set(f, FAULT_POS_LIMIT, j, s->q[j], l->pos_lo[j], l->pos_hi[j]);
            return -1;
        }
        if (fabs(s->qd[j]) > l->vel_max[j]) {
            fault_set(f, FAULT_VEL_LIMIT, j, s->qd[j], -l->vel_max[j], l->vel_max[j]);
            return -1;
        }
    }
    return 0;
}

int safety_check_desired(const double q_des[WAM_DOF], const double qd_des[WAM_DOF],
                         fault_info *f)
{
    for (int j = 0; j < WAM_DOF; j++) {
        if (!isfinite(q_des[j])) { fault_set(f, FAULT_NONFINITE_DES, j, q_des[j], 0, 0); return -1; }
        if (!isfinite(qd_des[j])) { fault_set(f, FAULT_NONFINITE_DES, j, qd_des[j], 1, 0); return -1; }
    }
    return 0;
}

int safety_saturate(const safety_limits *l, double tau[WAM_DOF], int sat[WAM_DOF],
                    fault_info *f)
{
    for (int j = 0; j < WAM_DOF; j++)
        if (!isfinite(tau[j])) {
            fault_set(f, FAULT_NONFINITE_TAU, j, tau[j], -l->torque_max[j], l->torque_max[j]);
            return -1;
        }
    int events = 0;
    for (int j = 0; j < WAM_DOF; j++) {
        double m = l->torque_max[j];
        int s = 0;
        if (tau[j] > m) { tau[j] = m; s = 1; }
        else if (tau[j] < -m) { tau[j] = -m; s = 1; }
        if (s && !sat[j]) events++;   /* count entries, not cycles in saturation */
        sat[j] = s;
    }
    return events;
}

void fault_set_backend(fault_info *f, const char *hw_name, const char *reason)
{
    fault_set(f, FAULT_BACKEND, -1, 0, 0, 0);
    /* Bounded copy without stdio: the RT thread calls this. */
    size_t k = 0;
    const char *parts[3] = { hw_name ? hw_name : "?", ": ", reason && *reason ? reason : "(no reason given)" };
    for (int p = 0; p < 3; p++)
        for (const char *c = parts[p]; *c && k + 1 < sizeof f->backend; c++) f->backend[k++] = *c;
    f->backend[k] = '\0';
}

int fault_format(const fault_info *f, char *buf, size_t n)
{
    int j = f->joint + 1;
    switch (f->kind) {
    case FAULT_NONE:
        return snprintf(buf, n, "%s", "");
    case FAULT_NONFINITE_Q:
        return snprintf(buf, n, "joint %d measured position is non-finite (%g)", j, f->value);
    case FAULT_NONFINITE_QD:
        return snprintf(buf, n, "joint %d measured velocity is non-finite (%g)", j, f->value);
    case FAULT_NONFINITE_TAU_MEAS:
        return snprintf(buf, n, "joint %d measured torque is non-finite (%g)", j, f->value);
    case FAULT_NONFINITE_DES:
        return snprintf(buf, n, "joint %d desired %s is non-finite (%g)", j,
                        f->lo != 0 ? "velocity" : "position", f->value);
    case FAULT_NONFINITE_TAU:
        return snprintf(buf, n, "joint %d commanded torque is non-finite (%g) before "
                        "saturation (limit %f)", j, f->value, f->hi);
    case FAULT_POS_LIMIT:
        return snprintf(buf, n, "joint %d position %f rad outside soft limits [%f, %f]",
                        j, f->value, f->lo, f->hi);
    case FAULT_VEL_LIMIT:
        return snprintf(buf, n, "joint %d velocity %f rad/s exceeds limit %f", j, f->value, f->hi);
    case FAULT_BACKEND:
        return snprintf(buf, n, "backend %s", f->backend);
    case FAULT_NODATA:
        return snprintf(buf, n, "backend gave no data for %d consecutive cycles (limit %d)",
                        (int)f->value, (int)f->hi);
    case FAULT_DYNAMICS:
        return snprintf(buf, n, "KDL dynamics solver failed (code %d)", (int)f->value);
    case FAULT_PREPARE:
        return snprintf(buf, n, "move to q_start did not converge: joint %d error %f rad "
                        "(tolerance %f)", j, f->value, f->hi);
    }
    return snprintf(buf, n, "unknown fault kind %d", f->kind);
}

int safety_events_format(int32_t events, const int32_t entries[WAM_DOF],
                         const int32_t cycles[WAM_DOF], char *buf, size_t n)
{
    int k = snprintf(buf, n, "%d", (int)events);
    int first = 1;
    for (int j = 0; j < WAM_DOF; j++) {
        if (entries[j] <= 0) continue;
        size_t at = (size_t)k < n ? (size_t)k : n;
        k += snprintf(buf + at, n - at, "%s joint %d for %d cycle%s", first ? " (torque limit:" : ";",
                      j + 1, (int)cycles[j], cycles[j] == 1 ? "" : "s");
        if (entries[j] > 1) {
            at = (size_t)k < n ? (size_t)k : n;
            k += snprintf(buf + at, n - at, " in %d spells", (int)entries[j]);
        }
        first = 0;
    }
    if (!first) {
        size_t at = (size_t)k < n ? (size_t)k : n;
        k += snprintf(buf + at, n - at, ")");
    }
    return k;
}
