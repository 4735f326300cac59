/* SPDX-License-Identifier: MIT */
/* vision_model.h - the simulated camera that estimates the serve (docs/tasks.md
 * "Vision model"; the task's [vision] table).
 *
 * Frames at rate_hz while the served shuttle flies (after its launch, before a hit or
 * landing), each the true position plus N(0, position_sigma_m^2) per axis, taken on
 * the control cycle a frame falls in (the frame time is that cycle's time). After
 * min_frames frames, every frame gives an estimate at its time t_obs: "difference":
 * the frame's position and the difference of the last two frames; "fit": a quadratic
 * least-squares fit per axis over the latest fit_frames frames (the shuttle's drag
 * decelerates it by several g, which a straight line would miss), its value and slope
 * at t_obs. The covariance is the fit's (sigma^2 (A^T A)^-1, the same for each axis,
 * no axis correlation). An estimate is delivered latency_s after its frame.
 *
 * The noise is drawn from the rollout's noise_seed (a stream of its own, so the serve
 * noise is unchanged): a rollout replays exactly. RT-safe: fixed buffers, no
 * allocation, no stdio.
 */
#ifndef RT_VISION_MODEL_H
#define RT_VISION_MODEL_H

#include <stdint.h>

#include "observer/serve_estimate.h"
#include "wam_config.h"

#define VISION_FRAMES_MAX 64     /* the latest frames kept (fit_frames <= this) */
#define VISION_PENDING_MAX 64    /* estimates made, not yet delivered (latency) */

typedef struct {
    int      enabled;
    double   period, latency, sigma;   /* s, s, m */
    int      fit, min_frames, fit_frames;
    uint64_t rng;
    double   next_frame;               /* s, time of the next frame */
    int      n_frames, ended;          /* frames so far; the flight is over */
    double   ft[VISION_FRAMES_MAX], fp[VISION_FRAMES_MAX][3];   /* ring of the latest frames */
    serve_estimate pending[VISION_PENDING_MAX];
    int      head, count;
} vision_model;

/* Configure from the task's [vision] table (disabled without one, or task NULL). */
void vision_init(vision_model *v, const wam_task_params *task);

/* A new rollout: no frames; noise from noise_seed. */
void vision_reset(vision_model *v, uint64_t noise_seed);

/* One control cycle at rollout time t. flight: 1 while the served shuttle flies,
 * pos its true position (m, court frame). Returns 1 with *out (sample_id 0: the
 * caller names the rollout) when an estimate is delivered this cycle, else 0. */
int vision_step(vision_model *v, double t, int flight, const double pos[3], serve_estimate *out);

#endif
