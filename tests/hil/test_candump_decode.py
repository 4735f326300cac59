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


TORQUES = [100, -200, 8191, -8191]


def _packed(vals: list[int]) -> bytes:
    w = 0xAA << 56
    for shift, v in zip((42, 28, 14, 0), vals):
        w |= (v & 0x3FFF) << shift
    return w.to_bytes(8, "big")


def _cycle_recs(t0_us: int) -> list[cd.Rec]:
    t = lambda us: (t0_us + us) / 1e6  # noqa: E731 - whole microseconds, as candump prints them
    recs = [cd.Rec(t(0), 0x404, b"\x30")]
    recs += [cd.Rec(t(10 * p), 0x403 | (p << 5), bytes([0x80, 0x00, p])) for p in range(1, 8)]
    recs += [cd.Rec(t(200), 0x401, _packed(TORQUES)), cd.Rec(t(210), 0x402, _packed([1, 2, 3, 0]))]
    return recs


def test_a_capture_written_by_python_can_reads_back_as_cycles(tmp_path):
    recs = _cycle_recs(1700000000_000000) + _cycle_recs(1700000000_002000)
    path = tmp_path / "capture.log"
    cd.write(path, recs)
    text = path.read_text()
    assert text.splitlines()[0].startswith("(1700000000.000000) vcan0 404#30")
    back = cd.read(path)
    assert back == recs
    pre, cycles = cd.cycles(back)
    assert not pre and len(cycles) == 2
    assert [cd.check_cycle(c) for c in cycles] == [[], []]
    assert [cd.position(r.data) for r in cycles[0].replies()] == list(range(1, 8))
    assert cd.torques(cycles[0].torque_frames()[0].data) == (0x2A, TORQUES)
    bad = [r if r.can_id != 0x401 else cd.Rec(r.t, r.can_id, _packed([0, 0, 0, -8192])) for r in recs[:10]]
    cd.write(path, bad)
    assert cd.check_cycle(cd.cycles(cd.read(path))[1][0]) == ["cycle 1: torque value out of range [0, 0, 0, -8192]"]


def test_error_frames_keep_their_class_and_unreadable_lines_are_skipped():
    text = "\n".join([
        "(1700000000.000100) vcan0 404#30",
        "(1700000000.000200) vcan0 20000040#0000000000000000",   # bus-off, as candump prints it
        "(1700000000.000300) vcan0 200000C0#0000000000000000",   # a bus error (the bit python-can keeps)
        "(1700000000.00",                                        # a line cut by the end of the capture
        "(1700000000.000400) vcan0 423#800002 R",
    ])
    msgs, bad = cd.messages(text)
    assert len(msgs) == 4 and bad == 1
    recs = cd.parse(text)
    assert [r.is_error for r in recs] == [False, True, True, False]
    assert recs[1].can_id == cd.ERR_FLAG | 0x40 and recs[2].can_id & cd.ERR_BUSERROR
    pre, cycles = cd.cycles(recs)
    assert cd.position(cycles[0].replies()[0].data) == 2
    # an error frame is not an unexpected frame of the cycle; a stray 11-bit frame is
    errs = cd.check_cycle(cycles[0])
    assert not any("unexpected" in e for e in errs)
    stray = cd.parse(text + "\n(1700000000.000500) vcan0 123#00")
    assert any("unexpected frame 123#00" in e for e in cd.check_cycle(cd.cycles(stray)[1][0]))
