"""A run's summary, rebuilt from its store, and the short headline printed at the end.

`build_summary` reads everything from `run.sqlite` (settings, iterations, evaluations,
every session's pool counters), so writing summary.json again (a resumed or re-finished
run) never loses anything: the demonstration's evaluation and the counters of earlier
sessions are in the store. `headline` is what `learner train` (and so `make run`) prints.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from learner.risk.entropic import entropic_risk
from learner.risk.measures import CVaR
from learner.wam.store.store import RunStore

__all__ = ["OK", "REJECTED", "FAULT", "ABORTED", "batch_returns", "stats", "batch_inputs", "build_summary",
           "headline", "write_json"]

OK, REJECTED, FAULT, ABORTED = 0, 1, 2, 3
_DROPPED = ("malformed", "invalid", "foreign", "unknown", "wrong_controller", "wrong_attempt", "wrong_token", "duplicate",
            "late", "store_dropped")


def batch_returns(rewards: np.ndarray, status: np.ndarray, penalty: float) -> np.ndarray:
    """Rewards the update sees: rejected and faulted rollouts get the batch's worst
    valid reward minus `penalty` (so they rank last without setting the reward scale);
    if no rollout in the batch was valid they all get −penalty."""
    r = np.asarray(rewards, float).copy()
    bad = (np.asarray(status) != OK) | ~np.isfinite(r)
    floor = float(r[~bad].min()) if np.any(~bad) else 0.0
    r[bad] = floor - penalty
    return r


def batch_inputs(store: RunStore, iteration: int, penalty: float) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """(θ (n, dim), returns (n,), result rows) of a training batch, in sample order, as
    stored: the one definition of what an update sees (training and the store checker)."""
    samples = store.samples("train", iteration)
    rows = store.results("train", iteration)
    by_sid = {r["sample_id"]: r for r in rows}
    missing = [sm["sample_index"] for sm in samples if sm["sample_id"] not in by_sid]
    if missing:
        raise ValueError(f"iteration {iteration}: samples {missing[:10]} have no result")
    thetas = np.array([sm["theta"] for sm in samples], float)
    ordered = [by_sid[sm["sample_id"]] for sm in samples]
    rewards = np.array([r["reward"] if r["reward"] is not None else np.nan for r in ordered], float)
    status = np.array([r["status"] for r in ordered])
    return thetas, batch_returns(rewards, status, penalty), ordered


def _impact_speed_mean(rows: list[dict], hit: np.ndarray) -> float | None:
    """Mean measured racket speed at the hit (m/s) over the hits; None without hits or
    for rows stored before the simulator reported it (schema < 3)."""
    v = [r.get("impact_speed") for r, h in zip(rows, hit) if h]
    v = [x for x in v if x is not None]
    return float(np.mean(v)) if v else None


def stats(rows: list[dict], gamma: float, penalty: float) -> dict:
    status = np.array([r["status"] for r in rows])
    rewards = np.array([r["reward"] if r["reward"] is not None else np.nan for r in rows], float)
    returned = np.array([bool(r["returned"]) and r["status"] == OK for r in rows])
    hit = np.array([bool(r["hit"]) and r["status"] == OK for r in rows])
    R = batch_returns(rewards, status, penalty)
    return {
        "n": len(rows),
        "return_rate": float(returned.mean()),
        "hit_rate": float(hit.mean()),
        "mean_reward": float(R.mean()),
        "J_gamma_batch": float(entropic_risk(R, gamma)),
        "CVaR_0.1_batch": CVaR(0.1).value(R),
        "impact_speed_mean": _impact_speed_mean(rows, hit),
        "rejected": int((status == REJECTED).sum()),
        "faults": int((status == FAULT).sum()),
        # contextual aborts (FALLBACK_ABORT): stored, a miss in the rates, never resent
        "aborted": int((status == ABORTED).sum()),
    }


def build_summary(store: RunStore, settings: dict, extra: dict | None = None) -> dict:
    """Everything summary.json holds, from the store (plus `extra`: this session's facts)."""
    g, pen = float(settings["gamma"]), float(settings["reject_penalty"])
    s: dict = {"algo": settings["algo"], "algo_params": dict(settings["algo_params"]), "gamma": g,
               "seed": settings["seed"], "session": store.get_meta("session")}
    if settings.get("risk_measure", "entropic") != "entropic":  # what the update optimised instead of J_γ
        s.update(risk_measure=settings["risk_measure"], risk_param=settings.get("risk_param"))
    s.update(extra or {})
    demo = store.results("eval_demo")
    if demo:
        s["demo_evaluation"] = stats(demo, g, pen)
    final = store.results("eval_final", int(settings["iterations"]))
    if final and len(final) == int(settings["eval_rollouts"]):
        s["final_evaluation"] = stats(final, g, pen)
    its = [st for st in store.iterations() if st["iteration"] < int(settings["iterations"])]
    sessions = store.sessions()
    pool: dict[str, int] = {}
    for sess in sessions:
        for k, v in sess["counters"].items():
            pool[k] = pool.get(k, 0) + int(v)
    s.update(
        iterations=len(its),
        rollouts_per_iteration=int(settings["rollouts"]),
        rollouts_total=store.count_results(),
        rollouts_train=store.count_results("train"),
        return_rate_final=s["final_evaluation"]["return_rate"] if "final_evaluation" in s else None,
        return_rate_last_iteration=its[-1]["return_rate"] if its else None,
        return_rate_per_iteration=[st["return_rate"] for st in its],
        J_gamma_per_iteration=[st["J_gamma"] for st in its],
        mean_reward_per_iteration=[st["mean_reward"] for st in its],
        CVaR_0_1_per_iteration=[st.get("CVaR_0.1_batch") for st in its],
        rejected=sum(st["rejected"] for st in its),
        faults=sum(st["faults"] for st in its),
        pool=pool,
        dropped_results=sum(pool.get(k, 0) for k in _DROPPED),
        sessions=len(sessions),
        wall_s_all_sessions=sum((x["ended"] or x["started"]) - x["started"] for x in sessions),
        store=str(store.path),
    )
    if its and any("kl_active" in st or "gamma_equiv" in st for st in its):
        # REPS: what each step did. Its temperature reads as a risk sensitivity γ = −1/η
        # only where the KL bound was active; where it was not (ties, or the bound cannot
        # bind), or every return was equal, there is no finite, meaningful η: None.
        s["kl_active_per_iteration"] = [bool(st.get("kl_active")) for st in its]
        s["ess_per_iteration"] = [st.get("ess") for st in its]
        s["gamma_equiv_per_iteration"] = [st.get("gamma_equiv") if st.get("kl_active") and not st.get("constant_returns")
                                          else None for st in its]
    return s


def write_json(path: Path, value: object) -> None:
    """Write via a temporary file and rename (learner.files): a crash or a full disk never
    leaves half a file, and nothing but a regular file is replaced."""
    from learner.files import write_atomic

    write_atomic(path, json.dumps(value, indent=2))


def headline(s: dict, out: Path | None = None) -> str:
    """The short table printed at the end of `learner train` (summary.json keeps the rest)."""
    lines = []
    if "kl_active_per_iteration" in s:
        act = s["kl_active_per_iteration"]
        ess = sorted(v for v in s.get("ess_per_iteration", []) if v is not None)
        g = sorted(v for v in s["gamma_equiv_per_iteration"] if v is not None)
        med_g = f"median {g[len(g) // 2]:.3g}" if g else "undefined"
        med_ess = f"{ess[len(ess) // 2]:.1f}" if ess else "n/a"
        risk = (f"ε = {s['algo_params'].get('epsilon')}; KL bound active in {sum(act)} of {len(act)} iterations, "
                f"median ESS {med_ess}; γ = −1/η where active: {med_g}")
    elif s.get("risk_measure") in ("cvar", "mean_variance"):
        risk = f"{s['risk_measure']}, {'α' if s['risk_measure'] == 'cvar' else 'λ'} = {s['risk_param']:g}"
    else:
        risk = f"γ = {s['gamma']:g}"
    lines.append(f"algorithm            {s['algo']} ({risk}), {s.get('workers', '?')} workers")
    demo = s.get("demo_evaluation")
    if demo is not None:
        lines.append(f"demonstration        {100 * demo['return_rate']:.1f} % of {demo['n']} serves returned")
    rates = " ".join(f"{100 * r:.0f}" for r in s["return_rate_per_iteration"])
    lines.append(f"return rate / iter   {rates}")
    fin = s.get("final_evaluation")
    if fin is not None:
        lines.append(f"final mean policy    {100 * fin['return_rate']:.1f} % of {fin['n']} fresh serves returned")
    wall = f" in {s['wall_s']:.0f} s" if "wall_s" in s else ""
    sess = f", {s['sessions']} sessions" if s.get("sessions", 1) > 1 else ""
    lines.append(f"rollouts             {s['rollouts_total']}{wall}{sess}; dropped results {s['dropped_results']}")
    if out is not None:
        lines.append(f"summary              {Path(out) / 'summary.json'}")
    for path in s.get("plots", {}).values():
        lines.append(f"plot                 {path}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """`python -m learner.wam.store.summary RUN_DIR`: print a run's headline."""
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0])
    from learner.files import read_json

    print(headline(read_json(out / "summary.json", "summary"), out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
