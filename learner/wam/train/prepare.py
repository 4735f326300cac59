"""`learner train`'s preparation: every check that needs no controller, then the run store
(a new run's settings, config copies, demonstration and first policy; a resumed run's
through train.resume), before any controller starts. Bad input is a UsageError."""

from __future__ import annotations

import errno
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from learner.files import FileError, make_out_dir, read_text, write_atomic
from learner.policy import GaussianPolicy
from wampaths import config_file
from learner.wam.config.algo_flags import check_algo_flags, parse_set
from learner.wam.config.config_hash import config_hash_files, config_hash_texts
from learner.wam.config.lcm_url import check_lcm_url
from learner.wam.config.options import TrainOptions
from learner.wam.config.settings import TrainSettings, check_flags, check_measure, check_settings
from learner.wam.config.task_file import check_task_file, read_toml
from learner.wam.config.usage import UsageError
from wamlcm.auth import ENV as LAB_KEY_ENV, LabKeyError, MsgAuth
from learner.wam.store.store import RunStore
from learner.wam.strike.demo import design_demo
from learner.wam.strike.task_config import TASK_FILES, load_task
from learner.wam.strike.theta_speed import policy_std, theta_map
from learner.wam.train.resume import check_resumable, resume_hint, resumed_settings, stored_demo
from learner.wam.train.runner import strike_dict

__all__ = ["prepare", "run_config_hash", "lab_key", "store_message", "has_run"]


def run_config_hash(paths: dict) -> str:
    """The hash of the run's own config copies: only controllers reporting it are used."""
    return config_hash_files(paths["robot"], paths["tool"], paths["task"])


def task_path(args: TrainOptions) -> Path:
    if args.config is not None:
        return Path(args.config)
    if args.task not in TASK_FILES:
        raise UsageError(f"--task {args.task}: unknown task; known: {', '.join(sorted(TASK_FILES))}")
    return config_file(TASK_FILES[args.task])


def store_message(exc: BaseException, db_path: Path) -> str:
    """One line for a store that cannot be written (full disk, read-only, ...)."""
    text = getattr(exc, "strerror", None) or str(exc)
    code = getattr(exc, "errno", None)
    if code == errno.ENOSPC or "full" in text.lower():
        return (f"disk full writing {db_path} ({text}); the store keeps every completed rollout: free space and "
                f"resume with: {resume_hint(db_path.parent)}")
    unwritable = not os.access(db_path.parent, os.W_OK) or (db_path.exists() and not os.access(db_path, os.W_OK))
    if code in (errno.EROFS, errno.EACCES, errno.EPERM) or unwritable or "readonly" in text.lower():
        return f"run store {db_path} cannot be written ({text}): make it writable or choose another --out"
    return f"run store {db_path}: {type(exc).__name__}: {text}"


def has_run(db_path: Path) -> bool:
    """True if the store holds a run (a session). A store killed before it held anything
    is not a run (a read-write open rolls back its hot journal); one that cannot be read
    counts as a run, so that nothing is overwritten by mistake."""
    try:
        con = sqlite3.connect(db_path, timeout=10.0)
        try:
            has_meta = con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'meta'").fetchone()
            return bool(has_meta) and con.execute("SELECT 1 FROM meta WHERE key = 'session'").fetchone() is not None
        finally:
            con.close()
    except sqlite3.Error:
        return True


def check_robot_tool(rt_ctrl: Path, robot: Path, tool: Path) -> None:
    """rt_ctrl checks the robot and tool files the way the workers will (--gravity loads
    both and exits), so a bad file is reported before any controller is started."""
    if not os.path.isfile(rt_ctrl) or not os.access(rt_ctrl, os.X_OK):  # (isfile: False for a name too long)
        raise UsageError(f"--rt-ctrl {rt_ctrl}: controller binary missing or not executable (run `make build`)")
    try:
        r = subprocess.run([str(rt_ctrl), "--robot", str(robot), "--tool", str(tool), "--gravity", "0,0,0,0,0,0,0"],
                           capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise UsageError(f"--rt-ctrl {rt_ctrl}: cannot run it: {exc}") from None
    if r.returncode != 0:
        first = (r.stderr.strip().splitlines() or [f"exit code {r.returncode}"])[0]
        raise UsageError(f"robot/tool config rejected by rt_ctrl: {first}")


def lab_key(args: TrainOptions) -> tuple[MsgAuth, str | None]:
    """--lab-key FILE (else $WAM_LAB_KEY): the key and its file, checked now."""
    path = getattr(args, "lab_key", None) or os.environ.get(LAB_KEY_ENV) or None
    try:
        return MsgAuth.from_file(path), path
    except LabKeyError as exc:
        raise UsageError(str(exc)) from None


def prepare(args: TrainOptions) -> dict:
    """Every check that needs no controller; returns what the run needs. UsageError on bad input."""
    check_flags(args)
    check_lcm_url(getattr(args, "lcm_url", None))
    lab_key(args)
    out = Path(args.out)
    db_path = out / "run.sqlite"
    if args.resume:
        check_resumable(out, db_path)
    elif (db_path.exists() or db_path.is_symlink()) and not db_path.is_file():
        raise UsageError(f"{db_path} exists and is not a regular file: choose a new --out")
    elif db_path.exists() and has_run(db_path):
        raise UsageError(f"{db_path} exists: choose a new --out, or pass --resume to continue that run")
    given = {"task": task_path(args), "robot": Path(args.robot) if args.robot is not None else config_file("wam7.toml"),
             "tool": Path(args.tool) if args.tool is not None else config_file("racket.toml")}
    texts: dict[str, str] = {}
    for name, p in given.items():
        _, texts[name] = read_toml(p, {"task": "task config", "robot": "robot config", "tool": "tool config"}[name])
    raw, _ = check_task_file(given["task"])
    parse_set(getattr(args, "set", None))
    if not args.resume:
        check_algo_flags(args, args.algo or raw["train"]["algo"], raw["train"])
        check_measure(args, raw["train"])
    try:
        make_out_dir(out)  # an existing parent folder, never / (learner.files)
    except FileError as exc:
        raise UsageError(str(exc)) from None
    try:
        store = RunStore(db_path)
    except (sqlite3.Error, OSError) as exc:
        raise UsageError(store_message(exc, db_path)) from None
    try:
        ctx = _prepare_store(args, store, out, given, texts, raw)
    except BaseException:
        store.close()
        raise
    return ctx


def _prepare_store(args: TrainOptions, store: RunStore, out: Path, given: dict, texts: dict, raw: dict) -> dict:
    db_path = store.path
    session = store.get_meta("session") if args.resume else None
    if args.resume:
        texts, settings = resumed_settings(args, store, texts)
    else:
        s = TrainSettings.resolve(args, raw["train"])
        check_settings(s, "--rollouts" if args.rollouts is not None else f"{given['task']}: [train] rollouts =")
        settings = s.as_dict()
    # Workers and the learner read the run's own copies of the configs: a file edited
    # after the run started cannot reach a resumed run.
    cfg_dir = out / "config"
    paths = {name: cfg_dir / f"{name}.toml" for name in ("task", "robot", "tool")}
    try:
        cfg_dir.mkdir(exist_ok=True)
        for name, p in paths.items():
            if not p.is_file() or read_text(p, f"{name} copy") != texts[name]:
                write_atomic(p, texts[name])
    except (OSError, FileError) as exc:
        raise UsageError(store_message(exc, db_path)) from None
    raw, _ = check_task_file(paths["task"])
    try:
        task = load_task(paths["task"], paths["robot"], paths["tool"])
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise UsageError(f"robot {given['robot']} / tool {given['tool']}: missing or bad entry {exc}") from None
    if not args.attach:
        check_robot_tool(Path(args.rt_ctrl), paths["robot"], paths["tool"])
    demo_strike = stored_demo(store) if session is not None else None
    demo = None  # designed now for a new run; a resumed one keeps its stored demonstration
    if demo_strike is None:
        if not args.quiet:  # the progress bar starts once the workers are up
            print(f"learner train: {out}: designing the demonstration, then starting the workers", file=sys.stderr)
        try:
            demo = design_demo(task)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise UsageError(f"{given['task']}: [demo] cannot design the demonstration: {exc}") from None
        demo_strike = demo.strike
    pol = task.table("policy")
    tmap = theta_map(demo_strike, task.dmp.n_basis, pol)
    try:
        s = TrainSettings(**settings)
        risk = s.risk()  # the run's estimator, built once
        updater = s.updater(risk)
    except ValueError as exc:
        raise UsageError(f"{given['task']}: [train.{settings['algo']}]: {exc}") from None
    argv = args.as_args()
    try:
        with store.transaction():
            if session is None:
                session = f"{time.strftime('%Y%m%d%H%M%S')}-{os.getpid()}"
                store.set_meta("session", session)
                store.set_meta("settings", settings)
                store.set_meta("noise_seeds", "position")
                store.set_meta("args", argv)
                store.set_meta("config_files", {str(given[n]): texts[n] for n in ("task", "robot", "tool")})
                store.set_meta("config_texts", texts)
                store.set_meta("config_hash", config_hash_texts(texts))  # check-store verifies the texts
                store.set_meta("demo", demo.summary())
                store.set_meta("demo_strike", strike_dict(demo.strike))
                store.set_meta("theta_layout", {k: [v.start, v.stop] for k, v in tmap.slices.items()})
                std0 = policy_std(tmap, pol)
                p0 = GaussianPolicy(tmap.theta0(), std=std0)
                store.add_policy(0, p0.mean, p0.cov, p0.diagonal)
            else:
                if settings != store.get_meta("settings"):
                    store.set_meta("settings", settings)  # --iterations extended
                if demo is not None:
                    store.set_meta("demo_strike", strike_dict(demo.strike))
            sess_id = store.start_session(argv)
    except (sqlite3.Error, OSError) as exc:
        raise UsageError(store_message(exc, db_path)) from None
    return dict(store=store, out=out, db_path=db_path, session=session, settings=settings, task=task, tmap=tmap,
                risk=risk, updater=updater, sess_id=sess_id, paths=paths, given=given)

