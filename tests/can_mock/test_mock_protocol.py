"""Codec vectors from the protocol worked examples (docs/references.md) and round trips."""

import pytest

from can_mock import protocol as pr


@pytest.mark.parametrize("counts,hexstr", [
    (-2, "BFFFFE"), (2, "800002"), (2097151, "9FFFFF"), (-2097152, "A00000"), (0, "800000"),
])
def test_position_vectors(counts, hexstr):
    assert pr.encode_position(counts) == bytes.fromhex(hexstr)
    assert pr.decode_position(bytes.fromhex(hexstr)) == (counts, None)


def test_position_ignores_top_bits_and_rejects_bad_dlc():
    assert pr.decode_position(bytes.fromhex("3FFFFE")) == (-2, None)   # bit 7 clear (manual form)
    assert pr.decode_position(bytes.fromhex("FFFFFE")) == (-2, None)   # bit 6 set too
    assert pr.decode_position(b"\x80\x00") is None
    assert pr.decode_position(pr.encode_position(5, -7)) == (5, -7)
    with pytest.raises(ValueError):
        pr.encode_position(2097152)


def test_torque_vector():
    data = pr.encode_torques([100, -100, 8191, -8191])
    assert data == bytes.fromhex("AA0193F9C7FFE001")
    assert pr.decode_torques(data) == (42, [100, -100, 8191, -8191])


def test_torque_wrist_frame_pads_fourth_slot():
    data = pr.encode_torques([1, -1, 0])
    assert len(data) == 8 and data[0] == 0xAA
    assert pr.decode_torques(data) == (42, [1, -1, 0, 0])
    assert pr.decode_torques(b"\x2a" + bytes(7)) is None


def test_saturate_floor():
    assert pr.saturate_torque(1e6) == 8191
    assert pr.saturate_torque(-1e6) == -8191
    assert pr.saturate_torque(-0.5) == -1
    assert pr.saturate_torque(2.9) == 2


def test_set_get_vectors():
    assert pr.encode_set(pr.MODE, 2) == bytes.fromhex("88000200")
    assert pr.encode_set(pr.STAT, 2) == bytes.fromhex("85000200")
    assert pr.encode_get(pr.P) == b"\x30"
    assert pr.decode_get(b"\x30") == 48
    assert pr.decode_get(b"\xb0") is None
    assert pr.decode_set(bytes.fromhex("88000200")) == (8, 2)
    assert pr.decode_set(pr.encode_set(pr.P, -5, wide=True)) == (48, -5)
    assert pr.decode_set(bytes.fromhex("88010200")) is None      # byte 1 must be 0
    assert pr.decode_set(bytes.fromhex("880002")) is None        # DLC 3
    assert pr.decode_set(bytes.fromhex("08000200")) is None      # bit 7 clear


def test_ids():
    assert pr.group_id(pr.HOST_ID, pr.GRP_WAM) == 0x404
    assert [pr.position_reply_id(n) for n in pr.WAM_IDS] == [0x423, 0x443, 0x463, 0x483, 0x4A3, 0x4C3, 0x4E3]
    assert pr.property_reply_id(5) == 0x4A6
    assert pr.property_reply_id(pr.SAFETY_ID) == 0x546
    assert pr.group_id(pr.SAFETY_ID, 0) == 0x540
    assert pr.node_id(0, 3) == 0x003 and pr.node_id(0, pr.SAFETY_ID) == 0x00A
    assert pr.split_id(0x4A3) == pr.CanIdent(True, 5, 3)
    assert pr.split_id(0x00A) == pr.CanIdent(False, 0, 10)


def test_pen_roundtrip():
    p = pr.Pendant(button=pr.PEN_BUTTON_IDLE, idle_light=True, display="1", torque=pr.PEN_FAULT)
    w = pr.encode_pen(p)
    assert (w >> 26) & 3 == 0b10 and (w >> 24) & 1 == 1 and (w >> 16) & 0xFF == 0x06
    assert (w >> 3) & 7 == 4 and w & 7 == 1
    assert pr.decode_pen(w) == p


def test_compact_notation_and_error_frame():
    f = pr.parse_compact("404#30")
    assert f == pr.Frame(0x404, b"\x30") and f.compact() == "404#30"
    e = pr.error_frame(["busoff"])
    assert e.can_id == pr.CAN_ERR_FLAG | pr.CAN_ERR_BUSOFF and e.is_error
    assert e.compact() == "20000040#0000000000000000"
    assert pr.parse_compact(e.compact()) == e
    with pytest.raises(ValueError):
        pr.parse_compact("123#R")
