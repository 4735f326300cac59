/* fuzz_recv.c - the C receivers of lcmtypes/receivers.toml, one function per
 * (receiver, type), each taking one packet the way its handler takes it (fuzz_main.c
 * is the libFuzzer entry). Configs are read from $WAM_CONFIG_DIR or ./config.
 *
 * rt_ctrl, policy_sample_t (WAM_SAMPLE_<id>, lcm_bridge.c on_sample_raw): the checks
 *   before the decoder (sample_wire.c: the generated layout, then n_basis/n_weights),
 *   the generated decoder, then the validation (validate.c, the strike DMP integrated
 *   at the control dt). Checked: the echoed session is terminated; every refusal has
 *   a reason; an accepted job is within the DMP's limits.
 * rt_ctrl, serve_estimate_t (WAM_SERVE_<id>, on_estimate): estimate_wire.c (the
 *   generated layout, the decoder, the field rules). Checked: every refusal has a
 *   reason; an accepted estimate is finite with t_obs >= 0.
 * rt_ctrl, controller_command_t (WAM_COMMAND_<id>, on_command): command_intake.c.
 *   Checked: a known outcome, a reason for every refusal, and a re-activation only
 *   for a packet that decodes to this controller and COMMAND_REACTIVATE. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <math.h>

#include "runtime/wire/command_intake.h"
#include "runtime/serve/estimate_wire.h"
#include "runtime/wire/sample_wire.h"
#include "runtime/wire/validate.h"
#include "wamlcm_controller_command_t.h"
#include "wamlcm_controller_status_t.h"

int fuzz_rt_ctrl__policy_sample_t(const uint8_t *data, size_t size);
int fuzz_rt_ctrl__controller_command_t(const uint8_t *data, size_t size);
int fuzz_rt_ctrl__serve_estimate_t(const uint8_t *data, size_t size);

static wam_robot_params robot;
static wam_task_params task;
static validate_ctx V;
static ctrl_job job;

static void load_configs(void)
{
    static int done;
    if (done) return;
    const char *dir = getenv("WAM_CONFIG_DIR");
    char path[512], err[512];
    snprintf(path, sizeof path, "%s/wam7.toml", dir ? dir : "config");
    if (wam_robot_load(path, &robot, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); abort(); }
    snprintf(path, sizeof path, "%s/tasks/wam_badminton.toml", dir ? dir : "config");
    if (wam_task_load(path, &task, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); abort(); }
    V = (validate_ctx){ .robot = &robot, .task = &task, .dt = 0.002 };
    done = 1;
}

int fuzz_rt_ctrl__policy_sample_t(const uint8_t *data, size_t size)
{
    load_configs();
    job_id id;
    char reason[512];
    int rc = validate_packet(&V, data, size, &job, &id, reason, sizeof reason);
    /* What comes out must be usable as is: a terminated session and a reason. */
    if (strnlen(id.session, sizeof id.session) >= sizeof id.session) abort();
    if (rc != SAMPLE_WIRE_OK && strnlen(reason, sizeof reason) == 0) abort();
    if (rc == SAMPLE_WIRE_OK && (job.n_basis < 1 || job.n_basis > DMP_MAX_BASIS)) abort();
    return 0;
}

int fuzz_rt_ctrl__serve_estimate_t(const uint8_t *data, size_t size)
{
    serve_estimate e;
    char reason[512];
    reason[0] = '\0';
    int rc = estimate_wire_check(data, size, &e, reason, sizeof reason);
    if (rc != 0 && reason[0] == '\0') abort();
    if (rc == 0) {
        if (!(e.t_obs >= 0.0) || e.sample_id < 0) abort();
        for (int i = 0; i < JOB_CONTEXT_MAX; i++)
            if (!isfinite(e.x[i])) abort();
    }
    return 0;
}

int fuzz_rt_ctrl__controller_command_t(const uint8_t *data, size_t size)
{
    char reason[512];
    const command_ctx ctx = { .controller_id = "cp9", .instance = 77, .command_seq = 5,
                              .capabilities = WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE, .now_us = 1000000 };
    int64_t seq = -1;
    int rc = command_intake(data, size, &ctx, &seq, reason, sizeof reason);
    if (rc < COMMAND_MALFORMED || rc > COMMAND_CANNOT) abort();
    if (rc != COMMAND_DO && reason[0] == '\0') abort();
    if (rc == COMMAND_DO) {
        /* Only the real thing re-activates: decode it again (it passed the checks). */
        wamlcm_controller_command_t m;
        if (wamlcm_controller_command_t_decode(data, 0, (int)size, &m) != (int)size) abort();
        if (strcmp(m.controller_id, "cp9") != 0 || m.instance != 77 || m.seq != 5 || seq != 5
            || m.command != WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE) abort();
        wamlcm_controller_command_t_decode_cleanup(&m);
    }
    return 0;
}
