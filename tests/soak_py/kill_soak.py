"""Kill -9 soak of `learner train`: SIGKILL the learner at random moments (and some of its
controllers), resume each time, then check the store and compare it with an
uninterrupted run of the same settings.

    python -m tests.soak_py.kill_soak --kills 25 --worker-kills 8 --out runs/soak

(inside scripts/netns_run.sh; `make soak` runs it through scripts/soak_py.sh). Prints
the figures: kills survived, worker kills, sessions, rollouts lost, rollouts counted
twice, batches short, replayed updates, and whether every stored result and policy
equals the uninterrupted run's. Exit status 0 only if all of them are clean.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))


def _cmd(out: Path, settings: dict, resume: bool) -> list[str]:
    cmd = [sys.executable, "-m", "learner.cli", "train", "--rt-ctrl", str(RT_CTRL), "--quiet", "--out", str(out)]
    for k, v in settings.items():
        cmd += [f"--{k.replace('_', '-')}", str(v)]
    return cmd + (["--resume"] if resume else [])


def _children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _has_run(db: Path) -> bool:
    """A killed first session may leave an empty store: that one is started afresh (as a
    user would: --resume on a store without a run is an error)."""
    if not db.exists():
        return False
    try:
        con = sqlite3.connect(db, timeout=5.0)  # read-write: rolls back a hot journal
        try:
            return con.execute("SELECT 1 FROM meta WHERE key = 'session'").fetchone() is not None
        finally:
            con.close()
    except sqlite3.Error:
        return False


def _workers(pid: int) -> list[int]:
    out = []
    for c in _children(pid):
        try:
            if "--backend" in Path(f"/proc/{c}/cmdline").read_text(errors="replace"):
                out.append(c)
        except OSError:
            pass
    return out


def _results(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
        try:
            return int(con.execute("SELECT COUNT(*) FROM results").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return -1


def check(out: Path) -> dict:
    r = subprocess.run([sys.executable, "-m", "learner.cli", "check-store", "--json", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    info = json.loads(r.stdout) if r.stdout.strip().startswith("{") else {"defect_list": [r.stderr]}
    info["returncode"] = r.returncode
    return info


def snapshot(out: Path) -> dict:
    """Every stored result's outcome by (kind, iteration, index) and every policy."""
    con = sqlite3.connect(f"file:{out / 'run.sqlite'}?mode=ro", uri=True)
    try:
        res = {(k, i, j): (s, rw, ret) for k, i, j, s, rw, ret in
               con.execute("SELECT kind, iteration, sample_index, status, reward, returned FROM results")}
        pol = {i: (m, c) for i, m, c in con.execute("SELECT iteration, mean, cov FROM policies")}
        thetas = {(k, i, j): t for k, i, j, t in con.execute("SELECT kind, iteration, sample_index, theta FROM samples")}
    finally:
        con.close()
    return {"results": res, "policies": pol, "thetas": thetas}


def soak(out: Path, settings: dict, kills: int, worker_kills: int, seed: int, max_delay: float = 2.5,
         log=print) -> dict:
    rnd = random.Random(seed)
    db = out / "run.sqlite"
    done_kills = done_worker_kills = sessions = 0
    settings = dict(settings)
    worker_kill_at = set(rnd.sample(range(kills), min(worker_kills, kills)))
    while True:
        resume = _has_run(db)
        proc = subprocess.Popen(_cmd(out, settings, resume), cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        sessions += 1
        if done_kills >= kills:
            _, err = proc.communicate(timeout=900)
            if proc.returncode != 0:
                raise RuntimeError(f"final session exited {proc.returncode}: {err[-2000:]}")
            break
        # A quarter of the kills land in the start-up (store creation, config copies, meta),
        # the rest once the controllers are up, at a random moment of the rollouts.
        t0 = time.monotonic()
        if rnd.random() < 0.25:
            delay = rnd.uniform(0.0, 3.0)
        else:
            while time.monotonic() - t0 < 60 and proc.poll() is None and not _workers(proc.pid):
                time.sleep(0.02)
            delay = time.monotonic() - t0 + rnd.uniform(0.0, max_delay)
        end = t0 + delay
        worker_killed = False
        while time.monotonic() < end and proc.poll() is None:
            time.sleep(0.02)
            if done_kills in worker_kill_at and not worker_killed and time.monotonic() > end - 0.5 * (end - t0) / 2:
                kids = _workers(proc.pid)
                if kids:
                    os.kill(rnd.choice(kids), signal.SIGKILL)
                    worker_killed = True
                    done_worker_kills += 1
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            done_kills += 1
            log(f"kill {done_kills:2d}/{kills} after {delay:.2f} s: {_results(db)} results stored"
                + (" (a worker killed first)" if worker_killed else ""))
        else:
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise RuntimeError(f"session exited {proc.returncode}: {err[-2000:]}")
            # Finished before the kills were all done: extend the run (resume may grow --iterations).
            settings["iterations"] = int(settings["iterations"]) + 2
            log(f"run finished; extending to {settings['iterations']} iterations")
    info = check(out)
    return {"kills": done_kills, "worker_kills": done_worker_kills, "sessions": sessions,
            "final_settings": settings, "check": info}


def compare(out: Path, ref: Path) -> dict:
    a, b = snapshot(out), snapshot(ref)
    common = set(b["results"])
    lost = sorted(k for k in common if k not in a["results"])
    differ = sorted(k for k in common & set(a["results"]) if a["results"][k] != b["results"][k])
    pol_differ = sorted(i for i in b["policies"] if a["policies"].get(i) != b["policies"][i])
    th_differ = sorted(k for k in b["thetas"] if a["thetas"].get(k) != b["thetas"][k])
    return {"reference_results": len(common), "missing_vs_reference": len(lost), "results_differ": len(differ),
            "policies_differ": len(pol_differ), "thetas_differ": len(th_differ), "first_differ": (differ or lost)[:3]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=25)
    ap.add_argument("--worker-kills", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="runs/soak_py")
    ap.add_argument("--iterations", type=int, default=16)
    ap.add_argument("--rollouts", type=int, default=10)
    a = ap.parse_args(argv)
    out = Path(a.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    settings = {"algo": "cmaes", "iterations": a.iterations, "rollouts": a.rollouts, "workers": 2,
                "eval_initial": 10, "eval_rollouts": 10, "seed": a.seed}
    r = soak(out / "killed", settings, a.kills, a.worker_kills, a.seed)
    ref = out / "reference"
    subprocess.run(_cmd(ref, r["final_settings"], False), cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    cmp = compare(out / "killed", ref)
    c = r["check"]
    figures = {
        "kills_survived": r["kills"], "worker_kills": r["worker_kills"], "sessions": r["sessions"],
        "rollouts_stored": c.get("results"), "rollouts_lost": c.get("missing_results", 0) + cmp["missing_vs_reference"],
        "rollouts_double_counted": c.get("duplicates", 0), "short_batches": c.get("short_batches", 0),
        "replayed_updates": f"{c.get('replay_match')}/{c.get('replayed')}", "store_defects": c.get("defect_list"),
        **cmp,
    }
    print(json.dumps(figures, indent=2))
    clean = (c["returncode"] == 0 and figures["rollouts_lost"] == 0 and figures["rollouts_double_counted"] == 0
             and cmp["results_differ"] == 0 and cmp["policies_differ"] == 0)
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
