/* test_validate.c - a policy sample is checked before it may run: each malformed or
 * out-of-limit field is rejected with a reason naming the field and the limit. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "runtime/wire/validate.h"

static wam_robot_params robot;
static wam_task_params task;
static validate_ctx V;
static double W[WAM_DOF * 8];

static wamlcm_policy_sample_t good(void)
{
    static const double qs[WAM_DOF] = { 0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0 };
    static const double qh[WAM_DOF] = { 0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5 };
    static const double qdh[WAM_DOF] = { 1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0 };
    wamlcm_policy_sample_t m;
    memset(&m, 0, sizeof m);
    m.session = "run-1";
    m.iteration = 3;
    m.sample_index = 4;
    m.sample_id = 1234;
    m.attempt = 1;
    m.noise_seed = 99;
    memcpy(m.q_start, qs, sizeof m.q_start);
    memcpy(m.q_hit, qh, sizeof m.q_hit);
    memcpy(m.qd_hit, qdh, sizeof m.qd_hit);
    m.t_hit = 0.5;
    m.t_end = 0.8;
    m.n_basis = task.dmp_n_basis;
    m.n_weights = WAM_DOF * m.n_basis;
    for (int i = 0; i < m.n_weights; i++) W[i] = 0.05 * cos(i);
    m.weights = W;
    return m;
}

static void expect_reject(const wamlcm_policy_sample_t *m, const char *needle)
{
    static ctrl_job job;
    char reason[512] = "";
    int r = validate_sample(&V, m, &job, reason, sizeof reason);
    CHECK(r == -1, "rejected (%s)", needle);
    CHECK(strstr(reason, needle) != NULL, "reason '%s' contains '%s'", reason, needle);
}

int main(void)
{
    char err[256];
    CHECK(wam_robot_load("config/wam7.toml", &robot, err, sizeof err) == 0, "%s", err);
    CHECK(wam_task_load("config/tasks/wam_badminton.toml", &task, err, sizeof err) == 0, "%s", err);
    V = (validate_ctx){ .robot = &robot, .task = &task, .dt = 0.002 };
    static ctrl_job job;
    char reason[512] = "";

    wamlcm_policy_sample_t m = good();
    CHECK(validate_sample(&V, &m, &job, reason, sizeof reason) == 0, "good sample: %s", reason);
    CHECK(strcmp(job.id.session, "run-1") == 0 && job.id.sample_id == 1234 && job.id.attempt == 1
          && job.id.iteration == 3 && job.id.sample_index == 4 && job.noise_seed == 99,
          "ids copied");
    CHECK(job.weights[7] == W[7] && job.t_hit == 0.5 && job.q_hit[3] == 1.0, "trajectory copied");

    char longs[100];
    memset(longs, 'x', 80);
    longs[80] = '\0';
    m = good(); m.session = longs;           expect_reject(&m, "session: length 80 exceeds 63");
    m = good(); m.n_basis = 4; m.n_weights = 28; expect_reject(&m, "n_basis: 4 != task dmp n_basis 5");
    m = good(); m.n_weights = 30;            expect_reject(&m, "n_weights: 30 != 7 * n_basis (35)");
    m = good(); W[12] = NAN;                 expect_reject(&m, "weights[13]: non-finite (nan)");
    m = good(); W[0] = INFINITY;             expect_reject(&m, "weights[1]: non-finite (inf)");
    m = good(); m.q_start[2] = NAN;          expect_reject(&m, "q_start[3]: non-finite");
    m = good(); m.q_hit[6] = -INFINITY;      expect_reject(&m, "q_hit[7]: non-finite");
    m = good(); m.qd_hit[0] = NAN;           expect_reject(&m, "qd_hit[1]: non-finite");
    m = good(); m.t_hit = NAN;               expect_reject(&m, "t_hit[1]: non-finite");
    m = good(); m.t_end = INFINITY;          expect_reject(&m, "t_end[1]: non-finite");
    m = good(); m.t_hit = 0.0;               expect_reject(&m, "t_hit: 0.000000 s must be >= 0.020000");
    m = good(); m.t_hit = -0.3;              expect_reject(&m, "t_hit: -0.300000 s must be >= 0.020000");
    m = good(); m.t_end = 0.4;               expect_reject(&m, "t_end: 0.400000 s < t_hit 0.500000");
    m = good(); m.t_end = 6.0;               expect_reject(&m, "t_end: 6.000000 s exceeds rollout max_time 5.000000");
    m = good(); m.q_start[3] = 3.1;          expect_reject(&m, "q_start[4]: 3.100000 rad outside soft limits [-0.800000, 3.000000]");
    m = good(); m.q_start[0] = -2.55;        expect_reject(&m, "q_start[1]: -2.550000 rad outside soft limits [-2.500000, 2.500000]");
    /* The trajectory leaves the soft range on the way (q_hit beyond it). */
    m = good(); m.t_hit = 1.0; m.t_end = 1.3; m.q_hit[1] = 1.95; m.qd_hit[1] = 0;
    expect_reject(&m, "q_des[2] = ");
    expect_reject(&m, "outside soft limits [-1.900000, 1.900000]");
    /* ... or only in the follow-through: q_hit inside, q_hit + qd_hit·τ_f outside. */
    m = good(); m.t_hit = 1.0; m.t_end = 1.3; m.q_hit[1] = 1.85; m.qd_hit[1] = 1.0;
    expect_reject(&m, "q_des[2] = ");
    expect_reject(&m, "at t = 1.");
    /* Too fast: qd_hit beyond the velocity limit. */
    m = good(); m.qd_hit[0] = 2.5;
    expect_reject(&m, "qd_des[1] = ");
    expect_reject(&m, "exceeds 0.9 of the velocity limit 2.000000 (1.800000)");
    /* Too fast on the way: a short strike over a long distance (quintic peak speed). */
    m = good(); m.q_hit[0] = 2.0; m.qd_hit[0] = 0; m.t_hit = 0.5;
    expect_reject(&m, "qd_des[1] = ");
    expect_reject(&m, "exceeds 0.9 of the velocity limit 2.000000 (1.800000)");
    /* The validation margins (config: 0.9 of velocity_max, 0.05 rad inside the soft
     * limits): a strike planned at 0.90-1.0 of joint 1's limit is refused, and
     * accepted against the bare limits. */
    m = good(); m.q_hit[0] = 0.6;            /* planned peak 1.80-1.81 rad/s of 2.0 */
    expect_reject(&m, "exceeds 0.9 of the velocity limit 2.000000 (1.800000)");
    {
        wam_robot_params bare = robot;
        bare.validation_margin = 1.0;
        bare.validation_position_margin = 0.0;
        validate_ctx vb = V;
        vb.robot = &bare;
        CHECK(validate_sample(&vb, &m, &job, reason, sizeof reason) == 0, "bare limits: %s", reason);
        m = good(); m.t_hit = 1.0; m.t_end = 1.3; m.q_hit[1] = 1.87; m.qd_hit[1] = 0;
        CHECK(validate_sample(&vb, &m, &job, reason, sizeof reason) == 0, "bare: %s", reason);
        expect_reject(&m, "less the validation margin 0.05 rad");   /* 0.03 rad from the limit */
    }
    /* Large weights push the trajectory out although goal and speeds are fine. */
    m = good(); for (int i = 0; i < m.n_weights; i++) W[i] = (i / 5 == 3) ? 400.0 : 0.0;
    expect_reject(&m, "[4] = ");

    /* The check uses the controller's own integration at the control dt: the same
     * sample is fine at 500 Hz and still fine at 1 kHz. */
    m = good();
    validate_ctx v2 = V;
    v2.dt = 0.001;
    CHECK(validate_sample(&v2, &m, &job, reason, sizeof reason) == 0, "1 kHz: %s", reason);
    return check_summary("test_validate");
}
