"""--risk-measure, --risk-alpha and --risk-lambda of `learner train` and of the seed
experiments: what they resolve to, and one line naming the flag and the limit when wrong.
These run without LCM: every check comes before a controller starts."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from learner.cli_args import risk_measure_flags
from learner.experiments.seed_sweep import load_config, settings_from_config
from learner.experiments.toy_badminton import TOY_BADMINTON
from learner.wam.config.options import TrainOptions
from learner.wam.config.settings import TrainSettings, check_settings
from learner.wam.config.usage import UsageError

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"
TRAIN = {"algo": "rsnpg", "gamma": 1.0, "iterations": 3, "rollouts": 4, "workers": 1, "eval_rollouts": 0,
         "eval_initial": 0, "seed": 1, "reject_penalty": -2.0}


def run(*argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, LCM_DEFAULT_URL="memq://")  # nothing may reach a network
    return subprocess.run([sys.executable, "-m", "learner.cli", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env=env)


def one_line_error(r: subprocess.CompletedProcess, *fragments: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, r.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def test_flags_resolve_to_the_measure() -> None:
    assert risk_measure_flags(None, None, None) == (None, None)
    assert risk_measure_flags("cvar", 0.25, None) == ("cvar", 0.25)
    assert risk_measure_flags("mean-variance", None, 0.5) == ("mean_variance", 0.5)
    assert risk_measure_flags("cvar", None, None, {"risk_alpha": 0.1}) == ("cvar", 0.1)  # the config's α
    assert risk_measure_flags("entropic", None, None) == ("entropic", None)
    for args, want in (((None, 0.1, None), "--risk-alpha 0.1: only with --risk-measure cvar"),
                       (("cvar", None, 1.0), "--risk-lambda 1: only with --risk-measure mean-variance"),
                       (("cvar", None, None), "--risk-measure cvar needs --risk-alpha")):
        with pytest.raises(ValueError, match=want):
            risk_measure_flags(*args)


def test_train_settings_carry_the_measure_to_the_objective(tmp_path: Path) -> None:
    o = TrainOptions(out=tmp_path / "r", risk_measure="cvar", risk_alpha=0.25)
    s = TrainSettings.resolve(o, TRAIN)
    assert (s.risk_measure, s.risk_param, s.gamma) == ("cvar", 0.25, 0.0)  # γ is the entropic one's
    risk = s.risk()
    assert risk.measure == "cvar" and risk.measure_param == 0.25
    s = TrainSettings.resolve(TrainOptions(out=tmp_path / "r"), {**TRAIN, "risk_measure": "mean_variance",
                                                                 "risk_lambda": 0.5})
    assert (s.risk_measure, s.risk_param) == ("mean_variance", 0.5)
    s = TrainSettings.resolve(TrainOptions(out=tmp_path / "r"), TRAIN)  # none given: entropic at [train] gamma
    assert (s.risk_measure, s.risk_param, s.gamma) == ("entropic", None, 1.0)
    assert TrainSettings(**s.as_dict()) == s  # stored and read back (runs stored before it: the defaults)
    with pytest.raises(UsageError, match="--gamma 2: the cvar measure has no γ"):
        TrainSettings.resolve(TrainOptions(out=tmp_path / "r", gamma=2.0, risk_measure="cvar", risk_alpha=0.1), TRAIN)
    with pytest.raises(UsageError, match="needs \\[train\\] risk_alpha"):
        TrainSettings.resolve(TrainOptions(out=tmp_path / "r"), {**TRAIN, "risk_measure": "cvar"})
    with pytest.raises(UsageError, match="--risk-measure cvar: vpg takes no risk"):
        check_settings(TrainSettings.resolve(TrainOptions(out=tmp_path / "r", algo="vpg", risk_measure="cvar",
                                                          risk_alpha=0.1), TRAIN), "--rollouts")


@pytest.mark.parametrize(("argv", "fragments"), [
    (["--risk-measure", "cvar"], ["--risk-measure cvar needs --risk-alpha"]),
    (["--risk-alpha", "0.3"], ["--risk-alpha 0.3: only with --risk-measure cvar"]),
    (["--risk-measure", "cvar", "--risk-alpha", "1.5"], ["--risk-alpha", "must be in (0, 1]"]),
    (["--risk-measure", "cvar", "--risk-alpha", "0"], ["--risk-alpha", "must be in (0, 1]"]),
    (["--risk-measure", "mean-variance", "--risk-lambda=-1"], ["--risk-lambda", ">= 0"]),
    (["--risk-measure", "entropic", "--risk-lambda", "1"], ["--risk-lambda 1: only with --risk-measure mean-variance"]),
    (["--risk-measure", "var"], ["--risk-measure", "invalid choice"]),
    (["--algo", "vpg", "--risk-measure", "cvar", "--risk-alpha", "0.1"], ["vpg takes no risk"]),
    (["--algo", "rsnpg", "--gamma", "1", "--risk-measure", "cvar", "--risk-alpha", "0.1"],
     ["--gamma 1: the cvar measure has no γ"]),
])
def test_train_refuses_bad_measure_flags(argv: list[str], fragments: list[str], tmp_path: Path) -> None:
    r = run("train", "--rt-ctrl", str(RT_CTRL), "--quiet", *argv, "--out", str(tmp_path / "run"))
    one_line_error(r, *fragments)
    assert not (tmp_path / "run" / "run.sqlite").exists()


def test_seed_experiment_settings_take_the_measure() -> None:
    config = load_config(TOY_BADMINTON)
    s = settings_from_config(config, 2, measure="cvar", measure_param=0.25)
    assert s.values == (0.0,) and s.measure == "cvar"  # no γ to sweep: one run per seed
    obj = s.objective(0.0)
    assert (obj.measure, obj.measure_param, obj.gamma) == ("cvar", 0.25, 0.0)
    assert settings_from_config(config, 2).objective(2.0).measure == "entropic"
    with pytest.raises(ValueError, match="has no γ or ε to sweep"):
        settings_from_config(config, 2, values=[1.0], measure="mean_variance", measure_param=1.0)
    with pytest.raises(ValueError, match="reps takes no risk at risk over joint"):
        settings_from_config(config, 2, algo="reps", measure="cvar", measure_param=0.1)


@pytest.mark.parametrize(("argv", "fragments"), [
    (["--risk-measure", "cvar"], ["--risk-measure cvar needs --risk-alpha"]),
    (["--risk-lambda", "0.5"], ["--risk-lambda 0.5: only with --risk-measure mean-variance"]),
    (["--risk-measure", "cvar", "--risk-alpha", "2"], ["--risk-alpha", "must be in (0, 1]"]),
    (["--risk-measure", "mean-variance", "--risk-lambda", "inf"], ["--risk-lambda", ">= 0"]),
    (["--algo", "cmaes", "--risk-measure", "cvar", "--risk-alpha", "0.1"], ["cmaes takes no risk"]),
    (["--gammas=-1,1", "--risk-measure", "cvar", "--risk-alpha", "0.1"], ["drop --gammas"]),
])
def test_toy_badminton_refuses_bad_measure_flags(argv: list[str], fragments: list[str], tmp_path: Path) -> None:
    r = run("experiment", "toy-badminton", *argv, "--out", str(tmp_path / "out"))
    one_line_error(r, *fragments)
    assert not (tmp_path / "out" / "summary.json").exists()


def test_toy_badminton_trains_at_cvar(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run("experiment", "toy-badminton", "--risk-measure", "cvar", "--risk-alpha", "0.25", "--seeds", "1",
            "--iterations", "3", "--rollouts", "50", "--quiet", "--no-plots", "--out", str(out))
    assert r.returncode == 0, r.stderr
    import json
    s = json.loads((out / "summary.json").read_text())
    assert (s["settings"]["risk_measure"], s["settings"]["risk_param"]) == ("cvar", 0.25)
    assert [row["gamma"] for row in s["rows"]] == [0.0]
    assert (out / "eval_returns.npz").is_file()


def test_resume_keeps_the_measure(tmp_path: Path) -> None:
    from learner.wam.train.resume import check_resume

    stored = TrainSettings.resolve(TrainOptions(out=tmp_path / "r", risk_measure="cvar", risk_alpha=0.25),
                                   TRAIN).as_dict()
    same = TrainOptions(out=tmp_path / "r", resume=True, risk_measure="cvar", risk_alpha=0.25)
    assert check_resume(stored, same, 1)["risk_measure"] == "cvar"
    for kw, want in (({"risk_measure": "mean-variance"}, "--risk-measure mean-variance: the run in --out was made "
                                                         "with cvar (0.25)"),
                     ({"risk_alpha": 0.5}, "--risk-alpha 0.5")):
        with pytest.raises(UsageError, match=want.replace("(", "\\(").replace(")", "\\)")):
            check_resume(stored, TrainOptions(out=tmp_path / "r", resume=True, **kw), 1)
    old = {k: v for k, v in stored.items() if k not in ("risk_measure", "risk_param")}  # stored before the measure
    with pytest.raises(UsageError, match="made with entropic"):
        check_resume(old, TrainOptions(out=tmp_path / "r", resume=True, risk_measure="cvar", risk_alpha=0.1), 1)


def test_train_headline_names_the_measure() -> None:
    from learner.wam.store.summary import headline

    base = {"algo": "rsnpg", "gamma": 0.0, "workers": 2, "return_rate_per_iteration": [0.5],
            "final_evaluation": None, "rollouts_total": 4, "wall_s": 1.0, "dropped_results": 0}
    s = {**base, "risk_measure": "cvar", "risk_param": 0.25}
    assert headline(s).splitlines()[0].startswith("algorithm            rsnpg (cvar, α = 0.25), 2 workers")
    assert "(γ = 0)" in headline(base).splitlines()[0]


@pytest.mark.parametrize(("kw", "want"), [
    ({"risk_measure": "cvar", "risk_alpha": 1.5}, "--risk-alpha 1.5: must be in (0, 1]"),
    ({"risk_measure": "mean-variance", "risk_lambda": -1.0}, "--risk-lambda -1.0: must be a finite number >= 0"),
    ({"risk_measure": "mean_variance", "risk_lambda": 1.0}, "--risk-measure mean_variance: choose from"),
])
def test_library_call_checks_the_measure_like_the_cli(kw: dict, want: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from learner.wam.train import loop as train_mod

    code = train_mod.train(TrainOptions(out=tmp_path / "run", quiet=True, algo="rsnpg", **kw))
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("learner train: ") and want in err, err
    assert not (tmp_path / "run" / "run.sqlite").exists()
