/* test_toml.c - the config reader (TOML 1.0 through toml++): accepted syntax, typed getters, and
 * error messages that name file:line and the key for bad input. */
#include "check.h"
#include "toml_config.h"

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

/* Documents that are not TOML 1.0: each refused with name:line and toml++'s reason. */
static void test_bad(void)
{
    bad("x = \n", 1, "value");
    bad("[t]\nx = 1\nx = 2\n", 3, "redefine");
    bad("[t]\n[t]\n", 2, "redefine");
    bad("x = 1 2\n", 1, "expected");
    bad("x = [1, 2\n", 1, "end-of-file");
    bad("x = [1 2]\n", 1, "array");
    bad("x = \"abc\n", 1, "string");
    bad("x = {a = 1,}\n", 1, "inline table");
    bad("a = 1\na.b = 2\n", 2, "a");
    bad("x = 1.\n", 1, "floating-point");
    bad("x = .5\n", 1, "floating-point");
    bad("x = 1__0\n", 1, "underscores");
    bad("x = \"\\q\"\n", 1, "escape");
    bad("x = TRUE\n", 1, "boolean");
    bad("\n\n# c\n[t\n", 4, "");
    bad("[t]\nx 1\n", 2, "");
    bad("x = 1979-13-27\n", 1, "date");
    bad("= 3\n", 1, "keys");
}

/* TOML 1.0 beyond what the shipped files use: accepted, flattened to dotted table
 * names, and what no loader can use (inf, nan, dates, tables in arrays) refused by the
 * getters with file:line. */
static const char *FULL =
    "title = \"\"\"two\nlines\"\"\"\n"          /* 1-2 */
    "hex = 0x10\n"                                 /* 3 */
    "big = 9007199254740993\n"                     /* 4 */
    "pos = inf\n"                                  /* 5 */
    "nan_ = nan\n"                                 /* 6 */
    "when = 1979-05-27T07:32:00Z\n"                /* 7 */
    "arm.joint.count = 7\n"                        /* 8 */
    "pt = { x = 1.5, y = { z = 2 } }\n"            /* 9 */
    "[[grid]]\n"                                   /* 10 */
    "gamma = 1\n"                                  /* 11 */
    "[[grid]]\n"                                   /* 12 */
    "gamma = 2\n"                                  /* 13 */
    "[\"quoted key\"]\n"                            /* 14 */
    "v = [1, inf]\n";                              /* 15 */

static void test_full(void)
{
    char err[256] = "", s[32];
    int n;
    double x, v[2];
    toml_doc *d = toml_parse_string(FULL, "full.toml", err, sizeof err);
    CHECK(d != NULL, "TOML 1.0 document refused: %s", err);
    if (!d) return;
    CHECK(toml_get_string(d, "", "title", s, sizeof s, err, sizeof err) == 0 && !strcmp(s, "two\nlines"),
          "multi-line string");
    CHECK(toml_get_int(d, "", "hex", &n, err, sizeof err) == 0 && n == 16, "hex integer");
    const toml_value *b = toml_get(d, "", "big");
    CHECK(b && b->is_integer && b->integer == 9007199254740993LL, "64-bit integer kept exactly");
    CHECK(toml_get_int(d, "", "big", &n, err, sizeof err) == -1 && strstr(err, "full.toml:4:") &&
          strstr(err, "32-bit"), "int range: %s", err);
    CHECK(toml_get_number(d, "", "pos", &x, err, sizeof err) == -1 && strstr(err, "full.toml:5:") &&
          strstr(err, "finite"), "inf refused: %s", err);
    CHECK(toml_get_number(d, "", "nan_", &x, err, sizeof err) == -1 && strstr(err, "finite"),
          "nan refused: %s", err);
    const toml_value *w = toml_get(d, "", "when");
    CHECK(w && w->type == TOML_DATETIME && !strcmp(w->string, "1979-05-27T07:32:00+00:00"),
          "date-time as ISO text: %s", w ? w->string : "(none)");
    CHECK(toml_get_number(d, "", "when", &x, err, sizeof err) == -1 && strstr(err, "date-time"),
          "date-time refused as a number: %s", err);
    CHECK(toml_get_int(d, "arm.joint", "count", &n, err, sizeof err) == 0 && n == 7, "dotted key");
    CHECK(toml_has_table(d, "arm") && toml_has_table(d, "arm.joint"), "dotted key tables");
    CHECK(toml_get_number(d, "pt", "x", &x, err, sizeof err) == 0 && x == 1.5, "inline table");
    CHECK(toml_get_int(d, "pt.y", "z", &n, err, sizeof err) == 0 && n == 2, "nested inline table");
    const toml_value *g = toml_get(d, "", "grid");
    CHECK(g && g->type == TOML_ARRAY && g->n_items == 2 && g->items[1].type == TOML_TABLE &&
          g->items[1].n_items == 1 && !strcmp(g->items[1].keys[0], "gamma") &&
          g->items[1].items[0].integer == 2, "array of tables");
    CHECK(toml_get_number(d, "", "grid", &x, err, sizeof err) == -1 && strstr(err, "array"),
          "array of tables refused as a number");
    CHECK(toml_get_vec(d, "quoted key", "v", v, 2, err, sizeof err) == -1 && strstr(err, "full.toml:15:")
          && strstr(err, "element 1"), "inf in a vector refused: %s", err);
    /* File order, whatever order toml++ keeps its tables in. */
    const char *table, *key;
    CHECK(toml_entry_at(d, 0, &table, &key, NULL) && !strcmp(key, "title"), "first entry");
    CHECK(toml_entry_at(d, 6, &table, &key, NULL) && !strcmp(table, "arm.joint") && !strcmp(key, "count"),
          "entries in file order: 6 is [%s] %s", table, key);
    toml_free(d);
    bad("\"a.b\" = { c = 1 }\n[a]\nb.c = 2\n", 3, "quoted name");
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
    test_full();
    test_file();
    return check_summary("test_toml");
}
