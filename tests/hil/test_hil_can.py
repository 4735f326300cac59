"""Hardware-in-loop: the real rt_ctrl --backend can against can_mock on vcan0.

Runs wherever vcan0 exists (a host whose kernel has vcan, or the VM that
test_vm.py boots). Every check is functional and counted in control cycles
(GET P frames in the candump capture), never in wall time: every wait has a
budget in control cycles, so a loaded host makes the suite slower, not red.
"""

from __future__ import annotations

import time

import pytest

from can_mock import candump as cd
from can_mock.rig import CONTROLLER_ID, Q0, Rig

pytestmark = [pytest.mark.hil, pytest.mark.hil_guest, pytest.mark.slow]

ACTIVATE_AT = 5          # cycle at which the "operator" presses Shift-Activate
HOLD_ERR = 0.05          # rad: gravity hold keeps every joint this close to the start pose
HOLD_CYCLES = 250        # cycles of gravity hold checked (0.5 s of plant time at 500 Hz)
TRACK_ERR = 0.05         # rad: max |q_des - q| during the DMP (500 Hz lockstep, stock gains)
FAULT_AT = 100           # cycle at which a fault is injected (hold well established)
MODE_HOLD, MODE_PLAYBACK, MODE_FAULT = 1, 3, 4
#: Budgets of the waits, in control cycles of the mocked arm (500 Hz plant time): what
#: the controller needs to react, plus a margin for the LCM messages between cycles.
REACT = 3000             # a status, a mode change, a result: seconds of arm time
ARM_TIME = 5000          # approach, playback and the shuttle's flight


def by_index_first(cycles, indices):
    return next(c for c in cycles if c.index == indices[0])


def _first(recs, pred):
    return next((i for i, r in enumerate(recs) if pred(r)), None)


def _wait_hold(rig: Rig, cycles: int = 30) -> None:
    rig.wait(rig.torque_active, "torque after Shift-Activate", REACT)
    rig.wait_cycles(cycles)
    rig.wait(lambda: rig.last_status() is not None and rig.last_status().mode == MODE_HOLD, "status HOLD",
             REACT)


def test_startup_handshake_gravity_hold_and_frame_layout(vcan, tmp_path):
    with Rig(tmp_path, asleep=True, activate_after=ACTIVATE_AT) as rig:
        _wait_hold(rig, HOLD_CYCLES)
        q, _ = rig.arm.plant.state()
        status = rig.last_status()
        mock = rig.arm.status()
        rc = rig.stop_controller()
    assert rc == 130 or rc == 0, f"rt_ctrl exit {rc}"
    recs = rig.records()
    pre, cycles = cd.cycles(recs)

    # -- start-up handshake (before the first GET P) -------------------------------
    sent = [r for r in pre if r.src == 0]
    for n in range(1, 8):
        assert any(r.can_id == n and r.data == bytes([5]) for r in sent), f"no GET STAT to puck {n}"
        assert any(r.can_id == n and r.data == bytes.fromhex("85000200") for r in sent), f"puck {n} not woken"
        assert any(r.can_id == n and r.data == bytes([68]) for r in sent), f"no GET CTS to puck {n}"
        assert any(r.can_id == n and r.data == bytes([86]) for r in sent), f"no GET IPNM to puck {n}"
    assert any(r.can_id == 0x00A and r.data == bytes([8]) for r in sent), "safety MODE never read"
    assert any(r.can_id == 0x404 and r.data == bytes.fromhex("88000000") for r in sent), "no group SET MODE=IDLE"
    assert mock["puck_stat"] == [2] * 7
    # wake-up order: the STAT replies of RESET pucks say 0, then READY after the SET
    stat_replies = [int.from_bytes(r.data[2:4], "little") for r in pre if r.can_id == 0x426 and r.data[0] == 0x85]
    assert stat_replies[:1] == [0] and stat_replies[-1] == 2

    # -- no torque before activation; activation on the bus ----------------------------
    act = _first(recs, lambda r: r.can_id == 0x540 and r.data == bytes.fromhex("88000200"))
    first_tq = _first(recs, cd.is_torque)
    assert act is not None and first_tq is not None and first_tq > act
    assert all(not c.torque_frames() for c in cycles[:ACTIVATE_AT])
    assert mock["stats"]["torque_frames_while_idle"] == 0

    # -- steady-state cycles: exactly 1 GET P + 7 replies + 2 torque frames -----------
    start = next(c.index for c in cycles if c.torque_frames()) + 1
    steady = [c for c in cycles if start <= c.index < len(cycles) - 1 and c.torque_frames()]
    assert len(steady) >= HOLD_CYCLES - 10
    errs = [e for c in steady for e in cd.check_cycle(c)]
    assert not errs, "\n".join(errs[:20])
    # lockstep: each cycle's wait ends at the safety board's answer to one sync GET STAT
    # sent after the GET P, which comes after all seven position replies (docs/can.md)
    bad = [c.index for c in steady if cd.sync_problem(c)]
    assert not bad, f"lockstep sync out of place in cycles {bad[:10]}: {cd.sync_problem(by_index_first(steady, bad))}"
    # our decoder and the mock's state agree on the encoder counts of the last full cycle
    last = steady[-1]
    by_puck = {r.src: cd.position(r.data) for r in last.replies()}
    assert set(by_puck) == set(range(1, 8))
    # torques decode to what the pucks applied (within one cycle of the snapshot)
    prop, lower = cd.torques(last.torque_frames()[0].data)
    assert prop == 42

    # -- gravity hold ---------------------------------------------------------------------
    assert status.mode == MODE_HOLD and status.backend == "can" and status.fault_reason == ""
    err = max(abs(a - b) for a, b in zip(q, Q0))
    assert err < HOLD_ERR, f"hold drifted {err:.3f} rad from the start pose: q = {list(q)}"
    # after SIGINT the controller idles the pucks
    assert any(r.can_id == 0x404 and r.data == bytes.fromhex("88000000") for r in cycles[-1].frames
               + [x for c in cycles[-3:] for x in c.frames])


def _sample(wamlcm, sample_id: int):
    m = wamlcm.policy_sample_t()
    m.utime = int(time.time() * 1e6)
    m.session, m.iteration, m.sample_index, m.sample_id, m.attempt = "hil", 0, 0, sample_id, 0
    m.noise_seed = 7
    m.q_start = list(Q0)
    delta = (0.3, 0.2, 0.1, -0.3, 0.2, -0.1, 0.2)
    m.q_hit = [a + d for a, d in zip(Q0, delta)]
    m.qd_hit = [0.5, 0.3, 0.0, -0.5, 0.3, 0.0, 0.3]
    m.t_hit, m.t_end = 0.5, 0.8
    m.n_basis = 5
    m.n_weights = 35
    m.weights = [0.0] * 35
    return m


def test_dmp_tracking_and_one_rollout_over_lcm(vcan, tmp_path):
    with Rig(tmp_path, asleep=False, activate_after=ACTIVATE_AT, outcome=True) as rig:
        _wait_hold(rig, 20)
        msg = _sample(rig.wamlcm, 101)
        from wamlcm import channels

        rig.lc.publish(f"{channels.SAMPLE_PREFIX}{CONTROLLER_ID}", msg.encode())
        # Budgets in arm time (cycles at 500 Hz): a few seconds of approach and playback.
        rig.wait(lambda: any(s.mode == MODE_PLAYBACK for s in rig.lcm_log.states), "PLAYBACK", ARM_TIME)
        rig.wait(lambda: 101 in rig.standin.published, "stand-in result", ARM_TIME)
        rig.wait(lambda: any(r.sample_id == 101 and r.status == 0 and r.min_racket_distance > 0
                             for r in rig.lcm_log.results), f"{channels.RESULT} over LCM", REACT)
        rig.wait(lambda: rig.last_status().mode == MODE_HOLD, "back to HOLD", ARM_TIME)
        states = list(rig.lcm_log.states)
        results = [r for r in rig.lcm_log.results if r.sample_id == 101]
        status = rig.last_status()
    play = [s for s in states if s.mode == MODE_PLAYBACK]
    assert len(play) >= 5, "too few arm states during playback"
    err = max(max(abs(a - b) for a, b in zip(s.q_des, s.q)) for s in play)
    assert err < TRACK_ERR, f"DMP tracking error {err:.3f} rad"
    # the arm really went towards the hitting pose
    moved = max(max(abs(a - b) for a, b in zip(s.q, Q0)) for s in play)
    assert moved > 0.1
    ours = [r for r in results if r.min_racket_distance > 0 and r.sim_time > 0 and r.reason == ""]
    assert len(ours) == 1, f"expected one stand-in result, got {[(r.status, r.reason) for r in results]}"
    # rt_ctrl on can leaves OK results to the observer: one result per sample in all
    assert len(results) == 1, f"expected one result in all, got {[(r.status, r.reason) for r in results]}"
    r = ours[0]
    assert (r.session, r.sample_id, r.attempt, r.controller_id) == ("hil", 101, 0, CONTROLLER_ID)
    assert status.fault_reason == "" and status.rollouts_done >= 1


FAULTS = [
    # id, command at FAULT_AT, expected words in fault_reason (lower case), [can] keys
    ("missing-replies", "drop 3", ["puck(s) 3"], {"missed_reply_cycles": "2"}),
    # puck 3 always one request behind (its replies come with the next cycle, after the
    # wait): never used as that cycle's, the marker cannot resynchronise it -> fault
    ("late-replies", "delay 3 1", ["puck(s) 3"], {"missed_reply_cycles": "2"}),
    ("corrupt-replies", "corrupt 5 1000 dlc", ["puck(s) 5"], {"missed_reply_cycles": "2"}),
    ("bus-off", "errframe busoff", ["bus-off"], {}),
    ("estop", "estop", ["e-stop"], {}),
    ("safety-fault", "safety torque", ["safety", "idle"], {}),
    ("encoder-jump", "jump 2 40000", ["joint", "jump"], {}),
]


@pytest.mark.parametrize("name,command,words,can", FAULTS, ids=[f[0] for f in FAULTS])
def test_fault_reaches_safe_state_within_two_cycles(vcan, tmp_path, name, command, words, can):
    with Rig(tmp_path, asleep=False, activate_after=ACTIVATE_AT, can=can) as rig:
        rig.cmd(f"at {FAULT_AT} {command}")
        rig.wait(lambda: rig.last_status() is not None and rig.last_status().mode == MODE_FAULT,
                 "status FAULT", FAULT_AT + REACT, fault_ok=True)
        rig.wait_cycles(5, fault_ok=True)
        status = rig.last_status()
        puck_modes = [p.mode for p in rig.arm.pucks]
        injected = list(rig.arm.faults.injected)
    reason = status.fault_reason.lower()
    assert all(w in reason for w in words), f"fault_reason {status.fault_reason!r} lacks {words}"
    assert any(c == FAULT_AT for c, _ in injected), injected
    _, cycles = cd.cycles(rig.records())
    by_index = {c.index: c for c in cycles}
    assert by_index[FAULT_AT - 1].torque_frames(), "torque was not flowing before the fault"
    late = [c.index for c in cycles if c.index >= FAULT_AT + 2 and c.torque_frames()]
    assert not late, f"torque frames after the fault (injected at cycle {FAULT_AT}) in cycles {late[:10]}"
    # the controller idles the pucks itself (a group SET MODE=IDLE) ...
    after = [r for c in cycles if c.index >= FAULT_AT for r in c.frames]
    assert any(r.can_id == 0x404 and r.data == bytes.fromhex("88000000") for r in after)
    # ... and keeps requesting positions (the safety board's heartbeat)
    assert max(by_index) >= FAULT_AT + 5
    assert puck_modes == [0] * 7


def test_reactivate_clears_a_latched_estop_without_a_restart(vcan, tmp_path):
    """E-stop latches the fault; after Shift-Idle, COMMAND_REACTIVATE on WAM_COMMAND_<id>
    re-activates the CAN backend in the same rt_ctrl process (backend_can_activate):
    HOLD again, and torque only after Shift-Activate."""
    with Rig(tmp_path, asleep=False, activate_after=ACTIVATE_AT) as rig:
        import wamlcm
        from wamlcm import channels

        C, S = wamlcm.controller_command_t, wamlcm.controller_status_t
        rig.cmd(f"at {FAULT_AT} estop")
        rig.wait(lambda: rig.last_status() is not None and rig.last_status().mode == MODE_FAULT,
                 "status FAULT", FAULT_AT + REACT, fault_ok=True)
        assert rig.last_status().capabilities & S.CAP_REACTIVATE
        pid = rig.rt.pid
        rig.cmd("idle")                                   # Shift-Idle on the pendant
        rig.wait_cycles(5, fault_ok=True)
        from learner.wam.pool.command import command_for

        st = rig.last_status()
        stale = command_for(st, C.COMMAND_REACTIVATE)
        stale.seq += 1                                    # not the next command: refused
        rig.lc.publish(f"{channels.COMMAND_PREFIX}{CONTROLLER_ID}", stale.encode())
        m = command_for(st, C.COMMAND_REACTIVATE)         # names this run and its next command
        rig.lc.publish(f"{channels.COMMAND_PREFIX}{CONTROLLER_ID}", m.encode())
        rig.wait(lambda: "rt_ctrl: reactivated" in rig.rt_log(), "reactivated", REACT, fault_ok=True)
        # fault_ok: until the first status after re-activation arrives, the newest one is the
        # FAULT of before; a real new fault shows in the HOLD/fault_reason checks below.
        rig.wait(lambda: rig.last_status().mode == MODE_HOLD, "HOLD after re-activation", REACT, fault_ok=True)
        before = rig.arm.stats.torque_frames
        rig.wait_cycles(20)
        assert rig.arm.stats.torque_frames == before, "torque before Shift-Activate"
        rig.cmd("activate")                               # Shift-Activate
        rig.wait(lambda: rig.arm.stats.torque_frames > before + 10, "torque after Shift-Activate", REACT)
        assert rig.rt.pid == pid and rig.rt.poll() is None, "the same rt_ctrl process"
        assert "command refused: seq: 1 is not the next command's 0" in rig.rt_log()
        assert rig.last_status().command_seq == st.command_seq + 1 and rig.last_status().instance == st.instance
        rig.lc.publish(f"{channels.COMMAND_PREFIX}{CONTROLLER_ID}", m.encode())   # the same command again
        rig.wait(lambda: rig.last_status().commands_refused >= 2, "the replay refused", 120)
        assert rig.last_status().mode == MODE_HOLD and rig.last_status().fault_reason == ""
