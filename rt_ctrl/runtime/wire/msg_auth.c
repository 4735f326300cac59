/* SPDX-License-Identifier: MIT */
/* msg_auth.c - HMAC-SHA256 trailers on LCM messages (see msg_auth.h), with libcrypto. */
#include "runtime/wire/msg_auth.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openssl/core_names.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>

void msg_auth_none(msg_auth *a)
{
    memset(a, 0, sizeof *a);
}

void msg_auth_free(msg_auth *a)
{
    if (a->mac) EVP_MAC_free(a->mac);
    OPENSSL_cleanse(a->key, sizeof a->key);
    msg_auth_none(a);
}

int msg_auth_set_key(msg_auth *a, const void *key, size_t len, char *err, size_t n)
{
    msg_auth_none(a);
    if (len < MSG_AUTH_KEY_MIN || len > sizeof a->key) {
        snprintf(err, n, "key: %zu bytes, need %d..%d", len, MSG_AUTH_KEY_MIN, MSG_AUTH_FILE_MAX);
        return -1;
    }
    a->mac = EVP_MAC_fetch(NULL, "HMAC", NULL);
    if (!a->mac) {
        snprintf(err, n, "key: libcrypto has no HMAC");
        return -1;
    }
    memcpy(a->key, key, len);
    a->key_len = len;
    a->enabled = 1;
    return 0;
}

int msg_auth_load(msg_auth *a, const char *path, char *err, size_t n)
{
    msg_auth_none(a);
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, n, "--lab-key %s: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    uint8_t buf[MSG_AUTH_FILE_MAX + 1];
    ssize_t got = -1;
    if (fstat(fd, &st) != 0) {
        snprintf(err, n, "--lab-key %s: %s", path, strerror(errno));
    } else if (!S_ISREG(st.st_mode)) {
        snprintf(err, n, "--lab-key %s: not a regular file", path);
    } else if (st.st_mode & 077) {
        snprintf(err, n, "--lab-key %s: mode %04o lets group or others read it; chmod 600 %s",
                 path, (unsigned)(st.st_mode & 07777), path);
    } else {
        got = read(fd, buf, sizeof buf);
        if (got < 0) snprintf(err, n, "--lab-key %s: %s", path, strerror(errno));
        else if (got > MSG_AUTH_FILE_MAX) {
            snprintf(err, n, "--lab-key %s: larger than %d bytes", path, MSG_AUTH_FILE_MAX);
            got = -1;
        }
    }
    close(fd);
    if (got < 0) return -1;
    size_t len = (size_t)got;
    while (len > 0 && (buf[len - 1] == '\n' || buf[len - 1] == '\r' || buf[len - 1] == ' '
                       || buf[len - 1] == '\t'))
        len--;
    int rc = 0;
    if (len < MSG_AUTH_KEY_MIN) {
        snprintf(err, n, "--lab-key %s: %zu bytes of key, need at least %d (e.g. openssl rand -hex 32 > %s)",
                 path, len, MSG_AUTH_KEY_MIN, path);
        rc = -1;
    } else if (msg_auth_set_key(a, buf, len, err, n) != 0) {
        rc = -1;
    }
    OPENSSL_cleanse(buf, sizeof buf);
    return rc;
}

static void put_be64(uint8_t *p, int64_t v)
{
    uint64_t u = (uint64_t)v;
    for (int i = 7; i >= 0; i--) { p[i] = (uint8_t)(u & 0xFF); u >>= 8; }
}

static int64_t get_be64(const uint8_t *p)
{
    uint64_t u = 0;
    for (int i = 0; i < 8; i++) u = (u << 8) | p[i];
    return (int64_t)u;
}

/* HMAC-SHA256(key, channel | 0 | payload | head). 0 or -1. */
static int mac_of(const msg_auth *a, const char *channel, const uint8_t *payload, size_t len,
                  const uint8_t *head, uint8_t out[MSG_AUTH_MAC_LEN])
{
    char digest[] = "SHA256";
    OSSL_PARAM params[] = { OSSL_PARAM_construct_utf8_string(OSSL_MAC_PARAM_DIGEST, digest, 0),
                            OSSL_PARAM_construct_end() };
    EVP_MAC_CTX *c = EVP_MAC_CTX_new(a->mac);
    size_t outl = 0;
    int ok = c != NULL
             && EVP_MAC_init(c, a->key, a->key_len, params) == 1
             && EVP_MAC_update(c, (const unsigned char *)channel, strlen(channel) + 1) == 1
             && (len == 0 || EVP_MAC_update(c, payload, len) == 1)
             && EVP_MAC_update(c, head, MSG_AUTH_HEAD_LEN) == 1
             && EVP_MAC_final(c, out, &outl, MSG_AUTH_MAC_LEN) == 1 && outl == MSG_AUTH_MAC_LEN;
    EVP_MAC_CTX_free(c);
    return ok ? 0 : -1;
}

int msg_auth_open(const msg_auth *a, const char *channel, const uint8_t *buf, size_t len,
                  int64_t now_us, size_t *payload_len)
{
    *payload_len = len;
    if (!a->enabled) return MSG_AUTH_OK;
    *payload_len = 0;
    if (!buf || len < MSG_AUTH_TRAILER) return MSG_AUTH_MISSING;
    const size_t body = len - MSG_AUTH_TRAILER;
    const uint8_t *head = buf + body;
    if (memcmp(head, MSG_AUTH_MAGIC, 4) != 0) return MSG_AUTH_MISSING;
    uint8_t want[MSG_AUTH_MAC_LEN];
    if (mac_of(a, channel, buf, body, head, want) != 0) return MSG_AUTH_ERROR;
    /* The MAC first: a stale verdict then says only what an authentic sender sent. */
    if (CRYPTO_memcmp(want, head + MSG_AUTH_HEAD_LEN, MSG_AUTH_MAC_LEN) != 0) return MSG_AUTH_BAD_MAC;
    const int64_t t = get_be64(head + 4);
    if (t < now_us - MSG_AUTH_MAX_AGE_US || t > now_us + MSG_AUTH_MAX_AGE_US) return MSG_AUTH_STALE;
    *payload_len = body;
    return MSG_AUTH_OK;
}

size_t msg_auth_seal(const msg_auth *a, const char *channel, uint8_t *buf, size_t len, int64_t now_us)
{
    if (!a->enabled) return len;
    uint8_t *head = buf + len;
    memcpy(head, MSG_AUTH_MAGIC, 4);
    put_be64(head + 4, now_us);
    if (mac_of(a, channel, buf, len, head, head + MSG_AUTH_HEAD_LEN) != 0) return 0;
    return len + MSG_AUTH_TRAILER;
}

const char *msg_auth_rc_name(int rc)
{
    switch (rc) {
    case MSG_AUTH_OK: return "ok";
    case MSG_AUTH_MISSING: return "missing trailer";
    case MSG_AUTH_STALE: return "stale (utime outside +-10 s)";
    case MSG_AUTH_BAD_MAC: return "bad MAC";
    default: return "libcrypto error";
    }
}
