"""Fuzz targets for every Python receiver of every LCM type, and can_mock's CAN frames
(atheris, libFuzzer).

The LCM targets are one per (receiver, type) of lcmtypes/receivers.toml, named
``<receiver>.<type>`` (wamlcm.wire_layout.RECEIVERS, generated from that list):

- ``pool.rollout_result_t``: the learner's WAM_RESULT handler (Dispatcher.handle_result)
  with jobs in flight, so decoded results reach the controller/attempt checks;
- ``pool.controller_status_t``: the learner's WAM_STATUS handler;
- ``observer.policy_sample_t``, ``observer.controller_status_t``: `learner observe`'s
  StrikeWatcher;
- ``play.rollout_trace_t``: `learner play`'s WAM_TRACE_<id> handler (TraceInbox);
- ``can_mock.policy_sample_t``, ``can_mock.controller_status_t``,
  ``can_mock.arm_state_t``: can_mock's outcome stand-in;
- ``can_frame``: can_mock's frame parser (protocol decoders, parse_compact) and the
  whole mock arm answering a sequence of frames (MockArm.handle + settle).

A receiver listed there without a builder here fails test_fuzz_py.py. A target may only
raise AssertionError for a broken invariant; any other exception is a crash.
`seeds(name)` gives valid inputs (the corpus seeds); `build(name)` returns the
one-input function.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable
from wamlcm import channels

from wamlcm.wire_layout import RECEIVERS

ROOT = Path(__file__).resolve().parents[2]
LCM_TARGETS = tuple(f"{r}.{t}" for r, lang, _ch, t in RECEIVERS if lang == "python")
TARGETS = LCM_TARGETS + ("can_frame",)


def _result(**kw: object) -> object:
    import wamlcm

    m = wamlcm.rollout_result_t()
    m.utime, m.session, m.iteration, m.sample_index, m.sample_id, m.attempt = 1, "sess", 0, 0, 0, 0
    m.controller_id, m.status, m.reason = "ctl-0", 0, ""
    m.hit = m.cleared_net = m.landed_in = m.returned = True
    m.landing_x, m.landing_y, m.net_clearance, m.min_racket_distance, m.reward = 3.0, 0.5, 0.4, 0.0, 1.0
    m.safety_events, m.max_tracking_error, m.sim_time, m.wall_time = 0, 0.01, 2.0, 0.1
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _status(**kw: object) -> object:
    import wamlcm

    m = wamlcm.controller_status_t()
    m.utime, m.controller_id, m.backend, m.mode, m.busy, m.current_sample_id = 1, "ctl-0", "sim", 1, False, -1
    m.fault_reason, m.cycles, m.overruns, m.rate_hz = "", 10, 0, 500.0
    m.compute_median_us = m.compute_p99_us = m.wake_latency_median_us = m.wake_latency_p99_us = 1.0
    m.wake_latency_max_us, m.rollouts_done, m.samples_rejected = 1.0, 0, 0
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _sample(**kw: object) -> object:
    import wamlcm

    m = wamlcm.policy_sample_t()
    m.utime, m.session, m.iteration, m.sample_index, m.sample_id, m.attempt, m.noise_seed = 1, "sess", 0, 0, 3, 0, 9
    m.q_start, m.q_hit, m.qd_hit = [0.0] * 7, [0.1] * 7, [0.0] * 7
    m.t_hit, m.t_end, m.n_basis, m.n_weights, m.weights = 0.5, 0.8, 5, 35, [0.0] * 35
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _state(**kw: object) -> object:
    import wamlcm

    m = wamlcm.arm_state_t()
    m.utime, m.controller_id, m.t, m.mode = 1, "ctl-0", 0.5, 3
    m.q = m.qd = m.q_des = m.tau_cmd = m.tau_meas = [0.0] * 7
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _trace(**kw: object) -> object:
    import wamlcm

    m = wamlcm.rollout_trace_t()
    m.utime, m.session, m.iteration, m.sample_index, m.sample_id, m.attempt = 1, "sess", 0, 0, 3, 0
    m.controller_id, m.status, m.dt, m.truncated, m.has_scene, m.n = "ctl-0", 0, 0.002, False, True, 2
    m.t, m.mode = [0.0, 0.002], [3, 3]
    for k in ("q", "qd", "q_des", "qd_des", "tau_cmd", "tau_meas"):
        setattr(m, k, [[0.0] * 7, [0.1] * 7])
    for k in ("racket_pos", "racket_vel", "racket_normal", "shuttle_pos"):
        setattr(m, k, [[0.0] * 3, [0.0, 0.0, 1.0]])
    m.hit, m.contact_index, m.returned, m.landing_x, m.landing_y = True, 1, True, 4.0, 0.2
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _estimate(**kw: object) -> object:
    import wamlcm

    m = wamlcm.serve_estimate_t()
    m.utime, m.sample_id, m.t_obs, m.source = 1, 3, 0.15, "sim-vision"
    m.position, m.velocity = [-4.0, 0.2, 2.5], [9.0, -0.3, 3.0]
    m.covariance = [1e-4 if i % 7 == 0 else 0.0 for i in range(36)]
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _type_seeds(typ: str) -> list[bytes]:
    if typ == "rollout_result_t":
        return [_result().encode(), _result(sample_id=1, attempt=1, controller_id="ctl-1").encode(),
                _result(status=3, reason="shutdown").encode(), _result(status=1, reason="queue: controller busy").encode(),
                _result(net_clearance=-math.inf, min_racket_distance=math.inf).encode(), _result(session="x").encode(),
                _result(context_status=1, t_estimate=0.2, n_context_used=6, context_used=[0.5] * 6).encode()]
    if typ == "controller_status_t":
        return [_status().encode(), _status(mode=4, fault_reason="velocity limit").encode(),
                _status(busy=True, current_sample_id=2).encode(), _status(mode=3, current_sample_id=3).encode()]
    if typ == "policy_sample_t":
        return [_sample().encode(), _sample(sample_id=4, attempt=1, session="x" * 63).encode(),
                _sample(n_basis=1, n_weights=7, weights=[0.1] * 7).encode(),
                _sample(n_context=6, context_mean=[0.0] * 6, context_scale=[1.0] * 6, n_gain=50 * 6,
                        gain=[0.01] * 300, estimate_deadline=0.3, fallback=1).encode()]
    if typ == "serve_estimate_t":
        return [_estimate().encode(), _estimate(source="").encode(), _estimate(sample_id=0, t_obs=0.0).encode()]
    if typ == "arm_state_t":
        return [_state().encode(), _state(mode=1).encode()]
    if typ == "rollout_trace_t":
        return [_trace().encode(), _trace(n=0, t=[], mode=[], contact_index=-1, **{
            k: [] for k in ("q", "qd", "q_des", "qd_des", "tau_cmd", "tau_meas", "racket_pos", "racket_vel",
                            "racket_normal", "shuttle_pos")}).encode()]
    raise KeyError(typ)


def seeds(name: str) -> list[bytes]:
    if name in LCM_TARGETS:
        return _type_seeds(name.split(".", 1)[1])
    if name == "can_frame":
        # 2 bytes id (little-endian, bit 15: error frame), 1 byte length, data; frames back to back.
        def f(can_id: int, data: bytes) -> bytes:
            return can_id.to_bytes(2, "little") + bytes([len(data)]) + data
        from can_mock import protocol as pr

        get_p = f(pr.group_id(0, pr.GRP_WAM), bytes([pr.P]))
        wake = f(pr.node_id(0, 1), pr.encode_set(5, 2))
        mode = f(pr.group_id(0, pr.GRP_WHOLE_BUS), pr.encode_set(pr.MODE, pr.MODE_TORQUE))
        torq = f(pr.group_id(0, pr.GRP_LOWER_WAM), pr.encode_torques([10, -10, 0, 5]))
        torq2 = f(pr.group_id(0, pr.GRP_UPPER_WAM), pr.encode_torques([1, 2, 3]))
        safety = f(pr.node_id(0, pr.SAFETY_ID), pr.encode_get(pr.S_PEN))
        return [get_p, wake + mode, get_p + torq + torq2, safety, f(0x400, bytes([pr.VERS]))]
    raise KeyError(name)


def _result_target() -> Callable[[bytes], None]:
    from learner.wam.strike.strike import Strike
    from learner.wam.pool.supervisor import Worker
    from learner.wam.pool.workers import Job, WorkerPool
    import numpy as np

    pool = WorkerPool("sess", lcm_url="memq://")
    strike = Strike(np.zeros(7), np.zeros(7), np.zeros(7), 0.5, 0.8, np.zeros((7, 5)))
    accepted: list[int] = []
    for cid in ("ctl-0", "ctl-1"):
        pool.workers[cid] = Worker(cid, None, None, last_status=time.monotonic())

    def reset() -> None:
        d = pool.dispatcher
        d.jobs = {i: Job(i, 0, i, i, strike, attempt=1) for i in range(3)}
        d.done = set()
        d.pending.clear()
        z = bytes(16)  # the seeds' token (all zeros), so mutated results reach acceptance
        d.sends = {0: {0: ("ctl-0", z)}, 1: {0: ("ctl-0", z), 1: ("ctl-1", z)}, 2: {0: ("ctl-1", z)}}
        d.inflight = {"ctl-0": {0: (0, time.monotonic()), 1: (0, time.monotonic())},
                      "ctl-1": {1: (1, time.monotonic()), 2: (0, time.monotonic())}}
        d.on_result = lambda job, msg: accepted.append(job.sample_id)

    def one(data: bytes) -> None:
        reset()
        before = sum(pool.counters.values())
        pool.dispatcher.handle_result(channels.RESULT, data)
        # Exactly one outcome per message: accepted, requeued (busy/aborted) or dropped by a reason.
        assert sum(pool.counters.values()) - before <= 1
        assert len(accepted) <= 1 or accepted[-1] in (0, 1, 2)
        accepted.clear()

    return one


def _status_target() -> Callable[[bytes], None]:
    from learner.wam.pool.workers import WorkerPool

    pool = WorkerPool("sess", lcm_url="memq://")

    def one(data: bytes) -> None:
        before = dict(pool.counters)
        pool.supervisor.handle_status(channels.STATUS, data)
        assert len(pool.seen) <= 4096
        if pool.counters == before:  # accepted: what it stored is in range
            cid = next(reversed(pool.seen)) if pool.seen else None
            if cid is not None:
                m = pool.seen[cid][1]
                assert isinstance(cid, str) and 1 <= len(cid) <= 32 and 0 <= m.mode <= 4

    return one


def _frames(data: bytes):
    from can_mock import protocol as pr

    i = 0
    while i + 3 <= len(data):
        raw_id = int.from_bytes(data[i:i + 2], "little")
        n = data[i + 2] % 9
        payload = data[i + 3:i + 3 + n]
        i += 3 + n
        can_id = (pr.CAN_ERR_FLAG | (raw_id & 0x1FF)) if raw_id & 0x8000 else raw_id & 0x7FF
        yield pr.Frame(can_id, bytes(payload))


def _can_target() -> Callable[[bytes], None]:
    from can_mock import protocol as pr
    from can_mock.arm import MockArm
    from can_mock.physics import StaticPlant
    from can_mock.arm import RobotConfig

    robot = RobotConfig.load(str(ROOT / "config/wam7.toml"))
    state = {"arm": None, "n": 0, "t": 0.0}

    def one(data: bytes) -> None:
        if state["arm"] is None or state["n"] % 500 == 0:  # a fresh arm now and then: state, not history
            state["arm"] = MockArm(robot=robot, plant=StaticPlant((0.0, -1.2, 0.0, 2.0, 0.0, 0.4, 0.0), 0.002),
                                   period=0.002, awake=False)
        state["n"] += 1
        arm = state["arm"]
        for frame in _frames(data):
            d = frame.data
            pr.decode_set(d), pr.decode_get(d), pr.decode_position(d), pr.decode_torques(d), pr.split_id(frame.can_id)
            if len(d) >= 4:
                pr.decode_pen(int.from_bytes(d[:4], "little"))
            state["t"] += 0.002
            for out in arm.handle(frame, state["t"]) + arm.settle(state["t"]):
                assert 0 <= len(out.data) <= 8, out
            frame.compact()
        try:
            pr.parse_compact(data.decode("latin-1"))
        except ValueError:
            pass

    return one


def _outcome_target(typ: str) -> Callable[[bytes], None]:
    from can_mock.arm import MockArm
    from can_mock.outcome import OutcomeStandIn
    from can_mock.physics import StaticPlant
    from can_mock.arm import RobotConfig

    robot = RobotConfig.load(str(ROOT / "config/wam7.toml"))
    arm = MockArm(robot=robot, plant=StaticPlant((0.0,) * 7, 0.002), period=0.002, awake=False)
    o = OutcomeStandIn(arm, "ctl-0", str(ROOT / "config/tasks/wam_badminton.toml"), lcm_url="memq://")
    handler = {"policy_sample_t": o._on_sample, "controller_status_t": o._on_status, "arm_state_t": o._on_state}[typ]

    def one(data: bytes) -> None:
        handler("WAM_X", data)
        assert len(o.samples) <= 1024
        o.pending = o.active = None

    return one


def _observer_target(typ: str) -> Callable[[bytes], None]:
    import lcm

    from learner.wam.pool.observer import SAMPLES_KEPT, StrikeWatcher

    done: list[object] = []
    w = StrikeWatcher(lcm.LCM("memq://"), "ctl-0", lambda sample, secs: done.append(sample))
    handler = {"policy_sample_t": w._on_sample, "controller_status_t": w._on_status}[typ]

    def one(data: bytes) -> None:
        if len(w.samples) < 2:  # something to end: a known sample running
            w._on_sample("WAM_X", _sample().encode())
            w.running = 3
        handler("WAM_X", data)
        assert len(w.samples) <= SAMPLES_KEPT
        for s in done:
            assert s.sample_id >= 0 and s.attempt >= 0
        done.clear()
        if len(w.done) > 4096:
            w.done.clear()

    return one


def _play_target(typ: str) -> Callable[[bytes], None]:
    from learner.wam.play.play import TraceInbox

    assert typ == "rollout_trace_t"
    traces: dict[int, dict] = {}
    problems: list[str] = []
    inbox = TraceInbox("sess", {3: 0}, traces, problems)

    def one(data: bytes) -> None:
        inbox.on_trace("WAM_X", data)
        for arrays in traces.values():
            n = arrays["t"].shape[0]
            assert arrays["q"].shape[0] == n and (n == 0 or (arrays["q"].shape == (n, 7)
                                                              and arrays["racket_pos"].shape == (n, 3)))
        traces.clear()
        assert len(problems) <= 100

    return one


def _pool_target(typ: str) -> Callable[[bytes], None]:
    return {"rollout_result_t": _result_target, "controller_status_t": _status_target}[typ]()


# Receivers (lcmtypes/receivers.toml) -> the builder of their targets by type.
BUILDERS: dict[str, Callable[[str], Callable[[bytes], None]]] = {
    "pool": _pool_target, "observer": _observer_target, "play": _play_target, "can_mock": _outcome_target}


def channel_of(name: str) -> str:
    """The channel a target's receiver listens on (for the reports), e.g. WAM_SAMPLE_<id>."""
    if name == "can_frame":
        return "CAN (can_mock's bus)"
    receiver, typ = name.split(".", 1)
    key = next(ch for r, _lang, ch, t in RECEIVERS if (r, t) == (receiver, typ))
    value = getattr(channels, key)
    return value + "<id>" if value.endswith("_") else value


def build(name: str) -> Callable[[bytes], None]:
    if name == "can_frame":
        return _can_target()
    receiver, typ = name.split(".", 1)
    return BUILDERS[receiver](typ)
