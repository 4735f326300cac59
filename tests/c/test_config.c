/* test_config.c - robot/tool/task loaders on the real config files, and on
 * copies with one edit each: missing / wrong-typed / wrong-length keys and
 * out-of-range values must fail with a message naming the file, the key and
 * the limit. Run from the repository root, or pass the config dir as argv[1]. */
#include "check.h"
#include "wam_config.h"
#include "toml_config.h"
#include "hw/can/can_config.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char robot_path[512], tool_path[512], task_path[512];

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = malloc((size_t)n + 1);
    if (s && fread(s, 1, (size_t)n, f) != (size_t)n) { free(s); s = NULL; }
    if (s) s[n] = '\0';
    fclose(f);
    return s;
}

typedef int (*loader_fn)(const char *path, void *out, char *err, size_t errlen);
static int load_robot(const char *p, void *o, char *e, size_t n) { return wam_robot_load(p, o, e, n); }
static int load_tool(const char *p, void *o, char *e, size_t n) { return wam_tool_load(p, o, e, n); }
static int load_task(const char *p, void *o, char *e, size_t n) { return wam_task_load(p, o, e, n); }
/* The [can] table's one reader (the robot loader does not look at it). */
static int load_can(const char *p, void *o, char *e, size_t n)
{
    can_config_defaults(o);
    return can_config_load(p, o, e, n);
}

/* Copy src with the first `from` replaced by `to` (or `to` appended when from
 * is NULL), load it, and check the result and the message. */
static void edited(const char *src, loader_fn load, const char *from, const char *to,
                   int want_ok, const char *hint1, const char *hint2)
{
    char *text = slurp(src);
    CHECK(text != NULL, "read %s", src);
    if (!text) return;
    char path[] = "/tmp/test_config_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    if (fd < 0) { free(text); return; }
    FILE *f = fdopen(fd, "w");
    if (from) {
        char *at = strstr(text, from);
        CHECK(at != NULL, "edit anchor '%s' not found in %s", from, src);
        if (!at) { fclose(f); remove(path); free(text); return; }
        fwrite(text, 1, (size_t)(at - text), f);
        fputs(to, f);
        fputs(at + strlen(from), f);
    } else {
        fputs(text, f);
        fputs(to, f);
    }
    fclose(f);
    static union { wam_robot_params r; wam_tool_params t; wam_task_params k; can_config c; } out;
    char err[512] = "";
    int rc = load(path, &out, err, sizeof err);
    if (want_ok) {
        CHECK(rc == 0, "edit '%s' -> '%s' should load: %s", from ? from : "(append)", to, err);
    } else {
        CHECK(rc == -1, "edit '%s' -> '%s' should fail", from ? from : "(append)", to);
        CHECK(strstr(err, path) != NULL, "message names the file: %s", err);
        CHECK(!hint1 || strstr(err, hint1), "message lacks '%s': %s", hint1, err);
        CHECK(!hint2 || strstr(err, hint2), "message lacks '%s': %s", hint2, err);
    }
    remove(path);
    free(text);
}

static void test_real_files(void)
{
    char err[512];
    wam_robot_params r;
    wam_tool_params t;
    wam_task_params k;
    CHECK(wam_robot_load(robot_path, &r, err, sizeof err) == 0, "robot: %s", err);
    CHECK(!strcmp(r.name, "wam7w"), "robot name");
    CHECK(r.gravity[2] == -9.805, "gravity");
    CHECK(r.base_position[0] == -1.9 && r.base_position[2] == 0.95, "base position");
    CHECK(r.dh_d[2] == 0.55 && r.dh_a[3] == -0.045 && r.dh_d[6] == 0.0609, "DH");
    CHECK(fabs(r.dh_alpha[0] + M_PI / 2) < 1e-15, "alpha");
    CHECK(r.link_mass[0] == 10.7677 && r.link_mass[6] == 0.07548270, "masses");
    CHECK(r.link_com[1][2] == 0.01542 && r.link_com[6][2] == -0.00335185, "COMs");
    CHECK(r.link_inertia[2][3] == -0.00249612 && r.link_inertia[6][2] == 0.00007614, "inertias");
    CHECK(r.pos_min[4] == -4.76 && r.pos_max[4] == 1.24, "J5 limits");
    CHECK(r.soft_pos_max[3] == 3.0 && r.vel_max[6] == 25.0 && r.torque_max[0] == 70.0, "limits");
    CHECK(r.kp[1] == 2500.0 && r.kd[6] == 0.05 && r.fault_kd[0] == 20.0, "gains");
    CHECK(r.sim_damping[0] == 0.5 && r.sim_friction[6] == 0.005 && r.sim_substeps == 2, "sim");
    CHECK(r.home_q[1] == -2.0 && r.home_q[3] == 3.13, "home");
    can_config c;
    CHECK(load_can(robot_path, &c, err, sizeof err) == 0, "[can]: %s", err);
    CHECK(c.units == CAN_UNITS_ALL, "[can] units all read");
    CHECK(c.cts[6] == 4096 && c.ipnm[6] == 17900.0 && c.j2mp[4][5] == -9.7 && c.j2mp[2][2] == -16.8155,
          "can");

    CHECK(wam_tool_load(tool_path, &t, err, sizeof err) == 0, "tool: %s", err);
    CHECK(t.present == 1 && !strcmp(t.name, "racket"), "tool present");
    CHECK(t.mass == 0.095 && t.com[2] == 0.33 && t.inertia[2] == 0.00005, "tool inertial");
    CHECK(t.head_center[2] == 0.5 && t.head_normal[0] == 1.0 && t.head_radius == 0.13, "tool head");
    CHECK(t.restitution == 0.65 && t.tangential_keep == 0.7, "tool impact");

    CHECK(wam_task_load(task_path, &k, err, sizeof err) == 0, "task: %s", err);
    CHECK(k.net_x == 0.0 && k.net_height == 1.524 && k.half_length == 6.7 && k.half_width == 3.05, "court");
    CHECK(k.shuttle_mass == 0.005 && k.aero_length == 4.6 && k.shuttle_gravity == 9.81, "shuttle");
    CHECK(k.serve_position[0] == 4.0 && k.serve_speed > 0 && k.serve_speed_sigma >= 0, "serve");
    CHECK(k.rollout_max_time == 5.0 && k.dt_shuttle == 0.00025, "rollout");
    CHECK(k.reward_kind == WAM_REWARD_RETURN_GRADED && k.x_des == 4.0 && k.miss_scale == 0.1, "reward");
    CHECK(k.dmp_n_basis == 5 && k.dmp_alpha_y == 25.0 && k.dmp_follow_through == 0.08, "dmp");

    CHECK(wam_robot_load("no/such.toml", &r, err, sizeof err) == -1 && strstr(err, "no/such.toml"),
          "missing robot file: %s", err);
    CHECK(wam_tool_load(NULL, &t, err, sizeof err) == -1, "NULL tool path");
    /* A short err buffer is still terminated. */
    char tiny[8];
    CHECK(wam_task_load("no/such/task/file.toml", &k, tiny, sizeof tiny) == -1 &&
          strlen(tiny) == sizeof tiny - 1, "truncated message terminated");
}

/* Not a regular file, or too large: refused before anything is read. */
static void test_file_kinds(void)
{
    char err[512];
    wam_task_params k;
    CHECK(wam_task_load("/dev/zero", &k, err, sizeof err) == -1 && strstr(err, "/dev/zero")
          && strstr(err, "not a regular file"), "device: %s", err);
    CHECK(wam_task_load("/tmp", &k, err, sizeof err) == -1 && strstr(err, "directory"),
          "directory: %s", err);
    char path[] = "/tmp/test_config_big_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    if (fd < 0) return;
    FILE *f = fdopen(fd, "w");
    for (int i = 0; i < (TOML_MAX_FILE / 16) + 10; i++) fputs("# padding line.\n", f);
    fclose(f);
    CHECK(wam_task_load(path, &k, err, sizeof err) == -1 && strstr(err, "limit"), "big: %s", err);
    remove(path);
}

static void test_robot_edits(void)
{
    loader_fn L = load_robot;
    const char *R = robot_path;
    edited(R, L, "mass = [10.7677", "mass = [-10.7677", 0, "[links] mass[0]", "(0, 100]");
    edited(R, L, "soft_position_min = [-2.5", "soft_position_min = [-2.7", 0,
           "[limits] soft_position_min[0]", "-2.6");
    edited(R, L, "soft_position_max = [2.5", "soft_position_max = [2.65", 0,
           "[limits] soft_position_max[0]", "2.6");
    edited(R, L, "position_max = [2.6", "position_max = [-2.7", 0, "position_max[0]", "min < max");
    edited(R, L, "substeps = 2", "", 0, "[sim] substeps", "missing");
    edited(R, L, "substeps = 2", "substeps = 0", 0, "[sim] substeps", "[1, 100]");
    edited(R, L, "substeps = 2", "substeps = 2.5", 0, "[sim] substeps", "integer");
    edited(R, L, "base_position = [-1.9, 0.0, 0.95]", "base_position = [-1.9, 0.0]", 0,
           "[robot] base_position", "3 numbers");
    edited(R, L, "name = \"wam7w\"", "name = 7", 0, "[robot] name", "string");
    edited(R, L, "dof = 7", "dof = 6", 0, "[robot] dof", "7");
    edited(R, L, "substeps = 2", "substeps = 2\ndampin = 1.0", 0, "[sim] dampin", "unknown key");
    edited(R, L, "damping = [0.5", "damping = [-0.5", 0, "[sim] damping[0]", "[0, 1000]");
    edited(R, L, "friction = [0.2", "friction = [-0.2", 0, "[sim] friction[0]", "[0, 1000]");
    edited(R, L, "[0.13488033, 0.11328369, 0.09046330", "[0.13488033, 0.11328369, -0.09046330", 0,
           "[links] inertia[0]", "positive definite");
    edited(R, L, "[0.13488033, 0.11328369, 0.09046330", "[0.01, 0.01, 0.09046330", 0,
           "[links] inertia[0]", "triangle");
    edited(R, L, "[-0.00443, 0.12189, -0.00066],\n", "", 0, "[links] com", "6 rows");
    edited(R, load_can, "cts = [4096", "cts = [4096.5", 0, "[can] cts", "integer");
    edited(R, load_can, "cts = [4096", "cts = [-4096", 0, "[can] cts[0]", "[1, 1e+07]");
    edited(R, load_can, "[0.0, 0.0, 0.0, -18.0", "[0.0, 0.0, 0.0, -1.8e4", 0, "[can] j2mp[3][3] = -18000", "[-1000, 1000]");
    edited(R, load_can, "j2mp = [", "j2mp_typo = [", 0, "[can]", "j2mp_typo");
    /* The robot loader leaves [can] to its reader: a broken unit does not stop the sim. */
    edited(R, L, "cts = [4096", "cts = [-4096", 1, NULL, NULL);
    edited(R, L, "velocity_max = [2.0", "velocity_max = [0.0", 0, "[limits] velocity_max[0]", "(0, 50]");
    edited(R, L, "[gains]", "[gains", 0, ":", "expected ']'");
    /* Absurd finite values are refused with file:line and the allowed range. */
    edited(R, L, "d     = [0.0, 0.0, 0.55", "d     = [0.0, 0.0, -1e9", 0, ":19: [dh] d[2] = -1e+09",
           "[-2, 2]");
    edited(R, L, "gravity = [0.0, 0.0, -9.805]", "gravity = [0.0, 0.0, -1e9]", 0,
           ":10: [robot] gravity[2] = -1e+09", "[-20, 20]");
    edited(R, L, "a     = [0.0, 0.0, 0.045", "a     = [0.0, 0.0, 45.0", 0, "[dh] a[2]", "[-2, 2]");
    edited(R, L, "base_position = [-1.9", "base_position = [-1900.0", 0, "[robot] base_position[0]",
           "[-100, 100]");
    edited(R, L, "torque_max = [70.0", "torque_max = [7e6", 0, "[limits] torque_max[0]", "(0, 500]");
    edited(R, L, "kp = [900.0", "kp = [9e9", 0, "[gains] kp[0]", "[0, 100000]");
    edited(R, L, "q = [0.0, -2.0", "q = [0.0, -200.0", 0, "[home] q[1]", "[-6.28");
    edited(R, L, "[0.13488033, 0.11328369, 0.09046330", "[134.88033, 113.28369, 90.46330", 0,
           "[links] inertia[0]", "<= 10");
    edited(R, load_can, "ipnm = [2700.0", "ipnm = [-2700.0", 0, "[can] ipnm[0]", "(0, 1e+06]");
    edited(R, L, "validation_margin = 0.9", "validation_margin = 0.3", 0,
           "[limits] validation_margin", "[0.5, 1]");
    edited(R, L, "validation_position_margin = 0.05", "validation_position_margin = -0.1", 0,
           "[limits] validation_position_margin", "[0, 0.5]");
    edited(R, L, "validation_margin = 0.9", "validation_margin = 0.8", 1, NULL, NULL);
    edited(R, L, "validation_margin = 0.9\nvalidation_position_margin = 0.05\n", "", 1, NULL, NULL);
    /* Tables the loader does not read are ignored, [can] included (its reader
     * refuses unknown keys, tests/c/test_backend_can.c). */
    edited(R, L, NULL, "\n[safety]\ntip_speed = 2.0\nmode = \"x\"\n", 1, NULL, NULL);
    edited(R, L, "ipnm = [", "bitrate = 1000000\nipnm = [", 1, NULL, NULL);
}

static void test_tool_edits(void)
{
    loader_fn L = load_tool;
    const char *T = tool_path;
    edited(T, L, "head_radius = 0.13", "head_radius = 0", 0, "[tool] head_radius", "(0, 1]");
    edited(T, L, "head_radius = 0.13", "", 0, "[tool] head_radius", "missing");
    edited(T, L, "restitution = 0.65", "restitution = 1.5", 0, "[tool] restitution", "[0, 1]");
    edited(T, L, "tangential_keep = 0.7", "tangential_keep = -0.1", 0, "[tool] tangential_keep", "[0, 1]");
    edited(T, L, "mass = 0.095", "mass = -0.095", 0, "[tool] mass", "(0, 3]");
    edited(T, L, "head_normal = [1.0, 0.0, 0.0]", "head_normal = [0.0, 0.0, 0.0]", 0,
           "[tool] head_normal", "non-zero");
    edited(T, L, "com = [0.0, 0.0, 0.33]", "com = [0.0, 0.0, -1e9]", 0, "[tool] com[2]", "[-2, 2]");
    edited(T, L, "head_normal = [1.0, 0.0, 0.0]", "head_normal = [1e9, 0.0, 0.0]", 0,
           "[tool] head_normal[0]", "[-1000, 1000]");
    edited(T, L, "com = [0.0, 0.0, 0.33]", "com = [0.0, 0.33]", 0, "[tool] com", "3 numbers");
    edited(T, L, "head_normal = [1.0, 0.0, 0.0]", "head_normal = [2.0, 0.0, 0.0]", 1, NULL, NULL);
    wam_tool_params t;
    char err[256];
    CHECK(wam_tool_load(tool_path, &t, err, sizeof err) == 0, "tool");
}

static void test_task_edits(void)
{
    loader_fn L = load_task;
    const char *K = task_path;
    edited(K, L, "aero_length = 4.6", "aero_length = -4.6", 0, "[shuttle] aero_length", "(0, 1000]");
    edited(K, L, "aero_length = 4.6", "aero_length = 0", 0, "[shuttle] aero_length", "(0, 1000]");
    edited(K, L, "mass = 0.005", "mass = -0.005", 0, "[shuttle] mass", "(0, 1]");
    edited(K, L, "net_height = 1.524", "", 0, "[court] net_height", "missing");
    edited(K, L, "net_height = 1.524", "net_height = \"high\"", 0, "[court] net_height", "number");
    edited(K, L, "kind = \"return_graded\"", "kind = \"score\"", 0, "[reward] kind", "\"distance\"");
    edited(K, L, "kind = \"return_graded\"", "kind = \"distance\"", 1, NULL, NULL);
    edited(K, L, "kind = \"return_graded\"", "kind = \"return\"", 1, NULL, NULL);
    edited(K, L, "dt_shuttle = 0.00025", "dt_shuttle = 0", 0, "[rollout] dt_shuttle", "[1e-06, 0.01]");
    edited(K, L, "max_time = 5.0", "max_time = -1", 0, "[rollout] max_time", "(0, 600]");
    edited(K, L, "miss_scale = 0.1", "miss_scale = 0", 0, "[reward] miss_scale", "(0, 1000]");
    edited(K, L, "speed_sigma = 0.08", "speed_sigma = -0.08", 0, "[serve] speed_sigma", "[0, 10]");
    edited(K, L, "position = [4.0, 0.6, 1.6]", "position = [4.0, 0.6, 1.6, 1.0]", 0,
           "[serve] position", "3 numbers");
    edited(K, L, "launch_time = 0.0", "launch_time = 9.0", 0, "[serve] launch_time", "5]");
    edited(K, L, "n_basis = 5", "n_basis = 0", 0, "[dmp] n_basis", "[1, 64]");
    edited(K, L, "gravity = 9.81", "gravity = 1e9", 0, "[shuttle] gravity", "(0, 20]");
    edited(K, L, "net_height = 1.524", "net_height = 1e9", 0, "[court] net_height", "(0, 10]");
    edited(K, L, "x_des = 4.0", "x_des = -1e9", 0, "[reward] x_des", "[-50, 50]");
    edited(K, L, "alpha_y = 25.0", "alpha_y = 1e12", 0, "[dmp] alpha_y", "(0, 1000]");
    edited(K, L, "azimuth = 3.1416", "azimuth = 1e9", 0, "[serve] azimuth", "[-6.28");
    edited(K, L, "[serve]", "[serve]\nspeeed = 3.0", 0, "[serve] speeed", "unknown key");
    edited(K, L, "[court]", "[court]\nnet_x = [1", 0, ":", "expected comma");
    /* Tables owned by others are ignored, whatever TOML values they hold. */
    edited(K, L, NULL,
           "\n[policy_x]\ninit_sigma = [0.1, 0.2]\nkind = \"gaussian\"\n[demo_x]\nq = [[1, 2], [3, 4]]\n"
           "[train_x.sub]\nalgorithm = \"reps\"\nrisk = true\n[train_x.empty]\n", 1, NULL, NULL);
    edited(K, L, "follow_through", "extra_key = 1.0\nfollow_through", 1, NULL, NULL);
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "config";
    snprintf(robot_path, sizeof robot_path, "%s/wam7.toml", dir);
    snprintf(tool_path, sizeof tool_path, "%s/racket.toml", dir);
    snprintf(task_path, sizeof task_path, "%s/tasks/wam_badminton.toml", dir);
    test_real_files();
    test_file_kinds();
    test_robot_edits();
    test_tool_edits();
    test_task_edits();
    return check_summary("test_config");
}
