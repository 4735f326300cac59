"""Safety board: pendant, torque/velocity/heartbeat faults, MODE broadcasts, PEN."""

import math

from can_mock import protocol as pr
from can_mock import safety as sm
from can_mock.puck import PuckState, handle as puck_handle
from can_mock.arm import RobotConfig
from wampaths import config_file

F = pr.Frame
GET_P = F(0x404, b"\x30")
IDLE_BCAST = F(0x540, bytes.fromhex("88000000"))
ACTIVE_BCAST = F(0x540, bytes.fromhex("88000200"))


def board(**kw):
    kin = RobotConfig.load(config_file("wam7.toml")).kinematics()
    return sm.SafetyState(kin=kin, period=0.002, **kw)


def feed_cycle(b, counts, now=None):
    out = sm.handle(b, GET_P, now)
    for n, c in zip(pr.WAM_IDS, counts):
        out += sm.handle(b, F(pr.position_reply_id(n), pr.encode_position(c)), now)
    return out


def test_pendant_sequence_and_broadcasts():
    b = board(mode=pr.SAFETY_ESTOP)
    assert sm.press_activate(b) == []                 # not from E-stop
    assert sm.press_idle(b) == []                     # E-stop -> idle: pucks already idle
    assert b.mode == pr.SAFETY_IDLE
    assert sm.press_activate(b) == [ACTIVE_BCAST]
    assert b.mode == pr.SAFETY_ACTIVE
    assert sm.press_estop(b) == [IDLE_BCAST]
    assert b.mode == pr.SAFETY_ESTOP and "E-stop" in b.fault_reason


def test_activation_needs_zero_and_host_cannot_raise_mode():
    b = board(zero=0)
    assert sm.press_activate(b) == [] and b.mode == pr.SAFETY_IDLE
    assert sm.handle(b, F(0x00A, pr.encode_set(pr.S_MODE, 2))) == []
    assert b.mode == pr.SAFETY_IDLE
    sm.handle(b, F(0x00A, pr.encode_set(pr.S_ZERO, 1)))
    assert sm.press_activate(b) == [ACTIVE_BCAST]
    assert sm.handle(b, F(0x00A, pr.encode_set(pr.S_MODE, 1))) == [IDLE_BCAST]


def test_get_replies_and_pen():
    b = board()
    (r,) = sm.handle(b, F(0x00A, pr.encode_get(pr.S_MODE)))
    assert r.can_id == 0x546 and pr.decode_set(r.data) == (pr.S_MODE, 1)
    (r,) = sm.handle(b, F(0x00A, pr.encode_get(pr.S_PEN)))
    assert r.dlc == 6
    pen = pr.decode_pen(pr.decode_set(r.data)[1])
    assert pen.idle_light and not pen.activate_light and pen.torque == pr.PEN_SAFE
    (r,) = sm.handle(b, F(0x00A, pr.encode_get(pr.S_TL2)))
    assert pr.decode_set(r.data) == (pr.S_TL2, sm.TL2_DEFAULT)


def test_torque_limits():
    b = board()
    sm.press_activate(b)
    assert sm.handle(b, F(0x401, pr.encode_torques([4800, 0, 0, 0]))) == []   # > TL1: warning
    assert b.status["torque"] == pr.PEN_WARN and b.mode == pr.SAFETY_ACTIVE
    out = sm.handle(b, F(0x402, pr.encode_torques([0, -5300, 0])))
    assert out == [IDLE_BCAST] and b.mode == pr.SAFETY_IDLE
    assert "puck 6" in b.fault_reason and b.status["torque"] == pr.PEN_FAULT


def test_velocity_fault_and_ifault():
    b = board()
    sm.press_activate(b)
    robot = RobotConfig.load(config_file("wam7.toml"))

    def counts(q):
        return [round(m * 4096 / (2 * math.pi)) for m in robot.motor_angles(q)]

    home = list(robot.home)
    assert feed_cycle(b, counts(home)) == []
    assert feed_cycle(b, counts(home)) == []          # complete cycle judged, v = 0
    # J1 turns 0.005 rad per 2 ms cycle: the elbow (~0.5 m off the axis) moves ~1.25 m/s
    def turned(k):
        return counts([home[0] + 0.005 * k] + home[1:])
    assert feed_cycle(b, turned(0)) == []
    b.ifault = 1
    assert feed_cycle(b, turned(1)) == []             # skipped by IFAULT
    out = feed_cycle(b, turned(2))
    out += sm.handle(b, GET_P)
    assert out == [IDLE_BCAST] and "velocity" in b.fault_reason
    assert 1.0 < float(b.fault_reason.split()[2]) < 2.0


def test_heartbeat_by_cycles_and_by_time():
    b = board(heartbeat_cycles=3)
    sm.press_activate(b)
    feed_cycle(b, [0] * 7)
    outs = []
    for _ in range(4):                            # GET P with only 6 replies
        outs += sm.handle(b, GET_P)
        for n in pr.WAM_IDS[:-1]:
            sm.handle(b, F(pr.position_reply_id(n), pr.encode_position(0)))
    assert outs == [IDLE_BCAST] and "[7]" in b.fault_reason
    b2 = board(heartbeat_timeout=0.1)
    sm.press_activate(b2)
    feed_cycle(b2, [0] * 7, now=1.0)
    assert sm.tick(b2, 1.05) == []
    assert sm.tick(b2, 1.2) == [IDLE_BCAST] and b2.status["heartbeat"] == pr.PEN_FAULT


def test_broadcast_idles_pucks():
    b = board()
    pucks = [PuckState.wam(n) for n in pr.WAM_IDS]
    for f in sm.press_activate(b):
        for p in pucks:
            puck_handle(p, f)
    assert all(p.mode == pr.MODE_TORQUE for p in pucks)
    for f in sm.press_estop(b):
        for p in pucks:
            puck_handle(p, f)
    assert all(p.mode == pr.MODE_IDLE for p in pucks)
