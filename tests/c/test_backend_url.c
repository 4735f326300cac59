/* test_backend_url.c - URL-like backend names (backend_url.h) and the registry
 * (backends.c): the header's examples, limits, and each refusal with its reason. */
#include <stdio.h>
#include <string.h>

#include "hw/api/backend.h"
#include "hw/backends.h"
#include "hw/can/backend_can.h"
#include "hw/sim/backend_sim.h"
#include "check.h"
#include "fake_backend.h"

static void test_parse(void)
{
    hw_url u;
    char err[256] = "";
    CHECK(hw_url_parse("sim://", &u, err, sizeof err) == 0, "%s", err);
    CHECK(!strcmp(u.scheme, "sim") && !u.target[0] && u.n_opts == 0, "sim://");
    CHECK(hw_url_parse("can://can0", &u, err, sizeof err) == 0, "%s", err);
    CHECK(!strcmp(u.scheme, "can") && !strcmp(u.target, "can0") && u.n_opts == 0, "can://can0");
    CHECK(hw_url_parse("can://vcan0?config=rig.toml", &u, err, sizeof err) == 0, "%s", err);
    CHECK(!strcmp(u.target, "vcan0") && u.n_opts == 1, "one option");
    CHECK(hw_url_get(&u, "config") && !strcmp(hw_url_get(&u, "config"), "rig.toml"), "config value");
    CHECK(hw_url_get(&u, "other") == NULL, "absent option");
    CHECK(hw_url_parse("x://t?a=1&b=2=3", &u, err, sizeof err) == 0, "%s", err);
    CHECK(u.n_opts == 2 && !strcmp(hw_url_get(&u, "b"), "2=3"), "second option keeps '='");

    static const struct { const char *in, *needle; } bad[] = {
        { "can0", "expected SCHEME://" },
        { "://x", "expected SCHEME://" },
        { "", "expected SCHEME://" },
        { "can://can0?config", "'config' is not KEY=VALUE" },
        { "can://can0?=x", "is not KEY=VALUE" },
        { "can://can0?config=", "'config' has an empty value" },
        { "can://can0?config=a&config=b", "'config' given twice" },
        { "can://can0?a=1&b=1&c=1&d=1&e=1", "more than 4 options" },
        { "averyveryverylongscheme://", "scheme longer than 15" },
        { "can://can0?config=a&", "is not KEY=VALUE" },
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        err[0] = '\0';
        CHECK(hw_url_parse(bad[i].in, &u, err, sizeof err) == -1, "'%s' refused", bad[i].in);
        CHECK(strstr(err, bad[i].needle) != NULL, "'%s': '%s' in '%s'", bad[i].in, bad[i].needle, err);
    }
    char longt[128];
    memset(longt, 'a', sizeof longt);
    memcpy(longt, "can://", 6);
    longt[sizeof longt - 1] = '\0';
    CHECK(hw_url_parse(longt, &u, err, sizeof err) == -1 && strstr(err, "target longer"), "%s", err);
}

static void test_registry(void)
{
    char err[256] = "", forms[256];
    hw_backend_usage(forms, sizeof forms);
    CHECK(!strcmp(forms, "sim://, can://IFNAME[?config=FILE]"), "usage: %s", forms);

    wam_robot_params robot;
    CHECK(wam_robot_load("config/wam7.toml", &robot, err, sizeof err) == 0, "%s", err);
    hw_backend_config hc = { .robot = &robot, .dt = 0.002 };
    static const struct { const char *url, *needle; } bad[] = {
        { "sim", "expected SCHEME://" },
        { "ode://", "unknown scheme 'ode' (known: sim://, can://IFNAME[?config=FILE])" },
        { "sim://x", "takes no target ('x'): sim://" },
        { "sim://?config=a", "unknown option 'config': sim://" },
        { "can://", "needs a target: can://IFNAME[?config=FILE]" },
        { "can://can0?speed=4", "unknown option 'speed'" },
        { "can://abcdefghijklmnopq", "longer than 15 characters" },
        { "can://wamnone0?config=/nonexistent/rig.toml", "/nonexistent/rig.toml" },
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        rollout_observer *obs = (rollout_observer *)&hc;
        err[0] = '\0';
        hw_backend *hw = hw_backend_open(bad[i].url, &hc, &obs, err, sizeof err);
        CHECK(hw == NULL && obs == NULL, "'%s' refused", bad[i].url);
        CHECK(strstr(err, bad[i].needle) != NULL, "'%s': '%s' in '%s'", bad[i].url, bad[i].needle, err);
        hw_backend_destroy(hw);
        if (bad[i].needle[0] != '/' && !strstr(bad[i].needle, "longer")) {   /* name errors: found without opening */
            char e2[256] = "";
            CHECK(hw_backend_lookup(bad[i].url, NULL, e2, sizeof e2) == NULL
                  && !strcmp(e2, err), "lookup says the same for '%s': %s", bad[i].url, e2);
        }
    }
    CHECK(hw_backend_lookup("can://can0?config=x.toml", NULL, err, sizeof err) == &hw_backend_can_kind,
          "lookup: can");
    /* A missing interface reaches the CAN backend itself: the socket fails (no
     * such interface, or no CAN in this kernel), not the name. */
    rollout_observer *obs = NULL;
    err[0] = '\0';
    hw_backend *hw = hw_backend_open("can://wamnone0", &hc, &obs, err, sizeof err);
    CHECK(hw == NULL && (strstr(err, "socket(PF_CAN") || strstr(err, "SIOCGIFINDEX, wamnone0"))
          && strstr(err, "backend '") == NULL,
          "no such interface: %s", err);

    wam_tool_params tool = { 0 };
    wam_task_params task;
    CHECK(wam_task_load("config/tasks/wam_badminton.toml", &task, err, sizeof err) == 0, "%s", err);
    hc.tool = &tool;
    hc.task = &task;
    hw = hw_backend_open("sim://", &hc, &obs, err, sizeof err);
    CHECK(hw && hw->kind == &hw_backend_sim_kind && (hw->flags & HW_LOCKSTEP), "sim://: %s", err);
    CHECK(obs != NULL, "sim:// comes with its observer");
    CHECK(hw_backend_capabilities(hw, obs) == 7, "sim: LOCKSTEP | RESET | OUTCOME = 7, got %d",
          (int)hw_backend_capabilities(hw, obs));
    backend_can_stats st;
    CHECK(backend_can_get_stats(hw, &st) == -1, "a sim backend is not taken for a CAN one");
    hw_backend_destroy(hw);

    /* CAN-like: no reset, no observer, torque off, re-activation; with [can] lockstep
     * also LOCKSTEP. */
    static fake_backend f;
    const double q[WAM_DOF] = { 0 };
    fake_init(&f, 0, q);
    CHECK(hw_backend_capabilities(&f.base, fake_observer(&f)) == 24, "can: SAFE_TORQUE_OFF | REACTIVATE = 24");
    f.base.flags |= HW_LOCKSTEP;
    CHECK(hw_backend_capabilities(&f.base, fake_observer(&f)) == 25, "can rig in lockstep: 25");
    f.base.reactivate = NULL;
    CHECK(hw_backend_capabilities(&f.base, fake_observer(&f)) == 9, "without reactivate: 9");
}

int main(void)
{
    test_parse();
    test_registry();
    return check_summary("test_backend_url");
}
