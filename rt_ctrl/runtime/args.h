/* SPDX-License-Identifier: MIT */
/* args.h - rt_ctrl's command line: the options, their parse and checks, --help. */
#ifndef RT_ARGS_H
#define RT_ARGS_H

#include <stdio.h>

#include "wam_config.h"   /* WAM_DOF */

/* Default configs, looked up by name in the config directories (config_path.h). */
#define DEFAULT_ROBOT "wam7.toml"
#define DEFAULT_TOOL  "racket.toml"
#define DEFAULT_TASK  "tasks/wam_badminton.toml"
#define DEFAULT_PRIO  80       /* SCHED_FIFO priority of the RT thread at the wall-clock rate */

typedef struct {
    const char *backend, *can_if, *robot, *tool, *task, *id, *lcm_url, *gravity, *strike, *lab_key, *serve;
    double rate, speed;
    int realtime, feedforward, verbose, can_if_given, trace, rate_given, speed_given, allow_mismatch, print_hash;
    long priority;          /* -1: default */
    long max_rollouts;
} rt_options;

/* Parse argv into *o (defaults for what is not given; robot, tool, task NULL: the
 * defaults above, found by config_path_default). Returns -1 to continue, else the
 * exit status (0 after --help or --version, 2 with the reason on stderr). */
int rt_parse_args(int argc, char **argv, rt_options *o);

/* "q1,...,q7" -> q: exactly 7 finite numbers separated by single commas, nothing
 * else (no empty field, no trailing comma, no spaces). Returns 0 or -1. */
int rt_parse_q(const char *s, double q[WAM_DOF]);

/* "prog: <fmt with what>", then the --help hint, on stderr. Returns 2 (the exit status). */
int rt_bad_arg(const char *prog, const char *fmt, const char *what);

#endif
