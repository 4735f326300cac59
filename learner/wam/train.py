"""`learner train`: risk-sensitive policy search for the WAM badminton return.

One iteration: sample M strikes θ ~ N(μ, Σ) (θ = DMP weights, Δq_hit, Δt_hit; see
learner.wam.strike.ThetaMap), run them on the controller workers over LCM, store each
result as it arrives, then update the policy with the chosen algorithm on the rewards
the simulator reports. After the last iteration the final mean policy is evaluated on a
fresh batch of serves; that return rate is `return_rate_final` (docs/training.md).

Every flag and config key is checked before a controller starts (learner.wam.settings);
bad input, a store that cannot be written, a full disk and Ctrl-C end with one line on
stderr (exit 2, or 130 after Ctrl-C) and a consistent store that `--resume` continues.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from learner import algos
from learner.files import FileError, make_out_dir, read_text, write_atomic
from learner.policy import GaussianPolicy
from learner.wam.settings import ALGO_PARAM_FLAGS, TrainOptions, TrainSettings, UsageError, check_algo_flags, \
    check_flags, check_resume, check_settings, check_task_file, parse_set, read_toml
from learner.wam.store import RESULT_FIELDS, ResultRow, RunStore
from learner.wam.summary import FAULT, OK, REJECTED, batch_inputs, batch_returns, build_summary, headline, stats, \
    write_json
from wampaths import config_file, rt_ctrl_binary
from learner.wam import risk_batch
from learner.wam.demo import design_demo
from learner.wam.strike import Strike, ThetaMap
from learner.wam.task_config import TASK_FILES, TaskConfig, load_task
from learner.wam.theta_speed import policy_std, theta_map
from learner.wam.workers import Job, PoolError, WorkerPool, WorkerSpec
from learner.wam.config_hash import config_hash_files, config_hash_texts
from learner.wam.lcm_log import LcmLogger
from wamlcm.auth import ENV as LAB_KEY_ENV, LabKeyError, MsgAuth
from learner.wam.tensorboard_log import RunLog


def run_config_hash(paths: dict) -> str:
    """The hash of the run's own config copies: only controllers reporting it are used."""
    return config_hash_files(paths["robot"], paths["tool"], paths["task"])

__all__ = ["add_parser", "train", "TrainOptions", "TrainSettings", "batch_returns", "policy_from_store",
           "sampling_rng"]

EXAMPLES = """examples:
  learner train --task wam-badminton --algo cmaes --iterations 30 --rollouts 24 --workers 2 --out runs/cma
  learner train --task wam-badminton --algo rsnpg --gamma 0.5 --iterations 60 --rollouts 40 --workers 2 --out runs/rsnpg
  learner train --task wam-badminton --algo reps --epsilon 0.3 --workers 2 --out runs/reps_eps03
  learner train --task wam-badminton --algo reps --set train.reps.kl_regularised=false --out runs/reps_plain
  learner train --task wam-badminton --algo reps --workers 2 --attach --out runs/attached
  learner train --task wam-badminton --out runs/cma --resume          # continue a crashed run
  learner train --out runs/cma --resume --iterations 50               # extend it

Settings not given on the command line come from the task config's [train] table.
With --resume only --workers, --attach, --rt-ctrl and a larger --iterations may differ.
Run inside scripts/netns_run.sh (LCM multicast on loopback only).
"""



class _Stop(Exception):
    """SIGTERM: stop like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def policy_from_store(store: RunStore, iteration: int) -> GaussianPolicy | None:
    got = store.policy(iteration)
    if got is None:
        return None
    mean, cov, diag = got
    return GaussianPolicy(mean, std=np.sqrt(cov)) if diag else GaussianPolicy(mean, cov)


def sampling_rng(seed: int, iteration: int) -> np.random.Generator:
    """The generator that samples iteration `iteration`'s θ: one per iteration, so a
    resumed run draws what an uninterrupted one would."""
    return np.random.default_rng(np.random.SeedSequence([seed, iteration]))


def noise_seed(seed: int, sample_id: int) -> int:
    """Serve-noise seed of a sample: fixed by the run seed and the sample id, so a resent
    sample sees the same serve."""
    return int(np.random.SeedSequence([seed, sample_id]).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


_KIND_CODE = {"train": 0, "eval_demo": 1, "eval_final": 2}


def serve_seed(seed: int, kind: str, iteration: int, index: int) -> int:
    """Serve-noise seed of a sample by its place in the run (runs since store schema 2,
    meta noise_seeds = "position"): a resumed or extended run gives each batch the serves
    an uninterrupted run would, and evaluation serves never repeat training ones."""
    ss = np.random.SeedSequence([seed, 1 + _KIND_CODE[kind], iteration, index])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def sample_seed(rule: str, seed: int, sample_id: int, kind: str, iteration: int, index: int) -> int:
    """The noise seed under a store's rule: "position" (serve_seed) or "sample_id" (noise_seed, older runs)."""
    return serve_seed(seed, kind, iteration, index) if rule == "position" else noise_seed(seed, sample_id)


def strike_dict(s: Strike) -> dict:
    return {"q_start": s.q_start, "q_hit": s.q_hit, "qd_hit": s.qd_hit, "t_hit": s.t_hit, "t_end": s.t_end,
            "weights": s.weights}


def _result_outcome(msg: object) -> dict:
    out = {}
    for k in RESULT_FIELDS:
        v = getattr(msg, k)
        out[k] = (int(v) if isinstance(v, bool) else float(v)) if v is not None else None
        if isinstance(out[k], float) and not math.isfinite(out[k]):
            out[k] = None
    return out


class Runner:
    """Runs batches of θ on the pool and writes everything to the store."""

    def __init__(self, pool: WorkerPool, store: RunStore, tmap: ThetaMap, seed: int, progress: object | None = None):
        self.pool, self.store, self.tmap, self.seed = pool, store, tmap, seed
        self.progress = progress
        self.next_id = store.max_sample_id() + 1
        self.seed_rule = store.get_meta("noise_seeds", "sample_id")

    def _new(self, kind: str, iteration: int, i: int, th: np.ndarray,
             seeds: list[int] | None = None) -> tuple[int, int, int, np.ndarray, dict]:
        sid = self.next_id
        self.next_id += 1
        ns = seeds[i] if seeds is not None else sample_seed(self.seed_rule, self.seed, sid, kind, iteration, i)
        return sid, i, ns, th, strike_dict(self.tmap.strike(th))

    def run(self, kind: str, iteration: int, thetas: np.ndarray | None = None,
            seeds: list[int] | None = None) -> list[dict]:
        """Run (or finish) the batch `kind`/`iteration`; returns one result row per sample, in order.

        A new batch is stored whole (one transaction) before anything is sent; a short
        batch of an older store is topped up with `thetas` at its missing indices."""
        existing = self.store.samples(kind, iteration)
        if not existing:
            assert thetas is not None
            self.store.add_batch(kind, iteration, [self._new(kind, iteration, i, th, seeds) for i, th in enumerate(thetas)])
            existing = self.store.samples(kind, iteration)
        elif thetas is not None and (len(existing) < len(thetas) or self.store.batch_size(kind, iteration) is None):
            have = {r["sample_index"] for r in existing}
            self.store.top_up_batch(kind, iteration, len(thetas),
                                    [self._new(kind, iteration, i, th, seeds) for i, th in enumerate(thetas)
                                     if i not in have])
            existing = self.store.samples(kind, iteration)
        jobs = [
            Job(r["sample_id"], iteration, r["sample_index"], r["noise_seed"], self.tmap.strike(r["theta"]), kind,
                attempt=r["attempts"] - 1)  # attempt numbers go on across sessions
            for r in existing if not self.store.has_result(r["sample_id"])
        ]

        def on_result(job: Job, msg: object) -> None:
            row = ResultRow(job.sample_id, kind, job.iteration, job.sample_index, int(msg.attempt), msg.controller_id,
                            int(msg.status), msg.reason, _result_outcome(msg))
            if self.store.add_result(row) and msg.status == REJECTED:
                self.store.add_event("rejected", msg.reason, job.sample_id, msg.controller_id)
            elif msg.status == FAULT:
                self.store.add_event("fault", msg.reason, job.sample_id, msg.controller_id)
            if self.progress is not None:
                self.progress.update(1)

        if jobs:
            self.pool.run(jobs, on_result)
        rows = self.store.results(kind, iteration)
        if len(rows) != len(existing):
            raise RuntimeError(f"batch {kind}/{iteration}: {len(rows)} results for {len(existing)} samples")
        return rows


def _plots(out: Path, store: RunStore, task: TaskConfig, summary: dict) -> dict[str, str]:
    """learning_curve and landing_points (learner.wam.run_figures); none, with a warning,
    where matplotlib is not installed (e.g. a lean image on the robot's PC): the run is kept."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("learner train: warning: matplotlib is not installed; no plots written "
              "(the store and summary.json are)", file=sys.stderr)
        return {}
    from learner.wam.run_figures import plot_run

    return plot_run(out, store, task.court, summary, task.table("reward").get("x_des"))


def _task_path(args: TrainOptions) -> Path:
    if args.config is not None:
        return Path(args.config)
    if args.task not in TASK_FILES:
        raise UsageError(f"--task {args.task}: unknown task; known: {', '.join(sorted(TASK_FILES))}")
    return config_file(TASK_FILES[args.task])


def _resume_hint(out: Path) -> str:
    return f"learner train --out {out} --resume"


def _store_message(exc: BaseException, db_path: Path) -> str:
    """One line for a store that cannot be written (full disk, read-only, ...)."""
    text = getattr(exc, "strerror", None) or str(exc)
    code = getattr(exc, "errno", None)
    if code == errno.ENOSPC or "full" in text.lower():
        return (f"disk full writing {db_path} ({text}); the store keeps every completed rollout: free space and "
                f"resume with: {_resume_hint(db_path.parent)}")
    unwritable = not os.access(db_path.parent, os.W_OK) or (db_path.exists() and not os.access(db_path, os.W_OK))
    if code in (errno.EROFS, errno.EACCES, errno.EPERM) or unwritable or "readonly" in text.lower():
        return f"run store {db_path} cannot be written ({text}): make it writable or choose another --out"
    return f"run store {db_path}: {type(exc).__name__}: {text}"


def _has_run(db_path: Path) -> bool:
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


def _check_robot_tool(rt_ctrl: Path, robot: Path, tool: Path) -> None:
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


def _config_texts(store: RunStore) -> dict[str, str] | None:
    texts = store.get_meta("config_texts")
    if texts is None:  # stores written before config_texts: config_files in task, robot, tool order
        files = store.get_meta("config_files")
        if not files or len(files) != 3:
            return None
        texts = dict(zip(("task", "robot", "tool"), files.values()))
    return texts


def _check_lcm_url(url: str | None) -> None:
    """--lcm-url: a URL LCM can open (on udpm, with its multicast route present)."""
    if not url:
        return
    # The provider's form first (LCM itself prints a line of its own for a URL it cannot parse).
    if len(url) > 1024 or not re.fullmatch(r"(udpm|mpudpm|memq|file|tcpq)://[^\s]*", url):
        raise UsageError(f"--lcm-url {url[:80]}: not an LCM provider URL (udpm://GROUP:PORT?ttl=N, memq://, "
                         "file://PATH, tcpq://HOST:PORT)")
    import lcm

    try:
        lcm.LCM(url)
    except (RuntimeError, OSError) as exc:
        raise UsageError(f"--lcm-url {url}: LCM cannot open it ({exc}; a provider such as "
                         "udpm://239.255.76.67:7667?ttl=1, and a multicast route on the interface)") from None


def _lab_key(args: TrainOptions) -> tuple[MsgAuth, str | None]:
    """--lab-key FILE (else $WAM_LAB_KEY): the key and its file, checked now."""
    path = getattr(args, "lab_key", None) or os.environ.get(LAB_KEY_ENV) or None
    try:
        return MsgAuth.from_file(path), path
    except LabKeyError as exc:
        raise UsageError(str(exc)) from None


def _prepare(args: TrainOptions) -> dict:
    """Every check that needs no controller; returns what the run needs. UsageError on bad input."""
    check_flags(args)
    _check_lcm_url(getattr(args, "lcm_url", None))
    _lab_key(args)
    out = Path(args.out)
    db_path = out / "run.sqlite"
    if args.resume:
        if not db_path.is_file():
            raise UsageError(f"--resume: {out} holds no run (no {db_path.name}); start it without --resume")
        from learner.wam.store_verify import StoreCorrupt, open_checked

        try:  # a corrupted store is one line, before anything is written to it
            open_checked(db_path).close()
        except StoreCorrupt as exc:
            raise UsageError(f"--resume: {exc}") from None
    elif (db_path.exists() or db_path.is_symlink()) and not db_path.is_file():
        raise UsageError(f"{db_path} exists and is not a regular file: choose a new --out")
    elif db_path.exists() and _has_run(db_path):
        raise UsageError(f"{db_path} exists: choose a new --out, or pass --resume to continue that run")
    given = {"task": _task_path(args), "robot": Path(args.robot) if args.robot is not None else config_file("wam7.toml"),
             "tool": Path(args.tool) if args.tool is not None else config_file("racket.toml")}
    texts: dict[str, str] = {}
    for name, p in given.items():
        _, texts[name] = read_toml(p, {"task": "task config", "robot": "robot config", "tool": "tool config"}[name])
    raw, _ = check_task_file(given["task"])
    parse_set(getattr(args, "set", None))
    if not args.resume:
        check_algo_flags(args, args.algo or raw["train"]["algo"], raw["train"])
    try:
        make_out_dir(out)  # an existing parent folder, never / (learner.files)
    except FileError as exc:
        raise UsageError(str(exc)) from None
    try:
        store = RunStore(db_path)
    except (sqlite3.Error, OSError) as exc:
        raise UsageError(_store_message(exc, db_path)) from None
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
        if session is None:
            raise UsageError(f"--resume: {db_path} holds no run (an empty store); start it without --resume")
        stored_texts = _config_texts(store)
        if stored_texts is None:
            raise UsageError(f"--resume: {db_path} does not hold the config texts of its run")
        for name, flag in (("task", args.config), ("robot", args.robot), ("tool", args.tool)):
            if flag and texts[name] != stored_texts[name]:
                raise UsageError(f"--{'config' if name == 'task' else name} {flag}: differs from the {name} config the run "
                                 "in --out was made with; --resume uses the stored one (start a new --out to change it)")
        texts = stored_texts
        done = len(store.iterations())
        settings = check_resume(store.get_meta("settings"), args, done)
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
        raise UsageError(_store_message(exc, db_path)) from None
    raw, _ = check_task_file(paths["task"])
    try:
        task = load_task(paths["task"], paths["robot"], paths["tool"])
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise UsageError(f"robot {given['robot']} / tool {given['tool']}: missing or bad entry {exc}") from None
    if not args.attach:
        _check_robot_tool(Path(args.rt_ctrl), paths["robot"], paths["tool"])
    stored_demo = store.get_meta("demo_strike") if session is not None else None
    if stored_demo is not None:
        # Resume: the demonstration designed when the run began (the design takes seconds).
        demo = None
        demo_strike = Strike(*(np.asarray(stored_demo[k], float) for k in ("q_start", "q_hit", "qd_hit")),
                             float(stored_demo["t_hit"]), float(stored_demo["t_end"]),
                             np.asarray(stored_demo["weights"], float))
    else:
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
        updater = TrainSettings(**settings).updater()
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
        raise UsageError(_store_message(exc, db_path)) from None
    return dict(store=store, out=out, db_path=db_path, session=session, settings=settings, task=task, tmap=tmap,
                updater=updater, sess_id=sess_id, paths=paths, given=given)


def train(options: TrainOptions) -> int:
    """One training run (`learner train`, or a library call); returns the exit code (0; 1
    for a store that fails its check; 2 for bad input or a store that cannot be written;
    128 + the signal after Ctrl-C or SIGTERM). Messages go to stderr, the headline to
    stdout, the results to options.out (run.sqlite, summary.json, plots)."""
    t_start = time.monotonic()

    def on_term(signum: int, _frame: object) -> None:
        raise _Stop(signum)

    old_term = signal.signal(signal.SIGTERM, on_term) if _main_thread() else None
    try:
        try:
            ctx = _prepare(options)
        except UsageError as exc:
            print(f"learner train: {exc}", file=sys.stderr)
            return 2
        return _run(options, ctx, t_start)
    except (KeyboardInterrupt, _Stop) as exc:
        code = 128 + (exc.signum if isinstance(exc, _Stop) else signal.SIGINT)
        print(f"learner train: interrupted; every completed rollout is stored; resume with: {_resume_hint(Path(options.out))}",
              file=sys.stderr)
        return code
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _run(args: TrainOptions, ctx: dict, t_start: float) -> int:
    store: RunStore = ctx["store"]
    out: Path = ctx["out"]
    settings: dict = ctx["settings"]
    s = TrainSettings(**settings)
    task: TaskConfig = ctx["task"]
    tmap: ThetaMap = ctx["tmap"]
    updater = ctx["updater"]
    sess_id: int = ctx["sess_id"]
    table = task.table("train")
    start_it = store.last_policy_iteration()
    if args.resume:
        print(f"resuming session {ctx['session']} at iteration {start_it}", file=sys.stderr)
    auth, key_file = _lab_key(args)
    ws = WorkerSpec(Path(args.rt_ctrl), ctx["paths"]["robot"], ctx["paths"]["tool"], ctx["paths"]["task"],
                    rate_hz=float(table["rate_hz"]), realtime=bool(table.get("realtime", False)), log_dir=out / "workers",
                    extra_args=(["--lcm-url", args.lcm_url] if getattr(args, "lcm_url", None) else [])
                    + (["--lab-key", str(Path(key_file).resolve())] if key_file else []))
    pool = WorkerPool(
        ctx["session"],
        auth=auth,
        lcm_url=getattr(args, "lcm_url", None),
        heartbeat_timeout=float(table["heartbeat_timeout_s"]),
        startup_timeout=float(table["startup_timeout_s"]),
        result_timeout=float(table["result_timeout_s"]),
        max_attempts=int(table["max_attempts"]),
        depth=int(table["depth"]),
        on_event=lambda kind, detail, sid, wid: (
            store.mark_sent(sid) if kind == "sent" else store.add_event(kind, detail, sid, wid)),
        config_hash=run_config_hash(ctx["paths"]),
        config_desc=", ".join(str(ctx["paths"][k]) for k in ("robot", "tool", "task")),
    )

    def counters() -> dict:
        return dict(pool.counters, respawns=pool.respawns, store_dropped=store.dropped)

    def save_counters(state: str | None = None) -> None:
        try:
            store.update_session(sess_id, counters(), state)
        except sqlite3.Error:
            pass  # the store cannot be written (full disk): the message says so already

    from tqdm import tqdm

    extra: dict = {"task_config": str(ctx["given"]["task"]), "out": str(out), "workers": s.workers}
    state, code = "failed", 2
    tb: RunLog | None = None
    lcm_log = None if getattr(args, "no_lcm_log", False) else LcmLogger(out, getattr(args, "lcm_url", None))
    try:
        if lcm_log is not None and lcm_log.start() is None:
            print("learner train: warning: no lcm-logger found; the run's LCM log is not written", file=sys.stderr)
        if start_it > 0 and hasattr(updater, "reset"):
            # A stateful updater (CMA-ES) continues where it was: replay the stored updates.
            from learner.wam.store_check import replay_updates

            bad = [r for r in replay_updates(store, settings, updater, start_it) if not r["match"]]
            if bad:
                print(f"learner train: warning: replaying the stored updates differs at iterations "
                      f"{[r['iteration'] for r in bad][:5]}; the updater restarts from the stored policy", file=sys.stderr)
        ids = pool.attach(s.workers) if args.attach else pool.start(ws, s.workers)
        extra["worker_ids"] = ids
        total = s.eval_initial + s.iterations * s.rollouts * s.serves_per_sample + s.eval_rollouts
        bar = tqdm(total=total, initial=min(total, store.count_results()), desc="rollouts", unit="ro", file=sys.stderr,
                   dynamic_ncols=True, disable=bool(args.quiet))
        runner = Runner(pool, store, tmap, s.seed, bar)
        tb = RunLog.start(out, store, settings)  # OUT/tensorboard/, rebuilt from the store

        if s.eval_initial > 0:
            bar.set_description("demo eval")
            runner.run("eval_demo", 0, np.repeat(tmap.theta0()[None], s.eval_initial, axis=0))

        for it in range(start_it, s.iterations):
            bar.set_description(f"iter {it + 1}/{s.iterations}")
            policy = policy_from_store(store, it)
            batch, seeds = risk_batch.expand(policy.sample(s.rollouts, sampling_rng(s.seed, it)), settings, it)
            runner.run("train", it, batch, seeds)
            thetas, R, rows = batch_inputs(store, it, s.reject_penalty)  # as stored (resume-safe)
            new_policy, diag = risk_batch.update(settings, updater, policy, thetas, R)
            st = stats(rows, s.gamma, s.reject_penalty)
            st.update({f"algo_{k}" if k == "J_gamma" else k: float(v) for k, v in diag.items()
                       if isinstance(v, (int, float, np.floating))})
            st["J_gamma"] = st["J_gamma_batch"]  # at the run's γ, whatever the updater uses
            st["mean_std"] = float(np.mean(policy.std))
            store.finish_iteration(it, st, new_policy.mean, new_policy.cov, new_policy.diagonal)
            save_counters()
            if tb is not None:
                tb.iteration(store, it, st)
            bar.set_postfix(ret=f"{100 * st['return_rate']:.0f}%", J=f"{st['J_gamma']:.3f}", hit=f"{100 * st['hit_rate']:.0f}%")
            if args.verbose:
                tqdm.write(f"iteration {it:3d}: return rate {100 * st['return_rate']:5.1f} %  hit "
                           f"{100 * st['hit_rate']:5.1f} %  J_γ {st['J_gamma']:+.3f}  mean R {st['mean_reward']:+.3f}",
                           file=sys.stderr)

        if s.eval_rollouts > 0:
            bar.set_description("final eval")
            final_policy = policy_from_store(store, s.iterations)
            runner.run("eval_final", s.iterations, np.repeat(final_policy.mean[None], s.eval_rollouts, axis=0))
        bar.close()
        state, code = "finished", 0
        # The controllers that ran the run's end (a worker that died was replaced by one of
        # another id); every id the run used is in the store's results and events.
        extra["worker_ids"] = pool.live_workers() or ids
    except (KeyboardInterrupt, _Stop):
        state = "interrupted"
        raise
    except PoolError as exc:
        print(f"learner train: {exc}", file=sys.stderr)
        return 2
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # An update that cannot go on (a step size or a bound that makes the policy non-finite):
        # every rollout so far is stored; one line, not a traceback.
        print(f"learner train: the policy update failed: {' '.join(str(exc).split())}; every completed "
              f"rollout is stored in {ctx['db_path']}", file=sys.stderr)
        return 2
    except (sqlite3.Error, OSError) as exc:
        print(f"learner train: {_store_message(exc, ctx['db_path'])}", file=sys.stderr)
        return 2
    finally:
        pool.close()
        if tb is not None and code != 0:
            tb.close()
        if lcm_log is not None:
            lcm_log.stop()
        save_counters(state)
        if code != 0:
            try:
                store.close()
            except sqlite3.Error:
                pass

    from learner.wam.store_check import check_store

    try:
        defects = check_store(store, replay=False)
        extra["wall_s"] = time.monotonic() - t_start
        summary = build_summary(store, settings, extra)
        summary["plots"] = _plots(out, store, task, summary)
        write_json(out / "summary.json", summary)
        if tb is not None:
            tb.finish(summary)
    except (sqlite3.Error, OSError) as exc:
        print(f"learner train: {_store_message(exc, ctx['db_path'])}", file=sys.stderr)
        return 2
    finally:
        store.close()
    if defects:
        print(f"learner train: the store fails its check: {defects[0]} ({len(defects)} defects; "
              f"learner check-store {out})", file=sys.stderr)
        return 1
    print(headline(summary, out))
    return 0

def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train",
        help="learn the WAM badminton return on simulated controllers over LCM",
        description=__doc__,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--task", default="wam-badminton", help="task name (default: wam-badminton)")
    p.add_argument("--config", help="task config file (default: the task's file in config/tasks/)")
    p.add_argument("--robot", help="robot config (default: config/wam7.toml)")
    p.add_argument("--tool", help="tool config (default: config/racket.toml)")
    p.add_argument("--algo", choices=sorted(algos.ALGORITHMS), help="policy-search algorithm")
    p.add_argument("--gamma", type=float, help="risk sensitivity γ (> 0 risk-averse, < 0 risk-seeking)")
    for key, algo in ALGO_PARAM_FLAGS.items():
        p.add_argument(f"--{key.replace('_', '-')}", dest=key, type=float,
                       help=f"{algo}'s {key} (default: the task config's [train.{algo}] {key})")
    p.add_argument("--set", action="append", metavar="train.ALGO.KEY=VALUE",
                   help="any algorithm parameter, e.g. --set train.reps.kl_regularised=false (repeatable)")
    p.add_argument("--iterations", type=int, help="policy updates")
    p.add_argument("--rollouts", type=int, help="rollouts (samples) per iteration")
    p.add_argument("--workers", type=int, help="controller workers (rt_ctrl --backend sim processes)")
    p.add_argument("--attach", action="store_true", help="use WORKERS controllers already running (by heartbeat)")
    p.add_argument("--eval-rollouts", dest="eval_rollouts", type=int,
                   help="fresh serves for evaluating the final mean policy")
    p.add_argument("--eval-initial", dest="eval_initial", type=int, help="serves for evaluating the demonstration")
    p.add_argument("--rt-ctrl", dest="rt_ctrl", default=rt_ctrl_binary(),
                   help="controller binary (default: $WAM_RT_CTRL, build/rt_ctrl of the checkout, or rt_ctrl on PATH)")
    p.add_argument("--seed", type=int, help="seed of policy sampling and serve noise")
    p.add_argument("--risk-over", dest="risk_over", choices=("joint", "system", "local"),
                   help="J_γ over exploration and serves pooled (joint, the seed paper's) or over the serves of each "
                        "sample only (system: K common serves per θ; local: as system, through a model of ρ near "
                        "the mean, [train] local_width/local_degree); default [train] risk_over or joint")
    p.add_argument("--serves-per-sample", dest="serves_per_sample", type=int,
                   help="K serves each sampled θ is played on (default [train] serves_per_sample; 16 for system)")
    p.add_argument("--out", required=True, help="run directory (store, plots, summary.json)")
    p.add_argument("--resume", action="store_true", help="continue the run stored in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per iteration")
    p.add_argument("--lcm-url", dest="lcm_url", metavar="URL",
                   help="LCM provider of the learner and the controllers it starts (default: $LCM_DEFAULT_URL, "
                   "else LCM's default); e.g. udpm://239.255.76.67:7667?ttl=1 for controllers on other hosts of the LAN")
    p.add_argument("--no-lcm-log", dest="no_lcm_log", action="store_true",
                   help="do not record the run's LCM channels into RUN/lcm.log.NN (docs/lcm.md)")
    p.add_argument("--lab-key", dest="lab_key", metavar="FILE",
                   help="authenticate every LCM message with the key in FILE (mode 0600, >= 32 bytes; default "
                        "$WAM_LAB_KEY, else none); the controllers it starts get it too, attached ones need the same "
                        "key (docs/training.md \"Trust model\")")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    """The CLI: the parsed flags as TrainOptions, then train()."""
    return train(TrainOptions.from_namespace(args))
