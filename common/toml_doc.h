/* SPDX-License-Identifier: MIT */
/* toml_doc.h - the storage of a parsed config document, shared by the parser
 * (toml_parse.cpp, which fills it from toml++) and the getters (toml_config.c).
 * Not for loaders: they use toml_config.h. */
#ifndef TOML_DOC_H
#define TOML_DOC_H

#include "toml_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* An empty document named name (for messages); NULL when out of memory. */
toml_doc *toml_doc_new(const char *name);

/* Record that [table] exists (defined at line; 0 if implicit). 0, or -1 when out of memory. */
int toml_doc_add_table(toml_doc *doc, const char *table, int line);

/* A new entry (table, key) whose value the caller fills (zeroed, owned by the doc and
 * freed by toml_free with toml_value_free). NULL when out of memory, or when the flat
 * name is already taken (e.g. ["a.b"] x and [a.b] x, distinct in TOML, one name here):
 * then *dup is set to 1. */
toml_value *toml_doc_add_entry(toml_doc *doc, const char *table, const char *key, int *dup);

/* Free what a value owns (strings, items, keys) and zero it. */
void toml_value_free(toml_value *v);

#ifdef __cplusplus
}
#endif

#endif /* TOML_DOC_H */
