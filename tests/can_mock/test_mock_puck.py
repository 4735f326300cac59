"""Motor puck behaviour: frame in -> frames out."""

import math

from can_mock import protocol as pr
from can_mock.puck import PuckState, handle

F = pr.Frame
GET_P = F(0x404, b"\x30")


def test_reset_puck_answers_only_stat_and_vers_and_wakes():
    p = PuckState.wam(3, awake=False)
    assert handle(p, GET_P) == []
    assert handle(p, F(0x003, pr.encode_get(pr.MODE))) == []
    (r,) = handle(p, F(0x003, pr.encode_get(pr.STAT)))
    assert r == F(0x466, pr.encode_set(pr.STAT, pr.STAT_RESET))
    (r,) = handle(p, F(0x003, pr.encode_get(pr.VERS)))
    assert pr.decode_set(r.data) == (pr.VERS, 175)
    assert handle(p, F(0x003, pr.encode_set(pr.STAT, 2))) == []
    assert p.stat == pr.STAT_READY
    assert len(handle(p, GET_P)) == 1


def test_position_reply_layout():
    p = PuckState.wam(5)
    p.motor_angle = -2 * 2 * math.pi / 4096          # -2 counts
    (r,) = handle(p, GET_P)
    assert r.can_id == 0x4A3 and r.data == bytes.fromhex("BFFFFE")
    # directed GET P also answers on group 3
    (r,) = handle(p, F(0x005, b"\x30"))
    assert r.can_id == 0x4A3


def test_groups_and_addressing():
    p1, p5 = PuckState.wam(1), PuckState.wam(5)
    assert p1.groups() == (0, 1, 4) and p5.groups() == (0, 2, 4)
    assert p1.pidx == 1 and p5.pidx == 1 and PuckState.wam(7).pidx == 3
    assert handle(p1, F(0x002, b"\x30")) == []           # other puck's id
    assert handle(p1, F(0x405, b"\x30")) == []           # group 5: not a member
    assert handle(p1, F(0x423, pr.encode_position(7))) == []  # another reply on group 3
    handle(p1, F(0x001, pr.encode_set(pr.GRPC, 0)))      # leave group 4
    assert handle(p1, GET_P) == []


def test_property_get_set():
    p = PuckState.wam(2, cts=4096, ipnm=2562)
    (r,) = handle(p, F(0x002, pr.encode_get(pr.CTS)))
    assert r.can_id == 0x446 and r.dlc == 6 and pr.decode_set(r.data) == (pr.CTS, 4096)
    (r,) = handle(p, F(0x002, pr.encode_get(pr.IPNM)))
    assert r.dlc == 4 and pr.decode_set(r.data) == (pr.IPNM, 2562)
    assert handle(p, F(0x002, pr.encode_set(pr.MODE, 2))) == []   # SET: no reply
    assert p.mode == pr.MODE_TORQUE
    (r,) = handle(p, F(0x002, pr.encode_get(pr.MODE)))
    assert pr.decode_set(r.data) == (pr.MODE, 2)
    (r,) = handle(p, F(0x002, pr.encode_get(99)))         # unknown reads 0
    assert pr.decode_set(r.data) == (99, 0)


def test_set_p_defines_position():
    p = PuckState.wam(4)
    p.motor_angle = 1.0
    handle(p, F(0x004, pr.encode_set(pr.P, -12345, wide=True)))
    (r,) = handle(p, GET_P)
    assert pr.decode_position(r.data) == (-12345, None)
    p.motor_angle += 2 * math.pi            # one motor rev later
    (r,) = handle(p, GET_P)
    assert pr.decode_position(r.data)[0] == -12345 + 4096


def test_packed_torque_by_pidx_only_in_torque_mode():
    pucks = [PuckState.wam(n) for n in pr.WAM_IDS]
    lower = F(0x401, pr.encode_torques([100, -100, 8191, -8191]))
    upper = F(0x402, pr.encode_torques([11, 22, 33]))
    for p in pucks:
        assert handle(p, lower) == [] and handle(p, upper) == []
    assert [p.applied_current() for p in pucks] == [0] * 7      # MODE 0: ignored
    for p in pucks:
        handle(p, F(0x540, pr.encode_set(pr.MODE, 2)))           # safety broadcast
        handle(p, lower)
        handle(p, upper)
    assert [p.applied_current() for p in pucks] == [100, -100, 8191, -8191, 11, 22, 33]
    handle(pucks[0], F(0x001, pr.encode_set(pr.MT, 50)))
    handle(pucks[0], lower)
    assert pucks[0].applied_current() == 50
    handle(pucks[0], F(0x404, pr.encode_set(pr.MODE, 0)))
    assert pucks[0].applied_current() == 0
    handle(pucks[0], lower)
    assert pucks[0].applied_current() == 0


def test_error_frames_ignored():
    p = PuckState.wam(1)
    assert handle(p, pr.error_frame(["busoff"])) == []
