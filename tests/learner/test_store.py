"""learner.wam.store.store: one result per sample, nothing lost across reopen (resume)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.wam.store.store import ResultRow, RunStore


def _row(sid: int, attempt: int = 0, reward: float = 1.0, status: int = 0, who: str = "w0") -> ResultRow:
    return ResultRow(sid, "train", 0, sid, attempt, who, status, "" if status == 0 else "bad",
                     {"hit": 1, "returned": 1, "reward": reward, "landing_x": 3.0})


def _fill(store: RunStore, n: int) -> None:
    for i in range(n):
        assert store.add_sample(i, "train", 0, i, 100 + i, np.arange(3.0) + i, {"t_hit": 0.8})


def test_no_double_counting(tmp_path: Path) -> None:
    with RunStore(tmp_path / "run.sqlite") as st:
        _fill(st, 3)
        assert st.add_result(_row(0))
        assert not st.add_result(_row(0, attempt=1, reward=-5.0, who="w1"))  # resent copy, late
        assert not st.add_result(_row(0))  # plain duplicate
        assert not st.add_result(_row(99))  # unknown sample (another run)
        assert st.add_result(_row(1, status=1))
        assert st.count_results() == 2
        assert st.dropped == 3
        rows = st.results("train", 0)
        assert [r["sample_id"] for r in rows] == [0, 1]
        assert rows[0]["reward"] == 1.0 and rows[0]["controller_id"] == "w0"  # first result kept
        assert rows[1]["status"] == 1 and rows[1]["reason"] == "bad"


def test_resume_keeps_everything(tmp_path: Path) -> None:
    path = tmp_path / "run.sqlite"
    with RunStore(path) as st:
        st.set_meta("session", "abc")
        _fill(st, 4)
        st.mark_sent(2)
        st.add_result(_row(0))
        st.add_result(_row(1))
        st.add_policy(0, np.zeros(3), np.eye(3) * 0.25, diagonal=True)
        st.add_iteration(0, {"return_rate": 0.5})
        st.add_event("resend", "attempt 1", 2, "w1")
    # a crash here loses nothing: reopen and continue
    with RunStore(path) as st:
        assert st.get_meta("session") == "abc"
        assert st.max_sample_id() == 3
        assert not st.add_sample(2, "train", 0, 2, 102, np.zeros(3), {})  # existing ids are kept
        smp = st.samples("train", 0)
        assert [s["attempts"] for s in smp] == [0, 0, 1, 0]
        np.testing.assert_allclose(smp[3]["theta"], [3.0, 4.0, 5.0])
        assert [s["sample_id"] for s in smp if not st.has_result(s["sample_id"])] == [2, 3]
        assert not st.add_result(_row(1))  # a result that was already in before the crash
        assert st.add_result(_row(2, attempt=1))
        assert st.count_results("train") == 3
        mean, var, diag = st.policy(0)
        assert diag and np.allclose(var, 0.25)
        assert st.last_policy_iteration() == 0
        assert st.iterations() == [{"return_rate": 0.5, "iteration": 0}]
        assert st.events("resend")[0]["sample_id"] == 2


def test_full_covariance_round_trip(tmp_path: Path) -> None:
    cov = np.array([[1.0, 0.2], [0.2, 0.5]])
    with RunStore(tmp_path / "r.sqlite") as st:
        st.add_policy(3, np.ones(2), cov, diagonal=False)
        m, c, d = st.policy(3)
        assert not d
        np.testing.assert_allclose(c, cov)
        assert st.policy(4) is None
