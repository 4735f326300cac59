"""SQLite run store: the config, every sample and result, and the policy per iteration.

One file (`run.sqlite` in the run directory), written as things happen, in WAL mode, so
a crash loses nothing that was completed. Results are keyed by sample id: the first
result of a sample is kept and any later one (a duplicate, a late result of a resent
sample) is counted in `dropped` and otherwise ignored, so nothing is counted twice even
when a run is resumed and samples are sent again. A batch's samples are inserted in one
transaction together with its `batches` row (the count it must have), so a crash never
leaves a short batch; an iteration's statistics and the policy it produced are written
in one transaction too. The schema (docs/training.md "Run store") has a version in
`PRAGMA user_version`; `migrate` upgrades older stores when they are opened.
"""

from __future__ import annotations

import json
import sqlite3
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from learner.policy import GaussianPolicy

__all__ = ["RunStore", "policy_from_store", "ResultRow", "RESULT_FIELDS", "SCHEMA_VERSION", "KINDS", "StoreVersionError", "migrate", "store_file"]

# Version 1: the first schema (no user_version set, so it reads 0). Version 2 adds
# `batches` (the count each batch must have) and `sessions` (one row per learner process
# working on the run, with its pool counters). Version 3 adds the results column
# `impact_speed` (the measured racket speed at the hit; NULL in rows of older runs).
SCHEMA_VERSION = 3
KINDS = ("train", "eval_demo", "eval_final")

# Outcome fields of rollout_result_t, stored one column each (names and column types
# pinned to lcmtypes/rollout_result_t.lcm by tests/learner/test_store_result_fields.py).
RESULT_FIELDS = (
    "hit",
    "cleared_net",
    "landed_in",
    "returned",
    "landing_x",
    "landing_y",
    "net_clearance",
    "min_racket_distance",
    "reward",
    "safety_events",
    "max_tracking_error",
    "sim_time",
    "wall_time",
    "impact_speed",
)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS samples (
    sample_id INTEGER PRIMARY KEY,
    kind TEXT NOT NULL,                 -- 'train', 'eval_demo' or 'eval_final'
    iteration INTEGER NOT NULL,
    sample_index INTEGER NOT NULL,
    noise_seed INTEGER NOT NULL,
    theta TEXT NOT NULL,                -- JSON list
    strike TEXT NOT NULL,               -- JSON: the DMP as sent
    created REAL NOT NULL,
    attempts INTEGER NOT NULL DEFAULT 0 -- sends so far
);
CREATE INDEX IF NOT EXISTS samples_iter ON samples (kind, iteration);
CREATE TABLE IF NOT EXISTS results (
    sample_id INTEGER PRIMARY KEY REFERENCES samples (sample_id),
    kind TEXT NOT NULL,
    iteration INTEGER NOT NULL,
    sample_index INTEGER NOT NULL,
    attempt INTEGER NOT NULL,
    controller_id TEXT NOT NULL,
    status INTEGER NOT NULL,
    reason TEXT NOT NULL,
    hit INTEGER, cleared_net INTEGER, landed_in INTEGER, returned INTEGER,
    landing_x REAL, landing_y REAL, net_clearance REAL, min_racket_distance REAL,
    reward REAL, safety_events INTEGER, max_tracking_error REAL, sim_time REAL, wall_time REAL,
    received REAL NOT NULL,
    impact_speed REAL                   -- m/s, schema 3 (NULL in rows of older runs)
);
CREATE INDEX IF NOT EXISTS results_iter ON results (kind, iteration);
CREATE TABLE IF NOT EXISTS policies (
    iteration INTEGER PRIMARY KEY,      -- the policy that sampled this iteration
    mean TEXT NOT NULL,
    cov TEXT NOT NULL,
    diagonal INTEGER NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS iterations (
    iteration INTEGER PRIMARY KEY,
    stats TEXT NOT NULL,                -- JSON: return rate, rewards, updater diagnostics
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    t REAL NOT NULL,
    kind TEXT NOT NULL,                 -- resend, worker_dead, dropped_<reason>, rejected, ...
    sample_id INTEGER,
    controller_id TEXT,
    detail TEXT NOT NULL
);
"""

# Tables added by version 2 (also created when an older store is migrated).
_SCHEMA_V2 = """
CREATE TABLE IF NOT EXISTS batches (
    kind TEXT NOT NULL,
    iteration INTEGER NOT NULL,
    n INTEGER NOT NULL,                 -- samples the batch has (inserted with them)
    created REAL NOT NULL,
    PRIMARY KEY (kind, iteration)
);
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started REAL NOT NULL,
    ended REAL,                         -- NULL while running (or after a kill)
    pid INTEGER NOT NULL,
    state TEXT NOT NULL,                -- running, finished, interrupted, failed
    argv TEXT NOT NULL,                 -- JSON: the command-line arguments
    counters TEXT NOT NULL              -- JSON: the pool's counters of this session
);
"""


def store_file(run: str | Path) -> Path | None:
    """The run store of a run directory (its run.sqlite) or a store file given directly;
    None where there is none."""
    p = Path(run)
    p = p / "run.sqlite" if p.is_dir() else p
    return p if p.is_file() else None


class StoreVersionError(RuntimeError):
    """The store was written by a newer version of the learner."""


def migrate(db: sqlite3.Connection) -> int:
    """Bring a store to SCHEMA_VERSION in one transaction; returns the version found.

    Version 0/1 (no user_version): add `batches` (filled from the samples already stored,
    so a short batch of an old run shows up in `learner check-store`) and `sessions`.
    Version < 3: add the results column `impact_speed` (NULL for the rows already there).
    """
    found = int(db.execute("PRAGMA user_version").fetchone()[0])
    if found > SCHEMA_VERSION:
        raise StoreVersionError(f"store schema version {found} is newer than this learner's {SCHEMA_VERSION}")
    if found == SCHEMA_VERSION:
        return found
    has_samples = db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'samples'").fetchone()
    db.execute("BEGIN IMMEDIATE")
    try:
        for stmt in (_SCHEMA + _SCHEMA_V2).split(";"):
            if stmt.strip():
                db.execute(stmt)
        if has_samples and found < 2:
            db.execute("INSERT OR IGNORE INTO batches (kind, iteration, n, created)"
                       " SELECT kind, iteration, COUNT(*), MIN(created) FROM samples GROUP BY kind, iteration")
        cols = {r[1] for r in db.execute("PRAGMA table_info(results)")}
        if "impact_speed" not in cols:
            db.execute("ALTER TABLE results ADD COLUMN impact_speed REAL")
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        db.execute("COMMIT")
    except BaseException:
        db.execute("ROLLBACK")
        raise
    return found


@dataclass(frozen=True)
class ResultRow:
    sample_id: int
    kind: str
    iteration: int
    sample_index: int
    attempt: int
    controller_id: str
    status: int
    reason: str
    outcome: dict[str, float]


def _json(value: Any) -> str:
    def default(o: Any) -> Any:
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")

    return json.dumps(value, default=default)


class RunStore:
    """The run's SQLite file; every write is committed at once (autocommit)."""

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        if readonly:
            if not self.path.is_file():
                raise FileNotFoundError(f"no run store at {self.path}")
            self._db = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, isolation_level=None,
                                       check_same_thread=False)
            self.version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self.version = migrate(self._db)  # the version found (0 for a new file)
        self.dropped = 0
        self._in_tx = False

    @contextmanager
    def transaction(self):
        """Everything inside commits together or not at all (nested uses join the outer)."""
        if self._in_tx:
            yield
            return
        self._db.execute("BEGIN IMMEDIATE")
        self._in_tx = True
        try:
            yield
        except BaseException:
            self._in_tx = False
            self._db.execute("ROLLBACK")
            raise
        self._in_tx = False
        self._db.execute("COMMIT")

    @property
    def db(self) -> sqlite3.Connection:
        return self._db

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "RunStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- meta ----
    def set_meta(self, key: str, value: Any) -> None:
        self._db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, _json(value)))

    def get_meta(self, key: str, default: Any = None) -> Any:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return json.loads(row[0]) if row else default

    # ---- samples ----
    def add_sample(
        self, sample_id: int, kind: str, iteration: int, sample_index: int, noise_seed: int, theta: np.ndarray, strike: dict
    ) -> bool:
        """Record a sample; False (and no change) if the id exists already (a resumed run)."""
        cur = self._db.execute(
            "INSERT OR IGNORE INTO samples (sample_id, kind, iteration, sample_index, noise_seed, theta, strike, created)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (int(sample_id), kind, int(iteration), int(sample_index), int(noise_seed), _json(theta), _json(strike), time.time()),
        )
        return cur.rowcount == 1

    def add_batch(self, kind: str, iteration: int, samples: list[tuple[int, int, int, np.ndarray, dict]]) -> None:
        """All samples (sample_id, index, noise_seed, theta, strike) of a new batch and its
        `batches` row, in one transaction: after a crash the batch is whole or absent."""
        with self.transaction():
            self._db.execute("INSERT INTO batches (kind, iteration, n, created) VALUES (?, ?, ?, ?)",
                             (kind, int(iteration), len(samples), time.time()))
            for sid, idx, seed, theta, strike in samples:
                if not self.add_sample(sid, kind, iteration, idx, seed, theta, strike):
                    raise ValueError(f"sample id {sid} exists already")

    def top_up_batch(self, kind: str, iteration: int, n: int, samples: list[tuple[int, int, int, np.ndarray, dict]]) -> None:
        """Complete a short batch of an older store (missing indices) and record its count."""
        with self.transaction():
            for sid, idx, seed, theta, strike in samples:
                self.add_sample(sid, kind, iteration, idx, seed, theta, strike)
            self._db.execute("INSERT OR REPLACE INTO batches (kind, iteration, n, created) VALUES (?, ?, ?, ?)",
                             (kind, int(iteration), int(n), time.time()))

    def batch_size(self, kind: str, iteration: int) -> int | None:
        row = self._db.execute("SELECT n FROM batches WHERE kind = ? AND iteration = ?", (kind, int(iteration))).fetchone()
        return None if row is None else int(row[0])

    def batches(self) -> list[tuple[str, int, int]]:
        return [(k, int(i), int(n)) for k, i, n in
                self._db.execute("SELECT kind, iteration, n FROM batches ORDER BY kind, iteration")]

    # ---- sessions ----
    def start_session(self, argv: dict) -> int:
        import os

        cur = self._db.execute("INSERT INTO sessions (started, pid, state, argv, counters) VALUES (?, ?, 'running', ?, '{}')",
                               (time.time(), os.getpid(), _json(argv)))
        return int(cur.lastrowid)

    def update_session(self, sid: int, counters: dict, state: str | None = None) -> None:
        if state is None:
            self._db.execute("UPDATE sessions SET counters = ? WHERE id = ?", (_json(counters), sid))
        else:
            self._db.execute("UPDATE sessions SET counters = ?, state = ?, ended = ? WHERE id = ?",
                             (_json(counters), state, time.time(), sid))

    def sessions(self) -> list[dict]:
        rows = self._db.execute("SELECT id, started, ended, pid, state, argv, counters FROM sessions ORDER BY id").fetchall()
        return [{"id": r[0], "started": r[1], "ended": r[2], "pid": r[3], "state": r[4], "argv": json.loads(r[5]),
                 "counters": json.loads(r[6])} for r in rows]

    def mark_sent(self, sample_id: int) -> None:
        self._db.execute("UPDATE samples SET attempts = attempts + 1 WHERE sample_id = ?", (int(sample_id),))

    def samples(self, kind: str, iteration: int) -> list[dict]:
        rows = self._db.execute(
            "SELECT sample_id, sample_index, noise_seed, theta, strike, attempts FROM samples"
            " WHERE kind = ? AND iteration = ? ORDER BY sample_index",
            (kind, int(iteration)),
        ).fetchall()
        return [
            {"sample_id": r[0], "sample_index": r[1], "noise_seed": r[2], "theta": np.asarray(json.loads(r[3])), "strike": json.loads(r[4]), "attempts": r[5]}
            for r in rows
        ]

    def max_sample_id(self) -> int:
        row = self._db.execute("SELECT MAX(sample_id) FROM samples").fetchone()
        return -1 if row[0] is None else int(row[0])

    # ---- results ----
    def add_result(self, row: ResultRow) -> bool:
        """Store the first result of a sample; return False for any later one (dropped)."""
        known = self._db.execute("SELECT 1 FROM samples WHERE sample_id = ?", (int(row.sample_id),)).fetchone()
        if known is None:
            self.dropped += 1
            return False
        vals = [row.outcome.get(k) for k in RESULT_FIELDS]
        cur = self._db.execute(
            "INSERT OR IGNORE INTO results (sample_id, kind, iteration, sample_index, attempt, controller_id, status, reason, "
            + ", ".join(RESULT_FIELDS)
            + ", received) VALUES ("
            + ", ".join("?" * (9 + len(RESULT_FIELDS)))
            + ")",
            (int(row.sample_id), row.kind, int(row.iteration), int(row.sample_index), int(row.attempt), row.controller_id, int(row.status), row.reason, *vals, time.time()),
        )
        if cur.rowcount != 1:
            self.dropped += 1
            return False
        return True

    def has_result(self, sample_id: int) -> bool:
        return self._db.execute("SELECT 1 FROM results WHERE sample_id = ?", (int(sample_id),)).fetchone() is not None

    def results(self, kind: str, iteration: int | None = None) -> list[dict]:
        q = "SELECT * FROM results WHERE kind = ?"
        args: list[Any] = [kind]
        if iteration is not None:
            q += " AND iteration = ?"
            args.append(int(iteration))
        cur = self._db.execute(q + " ORDER BY iteration, sample_index", args)
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r)) for r in cur.fetchall()]

    def count_results(self, kind: str | None = None) -> int:
        if kind is None:
            return int(self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0])
        return int(self._db.execute("SELECT COUNT(*) FROM results WHERE kind = ?", (kind,)).fetchone()[0])

    # ---- policies and iteration statistics ----
    def add_policy(self, iteration: int, mean: np.ndarray, cov: np.ndarray, diagonal: bool) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO policies (iteration, mean, cov, diagonal, created) VALUES (?, ?, ?, ?, ?)",
            (int(iteration), _json(mean), _json(np.diag(cov) if diagonal else cov), int(diagonal), time.time()),
        )

    def policy(self, iteration: int) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """(mean, cov or std-squared diagonal, diagonal) of the policy of an iteration."""
        row = self._db.execute("SELECT mean, cov, diagonal FROM policies WHERE iteration = ?", (int(iteration),)).fetchone()
        if row is None:
            return None
        return np.asarray(json.loads(row[0])), np.asarray(json.loads(row[1])), bool(row[2])

    def last_policy_iteration(self) -> int:
        row = self._db.execute("SELECT MAX(iteration) FROM policies").fetchone()
        return -1 if row[0] is None else int(row[0])

    def finish_iteration(self, iteration: int, stats: dict, mean: np.ndarray, cov: np.ndarray, diagonal: bool) -> None:
        """An iteration's statistics and the policy it produced (policy iteration+1), together."""
        with self.transaction():
            self.add_iteration(iteration, stats)
            self.add_policy(iteration + 1, mean, cov, diagonal)

    def add_iteration(self, iteration: int, stats: dict) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO iterations (iteration, stats, created) VALUES (?, ?, ?)",
            (int(iteration), _json(stats), time.time()),
        )

    def iterations(self) -> list[dict]:
        rows = self._db.execute("SELECT iteration, stats FROM iterations ORDER BY iteration").fetchall()
        return [dict(json.loads(s), iteration=i) for i, s in rows]

    # ---- events ----
    def add_event(self, kind: str, detail: str = "", sample_id: int | None = None, controller_id: str | None = None) -> None:
        self._db.execute(
            "INSERT INTO events (t, kind, sample_id, controller_id, detail) VALUES (?, ?, ?, ?, ?)",
            (time.time(), kind, sample_id, controller_id, detail),
        )

    def events(self, kind: str | None = None) -> list[dict]:
        q = "SELECT t, kind, sample_id, controller_id, detail FROM events"
        rows: Iterable = self._db.execute(q + (" WHERE kind = ?" if kind else "") + " ORDER BY id", (kind,) if kind else ())
        return [dict(zip(("t", "kind", "sample_id", "controller_id", "detail"), r)) for r in rows]


def policy_from_store(store: RunStore, iteration: int) -> GaussianPolicy | None:
    """The stored policy of `iteration` (None if it has none), diagonal or full."""
    got = store.policy(iteration)
    if got is None:
        return None
    mean, cov, diag = got
    return GaussianPolicy(mean, std=np.sqrt(cov)) if diag else GaussianPolicy(mean, cov)
