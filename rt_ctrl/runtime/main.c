/* SPDX-License-Identifier: MIT */
/* main.c - rt_ctrl: configuration, start-up and shutdown (the command line is args.c). */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hw/api/backend.h"
#include "hw/backends.h"
#include "runtime/args.h"
#include "config_hash.h"
#include "runtime/config_path.h"
#include "core/controller.h"
#include "core/kdl_dyn.h"
#include "runtime/lcm/lcm_bridge.h"
#include "runtime/loop/loop.h"
#include "runtime/loop/rt_setup.h"
#include "strike/strike_limits.h"
#include "runtime/strike_play.h"
#include "strike/serve_file.h"
#include "runtime/wire/validate.h"
#include "wam_version.h"
#include "wam_channels.h"
#include "wamlcm_controller_status_t.h"
#include "wamlcm_rollout_trace_t.h"

static volatile sig_atomic_t stop_signal;

static void on_signal(int signo) { stop_signal = signo; }

static int run_gravity(const char *prog, const rt_options *o, const wam_robot_params *robot,
                       const wam_tool_params *tool)
{
    double q[WAM_DOF], tau[WAM_DOF];
    char err[256];
    if (rt_parse_q(o->gravity, q) != 0)
        return rt_bad_arg(prog, "--gravity: '%s' must be exactly 7 finite numbers (rad) separated by commas, e.g. 0,1.5708,0,0,0,0,0", o->gravity);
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
static int run_strike(const char *prog, const rt_options *o, const strike_file *s, const validate_ctx *v,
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
    rt_options o;
    int rc = rt_parse_args(argc, argv, &o);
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
    static strike_serve given;
    if (o.serve) {
        serve_estimate est;
        /* The estimate replaces the sim's vision model: only for a contextual strike on the sim. */
        const char *why = !obs ? "needs a backend with an observer (sim)"
                          : strike.n_context == 0 ? "needs a contextual strike file (n_context 6)" : NULL;
        if (why) snprintf(err, sizeof err, "%s: %s", o.serve, why);
        if (why || serve_file_load(o.serve, &est, err, sizeof err) != 0) {
            char safe[4 * sizeof err];
            strike_text_safe(err, safe, sizeof safe);   /* it may quote the file's text */
            fprintf(stderr, "%s: --serve %s\n", prog, safe);
            hw_backend_destroy(hw);
            kdl_dyn_destroy(dyn);
            return 2;
        }
        obs = strike_serve_observer(&given, obs, &est);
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
