"""`learner.wam.train.loop.train` as a library function: typed TrainOptions, the same checks
and messages as the CLI, and every CLI flag an option (no flag lost on the way)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from learner.wam.train import cli as train_mod
from learner.wam.config.options import TrainOptions


def _parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    train_mod.add_parser(p.add_subparsers())
    return p.parse_args(["train", *argv])


def test_every_flag_is_an_option_and_the_defaults_agree(tmp_path: Path) -> None:
    ns = _parse("--out", str(tmp_path / "run"))
    dests = [k for k in vars(ns) if k != "func"]
    assert dests == [f.name for f in dataclasses.fields(TrainOptions)]  # same names, flag order
    assert TrainOptions.from_namespace(ns) == TrainOptions(out=str(tmp_path / "run"))
    assert ns.func is train_mod.main


def test_flags_become_typed_options(tmp_path: Path) -> None:
    ns = _parse("--out", "r", "--algo", "reps", "--gamma", "0.5", "--rollouts", "8", "--workers", "2", "--attach",
                "--eval-initial", "0", "--seed", "7", "--resume", "--verbose")
    o = TrainOptions.from_namespace(ns)
    assert (o.algo, o.gamma, o.rollouts, o.workers, o.attach, o.eval_initial, o.seed, o.resume, o.verbose) == \
        ("reps", 0.5, 8, 2, True, 0, 7, True, True)
    assert o.iterations is None and o.config is None  # not given: the task config's value
    args = o.as_args()
    assert args["out"] == "r" and "func" not in args


def test_as_args_gives_paths_as_strings(tmp_path: Path) -> None:
    o = TrainOptions(out=tmp_path / "run", config=tmp_path / "t.toml")
    a = o.as_args()
    assert a["out"] == str(tmp_path / "run") and a["config"] == str(tmp_path / "t.toml")


@pytest.mark.parametrize(("kw", "want"), [
    ({"rollouts": 0}, "--rollouts 0"),
    ({"gamma": float("nan")}, "--gamma nan"),
    ({"task": "nope"}, "--task nope: unknown task"),
])
def test_library_call_checks_like_the_cli(kw: dict, want: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code = train_mod.train(TrainOptions(out=tmp_path / "run", quiet=True, **kw))
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("learner train: ") and want in err, err
    assert not (tmp_path / "run" / "run.sqlite").exists()
