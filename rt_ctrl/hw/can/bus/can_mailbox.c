/* SPDX-License-Identifier: MIT */
/* can_mailbox.c - per-node boxes of property replies. */
#include "hw/can/bus/can_mailbox.h"

#include <string.h>

#include "hw/can/bus/wam_can.h"

void can_mbox_init(can_mailbox *m) { memset(m, 0, sizeof *m); }

int can_mbox_route(can_mailbox *m, const struct can_frame *f)
{
    wam_can_id_fields id;
    int prop;
    int32_t v;
    if (wam_can_id_parse(f->can_id, &id) != 0 || !id.is_group || id.to != WAM_CAN_GRP_PROPERTY
        || wam_can_parse_property(f, -1, &prop, &v) != 0)
        return 0;
    int k = id.from;
    if (m->n[k] == CAN_MBOX_DEPTH) {
        memmove(&m->q[k][0], &m->q[k][1], sizeof m->q[k][0] * (CAN_MBOX_DEPTH - 1));
        m->n[k]--;
        m->overflowed++;
    }
    m->q[k][m->n[k]++] = (can_mbox_entry){ prop, v };
    m->routed++;
    return 1;
}

static void remove_at(can_mailbox *m, int k, int i)
{
    memmove(&m->q[k][i], &m->q[k][i + 1], sizeof m->q[k][0] * (size_t)(m->n[k] - i - 1));
    m->n[k]--;
}

int can_mbox_take(can_mailbox *m, int node, int prop, int32_t *value)
{
    if (node < 0 || node >= CAN_MBOX_NODES) return -1;
    for (int i = 0; i < m->n[node]; i++)
        if (m->q[node][i].prop == prop) {
            *value = m->q[node][i].value;
            remove_at(m, node, i);
            return 0;
        }
    return -1;
}

void can_mbox_discard(can_mailbox *m, int node, int prop)
{
    for (int k = node < 0 ? 0 : node; k < (node < 0 ? CAN_MBOX_NODES : node + 1) && k < CAN_MBOX_NODES; k++)
        for (int i = m->n[k] - 1; i >= 0; i--)
            if (prop < 0 || m->q[k][i].prop == prop) {
                remove_at(m, k, i);
                m->discarded++;
            }
}
