/* SPDX-License-Identifier: MIT */
/* msg_auth.h - optional authentication of LCM messages with a lab key (non-RT).
 *
 * With a key every message on every channel carries a trailer after its LCM bytes:
 *
 *   LCM encoding | magic "WAM\x01" (4) | utime (int64, µs since the epoch, big-endian) |
 *   HMAC-SHA256(key, channel | 0x00 | LCM encoding | magic | utime) (32)
 *
 * A receiver with the key verifies and strips the trailer before anything else looks at
 * the packet (the LCM layout checks then see exactly the LCM bytes): a packet without a
 * trailer, with a wrong MAC (another key, a changed byte, another channel) or whose
 * utime is more than MSG_AUTH_MAX_AGE_US away from the receiver's clock (a replay from
 * another session) is dropped and counted. Learner and controllers must agree: all of
 * them with the same key, or none (docs/training.md "Trust model"). The Python side is
 * lcmtypes/auth.py; tests/c/test_msg_auth.c pins the two to each other.
 *
 * The key file: a regular file, not readable by group or others (mode 0600), at most
 * MSG_AUTH_FILE_MAX bytes; its content without trailing white space is the key and
 * must be at least MSG_AUTH_KEY_MIN bytes (e.g. `openssl rand -hex 32 > lab.key`).
 */
#ifndef RT_MSG_AUTH_H
#define RT_MSG_AUTH_H

#include <stddef.h>
#include <stdint.h>

#define MSG_AUTH_MAGIC "WAM\x01"
#define MSG_AUTH_MAC_LEN 32
#define MSG_AUTH_HEAD_LEN 12                                     /* magic + utime */
#define MSG_AUTH_TRAILER (MSG_AUTH_HEAD_LEN + MSG_AUTH_MAC_LEN)  /* 44 bytes */
#define MSG_AUTH_MAX_AGE_US 10000000LL                           /* 10 s either way */
#define MSG_AUTH_KEY_MIN 32
#define MSG_AUTH_FILE_MAX 4096

enum msg_auth_rc {
    MSG_AUTH_OK = 0,
    MSG_AUTH_MISSING = 1,   /* shorter than a trailer, or no magic */
    MSG_AUTH_STALE = 2,     /* utime outside the window */
    MSG_AUTH_BAD_MAC = 3,   /* wrong key, changed bytes or another channel */
    MSG_AUTH_ERROR = 4,     /* libcrypto failed */
};

typedef struct {
    int     enabled;                /* 0: no key, messages pass unchanged */
    size_t  key_len;
    uint8_t key[MSG_AUTH_FILE_MAX];
    void   *mac;                    /* libcrypto EVP_MAC (HMAC) */
} msg_auth;

/* No key: open passes every packet, seal appends nothing. */
void msg_auth_none(msg_auth *a);

/* Read the key file (rules above). Returns 0, or -1 with one line in err naming the
 * file and the rule. */
int msg_auth_load(msg_auth *a, const char *path, char *err, size_t n);

/* Same from bytes already in memory (tests). */
int msg_auth_set_key(msg_auth *a, const void *key, size_t len, char *err, size_t n);

void msg_auth_free(msg_auth *a);

/* Verify buf[0..len) received on channel at now_us; *payload_len gets the length of
 * the LCM bytes (len without a key). Returns enum msg_auth_rc. */
int msg_auth_open(const msg_auth *a, const char *channel, const uint8_t *buf, size_t len,
                  int64_t now_us, size_t *payload_len);

/* Append the trailer to buf[0..len) (buf has room for len + MSG_AUTH_TRAILER) for
 * channel at now_us. Returns the new length (len without a key), or 0 on a libcrypto
 * failure. */
size_t msg_auth_seal(const msg_auth *a, const char *channel, uint8_t *buf, size_t len, int64_t now_us);

/* "missing trailer", "stale", "bad MAC", "libcrypto error" */
const char *msg_auth_rc_name(int rc);

#endif
