/* wire_check.c - the C layout check (rt_ctrl/runtime/wire/lcm_wire.c on the tables generated from
 * lcmtypes/) on packets in files, for the cross-language test
 * (tests/test_wire_parity.py): prints one line per file, "ok" or the reason.
 *   build/tools/wire_check TYPE FILE... */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s TYPE FILE...\n", argv[0]);
        return 2;
    }
    const lcm_wire_type *t = NULL;
    for (int i = 0; i < WAM_WIRE_N_TYPES; i++)
        if (strcmp(wam_wire_types[i]->name, argv[1]) == 0) t = wam_wire_types[i];
    if (!t) {
        fprintf(stderr, "%s: unknown type %s\n", argv[0], argv[1]);
        return 2;
    }
    static unsigned char buf[1 << 20];
    for (int i = 2; i < argc; i++) {
        FILE *f = fopen(argv[i], "rb");
        if (!f) { perror(argv[i]); return 1; }
        size_t n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        /* A heap copy of exactly n bytes, so the sanitizers see a read past it. */
        unsigned char *copy = malloc(n ? n : 1);
        if (!copy) return 1;
        memcpy(copy, buf, n);
        char reason[512];
        int rc = lcm_wire_check(t, copy, n, NULL, reason, sizeof reason);
        free(copy);
        printf("%s\n", rc == 0 ? "ok" : reason);
    }
    return 0;
}
