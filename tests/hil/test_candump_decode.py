"""The test-side candump decoder: records come back in timestamp order."""

from can_mock import candump as cd


def test_parse_sorts_by_timestamp_and_keeps_ties_in_order():
    text = "\n".join([
        "(1700000000.000300) vcan0 423#800002",
        "(1700000000.000100) vcan0 404#30",
        "(1700000000.000300) vcan0 443#800003",
        "(1700000000.000200) vcan0 4E3#800001",
        "not a candump line",
    ])
    recs = cd.parse(text)
    assert [r.t for r in recs] == sorted(r.t for r in recs)
    assert [r.can_id for r in recs] == [0x404, 0x4E3, 0x423, 0x443]
    pre, cycles = cd.cycles(recs)
    assert not pre and len(cycles) == 1 and len(cycles[0].replies()) == 3


def _cycle(lines):
    t = 1700000000.0
    text = "\n".join(f"({t + i * 1e-4:.6f}) vcan0 {ln}" for i, ln in enumerate(lines))
    _, cycles = cd.cycles(cd.parse(text))
    return cycles[0]


REPLIES = [f"{0x403 | n << 5:03X}#800002" for n in range(1, 8)]


def test_lockstep_sync_in_place_and_out_of_place():
    good = _cycle(["404#30", "00A#05", *REPLIES, "546#85000200", "401#AA00000000000000", "402#AA00000000000000"])
    assert cd.sync_problem(good) == "" and cd.check_cycle(good) == []
    early = _cycle(["404#30", "00A#05", *REPLIES[:3], "546#85000200", *REPLIES[3:]])
    assert "before a position reply" in cd.sync_problem(early)
    assert "0 sync GET" in cd.sync_problem(_cycle(["404#30", *REPLIES]))
    # a safety poll (MODE, 08) is not a sync
    assert "0 sync GET" in cd.sync_problem(_cycle(["404#30", *REPLIES, "00A#08", "546#88000200"]))
