/* SPDX-License-Identifier: MIT */
/* ctrl_io.c - read -> ctrl_update -> write (see ctrl_io.h). */
#include "runtime/loop/ctrl_io.h"

#include <string.h>

void ctrl_io_configure(ctrl_config *cfg, const hw_backend *hw, const rollout_observer *obs)
{
    cfg->caps = (hw->rollout_begin ? CTRL_CAP_RESET : 0u)
              | (hw->flags & HW_SAFE_TORQUE_OFF ? CTRL_CAP_TORQUE_OFF : 0u)
              | (hw->reactivate ? CTRL_CAP_REARM : 0u);
    cfg->hw_name = hw->name;
    cfg->has_observer = obs != NULL;
}

/* Bounded copy of a backend reason (no stdio on the RT thread). */
static void copy_reason(char dst[HW_REASON_LEN], const char *src)
{
    size_t k = 0;
    for (; src && src[k] && k + 1 < HW_REASON_LEN; k++) dst[k] = src[k];
    dst[k] = '\0';
}

/* The sim camera's estimates matter until the strike is decided, and after a missed
 * deadline for one more (it makes the fallback late, not missing); the camera's later
 * frames would only be counted as ignored, every frame of every rollout. */
static int camera_wanted(const ctrl *c)
{
    return c->job.n_context > 0 && (!c->ctx_done || c->ctx_status == JOB_CONTEXT_MISSING_NOMINAL);
}

/* This cycle's serve estimate: the sim vision model's (during a contextual rollout,
 * while camera_wanted; checked by the rules an estimate off the wire passes,
 * observer/serve_estimate.h), else one from WAM_SERVE_<id> (checked by the LCM
 * thread). 1 with *e, or 0. */
static int estimate(const ctrl_io *io, serve_estimate *e)
{
    ctrl *c = io->c;
    if (io->obs && io->obs->estimate && ctrl_busy(c) && io->obs->estimate(io->obs, e) && camera_wanted(c)) {
        e->sample_id = c->job.id.sample_id;
        char why[8];   /* short: the reason is not used, only formatted on a failure */
        if (serve_estimate_check(e, why, sizeof why) != 0) {
            c->estimates_ignored++;
        } else {
            /* Logged once a rollout, the estimate the strike is decided on: one message a
             * rollout, not one a camera frame (in lockstep, thousands a second on the
             * multicast group every LCM socket of the machine reads). */
            if (io->estimates_out && !c->ctx_done) (void)spsc_push(io->estimates_out, e);
            return 1;
        }
    }
    return io->estimates_in && spsc_pop(io->estimates_in, e) == 0;
}

static int outcome(const ctrl_io *io, rollout_outcome *o)
{
    return io->obs && ctrl_busy(io->c) && rollout_observer_get(io->obs, o) == 0;
}

unsigned ctrl_io_cycle(const ctrl_io *io, double now)
{
    ctrl *c = io->c;
    hw_backend *hw = io->hw;
    ctrl_inputs in;
    in.now = now;

    /* read */
    in.read = hw->read(hw, c->t, &in.st);
    if (in.read != HW_OK) copy_reason(in.read_why, hw->reason);
    in.begun = ctrl_wants_begin(c, in.read);
    if (in.begun) {
        in.begin = hw->rollout_begin(hw, c->job.q_start, c->job.noise_seed);
        if (in.begin == HW_OK) in.begin = hw->read(hw, c->t, &in.st_begun);
        if (in.begin != HW_OK) copy_reason(in.begin_why, hw->reason);
    }
    in.safety = HW_OK;
    if (hw->safety_ok) {
        in.safety_why[0] = '\0';
        in.safety = hw->safety_ok(hw, in.safety_why, sizeof in.safety_why);
    }
    in.has_outcome = outcome(io, &in.outcome);
    in.has_estimate = estimate(io, &in.estimate);

    /* update */
    ctrl_outputs out;
    unsigned ev = ctrl_update(c, &in, &out);

    /* write */
    int w = hw->write(hw, out.tau, out.torque_enabled);
    rollout_outcome after;
    int has_after = w != HW_OK && outcome(io, &after);
    return ev | ctrl_written(c, w, hw->reason, now, has_after ? &after : NULL);
}

unsigned ctrl_io_abort(const ctrl_io *io, double now)
{
    rollout_outcome o;
    return ctrl_abort(io->c, now, outcome(io, &o) ? &o : NULL);
}

int ctrl_io_reactivate(const ctrl_io *io, char *err, size_t n)
{
    if (ctrl_rearm_check(io->c, err, n) != 0) return -1;
    if (io->hw->reactivate(io->hw, err, n) != 0) return -1;
    ctrl_rearmed(io->c);
    return 0;
}
