"""The whole mock (7 pucks + safety board + plant + faults) on python-can's virtual bus.

The same Runner serves socketcan (vcan) in the HIL tests; here a host-side bus
on the same virtual channel plays the controller.
"""

import threading
import uuid

import can
import pytest

from can_mock import protocol as pr
from can_mock.arm import MockArm
from can_mock.physics import StaticPlant
from can_mock.arm import RobotConfig
from wampaths import config_file
from can_mock.runner import Runner

Q0 = (0.0, -1.2, 0.0, 2.0, 0.0, 0.4, 0.0)


@pytest.fixture
def rig():
    ch = f"mock-{uuid.uuid4()}"
    robot = RobotConfig.load(config_file("wam7.toml"))
    plant = StaticPlant(Q0, 0.002)
    arm = MockArm(robot=robot, plant=plant, period=0.002, awake=False)
    mock_bus = can.Bus(interface="virtual", channel=ch)
    host = can.Bus(interface="virtual", channel=ch)
    runner = Runner(mock_bus, arm)
    t = threading.Thread(target=runner.run, daemon=True)
    t.start()
    yield arm, runner, host, robot
    runner.stop()
    t.join(5)
    host.shutdown()
    mock_bus.shutdown()


def xfer(host, can_id, data, n, timeout=2.0):
    host.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
    out = []
    while len(out) < n:
        m = host.recv(timeout)
        if m is None:
            break
        out.append(pr.Frame(m.arbitration_id | (pr.CAN_ERR_FLAG if m.is_error_frame else 0), bytes(m.data)))
    return out


def cycle(host, torques=None, n=7):
    reps = xfer(host, 0x404, b"\x30", n)
    if torques is not None:
        xfer(host, 0x401, pr.encode_torques(torques[:4]), 0)
        xfer(host, 0x402, pr.encode_torques(torques[4:]), 0)
        assert len(xfer(host, 0x00A, bytes([pr.STAT]), 1)) == 1     # barrier: mock has seen them
    return reps


def test_startup_wake_and_positions(rig):
    arm, runner, host, robot = rig
    assert xfer(host, 0x404, b"\x30", 1, timeout=0.3) == []      # asleep: no replies
    for n in pr.WAM_IDS:
        (r,) = xfer(host, n, bytes([pr.STAT]), 1)
        assert r.can_id == pr.property_reply_id(n) and pr.decode_set(r.data) == (pr.STAT, 0)
        xfer(host, n, pr.encode_set(pr.STAT, 2), 0)
    reps = cycle(host)
    assert [r.can_id for r in reps] == [0x423, 0x443, 0x463, 0x483, 0x4A3, 0x4C3, 0x4E3]
    counts = [pr.decode_position(r.data)[0] for r in reps]
    q = robot.joints_from_counts(counts)
    assert max(abs(a - b) for a, b in zip(q, Q0)) < 1e-3


def _wake(host):
    for n in pr.WAM_IDS:
        xfer(host, n, pr.encode_set(pr.STAT, 2), 0)


def test_torque_applied_only_after_activation(rig):
    arm, runner, host, robot = rig
    _wake(host)
    cycle(host, [100] * 7)
    assert list(arm.applied_torques()) == [0.0] * 7
    assert arm.stats.torque_frames_while_idle == 2
    assert runner.command("activate").startswith("ok")
    reps = cycle(host, [100, -100, 200, 300, 50, -50, 10])
    assert len(reps) == 7
    cycle(host)                                   # next GET P: the previous step is done
    currents = [p.applied_current() for p in arm.pucks]
    assert currents == [100, -100, 200, 300, 50, -50, 10]
    assert arm.plant.last_tau == pytest.approx(robot.joint_torques(currents))


def test_estop_broadcast_idles_pucks(rig):
    arm, runner, host, _ = rig
    _wake(host)
    runner.command("activate")
    host.send(can.Message(arbitration_id=0x00A, data=bytes([pr.S_MODE]), is_extended_id=False))
    m = host.recv(2)
    assert (m.arbitration_id, bytes(m.data)) == (0x540, bytes.fromhex("88000200")) or \
        (m.arbitration_id == 0x546)
    runner.command("estop")
    assert all(p.mode == pr.MODE_IDLE for p in arm.pucks)
    assert arm.board.mode == pr.SAFETY_ESTOP


def test_reply_faults_counted_in_cycles(rig):
    arm, runner, host, _ = rig
    _wake(host)
    cycle(host)
    runner.command("drop 3 2")
    for _ in range(2):
        reps = cycle(host, n=6)
        assert 0x463 not in [r.can_id for r in reps] and len(reps) == 6
        assert host.recv(0.2) is None
    assert len(cycle(host)) == 7
    runner.command("corrupt 5 1 dlc")
    reps = cycle(host)
    assert [r.dlc for r in reps if r.can_id == 0x4A3] == [2]
    base = pr.decode_position(cycle(host)[1].data)[0]
    runner.command("jump 2 20000")
    assert pr.decode_position(cycle(host)[1].data)[0] == base + 20000
    runner.command("clear")
    runner.command("stuck 4")
    a = cycle(host)[3].data
    arm.plant.q[3] += 0.5
    assert cycle(host)[3].data == a
    runner.command("clear")
    cycle(host)                                # the plant's move shows one step later
    assert cycle(host)[3].data != a
    runner.command("delay 6 2")
    assert 0x4C3 not in [r.can_id for r in cycle(host, n=6)]
    assert host.recv(0.2) is None
    assert 0x4C3 not in [r.can_id for r in cycle(host, n=6)]
    assert host.recv(0.2) is None
    reps = cycle(host, n=7)
    assert reps[-1].can_id == 0x4C3           # the reply of two cycles ago, after the others


def test_scheduled_error_frame(rig):
    arm, runner, host, _ = rig
    _wake(host)
    cycle(host)
    assert runner.command(f"at {arm.cycle + 1} errframe busoff").startswith("ok")
    frames = cycle(host, n=8)
    assert frames[0] == pr.Frame(pr.CAN_ERR_FLAG | pr.CAN_ERR_BUSOFF, bytes(8))
    assert runner.command("bogus").startswith("error")
    assert runner.command("drop 9").startswith("error")


def _burst(host, frames, until_id, timeout=5.0):
    """Send frames back to back, then read what comes until a frame with until_id."""
    for can_id, data in frames:
        host.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
    out = []
    while True:
        m = host.recv(timeout)
        assert m is not None, f"no frame 0x{until_id:03X} after {[hex(f.can_id) for f in out]}"
        out.append(pr.Frame(m.arbitration_id, bytes(m.data)))
        if m.arbitration_id == until_id:
            return out


def test_lockstep_sync_reply_follows_every_earlier_answer(rig):
    """rt_ctrl's [can] lockstep ends a cycle at the safety board's answer to a GET STAT
    sent right after the GET P (docs/can.md): the mock answers in order, so that reply
    comes after all position replies, a dropped reply never comes before it, and a
    delayed one only with the next GET P."""
    arm, runner, host, _ = rig
    _wake(host)
    cycle(host)
    sync = [(0x404, b"\x30"), (0x00A, bytes([pr.STAT]))]
    out = _burst(host, sync, 0x546)
    assert [f.can_id for f in out] == [0x423, 0x443, 0x463, 0x483, 0x4A3, 0x4C3, 0x4E3, 0x546]
    assert pr.decode_set(out[-1].data) == (pr.STAT, pr.STAT_READY)
    runner.command("drop 3 1")
    out = _burst(host, sync, 0x546)
    assert 0x463 not in [f.can_id for f in out] and len(out) == 7
    runner.command("delay 5 1")
    out = _burst(host, sync, 0x546)
    assert 0x4A3 not in [f.can_id for f in out]
    ids = [f.can_id for f in _burst(host, sync, 0x546)]
    assert ids.count(0x4A3) == 1 and ids[-2:] == [0x4A3, 0x546]   # last cycle's, after the others


def test_lockstep_heartbeat_counts_cycles_not_seconds():
    """A host in [can] lockstep may take any time per cycle: with heartbeat_timeout None
    the safety board never faults on the clock, only on cycles short of replies."""
    robot = RobotConfig.load(config_file("wam7.toml"))
    arm = MockArm(robot=robot, plant=StaticPlant(Q0, 0.002), period=0.002, heartbeat_timeout=None,
                  heartbeat_cycles=3)
    arm.pendant("activate")
    get_p = pr.Frame(0x404, b"\x30")
    arm.handle(get_p, 0.0)
    arm.settle(0.0)
    assert arm.tick(1000.0) == [] and arm.board.mode == pr.SAFETY_ACTIVE
    arm.faults.drop[7] = None
    for k in range(4):
        arm.handle(get_p, 1000.0 + k)
        arm.settle(1000.0 + k)
    assert arm.board.mode == pr.SAFETY_IDLE and "heartbeat" in arm.board.fault_reason
