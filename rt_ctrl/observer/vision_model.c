/* SPDX-License-Identifier: MIT */
/* vision_model.c - the simulated camera (see vision_model.h). */
#include "observer/vision_model.h"

#include <math.h>
#include <string.h>

#define SEED_SALT 0x5EEDCA3E7A5EC0DEull   /* the camera's stream, apart from the serve noise */

static uint64_t splitmix(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* N(0, 1) by Box-Muller (one of the pair; bounded work). */
static double gauss(uint64_t *s)
{
    double u1 = ((double)(splitmix(s) >> 11) + 1.0) * 0x1.0p-53;   /* (0, 1] */
    double u2 = (double)(splitmix(s) >> 11) * 0x1.0p-53;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

void vision_init(vision_model *v, const wam_task_params *task)
{
    memset(v, 0, sizeof *v);
    v->enabled = task && task->vision_enabled && task->vision_rate_hz > 0.0;
    if (!v->enabled) return;
    v->period = 1.0 / task->vision_rate_hz;
    v->latency = task->vision_latency_s;
    v->sigma = task->vision_position_sigma_m;
    v->fit = task->vision_velocity_fit;
    v->min_frames = task->vision_min_frames < 2 ? 2 : task->vision_min_frames;
    v->fit_frames = task->vision_fit_frames < 2 ? 2 : task->vision_fit_frames;
    if (v->min_frames > VISION_FRAMES_MAX) v->min_frames = VISION_FRAMES_MAX;
    if (v->fit_frames > VISION_FRAMES_MAX) v->fit_frames = VISION_FRAMES_MAX;
}

void vision_reset(vision_model *v, uint64_t noise_seed)
{
    v->rng = noise_seed ^ SEED_SALT;
    v->next_frame = 0.0;
    v->n_frames = 0;
    v->ended = 0;
    v->head = 0;
    v->count = 0;
}

/* The k-th latest frame (0: the latest). */
static int idx(const vision_model *v, int k)
{
    return ((v->n_frames - 1 - k) % VISION_FRAMES_MAX + VISION_FRAMES_MAX) % VISION_FRAMES_MAX;
}

/* Last two frames: position of the latest, velocity from their difference. */
static void by_difference(const vision_model *v, serve_estimate *e)
{
    int a = idx(v, 0), b = idx(v, 1);
    double dt = v->ft[a] - v->ft[b], s2 = v->sigma * v->sigma;
    for (int i = 0; i < 3; i++) {
        e->x[i] = v->fp[a][i];
        e->x[i + 3] = (v->fp[a][i] - v->fp[b][i]) / dt;
        e->cov[i * 6 + i] = s2;
        e->cov[(i + 3) * 6 + i + 3] = 2.0 * s2 / (dt * dt);
        e->cov[i * 6 + i + 3] = e->cov[(i + 3) * 6 + i] = s2 / dt;
    }
}

/* Quadratic least squares per axis over the latest m frames, in tau = t - t_obs:
 * p(tau) = a + b tau + c tau^2; the estimate is (a, b). The normal matrix is the same
 * for every axis; its inverse by cofactors (3 x 3). */
static void by_fit(const vision_model *v, int m, serve_estimate *e)
{
    double t0 = v->ft[idx(v, 0)], S[5] = { 0 }, r[3][3] = { { 0 } };
    for (int k = 0; k < m; k++) {
        int j = idx(v, k);
        double tau = v->ft[j] - t0, p = 1.0;
        for (int d = 0; d < 5; d++) { S[d] += p; p *= tau; }
        for (int i = 0; i < 3; i++) {
            r[i][0] += v->fp[j][i];
            r[i][1] += v->fp[j][i] * tau;
            r[i][2] += v->fp[j][i] * tau * tau;
        }
    }
    double A[3][3] = { { S[0], S[1], S[2] }, { S[1], S[2], S[3] }, { S[2], S[3], S[4] } }, inv[3][3];
    double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1])
               - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0])
               + A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
            inv[i][j] = (A[i1][j1] * A[i2][j2] - A[i1][j2] * A[i2][j1]) / det;
        }
    double s2 = v->sigma * v->sigma;
    for (int i = 0; i < 3; i++) {
        e->x[i] = inv[0][0] * r[i][0] + inv[0][1] * r[i][1] + inv[0][2] * r[i][2];
        e->x[i + 3] = inv[1][0] * r[i][0] + inv[1][1] * r[i][1] + inv[1][2] * r[i][2];
        e->cov[i * 6 + i] = s2 * inv[0][0];
        e->cov[(i + 3) * 6 + i + 3] = s2 * inv[1][1];
        e->cov[i * 6 + i + 3] = e->cov[(i + 3) * 6 + i] = s2 * inv[0][1];
    }
}

static void take_frame(vision_model *v, double t, const double pos[3])
{
    int j = v->n_frames % VISION_FRAMES_MAX;
    v->ft[j] = t;
    for (int i = 0; i < 3; i++) v->fp[j][i] = pos[i] + v->sigma * gauss(&v->rng);
    v->n_frames++;
    if (v->n_frames < v->min_frames || v->count == VISION_PENDING_MAX) return;
    serve_estimate *e = &v->pending[(v->head + v->count) % VISION_PENDING_MAX];
    memset(e, 0, sizeof *e);
    e->t_obs = t;
    int m = v->n_frames < v->fit_frames ? v->n_frames : v->fit_frames;
    if (v->fit && m >= 3) by_fit(v, m, e);
    else by_difference(v, e);
    v->count++;
}

int vision_step(vision_model *v, double t, int flight, const double pos[3], serve_estimate *out)
{
    if (!v->enabled) return 0;
    const double eps = 1e-9;
    if (!flight && v->n_frames > 0) v->ended = 1;   /* hit or landed: the serve is over */
    if (t + eps >= v->next_frame) {
        if (flight && !v->ended) take_frame(v, t, pos);
        /* The next frame on the camera's grid after t (at most one frame a cycle). */
        v->next_frame = (floor((t + eps) / v->period) + 1.0) * v->period;
    }
    if (v->count == 0 || v->pending[v->head].t_obs + v->latency > t + eps) return 0;
    *out = v->pending[v->head];
    v->head = (v->head + 1) % VISION_PENDING_MAX;
    v->count--;
    return 1;
}
