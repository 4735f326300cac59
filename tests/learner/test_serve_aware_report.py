"""`learner experiment serve-aware`'s rows and report from hand-made evaluation rows
(learner/experiments/serve_aware): the fields issue 16 names, and the figure's serves."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from learner.experiments.serve_aware.experiment import _checkpoints, row_of
from learner.experiments.serve_aware.report import serve_parameters, write_report


def _rows(returned: list[bool], x: np.ndarray | None = None) -> list[dict]:
    out = []
    for k, r in enumerate(returned):
        row = {"status": 0, "returned": r, "hit": True, "landing_x": 3.0 + 0.1 * k, "landing_y": 0.0,
               "reward": -0.1, "impact_speed": 5.0, "max_tracking_error": 0.0}
        if x is not None:
            row.update(context_status=1, context_used=list(x[k]))
        out.append(row)
    return out


def test_rows_and_report(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    n = 20
    x = np.column_stack([np.full(n, 3.6), rng.normal(0.6, 0.02, n), rng.normal(1.8, 0.05, n),
                         rng.normal(-11.8, 0.5, n), rng.normal(0, 0.3, n), rng.normal(5.4, 0.3, n)])
    fixed = [_rows([k % 2 == 0 for k in range(n)]), _rows([k % 4 != 0 for k in range(n)])]
    ctx = [_rows([True] * n, x), _rows([k != 3 for k in range(n)], x)]
    r_fixed = row_of("varied", "fixed", [1, 2], fixed, [None, 300])
    r_ctx = row_of("varied", "contextual", [1, 2], ctx, [60, 90])
    assert r_fixed["return_rate"] == (0.5 + 0.75) / 2 and r_fixed["rollouts_to_95"] is None
    assert r_ctx["return_rate_per_seed"] == [1.0, 0.95] and r_ctx["rollouts_to_95"] == 75.0
    assert r_ctx["landing_x_sd"] is not None
    xs = serve_parameters({"fixed": fixed, "contextual": ctx})
    assert all(v is not None for v in xs) and np.allclose(xs[0], x[0])
    settings = {"algo": "reps", "iterations": 10, "rollouts": 30, "seeds": [1, 2], "eval_seed": 1, "eval_serves": n}
    paths = write_report(tmp_path, settings, [r_fixed, r_ctx], {"varied": {"fixed": fixed, "contextual": ctx}})
    s = json.loads((tmp_path / "summary.json").read_text())
    assert [r["policy"] for r in s["rows"]] == ["fixed", "contextual"]
    assert (tmp_path / "serve_varied.png").is_file() and str(tmp_path / "serve_varied.png") in paths
    assert "| varied | contextual | 97.5 % |" in (tmp_path / "summary.md").read_text()


def test_checkpoints_end_at_the_last_iteration() -> None:
    assert _checkpoints(10, 3) == [3, 6, 9, 10]
    assert _checkpoints(4, 4) == [4]
