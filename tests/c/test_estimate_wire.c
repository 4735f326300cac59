/* test_estimate_wire.c - serve_estimate_t packets (WAM_SERVE_<id>): a good one gives the
 * estimate; malformed and invalid ones are refused with a reason naming the field. Run
 * under ASan/UBSan (make asan-test). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "runtime/serve/estimate_wire.h"
#include "wamlcm_serve_estimate_t.h"

static int encode(uint8_t *buf, int cap, double t_obs, double vy, double var0)
{
    wamlcm_serve_estimate_t m;
    memset(&m, 0, sizeof m);
    m.utime = 1;
    m.sample_id = 77;
    m.t_obs = t_obs;
    const double p[3] = { -4.0, 0.2, 2.5 }, v[3] = { 9.0, vy, 3.0 };
    memcpy(m.position, p, sizeof p);
    memcpy(m.velocity, v, sizeof v);
    for (int i = 0; i < 6; i++) m.covariance[i * 7] = i < 3 ? 1e-4 : 0.04;
    m.covariance[0] = var0;
    m.source = "sim-vision";
    return wamlcm_serve_estimate_t_encode(buf, 0, cap, &m);
}

/* On a heap copy of exactly len bytes, so ASan sees any read past the packet. */
static int intake(const uint8_t *src, size_t len, serve_estimate *e, char *reason, size_t n)
{
    uint8_t *copy = malloc(len ? len : 1);
    memcpy(copy, src, len);
    int rc = estimate_wire_check(copy, len, e, reason, n);
    free(copy);
    return rc;
}

static void expect_refused(const uint8_t *buf, size_t len, const char *needle, const char *what)
{
    serve_estimate e;
    char reason[256] = "";
    CHECK(intake(buf, len, &e, reason, sizeof reason) == -1, "%s: refused", what);
    CHECK(strstr(reason, needle) != NULL, "%s: reason '%s' names '%s'", what, reason, needle);
}

int main(void)
{
    static uint8_t buf[1024], pkt[1024];
    int len = encode(buf, sizeof buf, 0.15, -0.3, 1e-4);
    CHECK(len > 0, "encoded %d bytes", len);
    serve_estimate e;
    char reason[256] = "";
    CHECK(intake(buf, (size_t)len, &e, reason, sizeof reason) == 0, "good estimate: %s", reason);
    CHECK(e.sample_id == 77 && e.t_obs == 0.15 && e.x[0] == -4.0 && e.x[4] == -0.3 && e.cov[35] == 0.04,
          "fields: id %lld t %g", (long long)e.sample_id, e.t_obs);

    memcpy(pkt, buf, (size_t)len); pkt[2] ^= 0x21;
    expect_refused(pkt, (size_t)len, "fingerprint", "wrong fingerprint");
    expect_refused(buf, (size_t)len - 1, "source", "cut in the source");
    expect_refused(buf, 20, "needs", "truncated");
    memcpy(pkt, buf, (size_t)len); pkt[len] = 0;
    expect_refused(pkt, (size_t)len + 1, "size:", "trailing byte");
    for (size_t k = 0; k < (size_t)len; k++) {
        char r2[256] = "";
        CHECK(intake(buf, k, &e, r2, sizeof r2) == -1 && r2[0], "cut at %zu bytes", k);
    }
    int l2 = encode(pkt, sizeof pkt, -0.1, -0.3, 1e-4);
    expect_refused(pkt, (size_t)l2, "t_obs: -0.100000 s, must be >= 0", "negative t_obs");
    l2 = encode(pkt, sizeof pkt, 0.15, NAN, 1e-4);
    expect_refused(pkt, (size_t)l2, "velocity[2]: non-finite", "NaN velocity");
    l2 = encode(pkt, sizeof pkt, 0.15, -0.3, -1.0);
    expect_refused(pkt, (size_t)l2, "covariance[1]: variance -1 < 0", "negative variance");
    return check_summary("test_estimate_wire");
}
