/* fuzz_sample.c - libFuzzer target: the controller's LCM input. The bytes are one
 * packet on WAM_SAMPLE_<id>, taken the way lcm_bridge.c takes it: the pre-decoder
 * (sample_wire.c), the generated policy_sample_t decoder, then the validation
 * (validate.c, the strike DMP integrated at the control dt). Configs are read from
 * $WAM_CONFIG_DIR or ./config. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sample_wire.h"
#include "validate.h"

static wam_robot_params robot;
static wam_task_params task;
static validate_ctx V;
static ctrl_job job;

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc; (void)argv;
    const char *dir = getenv("WAM_CONFIG_DIR");
    char path[512], err[512];
    snprintf(path, sizeof path, "%s/wam7.toml", dir ? dir : "config");
    if (wam_robot_load(path, &robot, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); abort(); }
    snprintf(path, sizeof path, "%s/tasks/wam_badminton.toml", dir ? dir : "config");
    if (wam_task_load(path, &task, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); abort(); }
    V = (validate_ctx){ .robot = &robot, .task = &task, .dt = 0.002 };
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    job_id id;
    char reason[512];
    int rc = validate_packet(&V, data, size, &job, &id, reason, sizeof reason);
    /* What comes out must be usable as is: a terminated session and a reason. */
    if (strnlen(id.session, sizeof id.session) >= sizeof id.session) abort();
    if (rc != SAMPLE_WIRE_OK && strnlen(reason, sizeof reason) == 0) abort();
    if (rc == SAMPLE_WIRE_OK && (job.n_basis < 1 || job.n_basis > DMP_MAX_BASIS)) abort();
    return 0;
}
