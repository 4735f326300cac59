/* SPDX-License-Identifier: MIT */
/* toml_doc.c - the storage of a parsed config document (toml_doc.h): filled by the
 * parser (toml_parse.cpp), read by the getters (toml_config.c) and the loaders. */
#include "toml_doc.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    char *table;
    char *key;
    toml_value value;
    int  read;                 /* looked up by toml_get (a loader used it) */
} toml_entry;

typedef struct {
    char *name;
    int  line;
} toml_table;

struct toml_doc {
    char name[256];
    toml_entry *entries;
    size_t n_entries, cap_entries;
    toml_table *tables;
    size_t n_tables, cap_tables;
};

void toml_value_free(toml_value *v)
{
    if (!v) return;
    free(v->string);
    for (size_t i = 0; i < v->n_items; i++) {
        toml_value_free(&v->items[i]);
        if (v->keys) free(v->keys[i]);
    }
    free(v->items);
    free(v->keys);
    memset(v, 0, sizeof *v);
}

void toml_free(toml_doc *doc)
{
    if (!doc) return;
    for (size_t i = 0; i < doc->n_entries; i++) {
        toml_value_free(&doc->entries[i].value);
        free(doc->entries[i].table);
        free(doc->entries[i].key);
    }
    for (size_t i = 0; i < doc->n_tables; i++) free(doc->tables[i].name);
    free(doc->entries);
    free(doc->tables);
    free(doc);
}

toml_doc *toml_doc_new(const char *name)
{
    toml_doc *d = calloc(1, sizeof *d);
    if (d) snprintf(d->name, sizeof d->name, "%s", name ? name : "<string>");
    return d;
}

static toml_entry *find_entry(const toml_doc *d, const char *table, const char *key)
{
    for (size_t i = 0; i < d->n_entries; i++)
        if (!strcmp(d->entries[i].table, table) && !strcmp(d->entries[i].key, key))
            return &d->entries[i];
    return NULL;
}

int toml_doc_add_table(toml_doc *d, const char *table, int line)
{
    if (toml_has_table(d, table)) return 0;
    if (d->n_tables == d->cap_tables) {
        size_t nc = d->cap_tables ? d->cap_tables * 2 : 16;
        toml_table *nt = realloc(d->tables, nc * sizeof *nt);
        if (!nt) return -1;
        d->tables = nt;
        d->cap_tables = nc;
    }
    char *name = strdup(table);
    if (!name) return -1;
    d->tables[d->n_tables].name = name;
    d->tables[d->n_tables].line = line;
    d->n_tables++;
    return 0;
}

toml_value *toml_doc_add_entry(toml_doc *d, const char *table, const char *key, int *dup)
{
    *dup = find_entry(d, table, key) != NULL;
    if (*dup) return NULL;
    if (d->n_entries == d->cap_entries) {
        size_t nc = d->cap_entries ? d->cap_entries * 2 : 64;
        toml_entry *ne = realloc(d->entries, nc * sizeof *ne);
        if (!ne) return NULL;
        d->entries = ne;
        d->cap_entries = nc;
    }
    toml_entry *e = &d->entries[d->n_entries];
    memset(e, 0, sizeof *e);
    e->table = strdup(table);
    e->key = strdup(key);
    if (!e->table || !e->key) {
        free(e->table);
        free(e->key);
        return NULL;
    }
    d->n_entries++;
    return &e->value;
}

const char *toml_name(const toml_doc *doc) { return doc ? doc->name : ""; }

int toml_has_table(const toml_doc *doc, const char *table)
{
    for (size_t i = 0; i < doc->n_tables; i++)
        if (!strcmp(doc->tables[i].name, table)) return 1;
    return 0;
}

const toml_value *toml_get(const toml_doc *doc, const char *table, const char *key)
{
    /* The entries are the doc's own storage, not const: marking one as read is
     * bookkeeping (toml_entry_at), not a change of the document. */
    toml_entry *e = find_entry(doc, table, key);
    if (!e) return NULL;
    e->read = 1;
    return &e->value;
}

size_t toml_n_entries(const toml_doc *doc) { return doc ? doc->n_entries : 0; }

const toml_value *toml_entry_at(const toml_doc *doc, size_t i, const char **table,
                                const char **key, int *was_read)
{
    if (!doc || i >= doc->n_entries) return NULL;
    const toml_entry *e = &doc->entries[i];
    if (table) *table = e->table;
    if (key) *key = e->key;
    if (was_read) *was_read = e->read;
    return &e->value;
}
