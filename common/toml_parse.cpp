// SPDX-License-Identifier: MIT
// toml_parse.cpp - TOML 1.0 through toml++ into the flat (table, key, value) document of
// toml_config.h. The one C++ file of common/: it parses, copies every value into C
// structs the getters (toml_config.c) own, and reports toml++'s errors as name:line.
#include "toml_doc.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include <toml++/toml.h>

namespace {

struct failure {
    int line;
    std::string what;
};

int line_of(const toml::source_region &r) { return static_cast<int>(r.begin.line); }

char *copy_text(const std::string &s, int line)
{
    if (s.find('\0') != std::string::npos) throw failure{line, "string holds a NUL character"};
    char *out = static_cast<char *>(std::malloc(s.size() + 1));
    if (!out) throw std::bad_alloc();
    std::memcpy(out, s.c_str(), s.size() + 1);
    return out;
}

// The ISO 8601 text Python's datetime.isoformat() gives for the same value (microseconds,
// shown when not zero; a UTC offset as +00:00), so the parity test can compare them.
std::string iso_date(const toml::date &d)
{
    char b[16];
    std::snprintf(b, sizeof b, "%04u-%02u-%02u", unsigned{d.year}, unsigned{d.month}, unsigned{d.day});
    return b;
}

std::string iso_time(const toml::time &t)
{
    char b[32];
    unsigned us = t.nanosecond / 1000u;
    if (us)
        std::snprintf(b, sizeof b, "%02u:%02u:%02u.%06u", unsigned{t.hour}, unsigned{t.minute},
                      unsigned{t.second}, us);
    else
        std::snprintf(b, sizeof b, "%02u:%02u:%02u", unsigned{t.hour}, unsigned{t.minute},
                      unsigned{t.second});
    return b;
}

std::string iso_date_time(const toml::date_time &dt)
{
    std::string s = iso_date(dt.date) + "T" + iso_time(dt.time);
    if (dt.offset) {
        int m = dt.offset->minutes;
        char b[16];
        std::snprintf(b, sizeof b, "%c%02d:%02d", m < 0 ? '-' : '+', std::abs(m) / 60, std::abs(m) % 60);
        s += b;
    }
    return s;
}

void fill(toml_value *v, const toml::node &n);

void fill_table(toml_value *v, const toml::table &t)
{
    v->type = TOML_TABLE;
    v->n_items = 0;
    if (t.empty()) return;
    v->items = static_cast<toml_value *>(std::calloc(t.size(), sizeof *v->items));
    v->keys = static_cast<char **>(std::calloc(t.size(), sizeof *v->keys));
    if (!v->items || !v->keys) throw std::bad_alloc();
    for (auto &&[k, n] : t) {
        size_t i = v->n_items++;   // counted first, so toml_value_free frees a half-filled item
        v->keys[i] = copy_text(std::string(k.str()), line_of(k.source()));
        fill(&v->items[i], n);
    }
}

void fill(toml_value *v, const toml::node &n)
{
    v->line = line_of(n.source());
    if (auto i = n.as_integer()) {
        v->type = TOML_NUMBER;
        v->is_integer = 1;
        v->integer = i->get();
        v->number = static_cast<double>(i->get());
    } else if (auto f = n.as_floating_point()) {
        v->type = TOML_NUMBER;
        v->number = f->get();
    } else if (auto b = n.as_boolean()) {
        v->type = TOML_BOOL;
        v->boolean = b->get();
    } else if (auto s = n.as_string()) {
        v->type = TOML_STRING;
        v->string = copy_text(s->get(), v->line);
    } else if (auto d = n.as_date()) {
        v->type = TOML_DATETIME;
        v->string = copy_text(iso_date(d->get()), v->line);
    } else if (auto t = n.as_time()) {
        v->type = TOML_DATETIME;
        v->string = copy_text(iso_time(t->get()), v->line);
    } else if (auto dt = n.as_date_time()) {
        v->type = TOML_DATETIME;
        v->string = copy_text(iso_date_time(dt->get()), v->line);
    } else if (auto a = n.as_array()) {
        v->type = TOML_ARRAY;
        if (a->empty()) return;
        v->items = static_cast<toml_value *>(std::calloc(a->size(), sizeof *v->items));
        if (!v->items) throw std::bad_alloc();
        for (const toml::node &e : *a) fill(&v->items[v->n_items++], e);
    } else if (auto tb = n.as_table()) {
        fill_table(v, *tb);
    } else {
        throw failure{v->line, "value of an unknown kind"};
    }
}

// One key-value of the flat model, before it is stored in file order.
struct leaf {
    std::string table, key;
    const toml::node *node;
    toml::source_position at;
};

void flatten(toml_doc *doc, const toml::table &t, const std::string &path, std::vector<leaf> &out)
{
    if (!path.empty() && toml_doc_add_table(doc, path.c_str(), line_of(t.source())))
        throw std::bad_alloc();
    for (auto &&[k, n] : t) {
        std::string key(k.str());
        if (key.find('\0') != std::string::npos) throw failure{line_of(k.source()), "key holds a NUL character"};
        if (auto sub = n.as_table())
            flatten(doc, *sub, path.empty() ? key : path + "." + key, out);
        else
            out.push_back({path, key, &n, k.source().begin});
    }
}

void build(toml_doc *doc, const toml::table &root)
{
    std::vector<leaf> leaves;
    flatten(doc, root, "", leaves);
    // toml++'s tables are maps ordered by key; the document's order is where each key stands.
    std::stable_sort(leaves.begin(), leaves.end(), [](const leaf &a, const leaf &b) {
        return a.at.line != b.at.line ? a.at.line < b.at.line : a.at.column < b.at.column;
    });
    for (const leaf &l : leaves) {
        int dup = 0;
        toml_value *v = toml_doc_add_entry(doc, l.table.c_str(), l.key.c_str(), &dup);
        if (!v && dup)
            throw failure{static_cast<int>(l.at.line), "key '" + l.key + "' of table '" + l.table +
                          "' is also reached through a quoted name with dots; rename one"};
        if (!v) throw std::bad_alloc();
        fill(v, *l.node);
    }
}

void say(char *err, size_t errlen, const char *name, int line, const std::string &what)
{
    if (!err || !errlen) return;
    if (line > 0) std::snprintf(err, errlen, "%s:%d: %s", name, line, what.c_str());
    else std::snprintf(err, errlen, "%s: %s", name, what.c_str());
}

}  // namespace

extern "C" toml_doc *toml_parse_string(const char *text, const char *name, char *err, size_t errlen)
{
    if (err && errlen) err[0] = '\0';
    toml_doc *doc = toml_doc_new(name);
    if (!doc) {
        say(err, errlen, name ? name : "<string>", 0, "out of memory");
        return nullptr;
    }
    const char *shown = toml_name(doc);
    try {
        toml::table root = toml::parse(std::string_view(text ? text : ""), std::string_view(shown));
        build(doc, root);
        return doc;
    } catch (const toml::parse_error &e) {
        say(err, errlen, shown, line_of(e.source()), std::string(e.description()));
    } catch (const failure &f) {
        say(err, errlen, shown, f.line, f.what);
    } catch (const std::bad_alloc &) {
        say(err, errlen, shown, 0, "out of memory");
    } catch (const std::exception &e) {
        say(err, errlen, shown, 0, e.what());
    }
    toml_free(doc);
    return nullptr;
}
