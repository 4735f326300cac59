/* SPDX-License-Identifier: MIT */
/* ctrl_io.h - the I/O around the pure controller core (core/controller.h): one
 * cycle is read (backend, its reset at a rollout's start, its safety state, the
 * rollout observer) -> ctrl_update -> write -> ctrl_written, ros2_control's
 * read/update/write. Runs on the thread that owns the controller (RT rules of
 * backend.h and observer.h). */
#ifndef RT_CTRL_IO_H
#define RT_CTRL_IO_H

#include "core/controller.h"
#include "hw/api/backend.h"
#include "runtime/loop/spsc.h"

/* A controller with the backend and the observer its cycles talk to. */
typedef struct {
    ctrl             *c;
    hw_backend       *hw;       /* owned by the caller */
    rollout_observer *obs;      /* the rollout's judge (sim), NULL = external (can) */
    /* Serve estimates (serve_estimate), both optional (NULL): checked ones in from
     * WAM_SERVE_<id> (the LCM thread), and the sim vision model's out, for logging on
     * WAM_SERVE_<id> (lossy). */
    spsc             *estimates_in;
    spsc             *estimates_out;
} ctrl_io;

/* What the core must know of hw and obs: cfg's caps, hw_name and has_observer. */
void ctrl_io_configure(ctrl_config *cfg, const hw_backend *hw, const rollout_observer *obs);

/* One control cycle. now: wall clock (s), only used for results' wall_time.
 * Returns a mask of enum ctrl_event. */
unsigned ctrl_io_cycle(const ctrl_io *io, double now);

/* Stop the running job (shutdown): ctrl_abort with the observer's outcome. */
unsigned ctrl_io_abort(const ctrl_io *io, double now);

/* Clear a latched fault on a backend that can re-arm (hw->reactivate): mode IDLE,
 * then HOLD at the pose of the next good read. Between cycles, from the thread that
 * cycles the controller. Returns 0, or -1 with err (not in fault, a job running,
 * the backend cannot, or its reactivate failed; the controller stays as it was). */
int ctrl_io_reactivate(const ctrl_io *io, char *err, size_t n);

#endif
