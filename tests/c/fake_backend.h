/* fake_backend.h - an in-process hw_backend for controller unit tests (the spirit
 * of LCM's memq://): the test sets the state read() returns and the return codes,
 * write() records the torque. Optional rollout_begin puts the state at q_start. */
#ifndef FAKE_BACKEND_H
#define FAKE_BACKEND_H

#include <stdio.h>
#include <string.h>

#include "hw/api/backend.h"

typedef struct {
    hw_backend base;
    hw_state   st;
    int        read_rc, write_rc, safety_rc, begin_rc, reactivate_rc;
    char       safety_reason[64];
    double     tau[WAM_DOF];
    int        enabled;
    long       reads, writes, begins, reactivations;
    rollout_outcome  outcome;
    rollout_observer obs;       /* resettable fakes judge their rollouts (sim-like) */
} fake_backend;

static int fake_read(hw_backend *hw, double t, hw_state *out)
{
    (void)t;
    fake_backend *f = hw->impl;
    f->reads++;
    if (f->read_rc != HW_OK) {
        snprintf(hw->reason, sizeof hw->reason, "fake read failed");
        return f->read_rc;
    }
    *out = f->st;
    return HW_OK;
}

static int fake_write(hw_backend *hw, const double tau[WAM_DOF], int enabled)
{
    fake_backend *f = hw->impl;
    f->writes++;
    memcpy(f->tau, tau, sizeof f->tau);
    f->enabled = enabled;
    if (f->write_rc != HW_OK) snprintf(hw->reason, sizeof hw->reason, "fake write failed");
    return f->write_rc;
}

static int fake_begin(hw_backend *hw, const double q[WAM_DOF], uint64_t seed)
{
    (void)seed;
    fake_backend *f = hw->impl;
    f->begins++;
    memcpy(f->st.q, q, sizeof f->st.q);
    memset(f->st.qd, 0, sizeof f->st.qd);
    memset(f->st.tau_meas, 0, sizeof f->st.tau_meas);
    if (f->begin_rc != HW_OK) snprintf(hw->reason, sizeof hw->reason, "fake reset failed");
    return f->begin_rc;
}

static int fake_outcome(rollout_observer *obs, rollout_outcome *o)
{
    fake_backend *f = obs->impl;
    *o = f->outcome;
    return HW_OK;
}

static int fake_safety(hw_backend *hw, char *reason, size_t n)
{
    fake_backend *f = hw->impl;
    if (f->safety_rc != HW_OK) snprintf(reason, n, "%s", f->safety_reason);
    return f->safety_rc;
}

/* CAN-like fakes can be re-activated (backend_can_activate's place): it counts, and
 * fails with reactivate_rc != 0. */
static int fake_reactivate(hw_backend *hw, char *err, size_t n)
{
    fake_backend *f = hw->impl;
    if (f->reactivate_rc != 0) {
        snprintf(err, n, "fake reactivate failed");
        return -1;
    }
    f->reactivations++;
    f->safety_rc = HW_OK;       /* the hardware's own fault is cleared too */
    return 0;
}

/* resettable: sim-like (rollout_begin, an observer, damped hold on fault); otherwise
 * CAN-like (no reset, no observer, torque off on fault). */
static void fake_init(fake_backend *f, int resettable, const double q[WAM_DOF])
{
    memset(f, 0, sizeof *f);
    hw_backend *hw = &f->base;
    hw->name = "fake";
    hw->flags = resettable ? HW_LOCKSTEP : HW_SAFE_TORQUE_OFF;
    hw->read = fake_read;
    hw->write = fake_write;
    hw->rollout_begin = resettable ? fake_begin : NULL;
    hw->safety_ok = fake_safety;
    hw->reactivate = resettable ? NULL : fake_reactivate;
    hw->impl = f;
    memcpy(f->st.q, q, sizeof f->st.q);
    f->outcome.done = 1;
    f->obs.name = "fake";
    f->obs.outcome = fake_outcome;
    f->obs.impl = f;
}

/* The fake's observer: sim-like fakes have one, CAN-like ones do not (external). */
static inline rollout_observer *fake_observer(fake_backend *f)
{
    return f->base.rollout_begin ? &f->obs : NULL;
}

#endif
