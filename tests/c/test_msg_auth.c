/* test_msg_auth.c - the HMAC trailer (rt_ctrl/runtime/wire/msg_auth.c): the shared test vector of
 * lcmtypes/auth.py, what is refused (no trailer, another key, another channel,
 * a changed byte, stale or future utime), and the key file rules. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "check.h"
#include "runtime/wire/msg_auth.h"

#define KEY "0123456789abcdef0123456789abcdef"
#define T0 1700000000000000LL
/* tests/learner/test_msg_auth.py computes the same trailer with Python's hmac. */
static const char VECTOR[] = "57414d0100060a24181e4000dc92878bb04a0fde687e281d201f287c0e3248f8f66fb925ceab6bbcb6e17988";

static void hex(const uint8_t *p, size_t n, char *out)
{
    for (size_t i = 0; i < n; i++) sprintf(out + 2 * i, "%02x", p[i]);
}

static int write_file(const char *path, const char *text, mode_t mode)
{
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    fputs(text, f);
    fclose(f);
    return chmod(path, mode);
}

int main(void)
{
    char err[256];
    msg_auth a, other, none;
    msg_auth_none(&none);
    CHECK(msg_auth_set_key(&a, KEY, strlen(KEY), err, sizeof err) == 0, "%s", err);
    CHECK(msg_auth_set_key(&other, KEY "x", strlen(KEY) + 1, err, sizeof err) == 0, "%s", err);

    uint8_t buf[64 + MSG_AUTH_TRAILER];
    for (int i = 0; i < 10; i++) buf[i] = (uint8_t)i;
    size_t len = msg_auth_seal(&a, "WAM_RESULT", buf, 10, T0);
    CHECK(len == 10 + MSG_AUTH_TRAILER, "sealed length %zu", len);
    char h[2 * MSG_AUTH_TRAILER + 1];
    hex(buf + 10, MSG_AUTH_TRAILER, h);
    CHECK(strcmp(h, VECTOR) == 0, "trailer %s is the Python one", h);

    size_t pl = 99;
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, len, T0 + 1000, &pl) == MSG_AUTH_OK && pl == 10, "opens: %zu", pl);
    CHECK(msg_auth_open(&none, "WAM_RESULT", buf, len, T0, &pl) == MSG_AUTH_OK && pl == len, "no key: unchanged");
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, 10, T0, &pl) == MSG_AUTH_MISSING, "no trailer");
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, 3, T0, &pl) == MSG_AUTH_MISSING, "shorter than a trailer");
    CHECK(msg_auth_open(&other, "WAM_RESULT", buf, len, T0, &pl) == MSG_AUTH_BAD_MAC, "another key");
    CHECK(msg_auth_open(&a, "WAM_RESULT_x", buf, len, T0, &pl) == MSG_AUTH_BAD_MAC, "another channel");
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, len, T0 + MSG_AUTH_MAX_AGE_US + 1, &pl) == MSG_AUTH_STALE, "old");
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, len, T0 - MSG_AUTH_MAX_AGE_US - 1, &pl) == MSG_AUTH_STALE, "future");
    CHECK(pl == 0, "a refused packet has no payload");
    for (size_t i = 0; i < len; i++) {   /* any changed byte, payload or trailer */
        if (i >= 10 && i < 14) continue;  /* the magic: MISSING, checked above */
        buf[i] ^= 0x01;
        int rc = msg_auth_open(&a, "WAM_RESULT", buf, len, T0, &pl);
        CHECK(rc == MSG_AUTH_BAD_MAC, "byte %zu flipped: %s", i, msg_auth_rc_name(rc));
        buf[i] ^= 0x01;
    }
    buf[11] ^= 1;
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, len, T0, &pl) == MSG_AUTH_MISSING, "magic changed");
    buf[11] ^= 1;
    CHECK(msg_auth_seal(&none, "WAM_RESULT", buf, 10, T0) == 10, "no key: nothing appended");
    CHECK(msg_auth_set_key(&none, "short", 5, err, sizeof err) == -1 && strstr(err, "need 32"), "%s", err);

    /* Key files. */
    char dir[] = "/tmp/test_msg_auth_XXXXXX";
    CHECK(mkdtemp(dir) != NULL, "mkdtemp");
    char path[128];
    snprintf(path, sizeof path, "%s/lab.key", dir);
    msg_auth k;
    CHECK(write_file(path, KEY "\n", 0600) == 0, "write");
    CHECK(msg_auth_load(&k, path, err, sizeof err) == 0 && k.key_len == 32, "0600 key loads: %s", err);
    size_t l2 = msg_auth_seal(&k, "WAM_RESULT", buf, 10, T0);
    CHECK(msg_auth_open(&a, "WAM_RESULT", buf, l2, T0, &pl) == MSG_AUTH_OK, "trailing newline is not key");
    msg_auth_free(&k);
    CHECK(chmod(path, 0644) == 0, "chmod");
    CHECK(msg_auth_load(&k, path, err, sizeof err) == -1 && strstr(err, "mode 0644") && strstr(err, "chmod 600"),
          "world-readable refused: %s", err);
    CHECK(write_file(path, "too short\n", 0600) == 0, "write");
    CHECK(msg_auth_load(&k, path, err, sizeof err) == -1 && strstr(err, "9 bytes of key, need at least 32"),
          "short refused: %s", err);
    CHECK(msg_auth_load(&k, dir, err, sizeof err) == -1 && strstr(err, "not a regular file"), "dir: %s", err);
    CHECK(msg_auth_load(&k, "/nonexistent/lab.key", err, sizeof err) == -1 && strstr(err, "No such file"),
          "missing: %s", err);
    unlink(path);
    rmdir(dir);
    msg_auth_free(&a);
    msg_auth_free(&other);
    return check_summary("test_msg_auth");
}
