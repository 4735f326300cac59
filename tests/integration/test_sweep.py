"""`learner sweep` end to end: a small grid of WAM trials on a local Ray instance (two at a
time, each with its own controllers and LCM channels), resuming a sweep (finished trials are
not run again) and a trial killed mid-run (resumed from its store, not restarted).
Runs inside scripts/netns_run.sh (`make test`): LCM multicast and Ray stay on loopback."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"


def _needs_netns() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast and Ray need the test namespace)")


def sweep(spec: Path, out: Path, *extra: str, timeout: float = 600, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, WAM_RT_CTRL=str(RT_CTRL), **env))


def trials(out: Path) -> dict[str, dict]:
    return {d.name: json.loads((d / "trial.json").read_text()) for d in (out / "trials").iterdir()
            if (d / "trial.json").is_file()}


WAM_SPEC = """task = "wam-badminton"
[base]
seed = [1, 2]
iterations = 2
rollouts = 4
workers = 1
eval_rollouts = 4
eval_initial = 0
[[grid]]
algo = "rsnpg"
gamma = 0.5
"""


def test_a_small_grid_on_a_local_ray_instance(tmp_path: Path) -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail("Ray missing: it is the sweep extra, pip install '.[sweep]' (`make setup` installs it)")
    _needs_netns()
    spec = tmp_path / "spec.toml"
    spec.write_text(WAM_SPEC)
    out = tmp_path / "sweep"
    # a cluster registered on the machine (RAY_ADDRESS, or a `ray start`) is not joined: no --address, a local instance
    r = sweep(spec, out, "--num-cpus", "2", RAY_ADDRESS="127.0.0.1:1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr == "" and "network_util" not in r.stdout  # Ray's own output is in the sweep's log
    assert (out / "sweep.log").stat().st_size > 0
    got = trials(out)
    assert len(got) == 2 and all(t["state"] == "finished" for t in got.values())
    urls = {t["attempts"][0]["lcm_url"] for t in got.values()}
    assert len(urls) == 2  # each trial its own LCM channels
    for name, t in got.items():
        s = json.loads((out / "trials" / name / "summary.json").read_text())
        assert s["iterations"] == 2 and s["rollouts_train"] == 8
        assert s["dropped_results"] == 0, s["pool"]  # no trial heard another's controllers
        assert (out / "trials" / name / "run.sqlite").is_file()
    doc = json.loads((out / "sweep.json").read_text())
    assert len(doc["rows"]) == 1 and doc["rows"][0]["n"] == 2 and sorted(doc["rows"][0]["seeds"]) == [1, 2]
    row = doc["rows"][0]
    assert len(row["J_gamma"]["per_seed"]) == 2 and row["J_gamma"]["mean"] is not None
    assert len(row["curves"]["return_rate"]["mean"]) == 2
    for stem in ("learning_curves",):
        assert (out / f"{stem}.png").stat().st_size > 0 and (out / f"{stem}.pdf").stat().st_size > 0
    assert "2/2 trials finished" in r.stdout and "[2/2]" in r.stdout


TOY_SPEC = """task = "toy-badminton"
[base]
seed = [0, 1]
iterations = 4
rollouts = 50
eval_rollouts = 500
curve_samples = 200
[[grid]]
algo = "rsnpg"
gamma = [-2.0, 2.0]
"""


def test_a_resumed_sweep_does_not_rerun_finished_trials(tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(TOY_SPEC)
    out = tmp_path / "sweep"
    r = sweep(spec, out, "--local")
    assert r.returncode == 0, r.stderr
    first = trials(out)
    assert len(first) == 4 and all(len(t["attempts"]) == 1 for t in first.values())
    stamps = {n: (out / "trials" / n / "summary.json").stat().st_mtime_ns for n in first}
    # One trial "crashed": its record says running. Only it runs again, from scratch (no store), recorded so.
    crashed = sorted(first)[0]
    rec = first[crashed]
    rec["state"] = "running"
    (out / "trials" / crashed / "trial.json").write_text(json.dumps(rec))
    r = sweep(spec, out, "--local")
    assert r.returncode == 0, r.stderr
    assert "3 finished before, 1 to run" in r.stdout
    again = trials(out)
    for n in first:
        if n == crashed:
            assert [a["mode"] for a in again[n]["attempts"]] == ["new", "restarted"]
        else:
            assert again[n]["attempts"] == first[n]["attempts"]
            assert (out / "trials" / n / "summary.json").stat().st_mtime_ns == stamps[n]
    # The restart draws the same numbers (every draw comes from the seed).
    doc = json.loads((out / "sweep.json").read_text())
    assert len(doc["rows"]) == 2 and all(row["n"] == 2 for row in doc["rows"])
    r = sweep(spec, out, "--local")
    assert "4 finished before, 0 to run" in r.stdout


def test_sigterm_ends_a_ray_sweep_with_one_line_and_it_resumes(tmp_path: Path) -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail("Ray missing: it is the sweep extra, pip install '.[sweep]' (`make setup` installs it)")
    _needs_netns()
    spec = tmp_path / "spec.toml"
    spec.write_text(TOY_SPEC.replace("iterations = 4", "iterations = 100").replace("rollouts = 50", "rollouts = 200")
                    .replace("gamma = [-2.0, 2.0]", "gamma = 2.0"))
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out), "--num-cpus", "1"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list((out / "trials").glob("*/trial.log")):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)  # a trial is running (seconds before its end)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 130 and time.monotonic() - t0 < 90, err
    assert err.strip().splitlines() == ["learner sweep: interrupted; finished trials are kept, the others resume with "
                                        "the same command"], err
    recs = trials(out)
    cut = [t for t in recs.values() if t["state"] != "finished"]
    assert cut and all(t["attempts"][-1]["error"] == "the sweep was interrupted" for t in cut)
    r = sweep(spec, out, "--num-cpus", "2")
    assert r.returncode == 0, r.stdout + r.stderr
    again = trials(out)
    for t in cut:
        a = again[t["id"]]
        assert a["state"] == "finished"
        if a["attempts"][-1].get("taken"):  # its run had completed as the signal came: taken, not rerun
            assert len(a["attempts"]) == len(t["attempts"]) and a["attempts"][-1]["exit_code"] == 0
        else:
            assert a["attempts"][-1]["mode"] == "restarted" and len(a["attempts"]) == len(t["attempts"]) + 1
    for n, t in recs.items():
        if t["state"] == "finished":
            assert again[n]["attempts"] == t["attempts"]  # not run again


KILL_SPEC = """task = "wam-badminton"
[base]
seed = 3
iterations = 8
rollouts = 6
workers = 1
eval_rollouts = 0
eval_initial = 0
[[grid]]
algo = "rsnpg"
gamma = 0.5
"""


def _iterations_done(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
        try:
            return int(con.execute("SELECT COUNT(*) FROM iterations").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def test_a_trial_killed_mid_run_is_resumed_not_restarted(tmp_path: Path) -> None:
    _needs_netns()
    spec = tmp_path / "spec.toml"
    spec.write_text(KILL_SPEC)
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out), "--local"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            env=dict(os.environ, WAM_RT_CTRL=str(RT_CTRL)))
    deadline = time.monotonic() + 300
    db = None
    while time.monotonic() < deadline:
        ds = [d for d in (out / "trials").glob("*") if (d / "run.sqlite").is_file()] if (out / "trials").is_dir() else []
        if ds and _iterations_done(ds[0] / "run.sqlite") >= 2:
            db = ds[0] / "run.sqlite"
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    assert db is not None, "the trial never got 2 iterations done"
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its trial and the trial's controllers: a crash
    proc.wait(timeout=30)
    done_before = _iterations_done(db)
    assert 2 <= done_before < 8
    con = sqlite3.connect(db)
    before = con.execute("SELECT sample_id, theta FROM samples WHERE kind = 'train' ORDER BY sample_id").fetchall()
    con.close()
    rec = json.loads((db.parent / "trial.json").read_text())
    assert rec["state"] == "running"

    r = sweep(spec, out, "--local")
    assert r.returncode == 0, r.stdout + r.stderr
    rec = json.loads((db.parent / "trial.json").read_text())
    assert [a["mode"] for a in rec["attempts"]] == ["new", "resumed"]
    assert "--resume" in rec["attempts"][1]["argv"]
    s = json.loads((db.parent / "summary.json").read_text())
    assert s["iterations"] == 8 and s["sessions"] == 2
    assert s["rollouts_train"] == 8 * 6  # nothing counted twice, nothing lost
    con = sqlite3.connect(db)
    after = con.execute("SELECT sample_id, theta FROM samples WHERE kind = 'train' ORDER BY sample_id").fetchall()
    con.close()
    assert after[:len(before)] == before  # the samples stored before the kill were kept, not redrawn
    check = subprocess.run([sys.executable, "-m", "learner", "check-store", str(db.parent)], cwd=ROOT,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr


def test_without_a_shared_filesystem_trial_folders_come_back_as_bytes(tmp_path: Path) -> None:
    """The remote-cluster path on a local instance: each task works in a scratch folder of
    its node and returns the folder as tar.gz bytes, unpacked into DIR/trials/<id>/."""
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail("Ray missing: it is the sweep extra, pip install '.[sweep]' (`make setup` installs it)")
    _needs_netns()
    from learner.sweep.cluster.head import run_ray
    from learner.sweep.spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text(TOY_SPEC.replace("seed = [0, 1]", "seed = [0]"))
    s = load_spec(spec)
    trials_dir = tmp_path / "sweep" / "trials"
    trials_dir.mkdir(parents=True)
    seen: list[str] = []
    recs = run_ray(s.trials, trials_dir, lambda i, n, t, rec, dt: seen.append(t.id), num_cpus=2, shared_fs=False)
    assert sorted(seen) == sorted(t.id for t in s.trials) and all(r["state"] == "finished" for r in recs)
    for t in s.trials:
        d = trials_dir / t.id
        rec = json.loads((d / "trial.json").read_text())
        assert rec["state"] == "finished" and (d / "summary.json").is_file() and (d / "landing.png").is_file()
        ran_in = Path(rec["attempts"][0]["node_dir"])
        assert ran_in != d and ran_in.name == t.id  # it ran elsewhere; what is here came back as bytes
        assert rec["attempts"][0]["argv"][-1] == str(d)  # paths in what came back name the head's folder
        assert not ran_in.exists()  # the node's folder is removed once the head holds it


def test_pack_and_unpack_replace_a_folder(tmp_path: Path) -> None:
    from learner.sweep.runner import pack, unpack

    src = tmp_path / "a"
    (src / "sub").mkdir(parents=True)
    (src / "x.txt").write_text("one")
    (src / "sub" / "y.bin").write_bytes(bytes(range(256)))
    dest = tmp_path / "b"
    dest.mkdir()
    (dest / "stale").write_text("old")
    unpack(pack(src), dest)
    assert (dest / "x.txt").read_text() == "one" and (dest / "sub" / "y.bin").read_bytes() == bytes(range(256))
    assert not (dest / "stale").exists()


@pytest.mark.parametrize("python_filter", [True, False], ids=["with-data-filter", "python-3.11.2"])
def test_unpack_refuses_members_outside_the_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   python_filter: bool) -> None:
    """Trial bytes come from another host; Debian 12's Python (3.11.2) has no tarfile filter."""
    import io
    import tarfile

    from learner.sweep.runner import pack, unpack

    if not python_filter:
        monkeypatch.delattr(tarfile, "data_filter", raising=False)
    src = tmp_path / "a"
    src.mkdir()
    (src / "x.txt").write_text("one")
    dest = tmp_path / "b"
    unpack(pack(src), dest)
    assert (dest / "x.txt").read_text() == "one"

    for name, kind in (("../evil.txt", tarfile.REGTYPE), ("/abs.txt", tarfile.REGTYPE), ("link", tarfile.SYMTYPE)):
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            info = tarfile.TarInfo(name)
            info.type = kind
            if kind == tarfile.SYMTYPE:
                info.linkname = "/etc/passwd"
                tar.addfile(info)
            else:
                info.size = 3
                tar.addfile(info, io.BytesIO(b"bad"))
        with pytest.raises(ValueError, match="trial archive"):
            unpack(buf.getvalue(), tmp_path / "c")
    assert not (tmp_path / "evil.txt").exists()
