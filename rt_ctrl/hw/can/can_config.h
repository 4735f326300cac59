/* SPDX-License-Identifier: MIT */
/* can_config.h - the CAN backend's settings: the [can] table of the robot file
 * (config/wam7.toml). This is the one reader of [can]; the robot loader
 * (common/wam_config.c) does not look at it. The motor units are required by the
 * backend (in the robot file or the ?config= file); every other key is optional
 * and a missing key keeps the default below. Unknown [can] keys are an error
 * (catches typos).
 *
 *   [can]
 *   cts = [4096, ...]            # 7 integers: encoder counts per motor revolution,
 *                                # [1, 1e7] (the pucks' own CTS wins, with a warning)
 *   ipnm = [2700.0, ...]         # 7 numbers: puck current units per motor N·m, (0, 1e6]
 *   j2mp = [[-42.0, 0, ...], ...]  # 7x7: motor angle = j2mp * joint angle, [-1e3, 1e3]
 *   missed_reply_cycles = 5      # consecutive cycles with a missing/late position
 *                                # reply that make a fault (each such cycle sends
 *                                # no torque frame and reads HW_NODATA)
 *   reply_window = 0.5           # fraction of the period to wait for the 7 replies
 *   position_jump_max = 0.1      # rad per cycle; a larger joint step is a fault
 *   velocity_cutoff = 180.0      # rad/s, first-order low-pass on dq/dt (0 = off)
 *   probe_timeout = 0.05         # s, per GET at start-up
 *   wake_wait = 1.0              # s, silence after waking pucks from RESET
 *   safety_poll_hz = 50.0        # GETs of the safety board's MODE/PEN (alternating)
 *   safety_missed_polls = 5      # unanswered safety polls in a row = fault
 *   zero_policy = "refuse"       # safety ZERO != 1: "refuse" or "home" (define
 *                                # the current pose as [home] q, IFAULT first)
 *   ifault = 8                   # IFAULT written before defining the position
 *   set_groups = true            # rewrite GRPA/B/C and PIDX if they differ
 *                                # (false: refuse to start)
 *   error_faults = ["tx-timeout", "crtl", "trx", "ack", "busoff", "restarted"]
 *                                # CAN error-frame classes that are faults; the
 *                                # others ("lostarb", "prot", "buserror", "cnt")
 *                                # are only counted. "crtl" faults only on RX/TX
 *                                # overflow or error-passive, not on warnings.
 *   safety_tl1 = 0               # puck units; > 0: write TL1 (torque warning)
 *   safety_tl2 = 0               # puck units; > 0: write TL2 (torque fault)
 *   safety_vl1 = 0.0             # m/s; > 0: write VL1 = v * 4096 (velocity warning)
 *   safety_vl2 = 0.0             # m/s; > 0: write VL2 = v * 4096 (velocity fault)
 *   lockstep = false             # TEST RIGS ONLY, never on the real arm: time-dilated
 *                                # lockstep for a simulated bus (can_mock under
 *                                # emulation). A cycle ends when the bus has answered
 *                                # a sync GET sent after its requests (bus events, not
 *                                # wall time), velocities use the nominal period, and
 *                                # the RT loop does not hold a wall-clock rate while a
 *                                # rollout runs.
 *   lockstep_reply_timeout = 30  # s, lockstep only: silence after which the simulated
 *                                # bus counts as stopped (a slow bus never reaches it)
 */
#ifndef CAN_CONFIG_H
#define CAN_CONFIG_H

#include <stddef.h>

#include "wam_config.h"   /* WAM_DOF */

enum can_zero_policy { CAN_ZERO_REFUSE = 0, CAN_ZERO_HOME = 1 };

/* can_config.units: which of the motor-unit keys have been read. */
enum { CAN_UNITS_CTS = 1, CAN_UNITS_IPNM = 2, CAN_UNITS_J2MP = 4, CAN_UNITS_ALL = 7 };

typedef struct {
    int      cts[WAM_DOF];          /* counts per motor revolution */
    double   ipnm[WAM_DOF];         /* puck current units per motor N·m */
    double   j2mp[WAM_DOF][WAM_DOF];/* motor angle = j2mp * joint angle */
    unsigned units;                 /* CAN_UNITS_* read so far (the backend needs ALL) */
    int      missed_reply_cycles;
    double   reply_window;          /* fraction of dt, (0, 1] */
    double   position_jump_max;     /* rad per cycle */
    double   velocity_cutoff;       /* rad/s */
    double   probe_timeout;         /* s */
    double   wake_wait;             /* s */
    double   safety_poll_hz;        /* Hz */
    int      safety_missed_polls;
    int      zero_policy;           /* enum can_zero_policy */
    int      ifault;
    int      set_groups;
    unsigned error_fault_mask;      /* CAN_ERR_* class bits (linux/can/error.h) */
    int      safety_tl1, safety_tl2;  /* puck units, 0 = leave */
    double   safety_vl1, safety_vl2;  /* m/s, 0 = leave */
    int      lockstep;              /* test rigs only: see above */
    double   lockstep_reply_timeout;  /* s */
    int      quiet;                 /* not a file key: no start-up notes on stderr */
} can_config;

#define CAN_DEFAULT_ERROR_FAULT_MASK 0x175u

void can_config_defaults(can_config *c);

/* Read the optional [can] keys of a robot TOML file over the defaults already in
 * c. Returns 0, or -1 with "file:line: [can] key: what" in err. */
int can_config_load(const char *path, can_config *c, char *err, size_t n);

/* The same from a parsed document (tools that show what was read). */
struct toml_doc;
int can_config_load_doc(const struct toml_doc *d, can_config *c, char *err, size_t n);

/* The same from a TOML string (tests). */
int can_config_load_string(const char *text, can_config *c, char *err, size_t n);

#endif
