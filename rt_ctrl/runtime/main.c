/* SPDX-License-Identifier: MIT */
/* main.c - rt_ctrl: command line, configuration, start-up and shutdown. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hw/api/backend.h"
#include "config_hash.h"
#include "runtime/config_path.h"
#include "core/controller.h"
#include "core/kdl_dyn.h"
#include "runtime/lcm/lcm_bridge.h"
#include "runtime/loop/loop.h"
#include "runtime/loop/rt_setup.h"
#include "strike/strike_limits.h"
#include "runtime/strike_play.h"
#include "runtime/wire/validate.h"
#include "wam_version.h"
#include "wam_channels.h"
#include "wamlcm_controller_status_t.h"
#include "wamlcm_rollout_trace_t.h"

/* Default configs, looked up by name in the config directories (config_path.h). */
#define DEFAULT_ROBOT "wam7.toml"
#define DEFAULT_TOOL  "racket.toml"
#define DEFAULT_TASK  "tasks/wam_badminton.toml"
#define DEFAULT_PRIO  80

static volatile sig_atomic_t stop_signal;

static void on_signal(int signo) { stop_signal = signo; }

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

/* "q1,...,q7" -> q: exactly 7 finite numbers separated by single commas, nothing
 * else (no empty field, no trailing comma, no spaces). Returns 0 or -1. */
static int parse_q(const char *s, double q[WAM_DOF])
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

typedef struct {
    const char *backend, *can_if, *robot, *tool, *task, *id, *lcm_url, *gravity, *strike, *lab_key;
    double rate, speed;
    int realtime, feedforward, verbose, can_if_given, trace, rate_given, speed_given, allow_mismatch, print_hash;
    long priority;          /* -1: default */
    long max_rollouts;
} options;

#define STR_(x) #x
#define STR(x) STR_(x)

static int bad_arg(const char *prog, const char *fmt, const char *what)
{
    fprintf(stderr, "%s: ", prog);
    fprintf(stderr, fmt, what);
    fprintf(stderr, "\nTry '%s --help'.\n", prog);
    return 2;
}

/* Returns -1 to continue, else the exit status. */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_BACKEND = 256, O_CANIF, O_ROBOT, O_TOOL, O_TASK, O_RATE, O_ID, O_REALTIME,
           O_PRIO, O_URL, O_MAXR, O_NOFF, O_GRAV, O_VERBOSE, O_STRIKE, O_SPEED, O_ALLOW_MM,
           O_CFG_HASH, O_TRACE, O_LAB_KEY };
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
    *o = (options){ .backend = "sim", .can_if = "can0", .id = "sim0", .rate = 500.0,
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
                return bad_arg(prog, "--rate: '%s' is not a number in 50..2000 Hz", optarg);
            o->rate_given = 1;
            break;
        case O_ID:
            if (!valid_id(optarg))
                return bad_arg(prog, "--id: '%s' must be 1-" STR(WAMLCM_CONTROLLER_STATUS_T_CONTROLLER_ID_MAX)
                               " letters, digits, '_' or '-'", optarg);
            o->id = optarg;
            break;
        case O_REALTIME: o->realtime = 1; break;
        case O_PRIO:
            if (parse_long(optarg, 0, 98, &o->priority) != 0)
                return bad_arg(prog, "--priority: '%s' is not an integer in 0..98", optarg);
            break;
        case O_URL: o->lcm_url = optarg; break;
        case O_MAXR:
            if (parse_long(optarg, 1, 1000000000L, &o->max_rollouts) != 0)
                return bad_arg(prog, "--max-rollouts: '%s' is not a positive integer", optarg);
            break;
        case O_NOFF: o->feedforward = 0; break;
        case O_GRAV: o->gravity = optarg; break;
        case O_VERBOSE: o->verbose = 1; break;
        case O_STRIKE: o->strike = optarg; break;
        case O_SPEED:
            if (parse_double(optarg, &o->speed) != 0 || !(o->speed > 0.0 && o->speed <= 1.0))
                return bad_arg(prog, "--speed: '%s' is not a number in (0, 1]", optarg);
            o->speed_given = 1;
            break;
        case O_ALLOW_MM: o->allow_mismatch = 1; break;
        case O_CFG_HASH: o->print_hash = 1; break;
        case O_TRACE: o->trace = 1; break;
        case O_LAB_KEY: o->lab_key = optarg; break;
        case 'h': print_usage(stdout, prog); return 0;
        case 'V': printf("rt_ctrl %s\n", WAM_RISK_VERSION); return 0;
        case ':':
            return bad_arg(prog, "option '%s' needs an argument", argv[optind - 1]);
        default:
            return bad_arg(prog, "unknown option '%s'", argv[optind - 1]);
        }
    }
    if (optind < argc) return bad_arg(prog, "unexpected argument '%s'", argv[optind]);
    if (!o->strike && (o->speed_given || o->allow_mismatch))
        return bad_arg(prog, "%s goes with --strike FILE only", o->speed_given ? "--speed" : "--allow-config-mismatch");
    /* The aliases of the URL-like names (users and docs use them). */
    static char url[HW_URL_TARGET_LEN + HW_URL_VALUE_LEN + 32];
    if (strcmp(o->backend, "sim") == 0) {
        o->backend = "sim://";
    } else if (strcmp(o->backend, "can") == 0) {
        if ((size_t)snprintf(url, sizeof url, "can://%s", o->can_if) >= sizeof url)
            return bad_arg(prog, "--can-if: '%s' is too long", o->can_if);
        o->backend = url;
    } else if (!strstr(o->backend, "://")) {
        return bad_arg(prog, "--backend: '%s' is not sim, can or a name like sim:// or can://can0", o->backend);
    } else if (o->can_if_given) {
        return bad_arg(prog, "--can-if goes with --backend can only, not with '%s'", o->backend);
    }
    char why[HW_REASON_LEN + HW_URL_VALUE_LEN];
    if (!hw_backend_lookup(o->backend, NULL, why, sizeof why))
        return bad_arg(prog, "--backend: %s", why);
    return -1;
}

static int run_gravity(const char *prog, const options *o, const wam_robot_params *robot,
                       const wam_tool_params *tool)
{
    double q[WAM_DOF], tau[WAM_DOF];
    char err[256];
    if (parse_q(o->gravity, q) != 0)
        return bad_arg(prog, "--gravity: '%s' must be exactly 7 finite numbers (rad) separated by commas, e.g. 0,1.5708,0,0,0,0,0", o->gravity);
    kdl_dyn *d = kdl_dyn_create(robot, tool, err, sizeof err);
    if (!d) { fprintf(stderr, "%s: %s\n", prog, err); return 1; }
    int r = kdl_dyn_gravity(d, q, tau);
    kdl_dyn_destroy(d);
    if (r != 0) { fprintf(stderr, "%s: KDL gravity solver failed\n", prog); return 1; }
    for (int j = 0; j < WAM_DOF; j++) printf("%s%.6f", j ? " " : "", tau[j]);
    printf("\n");
    return 0;
}

/* --strike: validate, play once, print. Returns the exit status. */
static int run_strike(const char *prog, const options *o, const strike_file *s, const validate_ctx *v,
                      rt_loop *rt, hw_backend *hw, const char *cfg_hash)
{
    static ctrl_job job;
    char reason[512], fault[512];
    if (strike_job(v, s, o->speed, &job, reason, sizeof reason) != 0) {
        fprintf(stderr, "%s: --strike %s: refused: %s (the dmp, checked as a sample)\n", prog, o->strike, reason);
        return 2;
    }
    char msg[256] = "";
    if (rt_loop_start(rt, msg, sizeof msg) != 0) {
        fprintf(stderr, "%s: %s\n", prog, msg);
        return 1;
    }
    if (msg[0]) fprintf(stderr, "%s: warning: %s\n", prog, msg);
    char source[4 * sizeof s->source];
    strike_text_safe(s->source, source, sizeof source);   /* the file's text, for a terminal */
    fprintf(stderr, "%s: playing %s%s%s%s on %s at speed %g, %.0f Hz, config hash %s\n", prog, o->strike,
            source[0] ? " (" : "", source, source[0] ? ")" : "", hw->name, o->speed, o->rate, cfg_hash);
    ctrl_result r;
    /* Activation by the operator, PREPARE's move to q_start, then max_time of playback. */
    double timeout = v->task->rollout_max_time + 300.0;
    if (!(hw->flags & HW_LOCKSTEP))
        fprintf(stderr, "%s: the strike starts once the arm holds (Shift-Activate on the pendant)\n", prog);
    int rc = strike_play(rt, &job, &stop_signal, timeout, &r, fault, sizeof fault);
    rt_loop_stop(rt);
    if (rc != 0) {
        fprintf(stderr, "%s: --strike: %s\n", prog, stop_signal ? "interrupted" : "no result in time");
        return stop_signal ? 128 + stop_signal : 1;
    }
    strike_print_result(stdout, &r, fault);
    fflush(stdout);
    return r.status == JOB_OK ? 0 : 1;
}

int main(int argc, char **argv)
{
    const char *prog = argv[0];
    options o;
    int rc = parse_args(argc, argv, &o);
    if (rc >= 0) return rc;

    char err[CONFIG_PATH_LIST_LEN];
    static char robot_file[CONFIG_PATH_LEN], tool_file[CONFIG_PATH_LEN], task_file[CONFIG_PATH_LEN];
    if (config_path_default(&o.robot, DEFAULT_ROBOT, robot_file, sizeof robot_file, err, sizeof err) != 0
        || ((!o.tool || strcmp(o.tool, "none") != 0)
            && config_path_default(&o.tool, DEFAULT_TOOL, tool_file, sizeof tool_file, err, sizeof err) != 0)
        || (!o.gravity
            && config_path_default(&o.task, DEFAULT_TASK, task_file, sizeof task_file, err, sizeof err) != 0)) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    static wam_robot_params robot;   /* config, read once; static only to keep it off the stack */
    static wam_tool_params tool;
    static wam_task_params task;
    if (wam_robot_load(o.robot, &robot, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    memset(&tool, 0, sizeof tool);
    if (strcmp(o.tool, "none") != 0 && wam_tool_load(o.tool, &tool, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    if (o.gravity) return run_gravity(prog, &o, &robot, &tool);
    if (wam_task_load(o.task, &task, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    char cfg_hash[CONFIG_HASH_HEX_LEN];
    if (config_hash_files(o.robot, o.tool, o.task, cfg_hash, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        return 1;
    }
    if (o.print_hash) {
        printf("%s\n", cfg_hash);
        return 0;
    }
    static strike_file strike;
    if (o.strike) {
        if (strike_file_load(o.strike, &strike, err, sizeof err) != 0) {
            char safe[sizeof err];
            strike_text_safe(err, safe, sizeof safe);   /* it may quote the file's text */
            fprintf(stderr, "%s: --strike %s\n", prog, safe);
            return 2;
        }
        if (strcmp(strike.config_hash, cfg_hash) != 0) {
            fprintf(stderr, "%s: %s: --strike %s: config_hash %s (the configs it was learned with) differs "
                    "from this controller's %s (robot %s, tool %s, task %s)%s\n", prog,
                    o.allow_mismatch ? "warning" : "refused", o.strike, strike.config_hash, cfg_hash, o.robot,
                    o.tool, o.task, o.allow_mismatch ? "; playing it anyway (--allow-config-mismatch)"
                    : "; pass the run's config files (RUN/config/) or --allow-config-mismatch");
            if (!o.allow_mismatch) return 2;
        }
        if (!o.rate_given) o.rate = strike.rate_hz;
        else if (o.rate != strike.rate_hz)
            fprintf(stderr, "%s: warning: --rate %g differs from the strike's rate_hz %g: the DMP is "
                    "integrated at another step\n", prog, o.rate, strike.rate_hz);
        double speed_min = strike_speed_min(&task);
        if (!(o.speed >= speed_min)) {
            fprintf(stderr, "%s: --speed: %g below %g, the slowest for this task: the slowed rollout "
                    "(max_time %g s / speed) must fit in %g s of playback (docs/rt_ctrl.md)\n", prog, o.speed,
                    speed_min, task.rollout_max_time, STRIKE_PLAY_MAX_S);
            return 2;
        }
        strike_scale_task(&task, o.speed);
    }

    const double dt = 1.0 / o.rate;

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    /* Lock memory before the backend starts: mlockall can take seconds (2.5-28 s in
     * a VM), and once the CAN start-up is done the position requests must follow
     * without such a gap (the safety board's heartbeat). */
    char lock_err[256];
    int locked = rt_lock_memory(lock_err, sizeof lock_err);
    kdl_dyn *dyn = kdl_dyn_create(&robot, &tool, err, sizeof err);
    if (!dyn) { fprintf(stderr, "%s: %s\n", prog, err); return 1; }
    if (o.strike) {
        double rate_min, lambda;
        int joint;
        if (strike_rate_min(dyn, &robot, &task, &strike, &rate_min, &joint, &lambda, err, sizeof err) != 0) {
            fprintf(stderr, "%s: --strike %s: %s\n", prog, o.strike, err);
            kdl_dyn_destroy(dyn);
            return 1;
        }
        if (o.rate < rate_min) {
            char why[160];
            if (joint) snprintf(why, sizeof why, "kp/(2 kd) of joint %d", joint);
            else snprintf(why, sizeof why, "half of lambda_max(M(q)^-1 Kd), %.0f 1/s at the strike's poses", lambda);
            fprintf(stderr, "%s: %s: %g Hz below %.0f Hz, the lowest control rate at which the joint PD "
                    "is stable on this arm (%s; docs/rt_ctrl.md)\n", prog, o.rate_given ? "--rate" : "rate_hz",
                    o.rate, ceil(rate_min), why);
            kdl_dyn_destroy(dyn);
            return 2;
        }
    }
    hw_backend_config hc = { .robot = &robot, .robot_path = o.robot,
                             .tool = &tool, .task = &task, .dt = dt };
    rollout_observer *obs = NULL;
    hw_backend *hw = hw_backend_open(o.backend, &hc, &obs, err, sizeof err);
    if (!hw) {
        fprintf(stderr, "%s: %s\n", prog, err);
        kdl_dyn_destroy(dyn);
        return 1;
    }
    /* A backend that is not a lockstep plant (the real arm) always runs at the
     * wall-clock rate; a CAN test rig in lockstep ([can] lockstep) is paced by its
     * simulated bus instead. */
    int realtime = o.realtime || !(hw->flags & HW_LOCKSTEP);
    /* A fast lockstep sim has no deadlines; SCHED_FIFO would only starve the learner. */
    int prio = o.priority >= 0 ? (int)o.priority : (realtime ? DEFAULT_PRIO : 0);

    rc = 1;
    ctrl *c = calloc(1, sizeof *c);
    rt_loop *rt = calloc(1, sizeof *rt);
    lcm_bridge *br = calloc(1, sizeof *br);
    if (!c || !rt || !br) { fprintf(stderr, "%s: out of memory\n", prog); goto out; }
    ctrl_config cc = { .robot = &robot, .task = &task, .dyn = dyn, .dt = dt, .feedforward = o.feedforward };
    ctrl_io_configure(&cc, hw, obs);
    if (ctrl_init(c, &cc, err, sizeof err) != 0) { fprintf(stderr, "%s: %s\n", prog, err); goto out; }
    const ctrl_io io = { .c = c, .hw = hw, .obs = obs };
    if (rt_loop_init(rt, &io, o.rate, realtime, prio) != 0) {
        fprintf(stderr, "%s: cannot allocate the RT rings\n", prog);
        goto out;
    }
    static trace_rec traces;
    if (o.trace) {
        /* The whole rollout: max_time of playback plus the PREPARE move and settle on
         * the real arm (at most a few seconds). */
        double want = (task.rollout_max_time + 10.0) * o.rate + 16.0;
        _Static_assert(TRACE_MAX_SAMPLES <= WAMLCM_ROLLOUT_TRACE_T_N_MAX,
                       "the trace buffer fits the cap every receiver of rollout_trace_t checks");
        long cap = want < (double)TRACE_MAX_SAMPLES ? (long)want : TRACE_MAX_SAMPLES;
        if (cap < (long)want)
            fprintf(stderr, "%s: warning: --trace: a rollout of %.0f samples is cut at %ld (the trace buffer's "
                    "limit)\n", prog, want, cap);
        if (trace_init(&traces, cap, dt) != 0) {
            fprintf(stderr, "%s: --trace: cannot allocate %ld samples\n", prog, cap);
            goto out;
        }
        rt->trace = &traces;
    }
    validate_ctx v = { .robot = &robot, .task = &task, .dt = dt };
    if (o.strike) {
        rc = run_strike(prog, &o, &strike, &v, rt, hw, cfg_hash);
        goto out;
    }
    if (bridge_init(br, o.lcm_url, rt, &v, o.id, hw->name, o.max_rollouts, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        goto out;
    }
    br->verbose = o.verbose;
    static msg_auth key;   /* large (the key buffer); freed at out */
    msg_auth_none(&key);
    const char *key_file = o.lab_key ? o.lab_key : getenv("WAM_LAB_KEY");
    if (key_file && *key_file) {
        if (msg_auth_load(&key, key_file, err, sizeof err) != 0) {
            fprintf(stderr, "%s: %s\n", prog, err);
            rc = 2;
            goto out;
        }
        br->auth = &key;
    }
    /* No observer of its own (can): OK results come from the external observer
     * (docs/rt_ctrl.md). */
    br->publish_ok = obs != NULL;
    br->capabilities = hw_backend_capabilities(hw, obs);
    snprintf(br->config_hash, sizeof br->config_hash, "%s", cfg_hash);
    if (locked != 0) fprintf(stderr, "%s: warning: %s\n", prog, lock_err);
    if (rt_loop_start(rt, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", prog, err);
        goto out;
    }
    if (err[0]) fprintf(stderr, "%s: warning: %s\n", prog, err);
    fprintf(stderr, "%s: backend %s, id %s, %.0f Hz%s%s, listening on " WAM_CH_SAMPLE_PREFIX "%s\n", prog,
            hw->name, o.id, o.rate, realtime ? ", real time" : ", fast lockstep",
            rt->is_fifo ? ", SCHED_FIFO" : "", o.id);
    fprintf(stderr, "%s: config hash %s (robot %s, tool %s, task %s)\n", prog, cfg_hash, o.robot, o.tool, o.task);
    if (key.enabled) fprintf(stderr, "%s: messages authenticated with the lab key %s\n", prog, key_file);

    int br_rc = bridge_run(br, &stop_signal);
    rt_loop_stop(rt);
    bridge_finish(br);
    rc = stop_signal ? 128 + stop_signal : (br_rc == 0 ? 0 : 1);
out:
    if (rt) rt_loop_stop(rt);
    if (br) bridge_destroy(br);
    msg_auth_free(&key);
    if (rt) rt_loop_free(rt);
    free(br);
    free(rt);
    free(c);
    hw_backend_destroy(hw);
    kdl_dyn_destroy(dyn);
    if (o.trace) trace_free(&traces);
    return rc;
}
