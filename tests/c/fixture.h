/* fixture.h - the configs most controller tests start from: config/wam7.toml,
 * config/tasks/wam_badminton.toml, config/racket.toml and, when dyn is given, the KDL
 * model of that robot and tool. Header-only like check.h, so each test stays one file.
 *
 * fixture_load returns 0, or -1 with "robot: ...", "task: ...", "tool: ..." or "kdl: ..."
 * in err (nothing more is loaded after the first failure; *dyn is then NULL).
 * fixture_free(dyn) frees what fixture_load made (NULL-safe). */
#ifndef FIXTURE_H
#define FIXTURE_H

#include <stddef.h>
#include <stdio.h>

#include "core/kdl_dyn.h"
#include "wam_config.h"

static inline int fixture_load(wam_robot_params *robot, wam_task_params *task, wam_tool_params *tool,
                               kdl_dyn **dyn, char *err, size_t n)
{
    char why[192] = "";  /* with its "robot: " prefix it fits the tests' err[256] whole */
    const char *what = NULL;
    if (dyn) *dyn = NULL;
    if (wam_robot_load("config/wam7.toml", robot, why, sizeof why) != 0) what = "robot";
    else if (wam_task_load("config/tasks/wam_badminton.toml", task, why, sizeof why) != 0) what = "task";
    else if (wam_tool_load("config/racket.toml", tool, why, sizeof why) != 0) what = "tool";
    else if (dyn && !(*dyn = kdl_dyn_create(robot, tool, why, sizeof why))) what = "kdl";
    if (!what) return 0;
    if (err && n) snprintf(err, n, "%s: %s", what, why);
    return -1;
}

static inline void fixture_free(kdl_dyn *dyn)
{
    kdl_dyn_destroy(dyn);
}

#endif
