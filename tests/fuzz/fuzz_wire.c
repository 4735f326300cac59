/* fuzz_wire.c - the layout check of one LCM type against its lcm-gen decoder:
 * compiled once per type of lcmtypes/ with -DWIRE_TYPE=<type> (the Makefile takes the
 * list from build/gen/wam_wire.mk). Checked: every refusal has a reason; a packet the
 * check accepts is read by the decoder to exactly its last byte and encodes back to
 * the same bytes (so the check and the decoder agree on the layout). */
#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "runtime/wire/lcm_wire.h"
#include "wam_wire.h"

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define MSG CAT(wamlcm_, WIRE_TYPE)
#define FN(suffix) CAT(MSG, suffix)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char reason[512];
    lcm_wire_walk w;
    if (lcm_wire_check(&CAT(wam_wire_, WIRE_TYPE), data, size, &w, reason, sizeof reason) != 0) {
        if (reason[0] == '\0') abort();
        if (w.walked < 0 || w.walked > CAT(wam_wire_, WIRE_TYPE).n_fields) abort();
        return 0;
    }
    if (size > INT_MAX) abort();
    MSG m;
    memset(&m, 0, sizeof m);
    if (FN(_decode)(data, 0, (int)size, &m) != (int)size) abort();
    int n = FN(_encoded_size)(&m);
    if (n != (int)size) abort();
    uint8_t *again = malloc((size_t)n);
    if (!again) abort();
    if (FN(_encode)(again, 0, n, &m) != n || memcmp(again, data, size) != 0) abort();
    free(again);
    FN(_decode_cleanup)(&m);
    return 0;
}
