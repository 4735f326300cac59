/* test_strike_file.c - the strike file reader (rt_ctrl --strike) and the config hash.
 * A valid file parses to the DMP it holds; every hostile variant is refused with a
 * reason naming the field (or line and column) and the limit; the hash matches the
 * vectors the Python side pins (tests/learner/test_config_hash.py). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "check.h"
#include "config_hash.h"
#include "strike/serve_file.h"
#include "strike/strike_file.h"

static char doc[16384];

/* A valid file; `extra` is spliced in as the last top-level member(s). */
static const char *good(const char *extra)
{
    snprintf(doc, sizeof doc,
             "{\"format\": \"wam-risk-strike\", \"version\": 1, \"config_hash\": \"0123456789abcdef\",\n"
             " \"rate_hz\": 500.0, \"noise_seed\": 9007199254740993,\n"
             " \"dmp\": {\"n_basis\": 2, \"q_start\": [0, 0.6, 0, 1.6, 0, 0.2, 0],\n"
             "   \"q_hit\": [0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5], \"qd_hit\": [1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0],\n"
             "   \"t_hit\": 0.5, \"t_end\": 0.8,\n"
             "   \"weights\": [[1, 2], [3, 4], [5, 6], [7, 8], [9, 10], [11, 12], [13, -1.5e-3]]},\n"
             " \"theta\": [1, 2], \"source\": {\"description\": \"run r, sample 3 \\u00e9\"}%s}",
             extra);
    return doc;
}

static int parse(const char *text, strike_file *s, char *err, size_t n)
{
    return strike_file_parse(text, strlen(text), s, err, n);
}

/* text refused, and the reason contains `want`. */
static void refused(const char *text, const char *want)
{
    static strike_file s;
    char err[256] = "";
    int rc = parse(text, &s, err, sizeof err);
    CHECK(rc == -1 && strstr(err, want) != NULL, "want refusal with '%s', got rc %d '%s'", want, rc, err);
}

/* good() with `from` replaced by `to` (first occurrence). */
static const char *edit(const char *from, const char *to)
{
    static char out[16384];
    const char *g = good("");
    const char *p = strstr(g, from);
    if (!p) { snprintf(out, sizeof out, "%s", g); return out; }
    snprintf(out, sizeof out, "%.*s%s%s", (int)(p - g), g, to, p + strlen(from));
    return out;
}

static void test_valid(void)
{
    static strike_file s;
    char err[256] = "";
    CHECK(parse(good(""), &s, err, sizeof err) == 0, "valid file refused: %s", err);
    CHECK(strcmp(s.config_hash, "0123456789abcdef") == 0, "hash %s", s.config_hash);
    CHECK(s.noise_seed == 9007199254740993LL, "integer seed read exactly (not via double): %lld", (long long)s.noise_seed);
    CHECK(s.n_basis == 2 && s.weights[0] == 1 && s.weights[13] == -1.5e-3, "weights joint-major");
    CHECK(s.q_hit[6] == 0.5 && s.qd_hit[3] == -1.5 && s.t_hit == 0.5 && s.t_end == 0.8, "dmp fields");
    CHECK(strcmp(s.source, "run r, sample 3 \xc3\xa9") == 0, "\\u escape decoded to UTF-8: '%s'", s.source);
    CHECK(parse(good(", \"outcome\": {\"returned\": true, \"x\": null}, \"units\": {}"), &s, err, sizeof err) == 0,
          "optional members accepted: %s", err);
}

static void test_fields(void)
{
    refused(edit("\"wam-risk-strike\"", "\"other\""), "format: not \"wam-risk-strike\"");
    refused(edit("\"version\": 1", "\"version\": 2"), "version: unsupported");
    refused(edit("\"0123456789abcdef\"", "\"0123456789ABCDEF\""), "config_hash: not 16 lower-case hex digits");
    refused(edit("\"0123456789abcdef\"", "\"0123\""), "config_hash: not 16");
    refused(edit("\"rate_hz\": 500.0", "\"rate_hz\": 10"), "rate_hz: 10 outside 50..2000 Hz");
    refused(edit("\"rate_hz\": 500.0", "\"rate_hz\": \"500\""), "rate_hz: is a string, expected a number");
    refused(edit("9007199254740993", "-1"), "noise_seed: not an integer in 0..2^63-1");
    refused(edit("9007199254740993", "1.5"), "noise_seed: not an integer");
    refused(edit("9007199254740993", "99999999999999999999"), "not valid JSON: line 2, column 53: too big integer");
    refused(edit("\"n_basis\": 2", "\"n_basis\": 65"), "dmp.n_basis: not an integer in 1..64");
    refused(edit("[0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5]", "[0.5, 0.9]"), "dmp.q_hit: 2 numbers, expected 7");
    refused(edit("[0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5]", "[0.5, 0.9, 0.2, true, 0.3, -0.2, 0.5]"),
            "dmp.q_hit[3]: is a boolean, expected a number");
    refused(edit("\"t_end\": 0.8", "\"t_end\": 1e999"), "line 5, column 31: real number overflow");
    refused(edit("[13, -1.5e-3]", "[13]"), "dmp.weights[6]: 1 numbers, expected 2");
    refused(edit("[[1, 2], ", "["), "dmp.weights: 6 rows, expected 7");
    refused(edit("\"t_hit\": 0.5,", ""), "dmp.t_hit: missing");
    refused(edit("\"t_hit\": 0.5,", "\"t_hit\": 0.5, \"t_hit\": 0.6,"), "duplicate object key near '\"t_hit\"'");
    refused(edit("\"t_hit\": 0.5,", "\"t_hit\": 0.5, \"tau\": 1,"), "dmp.tau: unknown key");
    refused(good(", \"speed\": 1"), "speed: unknown key");
    refused(good(", \"theta\": 3"), "duplicate object key near '\"theta\"'");
    refused(edit("\"theta\": [1, 2]", "\"theta\": 3"), "theta: is a number");
    refused("[1, 2]", "top level is an array");
}

static void test_grammar(void)
{
    refused(good(","), "not valid JSON: line 7");
    refused(edit("0.5, \"t_end\"", "0.5,, \"t_end\""), "not valid JSON");
    refused(edit("500.0", "NaN"), "not valid JSON");
    refused(edit("500.0", "0500"), "line 2, column 13: invalid token");
    refused(edit("500.0", "5."), "invalid token near '5.'");
    refused(edit("\"run r", "'run r"), "not valid JSON");
    refused(edit("sample 3", "sample\t3"), "control character 0x9");
    refused(edit("\\u00e9", "\\ud800"), "invalid Unicode '\\uD800'");
    refused(edit("\\u00e9", "\\x41"), "invalid escape");
    refused(good("} trailing"), "end of file expected near 'trailing'");
    refused("{\"format\": \"wam-risk-strike\"", "'}' expected near end of file");
    refused("", "not valid JSON: line 1, column 0: '[' or '{' expected");
    /* nesting and size bounds */
    char deep[256] = "";
    for (int i = 0; i < 40; i++) strcat(deep, "[");
    for (int i = 0; i < 40; i++) strcat(deep, "]");
    refused(deep, "file: nested deeper than 16 levels");
    /* 16 levels of values pass the bound (and then fail as a strike), 17 do not */
    char lv[128];
    snprintf(lv, sizeof lv, "{\"configs\": %s}", "[[[[[[[[[[[[[[0]]]]]]]]]]]]]]");   /* object, 14 arrays, the 0 */
    refused(lv, "format: missing");
    snprintf(lv, sizeof lv, "{\"configs\": %s}", "[[[[[[[[[[[[[[[0]]]]]]]]]]]]]]]");
    refused(lv, "nested deeper than 16 levels");
    refused("{\"\\u0000\": 1}", "not valid JSON");   /* \u0000 never reaches a C string */
    size_t big = STRIKE_MAX_TOKENS * 2 + 8;
    char *many = malloc(big * 2 + 16);
    size_t k = 0;
    many[k++] = '[';
    for (size_t i = 0; i < STRIKE_MAX_TOKENS + 4; i++) { many[k++] = '0'; many[k++] = ','; }
    many[k++] = '0'; many[k++] = ']'; many[k] = '\0';
    refused(many, "file: too many values (limit " STRIKE_MAX_TOKENS_STR ")");
    free(many);
    static strike_file s;
    char err[128];
    char nul[] = "{\"a\": \"x\0y\"}";
    CHECK(strike_file_parse(nul, sizeof nul - 1, &s, err, sizeof err) == -1 && strstr(err, "NUL byte"),
          "NUL refused: %s", err);
    CHECK(strike_file_parse(good(""), STRIKE_FILE_MAX + 1, &s, err, sizeof err) == -1 && strstr(err, "more than the limit"),
          "oversize refused before reading: %s", err);
}

static void test_utf8_and_terminal_text(void)
{
    /* invalid UTF-8 anywhere is refused, naming the byte */
    refused(edit("run r", "run \xff"), "file: not valid UTF-8 (byte");
    refused(edit("run r", "run \xc0\xaf"), "not valid UTF-8");            /* overlong '/' */
    refused(edit("run r", "run \xed\xa0\x80"), "not valid UTF-8");        /* encoded surrogate */
    refused(edit("run r", "run \xf4\x90\x80\x80"), "not valid UTF-8");   /* past U+10FFFF */
    refused(edit("run r", "run \xe2\x82"), "not valid UTF-8");            /* cut sequence */
    CHECK(strike_utf8_invalid("a\xc3\xa9\xe2\x82\xac\xf0\x9f\x8e\xbe", 10) == -1, "valid multi-byte accepted");
    CHECK(strike_utf8_invalid("ab\x80", 3) == 2, "stray continuation at byte offset 2");
    static strike_file s;
    char err[256] = "";
    CHECK(parse(edit("run r", "run \xe2\x82\xac"), &s, err, sizeof err) == 0, "raw UTF-8 accepted: %s", err);
    /* a control character written as an escape parses, but never reaches a terminal raw */
    CHECK(parse(edit("run r", "run \\u001b[2J \\u009b r"), &s, err, sizeof err) == 0, "escaped ESC parses: %s", err);
    CHECK(strchr(s.source, 0x1b) != NULL, "decoded ESC kept in the field");
    char safe[256];
    strike_text_safe(s.source, safe, sizeof safe);
    CHECK(strcmp(safe, "run \\x1b[2J \\x9b r, sample 3 \xc3\xa9") == 0, "ESC and C1 CSI escaped, UTF-8 kept: '%s'", safe);
    strike_text_safe("a\x7f\tb\xff", safe, sizeof safe);
    CHECK(strcmp(safe, "a\\x7f\\x09b\\xff") == 0, "DEL, tab, non-UTF-8 escaped: '%s'", safe);
    strike_text_safe("\x1b\x1b\x1b", safe, 6);
    CHECK(strcmp(safe, "\\x1b") == 0, "cut at the limit, never inside an escape: '%s'", safe);
    /* an unknown key with a control character is named escaped once printed */
    CHECK(parse(good(", \"k\\u001b\": 1"), &s, err, sizeof err) == -1, "unknown key refused");
    strike_text_safe(err, safe, sizeof safe);
    CHECK(strstr(safe, "k\\x1b: unknown key") != NULL && !strchr(safe, 0x1b), "key escaped: '%s'", safe);
}

static void test_load_regular_files_only(void)
{
    static strike_file s;
    char err[512], dir[] = "/tmp/test_strike_XXXXXX";
    CHECK(mkdtemp(dir) != NULL, "mkdtemp");
    char fifo[64], big[64], ok[64];
    snprintf(fifo, sizeof fifo, "%s/fifo", dir);
    snprintf(big, sizeof big, "%s/big.json", dir);
    snprintf(ok, sizeof ok, "%s/ok.json", dir);
    /* a FIFO without a writer: refused at once (it blocked forever before) */
    CHECK(mkfifo(fifo, 0600) == 0, "mkfifo");
    time_t t0 = time(NULL);
    CHECK(strike_file_load(fifo, &s, err, sizeof err) == -1 && strstr(err, "file: not a regular file"), "FIFO: %s", err);
    CHECK(time(NULL) - t0 <= 2, "FIFO refused without waiting");
    CHECK(strike_file_load(dir, &s, err, sizeof err) == -1 && strstr(err, "not a regular file"), "directory: %s", err);
    CHECK(strike_file_load("/dev/zero", &s, err, sizeof err) == -1 && strstr(err, "not a regular file"), "device: %s", err);
    FILE *f = fopen(big, "w");
    CHECK(f && fseek(f, STRIKE_FILE_MAX, SEEK_SET) == 0 && fputc(' ', f) != EOF && fclose(f) == 0, "big file");
    CHECK(strike_file_load(big, &s, err, sizeof err) == -1 && strstr(err, "more than the limit"), "oversize: %s", err);
    f = fopen(ok, "w");
    CHECK(f && fputs(good(""), f) >= 0 && fclose(f) == 0, "ok file");
    CHECK(strike_file_load(ok, &s, err, sizeof err) == 0 && s.n_basis == 2, "regular file read: %s", err);
    unlink(fifo); unlink(big); unlink(ok); rmdir(dir);
}

/* The contextual fields: all six or none, the gain n_params x 6 (n_basis 2: 29 rows);
 * the serve estimate file of --serve. */
static void test_contextual(void)
{
    static char extra[8192], g[4096];
    static strike_file s;
    char err[256] = "";
    size_t k = 0;
    for (int i = 0; i < 29 * 6; i++) k += (size_t)snprintf(g + k, sizeof g - k, "%s%g", i ? ", " : "", i == 0 ? 0.25 : 0.0);
    snprintf(extra, sizeof extra, ", \"n_context\": 6, \"context_mean\": [-3, 0, 1.5, 6, 0, 2], "
             "\"context_scale\": [1, 1, 1, 1, 1, 1], \"gain\": [%s], \"estimate_deadline\": 0.3, \"fallback\": 1", g);
    CHECK(parse(good(extra), &s, err, sizeof err) == 0, "contextual file parses: %s", err);
    CHECK(s.n_context == 6 && s.gain[0] == 0.25 && s.context_mean[2] == 1.5 && s.estimate_deadline == 0.3
          && s.fallback == 1, "contextual fields read");
    CHECK(parse(good(""), &s, err, sizeof err) == 0 && s.n_context == 0, "a fixed file has n_context 0");
    refused(good(", \"n_context\": 6"), "context_mean: missing");
    char *p = strstr(extra, "0.25, ");
    memmove(p, p + 6, strlen(p + 6) + 1);   /* one number fewer */
    refused(good(extra), "gain: 173 numbers, expected 174");
    refused(good(", \"n_context\": 3, \"context_mean\": [], \"context_scale\": [], \"gain\": [], "
                 "\"estimate_deadline\": 0.3, \"fallback\": 0"), "n_context: not 6");

    serve_estimate e;
    const char *ok = "{\"t_obs\": 0.05, \"position\": [-2.5, 0.1, 1.5], \"velocity\": [6, 0, 2], \"source\": \"x\"}";
    CHECK(serve_file_parse(ok, strlen(ok), &e, err, sizeof err) == 0 && e.x[0] == -2.5 && e.x[3] == 6.0,
          "serve estimate parses: %s", err);
    static const char *const bad[][2] = {
        { "{\"t_obs\": 0.05, \"position\": [1, 2], \"velocity\": [6, 0, 2]}", "position: 2 numbers, expected 3" },
        { "{\"t_obs\": -1, \"position\": [1, 2, 3], \"velocity\": [6, 0, 2]}", "t_obs: " },
        { "{\"position\": [1, 2, 3], \"velocity\": [6, 0, 2]}", "t_obs: missing" },
        { "{\"t_obs\": 0, \"position\": [1, 2, 3], \"velocity\": [6, 0, 2], \"v\": 1}", "v: unknown key" },
        { "{\"t_obs\": 0, \"position\": [1, 2, 3], \"velocity\": [6, 0, 2],", "not valid JSON" },
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        err[0] = '\0';
        int rc = serve_file_parse(bad[i][0], strlen(bad[i][0]), &e, err, sizeof err);
        CHECK(rc == -1 && strstr(err, bad[i][1]), "serve estimate refused with '%s', got '%s'", bad[i][1], err);
    }
}

static void test_hash_vectors(void)
{
    /* Pinned with learner.wam.config.config_hash (tests/learner/test_config_hash.py). */
    config_hash c;
    char hex[CONFIG_HASH_HEX_LEN];
    config_hash_init(&c);
    config_hash_part(&c, "robot", "a", 1);
    config_hash_part(&c, "tool", NULL, 0);
    config_hash_part(&c, "task", "xyz", 3);
    config_hash_hex(&c, hex);
    CHECK(strcmp(hex, "2927d99eaa093450") == 0, "parts vector: %s", hex);
    config_hash_init(&c);
    config_hash_part(&c, "robot", "", 0);
    config_hash_part(&c, "tool", "", 0);
    config_hash_part(&c, "task", "", 0);
    config_hash_hex(&c, hex);
    CHECK(strcmp(hex, "e66ac08e092f06cc") == 0, "empty vector: %s", hex);
    char err[256];
    CHECK(config_hash_files("/nonexistent/robot.toml", "none", "x", hex, err, sizeof err) == -1
          && strstr(err, "/nonexistent/robot.toml: cannot open"), "missing file named: %s", err);
}

int main(void)
{
    test_valid();
    test_fields();
    test_grammar();
    test_utf8_and_terminal_text();
    test_load_regular_files_only();
    test_contextual();
    test_hash_vectors();
    return check_summary("test_strike_file");
}
