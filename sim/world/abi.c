/* SPDX-License-Identifier: MIT */
/* abi.c - sizes and field offsets of the structs bindings copy. */
#include "world/abi.h"

#include <string.h>

#include "world/sim.h"

typedef struct {
    const char *name;
    size_t      offset;
} abi_field;

#define F(type, f) { #f, offsetof(type, f) }
static const abi_field outcome_fields[] = {
    F(sim_outcome_t, done), F(sim_outcome_t, hit), F(sim_outcome_t, cleared_net),
    F(sim_outcome_t, landed_in), F(sim_outcome_t, returned), F(sim_outcome_t, landing_x),
    F(sim_outcome_t, landing_y), F(sim_outcome_t, net_clearance),
    F(sim_outcome_t, min_racket_distance), F(sim_outcome_t, hit_time), F(sim_outcome_t, reward),
    F(sim_outcome_t, impact_speed),
};
#undef F

static const struct {
    const char      *name;
    size_t           size;
    const abi_field *fields;
    size_t           n_fields;
} types[] = {
    { "sim_outcome_t", sizeof(sim_outcome_t), outcome_fields,
      sizeof outcome_fields / sizeof outcome_fields[0] },
};

static int find_type(const char *type)
{
    if (!type) return -1;
    for (size_t i = 0; i < sizeof types / sizeof types[0]; i++)
        if (strcmp(types[i].name, type) == 0) return (int)i;
    return -1;
}

size_t wamsim_sizeof(const char *type)
{
    int t = find_type(type);
    return t < 0 ? 0 : types[t].size;
}

long wamsim_offsetof(const char *type, const char *field)
{
    int t = find_type(type);
    if (t < 0 || !field) return -1;
    for (size_t i = 0; i < types[t].n_fields; i++)
        if (strcmp(types[t].fields[i].name, field) == 0) return (long)types[t].fields[i].offset;
    return -1;
}
