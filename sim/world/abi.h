/* SPDX-License-Identifier: MIT */
/* abi.h - the layout of the structs that bindings (ctypes) copy, so that a copy is
 * checked against the C definition when it is loaded, not trusted. */
#ifndef SIM_ABI_H
#define SIM_ABI_H

#include <stddef.h>

/* sizeof the named type ("sim_outcome_t"), or 0 for a type this library does not
 * describe. */
size_t wamsim_sizeof(const char *type);

/* offsetof the named field of the named type, or -1 for an unknown type or field. */
long wamsim_offsetof(const char *type, const char *field);

#endif
