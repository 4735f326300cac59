"""Is this file a run store the learner can read? Its structure, verified before any use.

`verify_store` checks, in this order, and returns the problems found (empty: none):

- SQLite itself (`PRAGMA quick_check`): a truncated or overwritten file;
- the schema version (`PRAGMA user_version` in 0..SCHEMA_VERSION; a newer learner's
  store is not read by this one);
- the tables and columns that version has (learner.wam.store.store's schema);
- every stored JSON value: meta values, the settings (the keys and types of
  TrainSettings), the config texts (three strings; against the stored config hash and the
  copies in `config_files`), the demonstration strike and every sample's θ and strike
  (the DMP's shapes, finite numbers), every policy (mean and covariance of one dimension),
  every iteration's statistics, every session's argv and counters.

`open_checked` opens a store read-only and raises `StoreCorrupt` (one line naming the
file and the first problem) when there is any; `learner check-store`, `export`, `play`
and `train --resume` open stores through it, so a corrupted store is one line and exit 2,
never a traceback.
"""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path
from typing import Any

from learner.wam.store.store import _SCHEMA, _SCHEMA_V2, SCHEMA_VERSION, RunStore

__all__ = ["StoreCorrupt", "verify_store", "open_checked", "check_strike"]

DOF = 7
_SETTINGS_TYPES: dict[str, tuple[type, ...]] = {
    "algo": (str,), "gamma": (int, float), "iterations": (int,), "rollouts": (int,), "workers": (int,),
    "eval_rollouts": (int,), "eval_initial": (int,), "seed": (int,), "algo_params": (dict,),
    "reject_penalty": (int, float), "risk_over": (str,), "serves_per_sample": (int,),
    "local_width": (int, float), "local_degree": (int,),
    "risk_measure": (str,), "risk_param": (int, float, type(None)), "contextual": (dict, type(None))}
# Keys stored only by runs made after they were added.
_SETTINGS_OPTIONAL = ("risk_over", "serves_per_sample", "local_width", "local_degree", "risk_measure", "risk_param",
                      "contextual")


class StoreCorrupt(ValueError):
    """The store cannot be used as it is: one line naming the file and what is wrong."""


def _columns() -> dict[str, list[str]]:
    """The columns of each table of the current schema."""
    db = sqlite3.connect(":memory:")
    try:
        db.executescript(_SCHEMA + _SCHEMA_V2)
        tables = [r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table' "
                                           "AND name NOT LIKE 'sqlite_%'")]
        return {t: [r[1] for r in db.execute(f"PRAGMA table_info({t})")] for t in tables}
    finally:
        db.close()


def _expected_tables(version: int) -> dict[str, list[str]]:
    cols = _columns()
    if version < 2:  # batches and sessions came with version 2
        cols.pop("batches", None)
        cols.pop("sessions", None)
    if version < 3:
        cols["results"] = [c for c in cols["results"] if c != "impact_speed"]
    return cols


def _finite_list(v: Any, n: int | None = None) -> bool:
    return (isinstance(v, list) and (n is None or len(v) == n)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_strike(v: Any) -> str | None:
    """What is wrong with a stored strike (the DMP as sent), or None."""
    if not isinstance(v, dict):
        return f"not a JSON object ({type(v).__name__})"
    for k in ("q_start", "q_hit", "qd_hit"):
        if not _finite_list(v.get(k), DOF):
            return f"{k}: not {DOF} finite numbers"
    for k in ("t_hit", "t_end"):
        if not _finite(v.get(k)):
            return f"{k}: not a finite number"
    w = v.get("weights")
    if not (isinstance(w, list) and len(w) == DOF and w and all(_finite_list(r, len(w[0])) for r in w)
            and len(w[0]) >= 1):
        return f"weights: not {DOF} rows of finite numbers"
    return None


def _json(text: Any, what: str) -> tuple[Any, str | None]:
    if not isinstance(text, str):
        return None, f"{what}: stored as {type(text).__name__}, not JSON text"
    try:
        return json.loads(text), None
    except json.JSONDecodeError as exc:
        return None, f"{what}: not valid JSON ({exc.msg} at character {exc.pos})"
    except RecursionError:
        return None, f"{what}: JSON nested too deeply"


def _check_settings(s: Any) -> str | None:
    if not isinstance(s, dict):
        return "meta settings: not a JSON object"
    for k, types in _SETTINGS_TYPES.items():
        if k not in s:
            if k in _SETTINGS_OPTIONAL:
                continue
            return f"meta settings: key {k} missing"
        v = s[k]
        if isinstance(v, bool) or not isinstance(v, types) or (isinstance(v, float) and not math.isfinite(v)):
            return f"meta settings: {k} = {v!r} is not {'a number' if float in types else types[0].__name__}"
    extra = sorted(set(s) - set(_SETTINGS_TYPES))
    if extra:
        return f"meta settings: unknown key {extra[0]}"
    from learner import algos

    # "ask_tell": a run driven by an outside optimiser (learner.wam.train.ask_tell, meta driver).
    if s["algo"] not in algos.ALGORITHMS and s["algo"] != "ask_tell":
        return f"meta settings: algo {s['algo']!r} is not one of {', '.join(sorted(algos.ALGORITHMS))}"
    for k in ("iterations", "rollouts", "workers", "serves_per_sample"):
        if k in s and s[k] < 1:
            return f"meta settings: {k} = {s[k]} (at least 1)"
    for k in ("eval_rollouts", "eval_initial", "seed"):
        if s[k] < 0:
            return f"meta settings: {k} = {s[k]} (at least 0)"
    return None


def _check_meta(meta: dict[str, Any]) -> list[str]:
    from learner.wam.config.config_hash import PARTS, config_hash_texts

    out: list[str] = []
    if "session" in meta and not isinstance(meta["session"], str):
        out.append("meta session: not a string")
    if "settings" in meta:
        bad = _check_settings(meta["settings"])
        if bad:
            out.append(bad)
    texts = meta.get("config_texts")
    if texts is not None:
        if not (isinstance(texts, dict) and all(isinstance(texts.get(k), str) for k in PARTS)):
            out.append(f"meta config_texts: not the three texts {', '.join(PARTS)}")
            texts = None
    want = meta.get("config_hash")
    if texts is not None and want is not None and config_hash_texts(texts) != want:
        out.append(f"meta config_texts: their hash {config_hash_texts(texts)} is not the stored config_hash {want} "
                   "(a config text was edited)")
    files = meta.get("config_files")
    if texts is not None and isinstance(files, dict) and len(files) == 3:
        copies = dict(zip(("task", "robot", "tool"), files.values()))
        differ = [k for k in PARTS if copies.get(k) != texts[k]]
        if differ:
            out.append(f"meta config_texts: the {differ[0]} text differs from its copy in config_files "
                       "(a config text was edited)")
    if texts is not None:
        import tomllib

        for k in PARTS:
            try:
                tomllib.loads(texts[k])
            except tomllib.TOMLDecodeError as exc:
                out.append(f"meta config_texts: the {k} text is not valid TOML ({exc})")
    if "demo_strike" in meta:
        bad = check_strike(meta["demo_strike"])
        if bad:
            out.append(f"meta demo_strike: {bad}")
    return out


def verify_store(db: sqlite3.Connection, max_problems: int = 20) -> list[str]:
    """The structural problems of a store (empty: none); see the module docstring."""
    problems: list[str] = []
    try:
        qc = [r[0] for r in db.execute("PRAGMA quick_check")]
    except sqlite3.Error as exc:
        return [f"not a readable SQLite database ({exc})"]
    if qc != ["ok"]:
        return [f"SQLite finds the file damaged ({qc[0]})"]
    version = int(db.execute("PRAGMA user_version").fetchone()[0])
    if not 0 <= version <= SCHEMA_VERSION:
        return [f"schema version {version}: this learner reads versions 0..{SCHEMA_VERSION} "
                "(a newer learner's store, or a damaged one)"]
    have = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    for table, cols in _expected_tables(version).items():
        if table not in have:
            problems.append(f"table {table} missing (schema version {version} has it)")
            continue
        got = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
        lack = [c for c in cols if c not in got]
        if lack:
            problems.append(f"table {table}: column {lack[0]} missing")
    if problems:
        return problems
    meta: dict[str, Any] = {}
    for key, text in db.execute("SELECT key, value FROM meta"):
        v, bad = _json(text, f"meta {key}")
        if bad:
            problems.append(bad)
        else:
            meta[key] = v
    problems += _check_meta(meta)
    dim = None
    for it, mean, cov, diag in db.execute("SELECT iteration, mean, cov, diagonal FROM policies ORDER BY iteration"):
        m, bad = _json(mean, f"policy {it} mean")
        c, bad2 = _json(cov, f"policy {it} cov")
        if bad or bad2:
            problems.append(bad or bad2)  # type: ignore[arg-type]
        elif not _finite_list(m) or not m:
            problems.append(f"policy {it} mean: not a list of finite numbers")
        elif dim is not None and len(m) != dim:
            problems.append(f"policy {it} mean: {len(m)} numbers, policy 0 has {dim}")
        elif diag not in (0, 1):
            problems.append(f"policy {it} diagonal: {diag!r} is not 0 or 1")
        elif not (_finite_list(c, len(m)) if diag else (isinstance(c, list) and len(c) == len(m)
                                                         and all(_finite_list(r, len(m)) for r in c))):
            problems.append(f"policy {it} cov: not {'a vector' if diag else 'a matrix'} of {len(m)} finite numbers"
                            f"{'' if diag else ' per row'}")
        dim = len(m) if dim is None and isinstance(m, list) else dim
        if len(problems) >= max_problems:
            return problems
    for sid, theta, strike in db.execute("SELECT sample_id, theta, strike FROM samples ORDER BY sample_id"):
        t, bad = _json(theta, f"sample {sid} theta")
        st, bad2 = _json(strike, f"sample {sid} strike")
        if bad or bad2:
            problems.append(bad or bad2)  # type: ignore[arg-type]
        elif not _finite_list(t) or (dim is not None and len(t) != dim):
            problems.append(f"sample {sid} theta: not {dim if dim is not None else 'a list of'} finite numbers")
        else:
            why = check_strike(st)
            if why:
                problems.append(f"sample {sid} strike: {why}")
        if len(problems) >= max_problems:
            return problems
    for it, text in db.execute("SELECT iteration, stats FROM iterations ORDER BY iteration"):
        v, bad = _json(text, f"iteration {it} stats")
        if bad or not isinstance(v, dict):
            problems.append(bad or f"iteration {it} stats: not a JSON object")
    if "sessions" in have:
        for sid, argv, counters in db.execute("SELECT id, argv, counters FROM sessions ORDER BY id"):
            for what, text in (("argv", argv), ("counters", counters)):
                v, bad = _json(text, f"session {sid} {what}")
                if bad or not isinstance(v, dict):
                    problems.append(bad or f"session {sid} {what}: not a JSON object")
    return problems[:max_problems]


def open_checked(path: str | Path) -> RunStore:
    """The store at `path`, opened read-only and verified; StoreCorrupt (one line) if it
    cannot be read or fails verify_store. The caller closes it."""
    try:
        store = RunStore(path, readonly=True)
    except (sqlite3.Error, OSError) as exc:
        raise StoreCorrupt(f"{path}: not a readable run store ({exc})") from None
    try:
        problems = verify_store(store.db)
    except sqlite3.Error as exc:
        problems = [f"not a readable run store ({exc})"]
    if problems:
        store.close()
        more = f" (and {len(problems) - 1} more problems; learner check-store)" if len(problems) > 1 else ""
        raise StoreCorrupt(f"{path}: corrupted run store: {problems[0]}{more}")
    return store
