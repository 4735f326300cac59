"""TensorBoard event files of a run and of a sweep, read back with TensorBoard's own reader
(EventAccumulator): every stored iteration's scalars at its step, the policy σ, the final
evaluation, the settings as hparams; a resumed session rebuilds the log (each step once)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from learner.wam.store import tensorboard_log as tbl
from learner.wam.store.store import RunStore

# tensorboard (the lab extra, `make setup` installs it) is the independent reader
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

SETTINGS = {"algo": "reps", "gamma": 0.5, "seed": 3, "iterations": 3, "rollouts": 8,
            "algo_params": {"epsilon": 0.4, "kl_regularised": True}, "reject_penalty": -1.0, "serves": None}


def _accumulate(logdir: Path) -> EventAccumulator:
    ea = EventAccumulator(str(logdir), size_guidance={"scalars": 0, "tensors": 0})
    ea.Reload()
    return ea


def _scalars(ea: EventAccumulator, tag: str) -> list[tuple[int, float]]:
    return [(e.step, e.value) for e in ea.Scalars(tag)]


def _hparams(ea: EventAccumulator) -> dict:
    content = ea.PluginTagToContent("hparams")
    for raw in content.values():
        data = plugin_data_pb2.HParamsPluginData.FromString(raw)
        if data.HasField("session_start_info"):
            out = {}
            for k, v in data.session_start_info.hparams.items():
                kind = v.WhichOneof("kind")
                out[k] = getattr(v, kind)
            return out
    raise AssertionError("no hparams session start in the event file")


def _stats(it: int) -> dict:
    return {"return_rate": 0.1 * it, "hit_rate": 0.2 + 0.1 * it, "J_gamma": -1.0 + 0.25 * it,
            "mean_reward": -0.5 + 0.125 * it, "kl": 0.4 - 0.01 * it, "ess": 5.0 + it}


def _store(path: Path, n_done: int) -> RunStore:
    store = RunStore(path / "run.sqlite")
    for it in range(n_done + 1):
        std = np.array([0.5, 0.25, 1.0]) * 0.9 ** it
        store.add_policy(it, np.zeros(3), np.diag(std ** 2), True)
    for it in range(n_done):
        store.add_iteration(it, _stats(it))
    return store


def test_a_run_log_holds_every_iteration_sigma_final_and_hparams(tmp_path: Path) -> None:
    store = _store(tmp_path, 2)  # two iterations stored by an earlier session
    log = tbl.RunLog.start(tmp_path, store, SETTINGS)
    assert log is not None
    st = _stats(2)
    st["ess"] = float("nan")  # not defined: not written
    store.finish_iteration(2, st, np.zeros(3), np.eye(3), True)
    log.iteration(store, 2, st)
    log.finish({"iterations": 3, "final_evaluation": {"return_rate": 0.75, "J_gamma": -0.125, "n": 20}})

    ea = _accumulate(tmp_path / "tensorboard")
    for key, tag in (("return_rate", "train/return_rate"), ("J_gamma", "train/J_gamma"),
                     ("mean_reward", "train/mean_reward"), ("kl", "update/kl")):
        got = _scalars(ea, tag)
        assert [s for s, _ in got] == [1, 2, 3], tag
        assert [v for _, v in got] == pytest.approx([_stats(i)[key] for i in range(3)]), tag
    assert [s for s, _ in _scalars(ea, "update/ess")] == [1, 2]
    sig = _scalars(ea, "policy/sigma_mean")
    assert [v for _, v in sig] == pytest.approx([np.mean([0.5, 0.25, 1.0]) * 0.9 ** i for i in range(3)])
    assert [v for _, v in _scalars(ea, "policy/sigma_max")] == pytest.approx([0.9 ** i for i in range(3)])
    assert _scalars(ea, "final/return_rate") == [(3, pytest.approx(0.75))]
    assert "final/hit_rate" not in ea.Tags()["scalars"]
    hp = _hparams(ea)
    assert hp["algo"] == "reps" and hp["gamma"] == pytest.approx(0.5) and hp["iterations"] == pytest.approx(3)
    assert hp["algo_params.epsilon"] == pytest.approx(0.4) and hp["algo_params.kl_regularised"] is True
    assert hp["serves"] == "null"


def test_a_resumed_session_rebuilds_the_log_with_each_step_once(tmp_path: Path) -> None:
    store = _store(tmp_path, 2)
    tbl.RunLog.start(tmp_path, store, SETTINGS).close()
    log = tbl.RunLog.start(tmp_path, store, SETTINGS)  # the next session
    log.close()
    files = list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    assert len(files) == 1
    assert [s for s, _ in _scalars(_accumulate(tmp_path / "tensorboard"), "train/J_gamma")] == [1, 2]


def test_a_sweep_log_has_one_run_per_trial(tmp_path: Path) -> None:
    runs = [{"id": f"g{g}-s{s}", "settings": {"gamma": g, "seed": s},
             "metrics": {"curves": {"J_gamma": [g, g + 1, g + 2], "return_rate": [0.1, None, 0.3]},
                         "final": {"J_gamma": 10 * g, "landing_x": None}}}
            for g in (0.5, -0.5) for s in (1, 2)]
    logdir = tbl.write_sweep(runs, tmp_path)
    assert logdir == tmp_path / "tensorboard"
    assert sorted(p.name for p in logdir.iterdir()) == sorted(r["id"] for r in runs)
    for r in runs:
        ea = _accumulate(logdir / r["id"])
        g = r["settings"]["gamma"]
        assert _scalars(ea, "train/J_gamma") == [(1, pytest.approx(g)), (2, pytest.approx(g + 1)), (3, pytest.approx(g + 2))]
        assert [s for s, _ in _scalars(ea, "train/return_rate")] == [1, 3]
        assert _scalars(ea, "final/J_gamma") == [(3, pytest.approx(10 * g))]
        assert _hparams(ea) == {"gamma": pytest.approx(g), "seed": pytest.approx(r["settings"]["seed"])}


def test_hparams_flatten_nested_tables_and_keep_scalars() -> None:
    hp = tbl.hparam_dict({"a": 1, "b": {"c": 0.5, "d": {"e": "x"}}, "f": [1, 2], "g": None, "h": np.float64(2.5)})
    assert hp == {"a": 1, "b.c": 0.5, "b.d.e": "x", "f": "[1, 2]", "g": "null", "h": 2.5}
