/* SPDX-License-Identifier: MIT */
/* config_dump.c - show what the C configuration library read from a config file,
 * so a test can compare it with Python's tomllib key for key
 * (tests/integration/test_config_parity.py).
 *
 * Usage: config_dump KIND FILE
 *   KIND: robot (robot loader, then the [can] reader), tool, task, or raw (parse
 *   only). Prints one JSON object per line for every key of FILE, in file order:
 *     {"table": "dh", "key": "a", "read": 1, "value": [0, 0, 0.045, ...]}
 *   read = 1 when a loader looked the key up. Numbers print with %.17g, so they
 *   round-trip. Exit 0; 1 if the file does not parse or a loader refuses it (the
 *   message on stderr); 2 on bad arguments.
 *
 * Examples:
 *   config_dump robot config/wam7.toml
 *   config_dump raw config/experiments/toy_badminton.toml
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hw/can/can_config.h"
#include "toml_config.h"
#include "wam_config.h"

static void put_string(const char *s)
{
    putchar('"');
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') printf("\\%c", c);
        else if (c == '\n') printf("\\n");
        else if (c == '\t') printf("\\t");
        else if (c == '\r') printf("\\r");
        else if (c < 0x20) printf("\\u%04x", c);
        else putchar(c);
    }
    putchar('"');
}

/* JSON as Python's json module reads it: NaN and Infinity for the non-finite floats,
 * a date-time as {"datetime": ISO text}, a table inside an array as an object. */
static void put_value(const toml_value *v)
{
    switch (v->type) {
    case TOML_NUMBER:
        if (v->is_integer) printf("%lld", v->integer);
        else if (isnan(v->number)) printf("NaN");
        else if (isinf(v->number)) printf(v->number > 0 ? "Infinity" : "-Infinity");
        else printf("%.17g", v->number);
        break;
    case TOML_STRING: put_string(v->string); break;
    case TOML_BOOL: printf(v->boolean ? "true" : "false"); break;
    case TOML_DATETIME:
        printf("{\"datetime\": ");
        put_string(v->string);
        putchar('}');
        break;
    case TOML_ARRAY:
        putchar('[');
        for (size_t i = 0; i < v->n_items; i++) {
            if (i) printf(", ");
            put_value(&v->items[i]);
        }
        putchar(']');
        break;
    case TOML_TABLE:
        putchar('{');
        for (size_t i = 0; i < v->n_items; i++) {
            if (i) printf(", ");
            put_string(v->keys[i]);
            printf(": ");
            put_value(&v->items[i]);
        }
        putchar('}');
        break;
    }
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: config_dump robot|tool|task|raw FILE\n");
        return 2;
    }
    const char *kind = argv[1], *path = argv[2];
    if (strcmp(kind, "robot") && strcmp(kind, "tool") && strcmp(kind, "task") && strcmp(kind, "raw")) {
        fprintf(stderr, "config_dump: KIND '%s' is not robot, tool, task or raw\n", kind);
        return 2;
    }
    char err[512] = "";
    toml_doc *d = toml_parse_file(path, err, sizeof err);
    if (!d) { fprintf(stderr, "config_dump: %s\n", err); return 1; }
    int rc = 0;
    static wam_robot_params robot;
    static wam_tool_params tool;
    static wam_task_params task;
    can_config can;
    can_config_defaults(&can);
    if (!strcmp(kind, "robot"))
        rc = wam_robot_load_doc(d, &robot, err, sizeof err) || can_config_load_doc(d, &can, err, sizeof err);
    else if (!strcmp(kind, "tool"))
        rc = wam_tool_load_doc(d, &tool, err, sizeof err);
    else if (!strcmp(kind, "task"))
        rc = wam_task_load_doc(d, &task, err, sizeof err);
    if (rc) {
        fprintf(stderr, "config_dump: %s\n", err);
        toml_free(d);
        return 1;
    }
    for (size_t i = 0; i < toml_n_entries(d); i++) {
        const char *table, *key;
        int read;
        const toml_value *v = toml_entry_at(d, i, &table, &key, &read);
        printf("{\"table\": ");
        put_string(table);
        printf(", \"key\": ");
        put_string(key);
        printf(", \"read\": %d, \"value\": ", read);
        put_value(v);
        printf("}\n");
    }
    toml_free(d);
    return 0;
}
