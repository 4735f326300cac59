/* SPDX-License-Identifier: MIT */
/* strike_play.h - `rt_ctrl --strike FILE [--speed F]`: one strike from a file, once,
 * on the configured backend, without LCM (the first run of a learned movement on the
 * real arm needs no learner).
 *
 * strike_job builds the job: the file's DMP, time-scaled by speed F (strike_limits.h: F_min <= F <= 1:
 * t_hit/F, t_end/F, qd_hit·F; the caller scales the task's follow-through and
 * max_time by 1/F too, so the whole movement is q(F·t) of the learned one), then the
 * sample checks of validate.h. strike_play hands it to the RT thread and waits for
 * its result.
 */
#ifndef RT_STRIKE_PLAY_H
#define RT_STRIKE_PLAY_H

#include <signal.h>
#include <stdio.h>

#include "runtime/loop/loop.h"
#include "observer/observer.h"
#include "strike/strike_file.h"
#include "runtime/wire/validate.h"

/* Returns 0 with *job, or -1 with the reason (a limit the file breaks). */
int strike_job(const validate_ctx *v, const strike_file *s, double speed, ctrl_job *job,
               char *reason, size_t n);

/* --serve ESTIMATE: an observer that is inner's but for its estimate, e's. */
typedef struct {
    rollout_observer  obs;
    rollout_observer *inner;
    serve_estimate    estimate;
} strike_serve;
rollout_observer *strike_serve_observer(strike_serve *g, rollout_observer *inner, const serve_estimate *e);

/* Scale the task's time constants for speed F (see above). */
void strike_scale_task(wam_task_params *task, double speed);

/* Run job on the started loop once the controller holds (HOLD: on the real arm after
 * Shift-Activate); waits at most timeout_s in all. Returns 0 with *out (and the fault
 * text for a FAULT, also a fault before the start), -1 on timeout or a stop signal. */
int strike_play(rt_loop *rt, const ctrl_job *job, volatile sig_atomic_t *stop, double timeout_s,
                ctrl_result *out, char *fault, size_t n);

/* The result, one "name value unit" line each (stdout of rt_ctrl --strike). */
void strike_print_result(FILE *f, const ctrl_result *r, const char *fault);

#endif
