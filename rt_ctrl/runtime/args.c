/* SPDX-License-Identifier: MIT */
/* args.c - rt_ctrl's command line (see args.h). */
#include "runtime/args.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hw/api/backend.h"
#include "hw/backends.h"
#include "runtime/config_path.h"
#include "wam_version.h"
#include "wamlcm_controller_status_t.h"

static void print_usage(FILE *f, const char *prog)
{
    fprintf(f,
"Usage: %s [options]\n"
"Real-time controller of a 7-DOF Barrett WAM: plays DMP strikes received over LCM\n"
"with PD + gravity compensation (KDL) and reports each rollout's result.\n"
"\n"
"Options:\n"
"  --backend URL        hardware, by name: sim:// (ODE simulation in lockstep) or\n"
"                       can://IFNAME[?config=FILE] (the arm over SocketCAN; FILE's\n"
"                       [can] keys win over the robot file's); default sim://.\n"
"                       Aliases: sim = sim://, can = can://<--can-if>\n"
"  --can-if NAME        SocketCAN interface for the alias --backend can (default can0;\n"
"                       NAME?config=FILE also works)\n"
"  --robot FILE         robot parameters (default " DEFAULT_ROBOT ")\n"
"  --tool FILE|none     tool on the flange, payload of the dynamics and the sim\n"
"                       (default " DEFAULT_TOOL ")\n"
"  --task FILE          task: DMP constants, rollout max_time, court and serve\n"
"                       (default " DEFAULT_TASK ")\n"
"  --rate HZ            control rate, 50..2000 (default 500)\n"
"  --id NAME            controller id: channels WAM_SAMPLE_<id>, WAM_STATE_<id>\n"
"                       (letters, digits, '_', '-'; default sim0)\n"
"  --realtime           sim: run at the wall-clock rate (default: no sleeping while a\n"
"                       rollout runs, faster than real time); always on with can\n"
"                       (except a test rig with [can] lockstep = true, docs/hil.md)\n"
"  --priority N         SCHED_FIFO priority of the control thread, 1..98, 0 = none\n"
"                       (default %d when timed by the wall clock, none in fast sim)\n"
"  --lcm-url URL        LCM provider (default $LCM_DEFAULT_URL or\n"
"                       udpm://239.255.76.67:7667?ttl=0)\n"
"  --max-rollouts N     exit 0 after N results of accepted samples (tests, bench)\n"
"  --lab-key FILE       authenticate every LCM message with the key in FILE (mode\n"
"                       0600, >= 32 bytes; default $WAM_LAB_KEY, else none): messages\n"
"                       in without a valid HMAC trailer are dropped and counted\n"
"  --no-feedforward     PD + gravity only, no inverse-dynamics feedforward\n"
"  --gravity q1,...,q7  print the 7 gravity-compensation torques (N·m) at q (rad) for\n"
"                       the robot and tool, space-separated on one line, and exit\n"
"  --strike FILE        play the strike in FILE (learner export) once on the backend,\n"
"                       print its result and exit (no LCM); --rate defaults to the\n"
"                       file's rate_hz. Exit 0 played, 1 fault or error, 2 refused\n"
"  --serve ESTIMATE     with --strike of a contextual strike: adapt it to the serve estimate\n"
"                       in the JSON file ESTIMATE (docs/rt_ctrl.md), not the sim's vision model\n"
"  --speed F            with --strike: play it F times as fast, max_time/600 s <= F <= 1\n"
"                       (default 1; 0.25 for the first run of a strike on the real arm)\n"
"  --allow-config-mismatch  with --strike: play a file whose config_hash is not this\n"
"                       controller's (robot, tool, task) hash (a warning instead)\n"
"  --trace              send each rollout's full-rate trace (rollout_trace_t) on\n"
"                       WAM_TRACE_<id> after it ends (off by default)\n"
"  --config-hash        print the hash of the robot, tool and task files and exit\n"
"  --verbose            log rejected and duplicate samples to stderr\n"
"  --version            print the version and exit\n"
"  -h, --help           this text\n"
"\n"
"Channels: in WAM_SAMPLE_<id> (policy_sample_t); out WAM_RESULT (rollout_result_t),\n"
"WAM_STATUS (controller_status_t, 10 Hz), WAM_STATE_<id> (arm_state_t, ~50 Hz).\n"
"Exit status: 0 done, 1 error, 2 bad arguments, 128+N after signal N.\n"
"\n"
"Examples:\n"
"  %s --backend sim --id sim0\n"
"  %s --backend sim --realtime --rate 500 --max-rollouts 10\n"
"  %s --backend can --can-if can0 --id wam0\n"
"  %s --backend 'can://vcan0?config=rig.toml' --id wam0\n"
"  %s --tool none --gravity 0,1.5708,0,0,0,0,0\n"
"  %s --strike strike.json --speed 0.25 --backend can --can-if can0\n",
        prog, DEFAULT_PRIO, prog, prog, prog, prog, prog, prog);
    char dirs[CONFIG_PATH_LIST_LEN];
    config_path_describe(dirs, sizeof dirs);
    fprintf(f, "\nDefault configs (--robot, --tool, --task not given) come from the first of these\n"
               "directories that holds the file (docs/rt_ctrl.md); $WAM_RISK_CONFIG_DIR, when set,\n"
               "replaces the list:\n%s", dirs);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !isfinite(v)) return -1;
    *out = v;
    return 0;
}

static int parse_long(const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi) return -1;
    *out = v;
    return 0;
}

int rt_parse_q(const char *s, double q[WAM_DOF])
{
    const char *p = s;
    for (int k = 0; k < WAM_DOF; k++) {
        const char *end = strchr(p, ',');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        char tok[64];
        if (len == 0 || len >= sizeof tok) return -1;
        memcpy(tok, p, len);
        tok[len] = '\0';
        if (tok[0] == ' ' || tok[0] == '\t' || parse_double(tok, &q[k]) != 0) return -1;
        if (k < WAM_DOF - 1) {
            if (!end) return -1;          /* fewer than 7 */
            p = end + 1;
        } else if (end) {
            return -1;                    /* more than 7, or a trailing comma */
        }
    }
    return 0;
}

static int valid_id(const char *s)
{
    size_t n = strlen(s);
    if (n == 0 || n > WAMLCM_CONTROLLER_STATUS_T_CONTROLLER_ID_MAX) return 0;   /* the cap every receiver checks */
    for (size_t i = 0; i < n; i++) {
        char c = s[i];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')
              || c == '_' || c == '-'))
            return 0;
    }
    return 1;
}


#define STR_(x) #x
#define STR(x) STR_(x)

int rt_bad_arg(const char *prog, const char *fmt, const char *what)
{
    fprintf(stderr, "%s: ", prog);
    fprintf(stderr, fmt, what);
    fprintf(stderr, "\nTry '%s --help'.\n", prog);
    return 2;
}

int rt_parse_args(int argc, char **argv, rt_options *o)
{
    enum { O_BACKEND = 256, O_CANIF, O_ROBOT, O_TOOL, O_TASK, O_RATE, O_ID, O_REALTIME,
           O_PRIO, O_URL, O_MAXR, O_NOFF, O_GRAV, O_VERBOSE, O_STRIKE, O_SPEED, O_ALLOW_MM,
           O_CFG_HASH, O_TRACE, O_LAB_KEY, O_SERVE };
    static const struct option longopts[] = {
        { "backend", required_argument, NULL, O_BACKEND },
        { "can-if", required_argument, NULL, O_CANIF },
        { "robot", required_argument, NULL, O_ROBOT },
        { "tool", required_argument, NULL, O_TOOL },
        { "task", required_argument, NULL, O_TASK },
        { "rate", required_argument, NULL, O_RATE },
        { "id", required_argument, NULL, O_ID },
        { "realtime", no_argument, NULL, O_REALTIME },
        { "priority", required_argument, NULL, O_PRIO },
        { "lcm-url", required_argument, NULL, O_URL },
        { "max-rollouts", required_argument, NULL, O_MAXR },
        { "no-feedforward", no_argument, NULL, O_NOFF },
        { "gravity", required_argument, NULL, O_GRAV },
        { "verbose", no_argument, NULL, O_VERBOSE },
        { "strike", required_argument, NULL, O_STRIKE },
        { "speed", required_argument, NULL, O_SPEED },
        { "serve", required_argument, NULL, O_SERVE },
        { "allow-config-mismatch", no_argument, NULL, O_ALLOW_MM },
        { "config-hash", no_argument, NULL, O_CFG_HASH },
        { "trace", no_argument, NULL, O_TRACE },
        { "lab-key", required_argument, NULL, O_LAB_KEY },
        { "help", no_argument, NULL, 'h' },
        { "version", no_argument, NULL, 'V' },
        { NULL, 0, NULL, 0 },
    };
    const char *prog = argv[0];
    /* robot, tool, task NULL: the defaults, found by config_path_default in main */
    *o = (rt_options){ .backend = "sim", .can_if = "can0", .id = "sim0", .rate = 500.0,
                    .feedforward = 1, .priority = -1, .speed = 1.0 };
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", longopts, NULL)) != -1) {
        switch (c) {
        case O_BACKEND: o->backend = optarg; break;
        case O_CANIF: o->can_if = optarg; o->can_if_given = 1; break;
        case O_ROBOT: o->robot = optarg; break;
        case O_TOOL: o->tool = optarg; break;
        case O_TASK: o->task = optarg; break;
        case O_RATE:
            if (parse_double(optarg, &o->rate) != 0 || o->rate < 50.0 || o->rate > 2000.0)
                return rt_bad_arg(prog, "--rate: '%s' is not a number in 50..2000 Hz", optarg);
            o->rate_given = 1;
            break;
        case O_ID:
            if (!valid_id(optarg))
                return rt_bad_arg(prog, "--id: '%s' must be 1-" STR(WAMLCM_CONTROLLER_STATUS_T_CONTROLLER_ID_MAX)
                               " letters, digits, '_' or '-'", optarg);
            o->id = optarg;
            break;
        case O_REALTIME: o->realtime = 1; break;
        case O_PRIO:
            if (parse_long(optarg, 0, 98, &o->priority) != 0)
                return rt_bad_arg(prog, "--priority: '%s' is not an integer in 0..98", optarg);
            break;
        case O_URL: o->lcm_url = optarg; break;
        case O_MAXR:
            if (parse_long(optarg, 1, 1000000000L, &o->max_rollouts) != 0)
                return rt_bad_arg(prog, "--max-rollouts: '%s' is not a positive integer", optarg);
            break;
        case O_NOFF: o->feedforward = 0; break;
        case O_GRAV: o->gravity = optarg; break;
        case O_VERBOSE: o->verbose = 1; break;
        case O_STRIKE: o->strike = optarg; break;
        case O_SERVE: o->serve = optarg; break;
        case O_SPEED:
            if (parse_double(optarg, &o->speed) != 0 || !(o->speed > 0.0 && o->speed <= 1.0))
                return rt_bad_arg(prog, "--speed: '%s' is not a number in (0, 1]", optarg);
            o->speed_given = 1;
            break;
        case O_ALLOW_MM: o->allow_mismatch = 1; break;
        case O_CFG_HASH: o->print_hash = 1; break;
        case O_TRACE: o->trace = 1; break;
        case O_LAB_KEY: o->lab_key = optarg; break;
        case 'h': print_usage(stdout, prog); return 0;
        case 'V': printf("rt_ctrl %s\n", WAM_RISK_VERSION); return 0;
        case ':':
            return rt_bad_arg(prog, "option '%s' needs an argument", argv[optind - 1]);
        default:
            return rt_bad_arg(prog, "unknown option '%s'", argv[optind - 1]);
        }
    }
    if (optind < argc) return rt_bad_arg(prog, "unexpected argument '%s'", argv[optind]);
    if (!o->strike && (o->speed_given || o->allow_mismatch || o->serve))
        return rt_bad_arg(prog, "%s goes with --strike FILE only",
                          o->speed_given ? "--speed" : o->serve ? "--serve" : "--allow-config-mismatch");
    /* The aliases of the URL-like names (users and docs use them). */
    static char url[HW_URL_TARGET_LEN + HW_URL_VALUE_LEN + 32];
    if (strcmp(o->backend, "sim") == 0) {
        o->backend = "sim://";
    } else if (strcmp(o->backend, "can") == 0) {
        if ((size_t)snprintf(url, sizeof url, "can://%s", o->can_if) >= sizeof url)
            return rt_bad_arg(prog, "--can-if: '%s' is too long", o->can_if);
        o->backend = url;
    } else if (!strstr(o->backend, "://")) {
        return rt_bad_arg(prog, "--backend: '%s' is not sim, can or a name like sim:// or can://can0", o->backend);
    } else if (o->can_if_given) {
        return rt_bad_arg(prog, "--can-if goes with --backend can only, not with '%s'", o->backend);
    }
    char why[HW_REASON_LEN + HW_URL_VALUE_LEN];
    if (!hw_backend_lookup(o->backend, NULL, why, sizeof why))
        return rt_bad_arg(prog, "--backend: %s", why);
    return -1;
}
