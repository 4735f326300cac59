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
