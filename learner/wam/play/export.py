"""`learner export-store RUN --format csv`: a run's samples and results as CSV files.

Writes `samples.csv` (one row per sample: ids, kind, iteration, index, noise seed, sends,
θ as theta_0 … theta_{d-1}) and `results.csv` (one row per result, every column of the
`results` table) into the run directory or `--dest`. Only the standard library: Parquet
would need pyarrow, which the project does not depend on.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sqlite3
import sys
from pathlib import Path

from learner.files import FileError, check_out_dir, make_out_dir, write_atomic
from learner.wam.store.store import RunStore, store_file

__all__ = ["export_csv", "add_parser"]


def export_csv(store: RunStore, dest: Path) -> dict[str, int]:
    """Write samples.csv and results.csv into dest (each atomically, learner.files); returns
    the row counts."""
    make_out_dir(dest, "--dest")
    db = store.db
    counts = {}
    rows = db.execute("SELECT sample_id, kind, iteration, sample_index, noise_seed, attempts, theta FROM samples "
                      "ORDER BY sample_id").fetchall()
    dim = max((len(json.loads(r[6])) for r in rows), default=0)
    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(["sample_id", "kind", "iteration", "sample_index", "noise_seed", "attempts"]
               + [f"theta_{i}" for i in range(dim)])
    for r in rows:
        w.writerow([*r[:6], *(repr(float(x)) for x in json.loads(r[6]))])
    write_atomic(dest / "samples.csv", f.getvalue())
    counts["samples"] = len(rows)
    cur = db.execute("SELECT * FROM results ORDER BY sample_id")
    names = [d[0] for d in cur.description]
    n = 0
    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(names)
    for r in cur:
        w.writerow(["" if v is None else (repr(v) if isinstance(v, float) else v) for v in r])
        n += 1
    write_atomic(dest / "results.csv", f.getvalue())
    counts["results"] = n
    return counts


def run(args: argparse.Namespace) -> int:
    path = store_file(args.run)
    if path is None:
        print(f"learner export-store: {args.run}: no run store (run.sqlite) there", file=sys.stderr)
        return 2
    from learner.wam.store.store_verify import StoreCorrupt, open_checked

    try:  # before the store is read
        dest = check_out_dir(args.dest, "--dest") if args.dest is not None else path.parent
    except FileError as exc:
        print(f"learner export-store: {exc}", file=sys.stderr)
        return 2
    try:
        with open_checked(path) as store:
            counts = export_csv(store, dest)
    except (StoreCorrupt, FileError) as exc:
        print(f"learner export-store: {exc}", file=sys.stderr)
        return 2
    except sqlite3.Error as exc:
        print(f"learner export-store: {path}: not a readable run store ({exc})", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"learner export-store: cannot write into {dest}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"{dest / 'samples.csv'}: {counts['samples']} samples\n{dest / 'results.csv'}: {counts['results']} results")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("export-store", help="write a run's samples and results as CSV",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", metavar="RUN", help="run directory (or its run.sqlite)")
    p.add_argument("--format", choices=["csv"], default="csv", help="output format (csv)")
    p.add_argument("--dest", help="directory for the files (default: the run directory)")
    p.set_defaults(func=run)
    return p
