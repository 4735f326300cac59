/* SPDX-License-Identifier: MIT */
/* config_hash.h - one number for "the same robot, tool and task configs".
 *
 * Definition (also in learner/wam/config/config_hash.py; tests/learner/test_config_hash.py
 * pins both to the same vectors): FNV-1a, 64 bit (offset basis 0xcbf29ce484222325,
 * prime 0x100000001b3), over, for each part in the order robot, tool, task:
 *     the part's name ("robot", "tool", "task"), one NUL byte,
 *     the length of the file in bytes as 8 bytes little-endian,
 *     the file's bytes exactly as stored.
 * A bare flange (--tool none) is a tool part of length 0. Written as 16 lower-case
 * hex digits. It detects a controller and a learner that were given different
 * files by mistake (a copy edited on one host); it is not a defence against a
 * forger, who can publish any status on the LAN anyway (docs/training.md).
 */
#ifndef WAM_CONFIG_HASH_H
#define WAM_CONFIG_HASH_H

#include <stddef.h>
#include <stdint.h>

#define CONFIG_HASH_HEX_LEN 17          /* 16 hex digits + NUL */
#define CONFIG_HASH_FILE_MAX (1 << 20)  /* bytes; a config file is far smaller */

typedef struct { uint64_t h; } config_hash;

void config_hash_init(config_hash *c);
/* One part: name, NUL, 8-byte little-endian length, bytes. */
void config_hash_part(config_hash *c, const char *name, const void *data, size_t len);
void config_hash_hex(const config_hash *c, char out[CONFIG_HASH_HEX_LEN]);

/* The hash of the robot, tool (NULL or "none": bare flange) and task files.
 * Returns 0, or -1 with err naming the file that cannot be read. */
int config_hash_files(const char *robot, const char *tool, const char *task,
                      char out[CONFIG_HASH_HEX_LEN], char *err, size_t errlen);

#endif
