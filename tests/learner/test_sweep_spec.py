"""The sweep spec is checked before any trial runs: every error names file:line, the key
and what is allowed; a setting a trial's algorithm ignores is an error, as in `learner train`."""

from __future__ import annotations

from pathlib import Path

import pytest

from learner.sweep.spec import SpecError, load_spec

ROOT = Path(__file__).resolve().parents[2]


def spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


BAD = {
    "unknown task": ('task = "nope"\n', ["spec.toml:1", "unknown task", "wam-badminton", "toy-badminton"]),
    "no task": ("[base]\nseed = 1\n", ["task missing"]),
    "unknown top key": ('task = "portfolio"\nseeds = 3\n', ["spec.toml:2", "seeds: unknown key"]),
    "typo in a setting": ('task = "portfolio"\n[base]\nitertions = 3\n', ["spec.toml:3", "itertions", "not a setting",
                                                                         "iterations"]),
    "wrong type": ('task = "toy-badminton"\n[base]\nrollouts = "many"\n', ["spec.toml:3", "rollouts", "integer"]),
    "empty axis": ('task = "toy-badminton"\n[[grid]]\ngamma = []\n', ["spec.toml:3", "gamma = []"]),
    "repeated value": ('task = "toy-badminton"\n[[grid]]\ngamma = [1.0, 1.0]\n', ["gamma", "repeats"]),
    "reps gamma toy": ('task = "toy-badminton"\n[[grid]]\nalgo = "reps"\ngamma = [1.0]\n',
                       ["spec.toml:4", "gamma", "reps ignores γ"]),
    "cmaes gamma wam": ('task = "wam-badminton"\n[base]\nseed = [1, 2]\n[[grid]]\nalgo = "cmaes"\ngamma = [0.5]\n',
                        ["spec.toml:6", "gamma", "cmaes ignores γ"]),
    "reps gamma wam": ('task = "wam-badminton"\n[[grid]]\nalgo = "reps"\ngamma = [1.0, 2.0]\n',
                       ["spec.toml:4", "--gamma 1", "reps ignores γ"]),
    "epsilon for rsnpg": ('task = "wam-badminton"\n[[grid]]\nalgo = "rsnpg"\nepsilon = [0.3]\n',
                          ["spec.toml:4", "rsnpg has no epsilon"]),
    "param of another algo": ('task = "wam-badminton"\n[[grid]]\nalgo = ["rsnpg", "cmaes"]\nrsnpg.kl_bound = [0.1]\n',
                              ["spec.toml:4", "rsnpg.kl_bound", "cmaes, which ignores"]),
    "unknown algo param": ('task = "wam-badminton"\n[[grid]]\nalgo = "reps"\nreps.epsln = 0.3\n',
                           ["spec.toml:4", "reps has no parameter 'epsln'", "epsilon"]),
    "bad algo param value": ('task = "wam-badminton"\n[[grid]]\nalgo = "reps"\nreps.epsilon = [0.3, -1]\n',
                             ["spec.toml:4", "reps.epsilon", "> 0"]),
    "workers over the limit": ('task = "wam-badminton"\n[base]\nworkers = 999\n', ["spec.toml:3", "workers", "1.."]),
    "cmaes rollouts": ('task = "wam-badminton"\n[base]\nalgo = "cmaes"\nrollouts = 3\n',
                       ["spec.toml:4", "rollouts", "at least 4"]),
    "named grid ignored gamma": ('task = "wam-badminton"\n[grids.r]\nalgo = "reps"\ngamma = [1.0]\n',
                                 ["spec.toml:4", "gamma", "reps ignores γ"]),
    "named grid unknown param": ('task = "wam-badminton"\n[grids.r]\nalgo = "reps"\n[grids.r.reps]\nepsln = 0.3\n',
                                 ["spec.toml:4", "reps.epsln", "reps has no parameter 'epsln'"]),
    "grids not tables": ('task = "toy-badminton"\ngrids = 3\n', ["grids must hold tables"]),
    "duplicate trial": ('task = "toy-badminton"\n[[grid]]\ngamma = [1.0]\n[[grid]]\ngamma = [1.0, 2.0]\n',
                        ["both hold the trial"]),
    "too many trials": ('task = "toy-badminton"\n[base]\nseed = [' + ", ".join(map(str, range(200))) + ']\n'
                        '[[grid]]\ngamma = [' + ", ".join(f"{g}.0" for g in range(60)) + ']\n', ["at most 10000"]),
    # Values and files that were tracebacks or passed --check (issue: specs and flags).
    "an array as task": ('task = ["wam-badminton"]\n', ["spec.toml:1", "unknown task"]),
    "a date as a value": ('task = "wam-badminton"\n[base]\nalgo = "reps"\nreps.epsilon = 1979-05-27\n',
                          ["spec.toml:4", "reps.epsilon", "a TOML date is not a setting value"]),
    "a datetime as a seed": ('task = "toy-badminton"\n[base]\nseed = 1979-05-27T07:32:00Z\n',
                             ["spec.toml:3", "seed", "TOML datetime"]),
    "a list inside an axis": ('task = "toy-badminton"\n[base]\ngamma = [[1.0], 2.0]\n', ["spec.toml:3", "a list inside"]),
    "a directory as config": ('task = "wam-badminton"\n[base]\nconfig = "."\n',
                              ["spec.toml:3", "config", "a directory, not a regular file"]),
    "/dev/zero as config": ('task = "wam-badminton"\n[base]\nconfig = "/dev/zero"\n',
                            ["spec.toml:3", "config", "/dev/zero: a device, not a regular file"]),
    "/dev/zero as a toy config": ('task = "toy-badminton"\n[base]\nconfig = "/dev/zero"\n',
                                  ["spec.toml:3", "config", "a device"]),
    "a robot that is not one": ('task = "wam-badminton"\n[base]\nrobot = "/etc/passwd"\n',
                                ["spec.toml:3", "robot", "/etc/passwd:1: not valid TOML"]),
    "a task file as robot": ('task = "wam-badminton"\n[base]\nrobot = "' + str(ROOT / "config/tasks/wam_badminton.toml")
                             + '"\n', ["spec.toml:3", "robot", "missing or bad entry"]),
    "a syntax error": ('task = "toy-badminton"\n[base\nseed = 1\n', ["spec.toml:2", "not valid TOML"]),
}


def test_a_spec_that_is_not_a_regular_file_is_refused_without_reading_it(tmp_path: Path) -> None:
    for p, why in (("/dev/zero", "a device"), (str(tmp_path), "a directory")):
        with pytest.raises(SpecError, match=why):
            load_spec(p)


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_spec_names_file_line_key_and_limit(case: str, tmp_path: Path) -> None:
    text, want = BAD[case]
    with pytest.raises(SpecError) as err:
        load_spec(spec(tmp_path, text))
    msg = str(err.value)
    for f in want:
        assert f in msg, (f, msg)


def test_the_grid_is_the_union_of_products_and_ids_are_stable(tmp_path: Path) -> None:
    text = ('task = "toy-badminton"\n[base]\nseed = [0, 1, 2]\niterations = 3\n'
            '[[grid]]\nalgo = "rsnpg"\ngamma = [-1.0, 0.0, 1.0]\n'
            '[[grid]]\nalgo = "reps"\nepsilon = [0.5]\nreps.kl_regularised = true\n')
    s = load_spec(spec(tmp_path, text))
    assert len(s.trials) == 3 * 3 + 3
    assert {t.settings["seed"] for t in s.trials} == {0, 1, 2}
    assert all(t.settings["iterations"] == 3 for t in s.trials)
    assert "gamma" in s.axes and "seed" in s.axes and "iterations" not in s.axes
    assert len({t.id for t in s.trials}) == len(s.trials)
    again = load_spec(spec(tmp_path, text))
    assert [t.id for t in again.trials] == [t.id for t in s.trials]
    one = next(t for t in s.trials if t.settings.get("gamma") == -1.0 and t.settings["seed"] == 2)
    assert one.id.startswith("algo=rsnpg_gamma=-1_seed=2_")


def test_wam_settings_are_the_train_flags_and_cpus_count_controllers(tmp_path: Path) -> None:
    text = ('task = "wam-badminton"\n[base]\nworkers = 2\niterations = 2\n'
            '[[grid]]\nalgo = "reps"\nepsilon = [0.3, 0.6]\nreps.kl_regularised = false\n')
    s = load_spec(spec(tmp_path, text))
    assert [t.cpus for t in s.trials] == [2, 2]
    from learner.sweep.tasks import sweep_tasks

    argv = sweep_tasks()["wam-badminton"].command(s.trials[0].settings, tmp_path / "t", False, "python")
    assert "--epsilon=0.3" in argv and "--set=train.reps.kl_regularised=false" in argv and "--workers=2" in argv
    assert "--resume" not in argv
    assert "--resume" in sweep_tasks()["wam-badminton"].command(s.trials[0].settings, tmp_path / "t", True, "python")


def test_named_grids_and_arrays_of_grids_make_one_union(tmp_path: Path) -> None:
    text = ('task = "toy-badminton"\n[base]\nseed = [0, 1]\n'
            '[grids.risk]\nalgo = "rsnpg"\ngamma = [-1.0, 1.0]\n'
            '[grids.reps]\nalgo = "reps"\n[grids.reps.reps]\nkl_regularised = [true, false]\n'
            '[[grid]]\nalgo = "vpg"\n')
    s = load_spec(spec(tmp_path, text))
    assert len(s.trials) == 2 * 2 + 2 * 2 + 2
    assert {t.settings.get("reps.kl_regularised") for t in s.trials if t.settings["algo"] == "reps"} == {True, False}


def test_the_shipped_sweep_specs_are_valid() -> None:
    specs = sorted((Path(__file__).resolve().parents[2] / "config" / "sweeps").glob("*.toml"))
    assert specs
    for p in specs:
        assert load_spec(p).trials, p
