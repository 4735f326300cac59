/* fuzz_strike.c - libFuzzer target: the strike file reader of rt_ctrl --strike
 * (rt_ctrl/strike/strike_file.c: jansson's parse, then the bounds and fields). The bytes are a
 * file's content. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "strike/strike_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static strike_file s;
    char err[512];
    err[0] = '\0';
    char safe[2048];
    if (strike_file_parse((const char *)data, size, &s, err, sizeof err) != 0) {
        if (strnlen(err, sizeof err) == 0) abort();          /* every refusal says why */
        /* ... and reaches a terminal without a control character (it may quote the file) */
        strike_text_safe(err, safe, sizeof safe);
        for (const unsigned char *p = (const unsigned char *)safe; *p; p++)
            if (*p < 0x20 || *p == 0x7f || (p[0] == 0xc2 && p[1] >= 0x80 && p[1] <= 0x9f)) abort();
        if (strike_utf8_invalid(safe, strlen(safe)) >= 0) abort();
        return 0;
    }
    /* Accepted: the text was UTF-8, the printed description has no control character. */
    if (strike_utf8_invalid((const char *)data, size) >= 0) abort();
    strike_text_safe(s.source, safe, sizeof safe);
    for (const unsigned char *p = (const unsigned char *)safe; *p; p++)
        if (*p < 0x20 || *p == 0x7f || (p[0] == 0xc2 && p[1] >= 0x80 && p[1] <= 0x9f)) abort();
    /* Accepted: the fields are within the documented limits. */
    if (s.n_basis < 1 || s.n_basis > DMP_MAX_BASIS || !(s.rate_hz >= 50.0 && s.rate_hz <= 2000.0)
        || s.noise_seed < 0 || strlen(s.config_hash) != 16 || strnlen(s.source, sizeof s.source) >= sizeof s.source)
        abort();
    return 0;
}
