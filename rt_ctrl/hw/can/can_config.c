/* SPDX-License-Identifier: MIT */
/* can_config.c - the [can] table of the robot file, read once (see can_config.h). */
#include "hw/can/can_config.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <linux/can/error.h>

#include "toml_config.h"

static const struct { const char *name; unsigned bit; } err_classes[] = {
    {"tx-timeout", CAN_ERR_TX_TIMEOUT}, {"lostarb", CAN_ERR_LOSTARB}, {"crtl", CAN_ERR_CRTL},
    {"prot", CAN_ERR_PROT}, {"trx", CAN_ERR_TRX}, {"ack", CAN_ERR_ACK},
    {"busoff", CAN_ERR_BUSOFF}, {"buserror", CAN_ERR_BUSERROR},
    {"restarted", CAN_ERR_RESTARTED}, {"cnt", 0x200u /* CAN_ERR_CNT, newer headers */},
};

void can_config_defaults(can_config *c)
{
    memset(c, 0, sizeof *c);
    c->missed_reply_cycles = 5;
    c->reply_window = 0.5;
    c->position_jump_max = 0.1;
    c->velocity_cutoff = 180.0;
    c->probe_timeout = 0.05;
    c->wake_wait = 1.0;
    c->safety_poll_hz = 50.0;
    c->safety_missed_polls = 5;
    c->zero_policy = CAN_ZERO_REFUSE;
    c->ifault = 8;
    c->set_groups = 1;
    c->error_fault_mask = CAN_DEFAULT_ERROR_FAULT_MASK;
    c->lockstep = 0;
    c->lockstep_reply_timeout = 30.0;
}

#define TRY(x) do { if ((x) != 0) return -1; } while (0)

static int opt_int(const toml_doc *d, const char *key, int *out, int lo, int hi, char *err, size_t n)
{
    if (!toml_get(d, "can", key))
        return 0;
    int v;
    TRY(toml_get_int(d, "can", key, &v, err, n));
    if (v < lo || v > hi) {
        snprintf(err, n, "%s:%d: [can] %s = %d out of range [%d, %d]", toml_name(d),
                 toml_get(d, "can", key)->line, key, v, lo, hi);
        return -1;
    }
    *out = v;
    return 0;
}

static int opt_num(const toml_doc *d, const char *key, double *out, double lo, double hi,
                   char *err, size_t n)
{
    if (!toml_get(d, "can", key))
        return 0;
    double v;
    TRY(toml_get_number(d, "can", key, &v, err, n));
    if (!(v >= lo && v <= hi)) {
        snprintf(err, n, "%s:%d: [can] %s = %g out of range [%g, %g]", toml_name(d),
                 toml_get(d, "can", key)->line, key, v, lo, hi);
        return -1;
    }
    *out = v;
    return 0;
}

static int range_err(const toml_doc *d, const char *key, const char *idx, double v,
                     const char *range, char *err, size_t n)
{
    snprintf(err, n, "%s:%d: [can] %s%s = %g out of range %s", toml_name(d),
             toml_get(d, "can", key)->line, key, idx, v, range);
    return -1;
}

/* cts, ipnm, j2mp: each optional here (a later file may give it), all needed by
 * the backend (c->units). */
static int opt_units(const toml_doc *d, can_config *c, char *err, size_t n)
{
    char idx[32];   /* "[i][k]" with any two ints */
    if (toml_get(d, "can", "cts")) {
        TRY(toml_get_ivec(d, "can", "cts", c->cts, WAM_DOF, err, n));
        for (int i = 0; i < WAM_DOF; i++)
            if (c->cts[i] < 1 || c->cts[i] > 10000000) {
                snprintf(idx, sizeof idx, "[%d]", i);
                return range_err(d, "cts", idx, c->cts[i], "[1, 1e+07]", err, n);
            }
        c->units |= CAN_UNITS_CTS;
    }
    if (toml_get(d, "can", "ipnm")) {
        TRY(toml_get_vec(d, "can", "ipnm", c->ipnm, WAM_DOF, err, n));
        for (int i = 0; i < WAM_DOF; i++)
            if (!(c->ipnm[i] > 0.0 && c->ipnm[i] <= 1e6)) {
                snprintf(idx, sizeof idx, "[%d]", i);
                return range_err(d, "ipnm", idx, c->ipnm[i], "(0, 1e+06]", err, n);
            }
        c->units |= CAN_UNITS_IPNM;
    }
    if (toml_get(d, "can", "j2mp")) {
        TRY(toml_get_mat(d, "can", "j2mp", &c->j2mp[0][0], WAM_DOF, WAM_DOF, err, n));
        for (int i = 0; i < WAM_DOF; i++)
            for (int k = 0; k < WAM_DOF; k++)
                if (!(fabs(c->j2mp[i][k]) <= 1e3)) {
                    snprintf(idx, sizeof idx, "[%d][%d]", i, k);
                    return range_err(d, "j2mp", idx, c->j2mp[i][k], "[-1000, 1000]", err, n);
                }
        c->units |= CAN_UNITS_J2MP;
    }
    return 0;
}

static int load_doc(const toml_doc *d, can_config *c, char *err, size_t n)
{
    static const char *const allowed[] = {
        "cts", "ipnm", "j2mp",
        "missed_reply_cycles", "reply_window", "position_jump_max", "velocity_cutoff",
        "probe_timeout", "wake_wait", "safety_poll_hz", "safety_missed_polls", "zero_policy",
        "ifault", "set_groups", "error_faults", "safety_tl1", "safety_tl2", "safety_vl1",
        "safety_vl2", "lockstep", "lockstep_reply_timeout", NULL,
    };
    TRY(toml_check_keys(d, "can", allowed, err, n));
    TRY(opt_units(d, c, err, n));
    TRY(opt_int(d, "missed_reply_cycles", &c->missed_reply_cycles, 1, 1000, err, n));
    TRY(opt_num(d, "reply_window", &c->reply_window, 0.05, 1.0, err, n));
    TRY(opt_num(d, "position_jump_max", &c->position_jump_max, 1e-4, 10.0, err, n));
    TRY(opt_num(d, "velocity_cutoff", &c->velocity_cutoff, 0.0, 1e5, err, n));
    TRY(opt_num(d, "probe_timeout", &c->probe_timeout, 1e-4, 10.0, err, n));
    TRY(opt_num(d, "wake_wait", &c->wake_wait, 0.0, 30.0, err, n));
    TRY(opt_num(d, "safety_poll_hz", &c->safety_poll_hz, 0.1, 1000.0, err, n));
    TRY(opt_int(d, "safety_missed_polls", &c->safety_missed_polls, 1, 1000, err, n));
    TRY(opt_int(d, "ifault", &c->ifault, 0, 255, err, n));
    TRY(opt_int(d, "safety_tl1", &c->safety_tl1, 0, 8191, err, n));
    TRY(opt_int(d, "safety_tl2", &c->safety_tl2, 0, 8191, err, n));
    /* Q4.12 in a 16-bit property: at most 7.99 m/s. */
    TRY(opt_num(d, "safety_vl1", &c->safety_vl1, 0.0, 7.99, err, n));
    TRY(opt_num(d, "safety_vl2", &c->safety_vl2, 0.0, 7.99, err, n));
    TRY(opt_num(d, "lockstep_reply_timeout", &c->lockstep_reply_timeout, 1e-3, 600.0, err, n));
    if (toml_get(d, "can", "lockstep"))
        TRY(toml_get_bool(d, "can", "lockstep", &c->lockstep, err, n));
    if (toml_get(d, "can", "set_groups"))
        TRY(toml_get_bool(d, "can", "set_groups", &c->set_groups, err, n));
    if (toml_get(d, "can", "zero_policy")) {
        char s[16];
        TRY(toml_get_string(d, "can", "zero_policy", s, sizeof s, err, n));
        if (strcmp(s, "refuse") == 0) c->zero_policy = CAN_ZERO_REFUSE;
        else if (strcmp(s, "home") == 0) c->zero_policy = CAN_ZERO_HOME;
        else {
            snprintf(err, n, "%s: [can] zero_policy = \"%s\": expected \"refuse\" or \"home\"",
                     toml_name(d), s);
            return -1;
        }
    }
    const toml_value *ef = toml_get(d, "can", "error_faults");
    if (ef) {
        if (ef->type != TOML_ARRAY) {
            snprintf(err, n, "%s:%d: [can] error_faults: expected an array of class names",
                     toml_name(d), ef->line);
            return -1;
        }
        unsigned mask = 0;
        for (size_t i = 0; i < ef->n_items; i++) {
            const toml_value *it = &ef->items[i];
            size_t k = 0, nk = sizeof err_classes / sizeof err_classes[0];
            if (it->type == TOML_STRING)
                for (; k < nk; k++)
                    if (strcmp(it->string, err_classes[k].name) == 0)
                        break;
            if (it->type != TOML_STRING || k == nk) {
                snprintf(err, n, "%s:%d: [can] error_faults[%zu]: expected one of tx-timeout, "
                         "lostarb, crtl, prot, trx, ack, busoff, buserror, restarted, cnt",
                         toml_name(d), it->line, i);
                return -1;
            }
            mask |= err_classes[k].bit;
        }
        c->error_fault_mask = mask;
    }
    if (c->safety_tl1 && c->safety_tl2 && c->safety_tl1 > c->safety_tl2) {
        snprintf(err, n, "%s: [can] safety_tl1 = %d above safety_tl2 = %d", toml_name(d),
                 c->safety_tl1, c->safety_tl2);
        return -1;
    }
    return 0;
}

int can_config_load_doc(const toml_doc *d, can_config *c, char *err, size_t n)
{
    return load_doc(d, c, err, n);
}

int can_config_load(const char *path, can_config *c, char *err, size_t n)
{
    toml_doc *d = toml_parse_file(path, err, n);
    if (!d)
        return -1;
    int rc = load_doc(d, c, err, n);
    toml_free(d);
    return rc;
}

int can_config_load_string(const char *text, can_config *c, char *err, size_t n)
{
    toml_doc *d = toml_parse_string(text, "<string>", err, n);
    if (!d)
        return -1;
    int rc = load_doc(d, c, err, n);
    toml_free(d);
    return rc;
}
