/* SPDX-License-Identifier: MIT */
/* can_fault.c - the CAN backend's fault latch and its words (see can_be.h): below
 * every other file of the backend, which all latch faults and say things, so that
 * none of them needs another to do it. */
#include "hw/can/can_be.h"

#include <stdarg.h>
#include <stdio.h>
#include <linux/can/error.h>

void can_latch(can_be *b, int code, const char *fmt, ...)
{
    if (b->fault)
        return;               /* keep the first reason: it is the cause */
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(b->fault_reason, sizeof b->fault_reason, fmt, ap);
    va_end(ap);
    b->fault = code;
    b->fault_reported = 0;
}

/* Start-up notes for the operator (non-RT only). */
void can_say(const can_be *b, const char *fmt, ...)
{
    if (b->cfg.quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "rt_ctrl: can: ");
    vfprintf(stderr, fmt, ap);
    va_end(ap);
}

int can_torque_allowed(const can_be *b)
{
    return !b->fault && b->armed && b->safety_mode == WAM_SAFETY_ACTIVE;
}

void can_mask_list(unsigned mask, char *out, size_t n)
{
    size_t k = 0;
    out[0] = '\0';
    for (int i = 0; i < WAM_DOF && k < n; i++)
        if (mask & (1u << i))
            k += (size_t)snprintf(out + k, n - k, "%s%d", k ? "," : "", i + 1);
}

void can_describe_err_classes(unsigned cls, char *out, size_t n)
{
    static const struct { unsigned bit; const char *name; } t[] = {
        {CAN_ERR_BUSOFF, "bus-off"}, {CAN_ERR_TX_TIMEOUT, "tx-timeout"}, {CAN_ERR_ACK, "no-ack"},
        {CAN_ERR_CRTL, "controller"}, {CAN_ERR_TRX, "transceiver"}, {CAN_ERR_RESTARTED, "restarted"},
        {CAN_ERR_PROT, "protocol"}, {CAN_ERR_BUSERROR, "bus-error"}, {CAN_ERR_LOSTARB, "lost-arbitration"},
    };
    size_t k = 0;
    out[0] = '\0';
    for (size_t i = 0; i < sizeof t / sizeof t[0] && k < n; i++)
        if (cls & t[i].bit)
            k += (size_t)snprintf(out + k, n - k, "%s%s", k ? "," : "", t[i].name);
    if (!k)
        snprintf(out, n, "class 0x%x", cls);
}

/* Which classes of an error frame make a fault under cfg. */
unsigned can_err_fault_bits(const can_be *b, const struct can_frame *f)
{
    unsigned cls = f->can_id & CAN_ERR_MASK;
    unsigned bits = cls & b->cfg.error_fault_mask;
    if (bits & CAN_ERR_CRTL) {
        /* Warning levels are normal on a busy bus; overflow and error-passive are not. */
        const unsigned serious = CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW
                               | CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE;
        if (!(f->data[1] & serious))
            bits &= ~(unsigned)CAN_ERR_CRTL;
    }
    return bits;
}

/* Return the latched fault once (then normal codes; safety_ok keeps reporting it). */
int can_report(can_be *b, int normal)
{
    if (b->fault && !b->fault_reported) {
        b->fault_reported = 1;
        snprintf(b->hw.reason, sizeof b->hw.reason, "%s", b->fault_reason);
        return b->fault;
    }
    return normal;
}
