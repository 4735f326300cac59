/* test_toml.c - the TOML-subset reader: accepted syntax, typed getters, and
 * error messages that name file:line and the key for bad input. */
#include "check.h"
#include "toml_lite.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *GOOD =
    "# leading comment\n"
    "top = 1\n"
    "\n"
    "[alpha]\n"
    "x = 1.5          # trailing comment\n"
    "n = -42\n"
    "big = 1_000\n"
    "e = 6.25e-3\n"
    "plus = +2.0E+2\n"
    "s = \"hello \\\"world\\\"\\n\"\n"
    "lit = 'C:\\path'\n"
    "on = true\n"
    "off = false\n"
    "v = [1, 2.5, -3e1]\n"
    "empty = []\n"
    "mixed = [\"a\", \"b\"]\n"
    "m = [\n"
    "  [1, 2, 3],   # row 0\n"
    "  # a comment line inside\n"
    "  [4, 5, 6],\n"
    "]\n"
    "[beta.gamma]\n"
    "key-with-dash = 3\r\n"
    "\tindented = 4\n";

static void test_good(void)
{
    char err[256] = "";
    toml_doc *d = toml_parse_string(GOOD, "good.toml", err, sizeof err);
    CHECK(d != NULL, "parse good: %s", err);
    if (!d) return;
    double x = 0, v[3], m[6];
    int n = 0, b = 0;
    char s[64];
    CHECK(toml_get_int(d, "", "top", &n, err, sizeof err) == 0 && n == 1, "root key");
    CHECK(toml_get_number(d, "alpha", "x", &x, err, sizeof err) == 0 && x == 1.5, "float");
    CHECK(toml_get_int(d, "alpha", "n", &n, err, sizeof err) == 0 && n == -42, "negative int");
    CHECK(toml_get_int(d, "alpha", "big", &n, err, sizeof err) == 0 && n == 1000, "underscore int");
    CHECK(toml_get_number(d, "alpha", "e", &x, err, sizeof err) == 0 && x == 6.25e-3, "exponent");
    CHECK(toml_get_number(d, "alpha", "plus", &x, err, sizeof err) == 0 && x == 200.0, "explicit +");
    CHECK(toml_get_number(d, "alpha", "n", &x, err, sizeof err) == 0 && x == -42, "int as number");
    CHECK(toml_get_string(d, "alpha", "s", s, sizeof s, err, sizeof err) == 0 &&
          !strcmp(s, "hello \"world\"\n"), "basic string with escapes: %s", s);
    CHECK(toml_get_string(d, "alpha", "lit", s, sizeof s, err, sizeof err) == 0 &&
          !strcmp(s, "C:\\path"), "literal string");
    CHECK(toml_get_bool(d, "alpha", "on", &b, err, sizeof err) == 0 && b == 1, "true");
    CHECK(toml_get_bool(d, "alpha", "off", &b, err, sizeof err) == 0 && b == 0, "false");
    CHECK(toml_get_vec(d, "alpha", "v", v, 3, err, sizeof err) == 0 && v[2] == -30.0, "vector");
    CHECK(toml_get_mat(d, "alpha", "m", m, 2, 3, err, sizeof err) == 0 && m[0] == 1 && m[5] == 6,
          "multi-line matrix with comments and trailing comma: %s", err);
    const toml_value *e = toml_get(d, "alpha", "empty");
    CHECK(e && e->type == TOML_ARRAY && e->n_items == 0, "empty array");
    const toml_value *mx = toml_get(d, "alpha", "mixed");
    CHECK(mx && mx->n_items == 2 && mx->items[1].type == TOML_STRING, "array of strings");
    CHECK(toml_get_int(d, "beta.gamma", "key-with-dash", &n, err, sizeof err) == 0 && n == 3,
          "dotted table name, dashed key, CRLF");
    CHECK(toml_get_int(d, "beta.gamma", "indented", &n, err, sizeof err) == 0 && n == 4, "indented key");
    CHECK(toml_has_table(d, "alpha") && !toml_has_table(d, "nope"), "has_table");

    /* Typed getter errors name file:line, table and key, and what was expected. */
    CHECK(toml_get_number(d, "alpha", "missing", &x, err, sizeof err) == -1 &&
          strstr(err, "good.toml") && strstr(err, "[alpha] missing") && strstr(err, "number"),
          "missing key message: %s", err);
    CHECK(toml_get_number(d, "nope", "k", &x, err, sizeof err) == -1 && strstr(err, "no table [nope]"),
          "missing table message: %s", err);
    CHECK(toml_get_number(d, "alpha", "s", &x, err, sizeof err) == -1 &&
          strstr(err, "good.toml:10:") && strstr(err, "expected a number, got string"),
          "wrong type message: %s", err);
    CHECK(toml_get_int(d, "alpha", "x", &n, err, sizeof err) == -1 && strstr(err, "integer"),
          "float where int expected: %s", err);
    CHECK(toml_get_vec(d, "alpha", "v", v, 2, err, sizeof err) == -1 &&
          strstr(err, "good.toml:14:") && strstr(err, "2 numbers") && strstr(err, "3 elements"),
          "wrong length message: %s", err);
    CHECK(toml_get_vec(d, "alpha", "mixed", v, 2, err, sizeof err) == -1 && strstr(err, "element 0"),
          "wrong element type: %s", err);
    CHECK(toml_get_mat(d, "alpha", "m", m, 3, 2, err, sizeof err) == -1 && strstr(err, "rows"),
          "wrong matrix shape: %s", err);
    CHECK(toml_get_mat(d, "alpha", "v", m, 3, 1, err, sizeof err) == -1 && strstr(err, "row 0"),
          "vector where matrix expected: %s", err);
    CHECK(toml_get_string(d, "alpha", "s", s, 4, err, sizeof err) == -1 && strstr(err, "longer"),
          "string too long: %s", err);
    static const char *const allowed[] = { "x", "n", NULL };
    CHECK(toml_check_keys(d, "alpha", allowed, err, sizeof err) == -1 &&
          strstr(err, "good.toml:7:") && strstr(err, "[alpha] big") && strstr(err, "unknown key"),
          "unknown key message: %s", err);
    static const char *const all_beta[] = { "key-with-dash", "indented", NULL };
    CHECK(toml_check_keys(d, "beta.gamma", all_beta, err, sizeof err) == 0, "check_keys pass");
    toml_free(d);
}

/* Each bad document must fail and the message must name name:line and a hint. */
static void bad(const char *text, int line, const char *hint)
{
    char err[256] = "", want[64];
    toml_doc *d = toml_parse_string(text, "bad.toml", err, sizeof err);
    snprintf(want, sizeof want, "bad.toml:%d:", line);
    CHECK(d == NULL, "accepted bad input: %s", text);
    CHECK(strstr(err, want) != NULL, "message '%s' lacks '%s' (input: %s)", err, want, text);
    CHECK(strstr(err, hint) != NULL, "message '%s' lacks '%s'", err, hint);
    toml_free(d);
}

static void test_bad(void)
{
    bad("x = \n", 1, "missing value");
    bad("[t]\nx = 1\nx = 2\n", 3, "defined twice");
    bad("[t]\n[t]\n", 2, "defined twice");
    bad("x = 1 2\n", 1, "end of line");
    bad("x = [1, 2\n", 2, "unterminated array");
    bad("x = [1 2]\n", 1, "expected ','");
    bad("x = \"abc\n", 1, "unterminated string");
    bad("x = {a = 1}\n", 1, "inline tables");
    bad("[[t]]\n", 1, "arrays of tables");
    bad("a.b = 1\n", 1, "dotted keys");
    bad("\"q\" = 1\n", 1, "quoted");
    bad("x = 1979-05-27\n", 1, "unsupported value");
    bad("x = inf\n", 1, "unsupported value");
    bad("x = nan\n", 1, "unsupported value");
    bad("x = 0x10\n", 1, "unsupported value");
    bad("x = 1.\n", 1, "malformed number");
    bad("x = .5\n", 1, "unsupported value");
    bad("x = 1__0\n", 1, "'_'");
    bad("x = 1e400\n", 1, "out of range");
    bad("x = \"\\q\"\n", 1, "escape");
    bad("x = TRUE\n", 1, "unsupported value");
    bad("\n\n# c\n[t\n", 4, "expected ']'");
    bad("[t]\nx 1\n", 2, "expected '='");
    bad("x = [[[[[[[[[1]]]]]]]]]\n", 1, "nested too deeply");
    bad("x = \"\"\"abc\"\"\"\n", 1, "multi-line strings");
    bad("= 3\n", 1, "expected a key");
}

static void test_file(void)
{
    char err[256];
    toml_doc *d = toml_parse_file("no/such/file.toml", err, sizeof err);
    CHECK(d == NULL && strstr(err, "no/such/file.toml") && strstr(err, "cannot open"),
          "missing file: %s", err);
    char path[] = "/tmp/test_toml_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    if (fd < 0) return;
    FILE *f = fdopen(fd, "w");
    fputs("[a]\nx = 2\ny = oops\n", f);
    fclose(f);
    d = toml_parse_file(path, err, sizeof err);
    char want[64];
    snprintf(want, sizeof want, "%s:3:", path);
    CHECK(d == NULL && strstr(err, want), "file error names file:line: %s", err);
    remove(path);
    toml_free(NULL);
}

int main(void)
{
    test_good();
    test_bad();
    test_file();
    return check_summary("test_toml");
}
