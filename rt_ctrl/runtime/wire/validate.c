/* SPDX-License-Identifier: MIT */
/* validate.c - policy sample validation before playback. */
#include "runtime/wire/validate.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "runtime/wire/sample_wire.h"

#define MIN_T_HIT_PERIODS DMP_MIN_T_HIT_PERIODS   /* core/dmp.h */

static int finite_vec(const double *v, int n, const char *name, char *reason, size_t len)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i])) {
            snprintf(reason, len, "%s[%d]: non-finite (%g)", name, i + 1, v[i]);
            return -1;
        }
    return 0;
}

void validate_reason(const wam_robot_params *r, const dmp_violation *b, char *reason, size_t n)
{
    const double vm = r->validation_margin > 0.0 ? r->validation_margin : 1.0;
    const double pm = r->validation_position_margin;
    int j = b->joint;
    if (b->kind == DMP_BAD_NONFINITE)
        snprintf(reason, n, "q_des[%d]: non-finite (%g, %g) at t = %f s", j + 1, b->y, b->yd, b->t);
    else if (b->kind == DMP_BAD_POSITION)
        snprintf(reason, n, "q_des[%d] = %f rad at t = %f s outside soft limits [%f, %f] "
                 "less the validation margin %g rad", j + 1, b->y, b->t, r->soft_pos_min[j],
                 r->soft_pos_max[j], pm);
    else
        snprintf(reason, n, "qd_des[%d] = %f rad/s at t = %f s exceeds %g of the velocity "
                 "limit %f (%f)", j + 1, b->yd, b->t, vm, r->vel_max[j], vm * r->vel_max[j]);
}

int validate_trajectory(const validate_ctx *v, const ctrl_job *job, char *reason, size_t n)
{
    const wam_robot_params *r = v->robot;
    dmp_consts k;
    dmp d;
    dmp_consts_from_task(v->task, &k);
    if (dmp_init_strike(&d, &k, v->dt, job->q_start, job->q_hit, job->qd_hit,
                        job->t_hit, job->t_end, job->weights) != 0) {
        snprintf(reason, n, "dmp: cannot set up the strike (n_basis %d, t_hit %f, t_end %f)",
                 k.n_basis, job->t_hit, job->t_end);
        return -1;
    }
    /* Validated against a margin inside the limits the RT loop enforces on the
     * measured state: the arm lags and overshoots q_des by its tracking error, so a
     * sample planned right at a limit would fault mid-strike (on CAN that fault
     * latches). margin = 1 and pmargin = 0 would check the bare limits. */
    dmp_violation bad;
    if (dmp_check_walk(&d, r, &bad) == 0) return 0;
    validate_reason(r, &bad, reason, n);
    return -1;
}

/* The contextual fields (policy_sample_t n_context .. fallback): a fixed strike has
 * n_context = n_gain = 0; a contextual one the full context, its gain for every
 * parameter, scales > 0, a deadline inside the strike (an estimate after the hit is of
 * no use) and a known fallback. */
static int validate_context(const wamlcm_policy_sample_t *m, char *reason, size_t n)
{
    if (m->n_context != 0 && m->n_context != JOB_CONTEXT_MAX) {
        snprintf(reason, n, "n_context: %d, expected 0 (fixed strike) or %d (serve position, velocity)",
                 m->n_context, JOB_CONTEXT_MAX);
        return -1;
    }
    int64_t np = 2 * WAM_DOF + 1 + (int64_t)m->n_weights;
    if ((int64_t)m->n_gain != np * m->n_context) {
        snprintf(reason, n, "n_gain: %d != n_params (%lld) * n_context (%d)", m->n_gain,
                 (long long)np, m->n_context);
        return -1;
    }
    if (m->n_context == 0) return 0;
    if (finite_vec(m->context_mean, m->n_context, "context_mean", reason, n)
        || finite_vec(m->context_scale, m->n_context, "context_scale", reason, n)
        || finite_vec(m->gain, m->n_gain, "gain", reason, n)
        || finite_vec(&m->estimate_deadline, 1, "estimate_deadline", reason, n))
        return -1;
    for (int i = 0; i < m->n_context; i++)
        if (!(m->context_scale[i] > 0.0)) {
            snprintf(reason, n, "context_scale[%d]: %g, must be > 0", i + 1, m->context_scale[i]);
            return -1;
        }
    if (!(m->estimate_deadline > 0.0 && m->estimate_deadline <= m->t_hit)) {
        snprintf(reason, n, "estimate_deadline: %f s outside (0, t_hit %f]", m->estimate_deadline, m->t_hit);
        return -1;
    }
    if (m->fallback != JOB_FALLBACK_NOMINAL && m->fallback != JOB_FALLBACK_ABORT) {
        snprintf(reason, n, "fallback: %d, expected %d (nominal) or %d (abort)", m->fallback,
                 JOB_FALLBACK_NOMINAL, JOB_FALLBACK_ABORT);
        return -1;
    }
    return 0;
}

int validate_sample(const validate_ctx *v, const wamlcm_policy_sample_t *m,
                    ctrl_job *job, char *reason, size_t n)
{
    const wam_robot_params *r = v->robot;
    int nb = v->task->dmp_n_basis;
    size_t slen = m->session ? strlen(m->session) : 0;
    if (slen >= JOB_SESSION_LEN) {
        snprintf(reason, n, "session: length %zu exceeds %d", slen, JOB_SESSION_LEN - 1);
        return -1;
    }
    if (m->n_basis != nb || nb < 1 || nb > DMP_MAX_BASIS) {
        snprintf(reason, n, "n_basis: %d != task dmp n_basis %d", m->n_basis, nb);
        return -1;
    }
    if (m->n_weights != WAM_DOF * m->n_basis) {
        snprintf(reason, n, "n_weights: %d != 7 * n_basis (%d)", m->n_weights,
                 WAM_DOF * m->n_basis);
        return -1;
    }
    if (finite_vec(m->q_start, WAM_DOF, "q_start", reason, n)
        || finite_vec(m->q_hit, WAM_DOF, "q_hit", reason, n)
        || finite_vec(m->qd_hit, WAM_DOF, "qd_hit", reason, n)
        || finite_vec(&m->t_hit, 1, "t_hit", reason, n)
        || finite_vec(&m->t_end, 1, "t_end", reason, n)
        || finite_vec(m->weights, m->n_weights, "weights", reason, n))
        return -1;
    double t_hit_min = MIN_T_HIT_PERIODS * v->dt;
    if (!(m->t_hit >= t_hit_min)) {
        snprintf(reason, n, "t_hit: %f s must be >= %f (%d control periods)", m->t_hit,
                 t_hit_min, MIN_T_HIT_PERIODS);
        return -1;
    }
    if (m->t_end < m->t_hit) {
        snprintf(reason, n, "t_end: %f s < t_hit %f", m->t_end, m->t_hit);
        return -1;
    }
    if (m->t_end > v->task->rollout_max_time) {
        snprintf(reason, n, "t_end: %f s exceeds rollout max_time %f", m->t_end,
                 v->task->rollout_max_time);
        return -1;
    }
    for (int j = 0; j < WAM_DOF; j++)
        if (m->q_start[j] < r->soft_pos_min[j] || m->q_start[j] > r->soft_pos_max[j]) {
            snprintf(reason, n, "q_start[%d]: %f rad outside soft limits [%f, %f]", j + 1,
                     m->q_start[j], r->soft_pos_min[j], r->soft_pos_max[j]);
            return -1;
        }
    if (validate_context(m, reason, n) != 0) return -1;

    memset(job, 0, sizeof *job);
    if (slen) memcpy(job->id.session, m->session, slen + 1);
    job->id.iteration = m->iteration;
    job->id.sample_index = m->sample_index;
    job->id.sample_id = m->sample_id;
    job->id.attempt = m->attempt;
    memcpy(job->id.token, m->token, sizeof job->id.token);
    job->noise_seed = (uint64_t)m->noise_seed;
    memcpy(job->q_start, m->q_start, sizeof job->q_start);
    memcpy(job->q_hit, m->q_hit, sizeof job->q_hit);
    memcpy(job->qd_hit, m->qd_hit, sizeof job->qd_hit);
    job->t_hit = m->t_hit;
    job->t_end = m->t_end;
    job->n_basis = m->n_basis;
    memcpy(job->weights, m->weights, sizeof(double) * (size_t)m->n_weights);
    job->n_context = m->n_context;
    if (m->n_context > 0) {
        memcpy(job->context_mean, m->context_mean, sizeof(double) * (size_t)m->n_context);
        memcpy(job->context_scale, m->context_scale, sizeof(double) * (size_t)m->n_context);
        memcpy(job->gain, m->gain, sizeof(double) * (size_t)m->n_gain);
        job->estimate_deadline = m->estimate_deadline;
        job->fallback = m->fallback;
    }
    return validate_trajectory(v, job, reason, n);
}

int validate_packet(const validate_ctx *v, const void *buf, size_t len, ctrl_job *job,
                    job_id *id, char *reason, size_t n)
{
    int rc = sample_wire_check(buf, len, id, reason, n);
    if (rc != SAMPLE_WIRE_OK) return rc;
    wamlcm_policy_sample_t m;
    memset(&m, 0, sizeof m);
    /* len was checked to be the exact size of a small packet. */
    if (wamlcm_policy_sample_t_decode(buf, 0, (int)len, &m) != (int)len) {
        snprintf(reason, n, "decode: LCM decoder refused a %zu-byte packet", len);
        wamlcm_policy_sample_t_decode_cleanup(&m);
        return SAMPLE_WIRE_REJECT;
    }
    rc = validate_sample(v, &m, job, reason, n) == 0 ? SAMPLE_WIRE_OK : SAMPLE_WIRE_REJECT;
    wamlcm_policy_sample_t_decode_cleanup(&m);
    return rc;
}
