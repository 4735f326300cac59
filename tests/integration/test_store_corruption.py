"""A corrupted run store is one line and exit 2 for every command that reads it.

One real run (real LCM and rt_ctrl, inside scripts/netns_run.sh), copied and damaged in
each way: a schema version this learner does not know (99, and 4 = the next one), a
dropped `batches` table, an edited config text (against the stored config hash), a
strike stored as "{", a θ that is not one, bad settings / policy / statistics JSON, a
truncated file and one overwritten with garbage. `check-store` fails on each (exit 2,
one line naming what is wrong); `export`, `export-store`, `play` and `train --resume`
refuse it in one line with exit 2, before they start anything.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import sqlite3
from pathlib import Path

import pytest

from learner import cli

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))

# name -> (SQL that damages the store, or a file operation; what check-store's line must name)
CORRUPTIONS = {
    "version_99": ("PRAGMA user_version = 99", "schema version 99"),
    "version_4": ("PRAGMA user_version = 4", "schema version 4"),
    "no_batches": ("DROP TABLE batches", "table batches missing"),
    "config_edited": ("UPDATE meta SET value = json_set(value, '$.task', json_extract(value, '$.task') || '# edited') "
                      "WHERE key = 'config_texts'", "a config text was edited"),
    "strike_open_brace": ("UPDATE samples SET strike = '{' WHERE sample_id = (SELECT MIN(sample_id) FROM samples)",
                          "strike: not valid JSON"),
    "strike_shape": ("UPDATE samples SET strike = '{\"q_start\": [1, 2]}' WHERE sample_id = "
                     "(SELECT MAX(sample_id) FROM samples)", "strike: q_start"),
    "theta": ("UPDATE samples SET theta = '\"x\"' WHERE sample_id = 0", "sample 0 theta"),
    "settings": ("UPDATE meta SET value = '{\"algo\": 1' WHERE key = 'settings'", "meta settings: not valid JSON"),
    "settings_key": ("UPDATE meta SET value = json_remove(value, '$.rollouts') WHERE key = 'settings'",
                     "key rollouts missing"),
    "policy": ("UPDATE policies SET mean = '[1, 2' WHERE iteration = 0", "policy 0 mean"),
    "policy_cov": ("UPDATE policies SET cov = '[1]' WHERE iteration = 1", "policy 1 cov"),
    "stats": ("UPDATE iterations SET stats = 'nan' WHERE iteration = 0", "iteration 0 stats"),
    "demo_strike": ("UPDATE meta SET value = '[]' WHERE key = 'demo_strike'", "meta demo_strike"),
    "truncated": ("truncate", "not a readable run store"),
    "garbage": ("garbage", "not a readable run store"),
}


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("corrupt") / "run"
    code = cli.main(["train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet", "--no-lcm-log", "--iterations",
                     "1", "--rollouts", "2", "--workers", "1", "--eval-initial", "0", "--eval-rollouts", "1"])
    assert code == 0
    return out


def _learner(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(list(argv))
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, err.getvalue()


def _damage(run: Path, dest: Path, how: str) -> Path:
    shutil.copytree(run, dest)
    db_path = dest / "run.sqlite"
    if how == "truncate":
        os.truncate(db_path, db_path.stat().st_size // 2)
    elif how == "garbage":
        with open(db_path, "r+b") as f:
            f.write(b"not a database" * 8)
    else:
        db = sqlite3.connect(db_path)
        db.execute(how)
        db.commit()
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        db.close()
    return dest


def test_the_intact_run_passes(run_dir: Path, tmp_path: Path) -> None:
    code, err = _learner("check-store", str(run_dir))
    assert code == 0, err
    assert _learner("export", str(run_dir), "--out", str(tmp_path / "s.json"))[0] == 0


@pytest.mark.parametrize("name", sorted(CORRUPTIONS))
def test_every_command_refuses_a_corrupted_store_in_one_line(name: str, run_dir: Path, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    how, named = CORRUPTIONS[name]
    d = _damage(run_dir, tmp_path / name, how)
    before = (d / "run.sqlite").read_bytes()
    from learner.wam.play import play
    from learner.wam.train import loop

    def no_work(*_a: object, **_k: object) -> None:
        raise AssertionError("a command started its work on a corrupted store")

    monkeypatch.setattr(play, "record_traces", no_work)
    monkeypatch.setattr(loop, "_run", no_work)
    for argv in (["check-store", str(d)], ["show", str(d)], ["export", str(d), "--out", str(tmp_path / "s.json")],
                 ["export-store", str(d), "--dest", str(tmp_path)], ["play", str(d), "--out", str(tmp_path / "p")],
                 ["train", "--rt-ctrl", str(RT_CTRL), "--out", str(d), "--resume", "--quiet", "--no-lcm-log"]):
        code, err = _learner(*argv)
        lines = [x for x in err.splitlines() if x.strip()]
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, (argv[0], code, err)
        assert named in lines[0], (argv[0], lines[0])
    assert (d / "run.sqlite").read_bytes() == before  # nothing wrote into it
    assert not (tmp_path / "s.json").exists() and not (tmp_path / "p").exists()
