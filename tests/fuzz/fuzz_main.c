/* fuzz_main.c - the libFuzzer entry of one receiver target: compiled once per
 * (receiver, type) of lcmtypes/receivers.toml with -DFUZZ_RECV=<receiver>__<type>
 * (the Makefile takes the list from build/gen/wam_wire.mk), it calls
 * fuzz_<receiver>__<type> of fuzz_recv.c. A pair without that function does not
 * link, so a new receiver cannot come without its target. */
#include <stddef.h>
#include <stdint.h>

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)

int CAT(fuzz_, FUZZ_RECV)(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    return CAT(fuzz_, FUZZ_RECV)(data, size);
}
