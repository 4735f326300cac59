"""The headline of `learner train` says what REPS actually did, not what its name promises."""
from learner.wam.store.summary import headline


def _summary(**extra: object) -> dict:
    s = {"algo": "reps", "gamma": 1.0, "algo_params": {"epsilon": 0.5}, "workers": 2,
         "return_rate_per_iteration": [0.5, 1.0], "rollouts_total": 60, "dropped_results": 0}
    s.update(extra)
    return s


def test_reps_headline_reports_bound_ess_and_defined_gamma_only() -> None:
    s = _summary(kl_active_per_iteration=[True, False], ess_per_iteration=[8.0, 30.0],
                 gamma_equiv_per_iteration=[-0.9, None])
    first = headline(s).splitlines()[0]
    assert "KL bound active in 1 of 2 iterations" in first
    assert "median ESS" in first and "-0.9" in first
    assert "γ = 1" not in first  # REPS ignores the [train] γ


def test_reps_headline_without_an_active_bound_says_undefined() -> None:
    s = _summary(kl_active_per_iteration=[False, False], ess_per_iteration=[30.0, 30.0],
                 gamma_equiv_per_iteration=[None, None])
    first = headline(s).splitlines()[0]
    assert "active in 0 of 2" in first and "undefined" in first


def test_other_algorithms_show_their_gamma() -> None:
    s = _summary(algo="rsnpg", gamma=2.0)
    assert "rsnpg (γ = 2)" in headline(s).splitlines()[0]
