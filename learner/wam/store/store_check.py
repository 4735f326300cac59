"""`learner check-store RUN`: recompute a run store's counts and replay its policy updates.

What is checked (each failure is a defect; the command exits 1 if there is any):

- every batch (kind, iteration) has the count the run's settings ask for (train:
  rollouts, eval_demo: eval_initial, eval_final: eval_rollouts), equal to its `batches`
  row, with sample indices 0..n-1 each once;
- every sample of a finished batch has exactly one result (results are keyed by sample
  id, so two are impossible; a result whose kind/iteration/index disagree with its
  sample, or without a sample, is a defect); stored status codes are final ones (OK,
  REJECTED, FAULT; ABORTED only with a contextual abort's context_status);
- every noise seed is the one the run seed and the sample's place give (its kind,
  iteration and index; the sample id in stores before noise_seeds = "position");
- iterations 0..N-1 each have their statistics and policies 0..N exist; the statistics
  recomputed from the stored results equal the stored ones;
- replay: each stored update policy(i) + batch i -> policy(i+1) is recomputed with the
  run's updater (one instance, in order, so a stateful updater such as CMA-ES sees what
  it saw) and must reproduce the stored policy to rounding.

Before all of this the store's structure is verified (learner.wam.store.store_verify: schema
version, tables and columns, every stored JSON value, the config texts against the stored
config hash); a store that fails it is reported in one line with exit status 2.

The batch the run was working on when it stopped (killed, interrupted) is reported as
in progress, not as a defect: `--resume` finishes it. A run of an external optimiser
(learner.wam.train.ask_tell, meta driver = "ask_tell") stores no policies: those are neither
required nor replayed; everything else is checked the same way.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from learner.objective import RiskObjective
from learner.wam.batch import risk_batch
from learner.wam.batch.seeds import crn_seed, sample_seed
from learner.wam.config.settings import TrainSettings
from learner.wam.store.store import SCHEMA_VERSION, RunStore, policy_from_store, store_file
from learner.wam.store.store_verify import StoreCorrupt, open_checked, verify_store
from learner.wam.store.summary import ABORTED, FAULT, OK, REJECTED, batch_inputs, stats

__all__ = ["check_store", "replay_updates", "report", "add_parser", "verify_store", "open_checked", "StoreCorrupt"]

_REPLAY_RTOL = 1e-9
_STAT_KEYS = ("n", "return_rate", "hit_rate", "mean_reward", "J_gamma_batch", "rejected", "faults")


def _expected(settings: dict) -> dict[str, int]:
    # A training batch is N samples × K serves (learner.wam.batch.risk_batch; K = 1 before it).
    k = int(settings.get("serves_per_sample", 1))
    return {"train": int(settings["rollouts"]) * k, "eval_demo": int(settings["eval_initial"]),
            "eval_final": int(settings["eval_rollouts"])}


def replay_updates(store: RunStore, settings: dict, updater: object | None = None, upto: int | None = None,
                   risk: RiskObjective | None = None) -> list[dict]:
    """Recompute policy(i+1) from policy(i) and batch i for i < upto (default: every stored
    iteration); one updater instance in order, under the run's risk estimator (`risk`, else
    built from `settings`). Returns one dict per iteration."""
    s = TrainSettings(**settings)
    if s.contextual is not None:
        return _replay_contextual(store, s, upto)
    risk_error = None
    if risk is None:
        try:
            risk = s.risk()
        except ValueError as exc:  # stored settings no estimator accepts: every update fails
            risk_error = str(exc)
    upd = updater if updater is not None or risk is None else s.updater(risk)
    n = len(store.iterations()) if upto is None else upto
    out = []
    for it in range(n):
        pol, nxt = policy_from_store(store, it), policy_from_store(store, it + 1)
        if pol is None or nxt is None:
            out.append({"iteration": it, "match": False, "error": "policy missing"})
            continue
        if risk is None:
            out.append({"iteration": it, "match": False, "error": risk_error})
            continue
        try:
            thetas, R, _ = batch_inputs(store, it, float(settings["reject_penalty"]))
            new, _ = risk_batch.update(risk, upd, pol, thetas, R)
        except (ValueError, ArithmeticError) as exc:
            out.append({"iteration": it, "match": False, "error": str(exc)})
            continue
        dm = float(np.max(np.abs(new.mean - nxt.mean)))
        dc = float(np.max(np.abs(new.cov - nxt.cov)))
        scale = max(1.0, float(np.max(np.abs(nxt.mean))), float(np.max(np.abs(nxt.cov))))
        out.append({"iteration": it, "match": max(dm, dc) <= _REPLAY_RTOL * scale, "exact": dm == 0.0 and dc == 0.0,
                    "max_abs_diff": max(dm, dc)})
    return out


def _replay_contextual(store: RunStore, s: TrainSettings, upto: int | None) -> list[dict]:
    """A contextual run's updates (learner.wam.train.contextual_loop): M, L of policy i+1 from
    policy i and batch i as the run saw it (context_store.update_inputs)."""
    from learner.wam.store.context_store import context_policy, contexts, update_inputs

    adapt = store.get_meta("context_adaptation")   # the run's adaptation space, if any
    upd = s.contextual_updater(None if adapt is None else np.asarray(adapt["basis"], float))
    out = []
    for it in range(len(store.iterations()) if upto is None else upto):
        pol, nxt = context_policy(store, it), context_policy(store, it + 1)
        if pol is None or nxt is None:
            out.append({"iteration": it, "match": False, "error": "contextual policy missing"})
            continue
        try:
            _, _, rows = batch_inputs(store, it, s.reject_penalty)
            phi, thetas, R, _ = update_inputs(pol, rows, contexts(store, [r["sample_id"] for r in rows]),
                                              s.reject_penalty)
            new = upd.update(pol, phi, thetas, R)[0] if len(R) >= 2 else pol
        except (ValueError, ArithmeticError, KeyError) as exc:
            out.append({"iteration": it, "match": False, "error": str(exc)})
            continue
        dm = float(np.max(np.abs(new.gain - nxt.gain)))
        dc = float(np.max(np.abs(new.chol - nxt.chol)))
        scale = max(1.0, float(np.max(np.abs(nxt.gain))), float(np.max(np.abs(nxt.chol))))
        out.append({"iteration": it, "match": max(dm, dc) <= _REPLAY_RTOL * scale, "exact": dm == 0.0 and dc == 0.0,
                    "max_abs_diff": max(dm, dc)})
    return out


def check_store(store: RunStore, replay: bool = True, info: dict | None = None) -> list[str]:
    """Defects of the store (empty: none). `info` (if given) receives the figures."""
    info = {} if info is None else info
    defects: list[str] = []
    db = store.db
    settings = store.get_meta("settings")
    if store.get_meta("session") is None or settings is None:
        return ["no run in this store (no session or settings in meta)"]
    info["schema_version"] = store.version
    if store.version < SCHEMA_VERSION:
        info["note"] = f"schema version {store.version} (current {SCHEMA_VERSION}): no batches table; " \
                       "counts checked against the settings"
    expected = _expected(settings)
    has_batches = bool(db.execute("SELECT 1 FROM sqlite_master WHERE name = 'batches'").fetchone())
    recorded = {(k, i): n for k, i, n in store.batches()} if has_batches else {}
    groups = db.execute("SELECT kind, iteration, COUNT(*), COUNT(DISTINCT sample_index), MIN(sample_index), "
                        "MAX(sample_index) FROM samples GROUP BY kind, iteration ORDER BY kind, iteration").fetchall()
    its = store.iterations()
    done_its = {st["iteration"] for st in its}
    sessions = store.sessions() if has_batches else []
    finished = bool(sessions) and sessions[-1]["state"] == "finished"
    n_iter = int(settings["iterations"])
    in_progress: list[str] = []
    info.update(batches=len(groups), samples=0, results=store.count_results(), missing_results=0,
                short_batches=0, duplicates=0, iterations=len(its), sessions=len(sessions),
                sessions_interrupted=sum(1 for x in sessions if x["state"] != "finished"))
    for kind, it, n, n_idx, lo, hi in groups:
        info["samples"] += n
        want = expected.get(kind)
        if want is None:
            defects.append(f"{kind}/{it}: unknown kind")
            continue
        if n_idx != n:
            info["duplicates"] += n - n_idx
            defects.append(f"{kind}/{it}: {n - n_idx} duplicate sample indices")
        if n != want or lo != 0 or hi != n - 1:
            info["short_batches"] += 1
            defects.append(f"{kind}/{it}: {n} samples (indices {lo}..{hi}), the run needs {want}")
        if has_batches and recorded.get((kind, it)) != n:
            defects.append(f"{kind}/{it}: batches row says {recorded.get((kind, it))}, {n} samples stored")
        missing = db.execute("SELECT COUNT(*) FROM samples s LEFT JOIN results r ON r.sample_id = s.sample_id "
                             "WHERE s.kind = ? AND s.iteration = ? AND r.sample_id IS NULL", (kind, it)).fetchone()[0]
        if missing:
            # Past batches must be complete; the last one may be the one the run stopped in.
            past = (kind == "train" and it in done_its) or (kind == "eval_demo" and bool(done_its)) or finished
            if past:
                info["missing_results"] += missing
                defects.append(f"{kind}/{it}: {missing} of {n} samples without a result")
            else:
                in_progress.append(f"{kind}/{it}: {n - missing}/{n} results")
    for kind, it in set(recorded) - {(g[0], g[1]) for g in groups}:
        defects.append(f"{kind}/{it}: batches row without samples")
    orphans = db.execute("SELECT COUNT(*) FROM results r LEFT JOIN samples s ON s.sample_id = r.sample_id "
                         "WHERE s.sample_id IS NULL").fetchone()[0]
    if orphans:
        defects.append(f"{orphans} results without a sample")
    mism = db.execute("SELECT COUNT(*) FROM results r JOIN samples s ON s.sample_id = r.sample_id WHERE "
                      "r.kind != s.kind OR r.iteration != s.iteration OR r.sample_index != s.sample_index").fetchone()[0]
    if mism:
        defects.append(f"{mism} results whose kind/iteration/index differ from their sample's")
    from learner.wam.store.context_store import CONTEXT_ABORTS, has_context_tables

    if has_context_tables(store):  # a contextual abort (the sample's FALLBACK_ABORT) is final too
        bad_status = db.execute("SELECT COUNT(*) FROM results r LEFT JOIN contexts c ON c.sample_id = r.sample_id "
                                "WHERE r.status NOT IN (?, ?, ?) AND NOT (r.status = ? AND c.context_status IN (?, ?))",
                                (OK, REJECTED, FAULT, ABORTED, *CONTEXT_ABORTS)).fetchone()[0]
    else:
        bad_status = db.execute("SELECT COUNT(*) FROM results WHERE status NOT IN (?, ?, ?)",
                                (OK, REJECTED, FAULT)).fetchone()[0]
    if bad_status:
        defects.append(f"{bad_status} results with a status that is not final (OK, REJECTED, FAULT, "
                       "or ABORTED by a contextual sample's fallback)")
    seed = int(settings["seed"])
    rule = store.get_meta("noise_seeds", "sample_id")
    crn = settings.get("risk_over", "joint") in ("system", "local")
    n_serves = int(settings.get("serves_per_sample", 1))

    def want_seed(sid: int, k: str, i: int, j: int) -> int:
        if crn and k == "train":  # the iteration's K common serves (learner.wam.batch.risk_batch)
            return crn_seed(seed, i, j % n_serves)
        return sample_seed(rule, seed, sid, k, i, j)

    wrong_seed = [sid for sid, ns, k, i, j in db.execute("SELECT sample_id, noise_seed, kind, iteration, sample_index "
                                                         "FROM samples") if ns != want_seed(sid, k, i, j)]
    if wrong_seed:
        defects.append(f"{len(wrong_seed)} samples whose noise seed is not the run's (first: sample {wrong_seed[0]})")
    # Iterations and policies.
    want_its = list(range(len(its)))
    if sorted(done_its) != want_its:
        defects.append(f"iterations stored {sorted(done_its)[:10]}... are not 0..{len(its) - 1}")
    ask_tell = store.get_meta("driver") == "ask_tell"  # an external optimiser's run (learner.wam.train.ask_tell): no policies
    for it in range(0 if ask_tell else len(its) + 1):
        if store.policy(it) is None:
            defects.append(f"policy {it} missing")
    if finished and len(its) != n_iter:
        defects.append(f"run finished with {len(its)} iterations, settings say {n_iter}")
    g, pen = float(settings["gamma"]), float(settings["reject_penalty"])
    for st in its:
        rows = store.results("train", st["iteration"])
        if not rows:
            continue
        re = stats(rows, g, pen)
        diff = [k for k in _STAT_KEYS if not np.isclose(re[k], st.get(k, np.nan), rtol=1e-12, atol=1e-12)]
        if diff:
            defects.append(f"train/{st['iteration']}: stored statistics {diff} differ from the stored results'")
    if replay and ask_tell:
        info["replay_note"] = "an ask/tell run: the optimiser's updates are its own, nothing to replay"
    elif replay:
        rep = replay_updates(store, settings)
        info["replayed"] = len(rep)
        info["replay_match"] = sum(r["match"] for r in rep)
        info["replay_exact"] = sum(bool(r.get("exact")) for r in rep)
        info["replay_max_abs_diff"] = max((r.get("max_abs_diff", 0.0) for r in rep), default=0.0)
        for r in rep:
            if not r["match"]:
                defects.append(f"train/{r['iteration']}: replayed update does not reproduce policy {r['iteration'] + 1} "
                               f"({r.get('error') or 'max |diff| %.3g' % r['max_abs_diff']})")
    info["in_progress"] = in_progress
    info["defects"] = len(defects)
    return defects


def report(info: dict, defects: list[str], path: Path) -> str:
    lines = [f"store {path}: schema v{info.get('schema_version')}, {info.get('sessions', 0)} sessions "
             f"({info.get('sessions_interrupted', 0)} not finished), {info.get('iterations', 0)} iterations"]
    if "note" in info:
        lines.append(f"note: {info['note']}")
    lines.append(f"batches {info.get('batches', 0)}, samples {info.get('samples', 0)}, results {info.get('results', 0)}; "
                 f"short batches {info.get('short_batches', 0)}, duplicate indices {info.get('duplicates', 0)}, "
                 f"missing results {info.get('missing_results', 0)}")
    if "replayed" in info:
        lines.append(f"replayed updates {info['replay_match']}/{info['replayed']} reproduce the stored policies "
                     f"({info['replay_exact']} bit for bit, max |diff| {info['replay_max_abs_diff']:.3g})")
    for p in info.get("in_progress", []):
        lines.append(f"in progress (resume finishes it): {p}")
    lines += [f"DEFECT {d}" for d in defects]
    lines.append("OK" if not defects else f"{len(defects)} defects")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    path = store_file(args.run)
    if path is None:
        print(f"learner check-store: {args.run}: no run store (run.sqlite) there", file=sys.stderr)
        return 2
    import sqlite3

    try:
        with open_checked(path) as store:  # schema, tables, every JSON value, config texts
            info: dict = {}
            defects = check_store(store, replay=not args.no_replay, info=info)
    except StoreCorrupt as exc:
        print(f"learner check-store: {exc}", file=sys.stderr)
        return 2
    except sqlite3.Error as exc:
        print(f"learner check-store: {path}: not a readable run store ({exc})", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(dict(info, defect_list=defects), indent=2))
    else:
        print(report(info, defects, path))
    return 1 if defects else 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("check-store", help="check a run store: counts, duplicates, missing results, replay",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog="exit status: 0 no defect, 1 defects found, 2 no readable store or a corrupted "
                                     "one (schema version, tables, a stored JSON value, config texts; one line)")
    p.add_argument("run", metavar="RUN", help="run directory (or its run.sqlite)")
    p.add_argument("--no-replay", action="store_true", help="skip replaying the policy updates")
    p.add_argument("--json", action="store_true", help="figures and defects as JSON")
    p.set_defaults(func=run)
    return p
