"""End to end: the learner, real LCM (udpm in the test namespace) and two rt_ctrl
--backend sim processes. `make test` runs pytest inside scripts/netns_run.sh; a missing
controller binary is a failure, not a skip (build it with `make build`)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from learner.wam.strike.demo import design_demo
from learner.wam.strike.strike import ThetaMap
from learner.wam.strike.task_config import TaskConfig, load_task
from wampaths import config_file
from learner.wam.train import loop as train_mod
from learner.wam.config.options import TrainOptions
from learner.wam.store.store import RunStore
from learner.wam.store.summary import batch_returns
from learner.wam.train.runner import Runner
from learner.wam.pool.workers import Job, WorkerPool, WorkerSpec
from wamlcm import channels

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
TASK = config_file("tasks/wam_badminton.toml")


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build` (e2e tests need the controller)")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


@pytest.fixture(scope="module")
def tc() -> TaskConfig:
    return load_task(TASK)


@pytest.fixture(scope="module")
def tmap(tc: TaskConfig) -> ThetaMap:
    return ThetaMap(design_demo(tc).strike, tc.dmp.n_basis)


def _spec(tc: TaskConfig, tmp: Path) -> WorkerSpec:
    return WorkerSpec(RT_CTRL, tc.robot_path, tc.tool_path, tc.path, log_dir=tmp / "workers")


def test_short_training_run_raises_the_return_rate(tmp_path: Path) -> None:
    out = tmp_path / "run"
    t0 = time.monotonic()
    opts = TrainOptions(rt_ctrl=RT_CTRL, out=out, quiet=True, algo="cmaes", iterations=14, rollouts=16, workers=2,
                        eval_initial=30, eval_rollouts=40, seed=3)
    assert train_mod.train(opts) == 0  # a library call, no argparse
    assert time.monotonic() - t0 < 120
    s = json.loads((out / "summary.json").read_text())
    for key in ("iterations", "rollouts_total", "return_rate_final", "return_rate_per_iteration", "wall_s", "workers"):
        assert key in s
    assert s["iterations"] == 14 and s["workers"] == 2
    assert s["rollouts_total"] == 30 + 14 * 16 + 40
    rates = s["return_rate_per_iteration"]
    # the demonstration is roughly right but does not solve the task; learning fixes it
    assert s["demo_evaluation"]["return_rate"] < 0.3
    assert np.mean(rates[-3:]) > np.mean(rates[:3]) + 0.3
    assert s["return_rate_final"] > s["demo_evaluation"]["return_rate"] + 0.4
    for p in s["plots"].values():
        assert Path(p).stat().st_size > 1000
    for name, src in (("task", TASK), ("robot", config_file("wam7.toml")), ("tool", config_file("racket.toml"))):
        assert (out / "config" / f"{name}.toml").read_bytes() == src.read_bytes()  # "the configs used"
    db = sqlite3.connect(out / "run.sqlite")
    n_samples, n_results = db.execute(
        "SELECT (SELECT COUNT(*) FROM samples), (SELECT COUNT(*) FROM results)").fetchone()
    assert n_samples == n_results == s["rollouts_total"]
    assert db.execute("SELECT COUNT(*) FROM policies").fetchone()[0] == 15


def test_invalid_samples_are_rejected_with_a_reason_and_the_run_goes_on(tc: TaskConfig, tmap: ThetaMap,
                                                                         tmp_path: Path) -> None:
    good = tmap.strike(tmap.theta0())
    out_of_limits = tmap.strike(tmap.theta0())
    out_of_limits.q_hit = out_of_limits.q_hit.copy()
    out_of_limits.q_hit[0] = 3.0  # beyond joint 1's soft limit (2.5 rad)
    malformed = tmap.strike(tmap.theta0())
    malformed.weights = malformed.weights[:, :3]  # n_basis 3 != the task's 5
    too_fast = tmap.strike(tmap.theta0())
    too_fast.qd_hit = too_fast.qd_hit * 20.0
    batch = [good, out_of_limits, good, malformed, good, too_fast, good]
    results: dict[int, object] = {}
    with WorkerPool(on_event=None) as pool:
        pool.start(_spec(tc, tmp_path), 2)
        pool.run([Job(i, 0, i, 10 + i, s) for i, s in enumerate(batch)], lambda j, m: results.__setitem__(j.sample_id, m))
        assert sorted(results) == list(range(len(batch)))
        R = type(results[0])
        for i in (1, 3, 5):
            assert results[i].status == R.STATUS_REJECTED and results[i].reason
        assert "limit" in results[1].reason  # the swing to it breaks a position or speed limit
        assert "n_basis" in results[3].reason
        assert "velocity limit" in results[5].reason
        for i in (0, 2, 4, 6):
            assert results[i].status == R.STATUS_OK
        # the same controllers keep working
        later: list[object] = []
        pool.run([Job(100 + i, 1, i, 50 + i, good) for i in range(4)], lambda j, m: later.append(m))
        assert [m.status for m in later] == [R.STATUS_OK] * 4
    # and in the update a rejected sample ranks last
    r = batch_returns(np.array([1.0, 0.0, -2.0]), np.array([0, 1, 0]), 1.0)
    assert r[1] == r.min() == -3.0


def test_killing_a_worker_mid_rollout_loses_no_result(tc: TaskConfig, tmap: ThetaMap, tmp_path: Path) -> None:
    n = 40
    rng = np.random.default_rng(0)
    thetas = tmap.theta0() + rng.normal(0, 1, (n, tmap.dim)) * tmap.std(1.0, 0.02, 0.005)
    store = RunStore(tmp_path / "run.sqlite")
    killed: list[str] = []
    pool = WorkerPool(on_event=lambda kind, detail, sid, wid: store.add_event(kind, detail, sid, wid), respawn=False)
    try:
        pool.start(_spec(tc, tmp_path), 2)
        runner = Runner(pool, store, tmap, seed=7)
        orig_run = pool.run

        frozen: dict[str, object] = {}

        def run_and_kill(jobs, on_result, tick=None):
            # Freeze a busy worker first, let the results it already published drain, and
            # kill it only if it still holds samples without a result: those are then
            # certainly mid-rollout (or queued) and must be resent elsewhere.
            def kill_tick() -> None:
                if killed or store.count_results() < 8:
                    return
                if not frozen:
                    for w in pool.workers.values():
                        if w.alive and pool.in_flight(w.id) and w.proc is not None:
                            os.kill(w.proc.pid, signal.SIGSTOP)
                            frozen.update(worker=w, at=time.monotonic())
                            break
                    return
                w = frozen["worker"]
                if time.monotonic() - frozen["at"] < 0.3:  # type: ignore[operator]
                    return
                if pool.in_flight(w.id):
                    os.kill(w.proc.pid, signal.SIGKILL)
                    killed.append(w.id)
                else:
                    os.kill(w.proc.pid, signal.SIGCONT)
                frozen.clear()
            return orig_run(jobs, on_result, kill_tick)

        pool.run = run_and_kill  # type: ignore[method-assign]
        rows = runner.run("train", 0, thetas)
    finally:
        pool.close()
    assert killed, "a worker was killed while it had samples in flight"
    assert len(rows) == n
    assert sorted(r["sample_id"] for r in rows) == list(range(n))  # exactly one result per sample
    assert store.count_results() == n
    assert pool.counters["dead"] >= 1 and pool.counters["resent"] >= 1
    assert any(e["controller_id"] == killed[0] for e in store.events("worker_dead"))
    resent = {e["sample_id"] for e in store.events("resend")}
    assert resent and all(store.has_result(s) for s in resent)
    # the resent samples finished on the surviving worker
    alive = [w for w in pool.live_workers()]
    assert all(r["controller_id"] in alive for r in rows if r["sample_id"] in resent)
    store.close()


def test_attach_and_drop_duplicate_and_foreign_results(tc: TaskConfig, tmap: ThetaMap, tmp_path: Path) -> None:
    proc = subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", "attach-test", "--robot", str(tc.robot_path),
                             "--tool", str(tc.tool_path), "--task", str(tc.path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with WorkerPool(session="attach-session") as pool:
            ids = pool.attach(1, wait_s=20.0)
            assert ids == ["attach-test"]
            got: list[object] = []
            pool.run([Job(i, 0, i, i, tmap.strike(tmap.theta0())) for i in range(3)], lambda j, m: got.append(m))
            assert len(got) == 3
            first = got[0]
            # a copy of an accepted result (a late duplicate) and another session's result
            dup = type(first).decode(first.encode())
            foreign = type(first).decode(first.encode())
            foreign.session = "someone-else"
            more: list[object] = []

            def inject_once(state: list[bool] = []) -> None:
                if not state:
                    pool.lc.publish(channels.RESULT, dup.encode())
                    pool.lc.publish(channels.RESULT, foreign.encode())
                    state.append(True)

            pool.run([Job(10, 1, 0, 10, tmap.strike(tmap.theta0()))], lambda j, m: more.append(m), inject_once)
            pool.poll(0.2)
            assert len(more) == 1 and more[0].sample_id == 10
            assert pool.counters["duplicate"] >= 1 and pool.counters["foreign"] >= 1
            assert pool.counters["accepted"] == 4
    finally:
        proc.terminate()
        proc.wait(timeout=10)
