/* fuzz_strike.c - libFuzzer target: the strike file reader of rt_ctrl --strike
 * (rt_ctrl/json_lite.c, rt_ctrl/strike_file.c). The bytes are a file's content. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "strike_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static strike_file s;
    char err[512];
    err[0] = '\0';
    if (strike_file_parse((const char *)data, size, &s, err, sizeof err) != 0) {
        if (strnlen(err, sizeof err) == 0) abort();          /* every refusal says why */
        return 0;
    }
    /* Accepted: the fields are within the documented limits. */
    if (s.n_basis < 1 || s.n_basis > DMP_MAX_BASIS || !(s.rate_hz >= 50.0 && s.rate_hz <= 2000.0)
        || s.noise_seed < 0 || strlen(s.config_hash) != 16 || strnlen(s.source, sizeof s.source) >= sizeof s.source)
        abort();
    return 0;
}
