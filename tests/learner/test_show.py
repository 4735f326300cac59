"""`learner show` on a small stored real run, `learner play`'s serve lines, and `learner
compare`'s refusal of mixed tasks and its labels."""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from learner.cli import main

SOURCE = Path(__file__).parent / "data" / "small_run"


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the stored run: reading a store may write its -shm/-wal files beside it."""
    d = tmp_path_factory.mktemp("show") / "small_run"
    shutil.copytree(SOURCE, d)
    return d


def _final_rows(data: Path) -> list[dict]:
    db = sqlite3.connect(f"file:{data / 'run.sqlite'}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    rows = [dict(r) for r in db.execute("SELECT * FROM results WHERE kind = 'eval_final' ORDER BY sample_index")]
    db.close()
    return rows


def test_show_lists_every_missed_serve_with_its_id_and_how_close_it_came(data: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["show", str(data)]) == 0
    out = capsys.readouterr().out
    missed = [r for r in _final_rows(data) if not r["returned"]]
    assert missed  # the stored run's final policy misses some serves
    for r in missed:
        line = next(ln for ln in out.splitlines() if f"sample {r['sample_id']:>6}" in ln)
        assert f"serve {r['sample_index']}" in line
        assert f"closest approach {100 * r['min_racket_distance']:.1f} cm" in line
    n = len(_final_rows(data))
    assert f"{100 * (n - len(missed)) / n:.1f} % of {n} serves returned" in out
    # the store holds no trace: one line names the replay that tells why, for the first miss
    first = missed[0]["sample_id"]
    why = next(ln for ln in out.splitlines() if "why the racket missed" in ln)
    assert why.endswith(f"scripts/netns_run.sh .venv/bin/learner play {data} --sample {first} --out {data}/play_{first}")
    assert out.count("\n      ") >= 4  # one line per iteration (4 iterations)


def test_show_json_holds_the_same(data: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["show", str(data), "--json", "--best", "3"]) == 0
    v = json.loads(capsys.readouterr().out)
    assert [it["iteration"] for it in v["iterations"]] == [0, 1, 2, 3]
    assert {r["sample_id"] for r in v["final_missed"]} == {r["sample_id"] for r in _final_rows(data) if not r["returned"]}
    assert all(r["cause"] == "no_hit" for r in v["final_missed"])
    assert len(v["best_samples"]) == 3
    rewards = [r["reward"] for r in v["best_samples"]]
    assert rewards == sorted(rewards, reverse=True)
    assert v["final_evaluation"]["causes"]["returned"] == sum(bool(r["returned"]) for r in _final_rows(data))


def test_show_refuses_what_is_not_a_run(data: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["show", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no run store" in err
    assert main(["show", str(data), "--best", "-1"]) == 2
    assert "--best -1" in capsys.readouterr().err


def test_outcome_words_name_the_cause_and_the_amount() -> None:
    from learner.wam.play.show import limit_of, outcome_text

    court = {"net_x": 0.0, "half_length": 6.7, "half_width": 3.05}
    base = {"status": 0, "reason": "", "hit": 1, "returned": 0, "cleared_net": 1, "landing_x": 7.2, "landing_y": 0.5,
            "net_clearance": 0.3, "min_racket_distance": 0.0}
    assert "0.50 m long" in outcome_text(base, court)
    assert "into the net (4.0 cm below the net top)" in outcome_text(dict(base, cleared_net=0, net_clearance=-0.04), court)
    assert outcome_text(dict(base, status=1, reason="q_des[2] = 2.1 rad outside"), court) == \
        "rejected: q_des[2] = 2.1 rad outside"
    assert limit_of("q_des[6] = -1.450352 rad at t = 0.538000 s") == limit_of("q_des[6] = -1.45 rad at t = 0.5 s")
    assert limit_of("q_des[6] = -1.45 rad") != limit_of("q_des[5] = -1.45 rad")


def test_play_prints_one_line_per_serve_from_its_outcome(data: Path) -> None:
    from learner.wam.play.play import serve_line

    doc = json.loads((data / "play" / "play.json").read_text())
    lines = [serve_line(k, o, doc["court"]) for k, o in enumerate(doc["serves"])]
    assert len(lines) == 3
    for k, (ln, o) in enumerate(zip(lines, doc["serves"])):
        assert ln.startswith(f"serve {k}: ") and str(o["noise_seed"]) in ln
        assert ("returned: landed at" in ln) == o["returned"]
        if not o["hit"]:
            assert f"closest approach {100 * o['min_racket_distance']:.1f} cm" in ln
        if o["safety_events"]:
            assert f"safety events {o['safety_events']}" in ln and "torque saturation: τ" in ln


def test_a_missed_serve_line_says_why() -> None:
    from learner.wam.play.play import serve_line

    o = {"noise_seed": 7, "status": 0, "reason": "", "hit": False, "returned": False, "cleared_net": False,
         "min_racket_distance": 0.032, "safety_events": 0,
         "miss": {"text": "late by 12 ms, shuttle 3.1 cm above the face edge"}}
    assert serve_line(3, o, None) == ("serve 3: missed, late by 12 ms, shuttle 3.1 cm above the face edge; "
                                      "closest approach 3.2 cm (noise seed 7)")


def _toy_experiment(d: Path) -> Path:
    """A `learner experiment toy-badminton` folder of one (γ, seed) row."""
    d.mkdir(parents=True)
    row = {"gamma": 1.0, "seed": 0, "J_gamma": -1.0, "mean_landing_x": 3.9, "x_des": 4.0,
           "iterations_to_converge": 3, "learning_curve": [-2.0, -1.5, -1.0, -1.0]}
    (d / "summary.json").write_text(json.dumps({"task": "toy-badminton", "algo": "rsnpg", "sweep": "gamma",
                                                "settings": {"rollouts": 10}, "rows": [row]}))
    return d


def test_compare_refuses_runs_of_different_tasks_in_one_line(data: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    toy = _toy_experiment(tmp_path / "toy")
    assert main(["compare", str(data), str(toy), "--out", str(tmp_path / "cmp")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "different tasks" in err and "toy-badminton" in err and "wam-badminton" in err
    assert not (tmp_path / "cmp").exists()


def test_compare_labels_by_the_settings_that_differ() -> None:
    from learner.sweep.compare import differing_settings

    def run(algo: str, gamma: float, seed: int, **params: float) -> dict:
        return {"id": f"{algo}{gamma}{seed}", "settings": {"algo": algo, "gamma": gamma, "seed": seed,
                                                           **{f"{algo}.{k}": v for k, v in params.items()}}}

    runs = [run("reps", 1.0, 1, epsilon=0.5, cov_rate=0.3), run("reps", 1.0, 2, epsilon=0.5, cov_rate=0.3),
            run("rsnpg", 2.0, 1, kl_bound=0.1), run("rsnpg", 10.0, 1, kl_bound=0.1)]
    assert differing_settings(runs) == ["gamma", "algo"]  # not every parameter of each algorithm
    runs.append(run("reps", 1.0, 3, epsilon=0.2, cov_rate=0.3))
    assert differing_settings(runs) == ["gamma", "algo", "reps.epsilon"]
