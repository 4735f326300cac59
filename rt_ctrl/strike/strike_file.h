/* SPDX-License-Identifier: MIT */
/* strike_file.h - a learned strike as a file (`learner export`, `rt_ctrl --strike`).
 *
 * JSON read by jansson (RFC 8259 only, duplicate keys refused), within the bounds of
 * this reader: at most STRIKE_FILE_MAX bytes, 16 levels, STRIKE_MAX_TOKENS values and
 * keys. Format "wam-risk-strike", version 1:
 *   format       "wam-risk-strike"
 *   version      1
 *   config_hash  16 hex digits: the robot/tool/task configs it was learned with
 *                (common/config_hash.h)
 *   rate_hz      control rate it was learned at, Hz (50..2000)
 *   noise_seed   serve-noise seed of the simulator, integer 0..2^63-1
 *   dmp          { n_basis (1..64), q_start[7] (rad), q_hit[7] (rad),
 *                  qd_hit[7] (rad/s), t_hit (s), t_end (s),
 *                  weights: 7 arrays of n_basis numbers (rad, joint 1..7) }
 *   optional, a contextual strike (learner export of a --contextual run), all six or none,
 *   the fields of policy_sample_t (lcmtypes/policy_sample_t.lcm), the DMP above its strike
 *   at phi = 0: n_context (6), context_mean[6] (m, m/s), context_scale[6] (> 0),
 *   gain[n_params * 6] (row-major, n_params = 15 + 7 * n_basis), estimate_deadline (s),
 *   fallback (0 nominal, 1 abort); their limits are validate.h's, applied with the DMP's.
 *   optional, read by people and the learner, not by rt_ctrl (type-checked only):
 *   configs {}, source {}, units {}, theta [], outcome {}
 * The text must be UTF-8 (RFC 8259 §8.1): a file with an invalid sequence is
 * refused ("file: not valid UTF-8 (byte N)"). Strings may hold any character, also
 * a control character written as \u001b; rt_ctrl writes them to a terminal only
 * through strike_text_safe.
 * Any other key is refused. Each error names the field and the limit, e.g.
 * "dmp.q_hit: 6 numbers, expected 7", "rate_hz: 10 outside 50..2000 Hz".
 * The DMP's limits (soft joint limits, velocities, t_end vs the task's max_time)
 * are the sample checks of validate.h, applied by rt_ctrl after this parse.
 */
#ifndef RT_STRIKE_FILE_H
#define RT_STRIKE_FILE_H

#include <stddef.h>
#include <stdint.h>

#include "config_hash.h"
#include "core/dmp.h"
#include "core/job.h"

#define STRIKE_FORMAT "wam-risk-strike"
#define STRIKE_VERSION 1
#define STRIKE_FILE_MAX (256 * 1024)   /* bytes; a strike file is a few kB */
#define STRIKE_MAX_TOKENS 4096       /* values and keys: a full gain (JOB_GAIN_MAX) fits */
#define STRIKE_MAX_TOKENS_STR "4096"

typedef struct {
    char    config_hash[CONFIG_HASH_HEX_LEN];
    double  rate_hz;
    int64_t noise_seed;
    int32_t n_basis;
    double  q_start[WAM_DOF], q_hit[WAM_DOF], qd_hit[WAM_DOF];
    double  t_hit, t_end;
    double  weights[WAM_DOF * DMP_MAX_BASIS];   /* joint-major */
    char    source[160];                         /* "run R, iteration N" etc., informational */
    /* Contextual strike (policy_sample_t's fields): n_context 0 (fixed) or JOB_CONTEXT_MAX. */
    int32_t n_context;
    double  context_mean[JOB_CONTEXT_MAX], context_scale[JOB_CONTEXT_MAX];
    double  gain[JOB_GAIN_MAX];                  /* n_params x n_context, row-major */
    double  estimate_deadline;                   /* s after playback start */
    int32_t fallback;                            /* enum job_fallback */
} strike_file;

/* Parse and check buf[0..len). Returns 0, or -1 with err ("field: why"). */
int strike_file_parse(const char *buf, size_t len, strike_file *s, char *err, size_t errlen);

/* Read path and parse it; err names the file. Only a regular file of at most
 * STRIKE_FILE_MAX bytes is read: it is opened without blocking (a FIFO never holds
 * it up) and checked with fstat ("file: not a regular file"). */
int strike_file_load(const char *path, strike_file *s, char *err, size_t errlen);

/* Byte offset of the first invalid UTF-8 sequence in buf (overlong forms,
 * surrogates and code points past U+10FFFF are invalid), or -1 if it is all valid. */
long strike_utf8_invalid(const char *buf, size_t len);

/* in for a terminal: C0 and C1 control characters, DEL and non-UTF-8 bytes written as
 * \xHH, the rest copied; out holds at most n - 1 characters (cut, never split). */
void strike_text_safe(const char *in, char *out, size_t n);

#endif
