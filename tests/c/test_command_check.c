/* test_command_check.c - which controller_command_t is done (rt_ctrl/runtime/wire/command_check.c):
 * only one naming this controller, its instance and its next command_seq, fresh, known
 * and possible on the backend; each refusal says why. */
#include <string.h>

#include "check.h"
#include "runtime/wire/command_check.h"
#include "wamlcm_controller_status_t.h"

#define NOW 1700000000000000LL

static int verdict(const command_ctx *c, const char *id, int64_t inst, int64_t seq, int64_t utime, int8_t cmd,
                   const char *needle)
{
    wamlcm_controller_command_t m = { .utime = utime, .controller_id = (char *)id, .instance = inst,
                                      .seq = seq, .command = cmd };
    char reason[256];
    int v = command_check(c, &m, reason, sizeof reason);
    CHECK(needle == NULL || strstr(reason, needle) != NULL, "reason '%s' names '%s'", reason, needle);
    return v;
}

int main(void)
{
    const int8_t R = WAMLCM_CONTROLLER_COMMAND_T_COMMAND_REACTIVATE;
    command_ctx can = { .controller_id = "wam0", .instance = 77, .command_seq = 3,
                        .capabilities = WAMLCM_CONTROLLER_STATUS_T_CAP_REACTIVATE, .now_us = NOW };
    command_ctx sim = can;
    sim.capabilities = WAMLCM_CONTROLLER_STATUS_T_CAP_RESET | WAMLCM_CONTROLLER_STATUS_T_CAP_OUTCOME;

    CHECK(verdict(&can, "wam0", 77, 3, NOW, R, NULL) == COMMAND_DO, "the right command is done");
    CHECK(verdict(&can, "wam0", 77, 3, NOW - 4000000, R, NULL) == COMMAND_DO, "4 s old: still fresh");
    CHECK(verdict(&can, "wam1", 77, 3, NOW, R, "not wam0") == COMMAND_NOT_OURS, "another controller's");
    CHECK(verdict(&can, "wam0", 78, 3, NOW, R, "instance: 78 is not this run's 77") == COMMAND_STALE_INSTANCE,
          "an earlier run's");
    CHECK(verdict(&can, "wam0", 77, 2, NOW, R, "seq: 2 is not the next command's 3") == COMMAND_STALE_SEQ,
          "a replay of the last command");
    CHECK(verdict(&can, "wam0", 77, 4, NOW, R, "seq: 4") == COMMAND_STALE_SEQ, "a guessed future seq");
    CHECK(verdict(&can, "wam0", 77, 3, NOW - 6000000, R, "utime: 6.0 s") == COMMAND_NOT_FRESH, "6 s old");
    CHECK(verdict(&can, "wam0", 77, 3, NOW + 6000000, R, "utime: -6.0 s") == COMMAND_NOT_FRESH, "6 s ahead");
    CHECK(verdict(&can, "wam0", 77, 3, NOW, 9, "command 9: unknown") == COMMAND_UNKNOWN, "unknown command");
    CHECK(verdict(&sim, "wam0", 77, 3, NOW, R, "no CAP_REACTIVATE") == COMMAND_CANNOT, "sim cannot reactivate");
    CHECK(verdict(&can, NULL, 77, 3, NOW, R, NULL) == COMMAND_NOT_OURS, "no controller_id");
    return check_summary("test_command_check");
}
