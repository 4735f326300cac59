/* fuzz_toml.c - libFuzzer target: the TOML reader (toml++ through common/toml_parse.cpp,
 * common/toml_config.c) and the config
 * readers on top of it (robot, tool, task: common/wam_config.c; [can]:
 * rt_ctrl/hw/can/can_config.c). The bytes are a config file's text. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hw/can/can_config.h"
#include "toml_config.h"
#include "wam_config.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* toml_parse_file refuses NUL bytes; the string parser sees text up to one. */
    char *text = malloc(size + 1);
    if (!text) return 0;
    memcpy(text, data, size);
    text[size] = '\0';
    char err[512];
    toml_doc *d = toml_parse_string(text, "fuzz.toml", err, sizeof err);
    if (!d) {
        if (strnlen(err, sizeof err) == 0) abort();   /* every refusal says why */
    } else {
        static wam_robot_params r;
        static wam_tool_params t;
        static wam_task_params k;
        (void)wam_robot_load_doc(d, &r, err, sizeof err);
        (void)wam_tool_load_doc(d, &t, err, sizeof err);
        (void)wam_task_load_doc(d, &k, err, sizeof err);
        double x[8];
        (void)toml_get_vec(d, "robot", "gravity", x, 3, err, sizeof err);
        toml_free(d);
        can_config c;
        can_config_defaults(&c);
        (void)can_config_load_string(text, &c, err, sizeof err);
    }
    free(text);
    return 0;
}
