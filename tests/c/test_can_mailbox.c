/* test_can_mailbox.c - property replies are routed by node: another node's reply is
 * kept for it (not skipped), oldest-first per node and per property, bounded, and
 * only property replies are routed. */
#include <string.h>

#include "hw/can/bus/can_mailbox.h"
#include "check.h"
#include "hw/can/bus/wam_can.h"

static struct can_frame reply(int node, int prop, int32_t v)
{
    struct can_frame f;
    wam_can_encode_set(&f, wam_can_id_reply(node, WAM_CAN_GRP_PROPERTY), prop, v, 4);
    return f;
}

int main(void)
{
    static can_mailbox m;
    can_mbox_init(&m);
    int32_t v = 0;

    /* Interleaved replies of three nodes: each goes to its own box. */
    struct can_frame f = reply(3, WAM_PROP_STAT, 2);
    CHECK(can_mbox_route(&m, &f) == 1, "a puck's property reply is routed");
    f = reply(10, WAM_PROP_STAT, 2);
    can_mbox_route(&m, &f);
    f = reply(3, WAM_PROP_VERS, 190);
    can_mbox_route(&m, &f);
    f = reply(5, WAM_PROP_STAT, 0);
    can_mbox_route(&m, &f);
    CHECK(m.routed == 4, "4 routed");
    CHECK(can_mbox_take(&m, 10, WAM_PROP_STAT, &v) == 0 && v == 2, "the safety board's STAT kept for it");
    CHECK(can_mbox_take(&m, 10, WAM_PROP_STAT, &v) == -1, "taken once");
    CHECK(can_mbox_take(&m, 3, WAM_PROP_VERS, &v) == 0 && v == 190, "node 3's VERS behind its STAT");
    CHECK(can_mbox_take(&m, 3, WAM_PROP_STAT, &v) == 0 && v == 2, "node 3's STAT");
    CHECK(can_mbox_take(&m, 4, WAM_PROP_STAT, &v) == -1, "nothing from node 4");
    CHECK(can_mbox_take(&m, 99, WAM_PROP_STAT, &v) == -1 && can_mbox_take(&m, -1, 0, &v) == -1,
          "out-of-range nodes have no box");

    /* Oldest first; a full box drops its oldest and counts it. */
    for (int i = 0; i < CAN_MBOX_DEPTH + 2; i++) {
        f = reply(7, WAM_PROP_STAT, i);
        can_mbox_route(&m, &f);
    }
    CHECK(m.overflowed == 2, "2 pushed out, got %ld", m.overflowed);
    CHECK(can_mbox_take(&m, 7, WAM_PROP_STAT, &v) == 0 && v == 2, "oldest kept is the third (%d)", v);

    /* Discard: stale replies before a new request. */
    can_mbox_discard(&m, 7, WAM_PROP_STAT);
    CHECK(can_mbox_take(&m, 7, WAM_PROP_STAT, &v) == -1 && m.discarded == 3, "node 7's STATs discarded");
    CHECK(can_mbox_take(&m, 5, WAM_PROP_STAT, &v) == 0 && v == 0, "node 5 untouched by node 7's discard");
    f = reply(1, WAM_PROP_STAT, 2);
    can_mbox_route(&m, &f);
    f = reply(2, WAM_PROP_VERS, 1);
    can_mbox_route(&m, &f);
    can_mbox_discard(&m, -1, -1);
    CHECK(can_mbox_take(&m, 1, WAM_PROP_STAT, &v) == -1 && can_mbox_take(&m, 2, WAM_PROP_VERS, &v) == -1,
          "discard all empties every box");

    /* Not property replies: positions, a GET request, the 0x540 broadcast, malformed. */
    struct can_frame pos = { .can_id = wam_can_id_reply(2, WAM_CAN_GRP_POSITION), .len = 3 };
    CHECK(can_mbox_route(&m, &pos) == 0, "a position reply is not routed");
    struct can_frame get;
    wam_can_encode_get(&get, wam_can_id_node(4), WAM_PROP_STAT);
    CHECK(can_mbox_route(&m, &get) == 0, "a request is not a reply");
    struct can_frame bc;
    wam_can_encode_set(&bc, wam_can_id_reply(10, 0), 8, 0, 2);
    CHECK(can_mbox_route(&m, &bc) == 0, "the safety board's group-0 frame is not a reply");
    f = reply(6, WAM_PROP_STAT, 2);
    f.len = 3;
    CHECK(can_mbox_route(&m, &f) == 0, "a reply with a bad length is not routed");
    return check_summary("test_can_mailbox");
}
