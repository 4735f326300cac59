"""`learner show RUN [--json] [--best K] [--misses K]`: a run at a glance in the terminal.

Reads the run store (`run.sqlite`, read-only) and prints:

- the settings: task, algorithm and its parameters, γ, seed, iterations × rollouts, sessions;
- every iteration: return and hit rate of the sampled batch, J_γ, mean reward, rejected
  and faulted rollouts;
- the final evaluation (and the demonstration's): return rate, J_γ, and its misses by cause;
- the best training samples (highest reward) and the final evaluation's missed serves, each
  with its sample id (for `learner play RUN --sample ID` and `learner export --sample ID`) and
  its outcome: for a serve the racket never touched, how close the racket face came; for a
  hit that was not returned, whether it went into the net (by how much below the net top) or
  where it landed out; for a rejected or faulted sample, which limit it hit (the
  controller's reason); the store holds no trace, so for why the racket missed (early or
  late, over, under or wide) it names the `learner play` command of the first such serve;
- the training samples that were rejected or faulted, counted by reason.

`--json` prints the same as one JSON document.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tomllib
from collections import Counter
from pathlib import Path
from typing import Any

from learner.wam.store.store import RunStore, store_file
from learner.wam.store.store_verify import StoreCorrupt, open_checked
from learner.wam.store.summary import FAULT, OK, REJECTED, stats

__all__ = ["outcome_text", "cause", "why_command", "run_view", "format_view", "add_parser"]

STATUS_NAMES = {OK: "ok", REJECTED: "rejected", FAULT: "fault", 3: "aborted"}


class ShowError(ValueError):
    """The path holds no run store."""


def cause(r: dict) -> str:
    """Why a result is not a return, in one word: no_hit, net, out, rejected, fault, aborted."""
    if r["status"] != OK:
        return STATUS_NAMES.get(int(r["status"]), "aborted")
    if not r["hit"]:
        return "no_hit"
    if r["returned"]:
        return "returned"
    if not r["cleared_net"]:
        return "net"
    return "out"


def outcome_text(r: dict, court: dict | None) -> str:
    """One result's outcome in words, with the numbers that say by how much."""
    c = cause(r)
    if c in ("rejected", "fault", "aborted"):
        return f"{c}: {r['reason'] or 'no reason given'}"
    if c == "no_hit":
        d = r.get("min_racket_distance")
        return "missed: racket never touched the shuttle" + (f", closest approach {100 * d:.1f} cm" if d is not None else "")
    land = f"landed at x = {r['landing_x']:.2f} m, y = {r['landing_y']:+.2f} m"
    if c == "returned":
        return f"returned: {land}"
    if c == "net":
        nc = r.get("net_clearance")
        below = f" ({-100 * nc:.1f} cm below the net top)" if nc is not None and nc < 0 else ""
        return f"hit, into the net{below}; {land}"
    where = ""
    if court is not None:
        nx, L, W = float(court["net_x"]), float(court["half_length"]), float(court["half_width"])
        x, y = float(r["landing_x"]), float(r["landing_y"])
        bits = []
        if x > nx + L:
            bits.append(f"{x - nx - L:.2f} m long")
        if x < nx:
            bits.append("on the own side")
        if abs(y) > W:
            bits.append(f"{abs(y) - W:.2f} m wide")
        where = f" ({', '.join(bits)})" if bits else ""
    return f"hit, landed out{where}: {land}"


def limit_of(reason: str) -> str:
    """A controller's reason with its measured values elided, so that samples stopped by the
    same limit count together ("q_des[6] = … rad at t = … s outside soft limits […, …] …")."""
    return re.sub(r"[-+]?\d+\.\d+(?:[eE][-+]?\d+)?", "…", reason)


def _court(store: RunStore, run_dir: Path) -> dict | None:
    texts = store.get_meta("config_texts") or {}
    try:
        if "task" in texts:
            return dict(tomllib.loads(texts["task"]).get("court") or {}) or None
        task = run_dir / "config" / "task.toml"
        return dict(tomllib.loads(task.read_text()).get("court") or {}) or None
    except (OSError, tomllib.TOMLDecodeError):
        return None


def why_command(run: str, sample_id: int) -> str:
    """The `learner play` command that replays one missed sample with its trace and says
    why the racket missed (early or late, over, under or wide; learner.wam.play.miss)."""
    import shlex

    out = f"{run.rstrip('/') or run}/play_{sample_id}"
    return (f"scripts/netns_run.sh .venv/bin/learner play {shlex.quote(run)} --sample {sample_id} "
            f"--out {shlex.quote(out)}")


def _sample_row(r: dict, court: dict | None) -> dict:
    keep = ("sample_id", "kind", "iteration", "sample_index", "controller_id", "status", "reason", "hit", "cleared_net",
            "returned", "landing_x", "landing_y", "net_clearance", "min_racket_distance", "reward", "safety_events",
            "max_tracking_error", "impact_speed")
    out = {k: r.get(k) for k in keep}
    for k in ("hit", "cleared_net", "returned"):
        out[k] = None if out[k] is None else bool(out[k])
    out["cause"] = cause(r)
    out["outcome"] = outcome_text(r, court)
    return out


def _evaluation(rows: list[dict], gamma: float, penalty: float, court: dict | None) -> dict:
    s = stats(rows, gamma, penalty)
    s["causes"] = dict(Counter(cause(r) for r in rows))
    return s


def run_view(run: Path, *, best: int = 5, misses: int = 20) -> dict:
    """Everything `learner show` prints, as one dict (what --json writes)."""
    path = store_file(run)
    if path is None:
        raise ShowError(f"{run}: no run store (run.sqlite) there")
    try:
        store = open_checked(path)   # a corrupted store is one line, not a traceback
    except StoreCorrupt as exc:
        raise ShowError(str(exc)) from None
    with store:
        settings = dict(store.get_meta("settings") or {})
        args = store.get_meta("args") or {}
        if isinstance(args, dict) and args.get("task") and "task" not in settings:
            settings["task"] = args["task"]
        if not settings:
            raise ShowError(f"{path}: the store holds no settings (meta settings): not a finished or started run")
        court = _court(store, path.parent)
        g, pen = float(settings.get("gamma", 0.0)), float(settings.get("reject_penalty", 1.0))
        planned = int(settings.get("iterations", 0))
        its = []
        for st in store.iterations():
            if st["iteration"] >= planned:
                continue
            its.append({k: st.get(k) for k in ("iteration", "return_rate", "hit_rate", "J_gamma", "mean_reward",
                                               "rejected", "faults")})
        view: dict[str, Any] = {"run": str(run), "store": str(path)}
        view["settings"] = {k: settings.get(k) for k in ("task", "algo", "algo_params", "gamma", "seed", "iterations",
                                                          "rollouts", "eval_rollouts", "reject_penalty") if k in settings}
        sessions = store.sessions()
        view["sessions"] = [{"id": s["id"], "state": s["state"]} for s in sessions]
        view["iterations"] = its
        demo = store.results("eval_demo")
        if demo:
            view["demo_evaluation"] = _evaluation(demo, g, pen, court)
        final = store.results("eval_final", planned)
        samples = {sm["sample_id"]: sm for sm in store.samples("eval_final", planned)} if final else {}
        if final:
            view["final_evaluation"] = _evaluation(final, g, pen, court)
            view["final_evaluation"]["complete"] = len(final) == int(settings.get("eval_rollouts", len(final)))
            missed = [r for r in final if cause(r) != "returned"]
            view["final_missed"] = [dict(_sample_row(r, court), noise_seed=samples.get(r["sample_id"], {}).get("noise_seed"))
                                    for r in missed[:misses]]
            view["final_missed_total"] = len(missed)
            first = next((r for r in missed if cause(r) == "no_hit"), None)
            if first is not None:  # the store keeps the closest approach only; the trace tells why
                view["final_missed_why"] = why_command(str(run), int(first["sample_id"]))
        train = store.results("train")
        ok = [r for r in train if r["status"] == OK and r["reward"] is not None]
        ok.sort(key=lambda r: (-float(r["reward"]), r["sample_id"]))
        view["best_samples"] = [_sample_row(r, court) for r in ok[:best]]
        bad = [r for r in train if r["status"] in (REJECTED, FAULT)]
        groups: dict[str, list[int]] = {}
        for r in bad:
            groups.setdefault(f"{STATUS_NAMES[r['status']]}: {limit_of(r['reason'])}", []).append(int(r["sample_id"]))
        view["train_rejected_by_limit"] = [{"limit": k, "count": len(ids), "sample_ids": ids}
                                           for k, ids in sorted(groups.items(), key=lambda kv: -len(kv[1]))]
        view["train_rejected_first"] = [_sample_row(r, court) for r in bad[:misses]]
    return view


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f}"


def _num(x: float | None, fmt: str = ".3f") -> str:
    return "–" if x is None else format(float(x), fmt)


def _sample_line(r: dict) -> str:
    where = f"iteration {r['iteration']}, #{r['sample_index']}" if r["kind"] == "train" else f"serve {r['sample_index']}"
    reward = _num(r["reward"]) if r["status"] == OK else "–"
    return f"  sample {r['sample_id']:>6}  {where:<20} reward {reward:>6}  {r['outcome']}"


def format_view(v: dict) -> str:
    """The terminal text of a view (run_view)."""
    s = v["settings"]
    lines = [f"run          {v['run']}"]
    params = ", ".join(f"{k} = {p}" for k, p in (s.get("algo_params") or {}).items())
    lines.append(f"task         {s.get('task', 'wam-badminton')}; {s.get('algo')} ({params or 'defaults'}); "
                 f"γ = {s.get('gamma')}; seed {s.get('seed')}")
    states = Counter(x["state"] for x in v["sessions"])
    lines.append(f"planned      {s.get('iterations')} iterations × {s.get('rollouts')} rollouts, final evaluation on "
                 f"{s.get('eval_rollouts')} serves; {len(v['sessions'])} session(s) "
                 f"({', '.join(f'{n} {k}' for k, n in sorted(states.items()))})")
    lines.append("")
    lines.append(f"iterations ({len(v['iterations'])} done): return and hit rate [%] of the sampled batch, J_γ, mean reward")
    lines.append("   iter  return  hit      J_γ    mean R  rejected  faults")
    for it in v["iterations"]:
        lines.append(f"  {it['iteration']:>5}  {_pct(it['return_rate']):>6}  {_pct(it['hit_rate']):>3}  "
                     f"{_num(it['J_gamma']):>7}  {_num(it['mean_reward']):>8}  {it.get('rejected') or 0:>8}  "
                     f"{it.get('faults') or 0:>6}")
    lines.append("")
    for key, name in (("demo_evaluation", "demonstration"), ("final_evaluation", "final evaluation")):
        e = v.get(key)
        if e is None:
            lines.append(f"{name:<17}none stored")
            continue
        causes = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(e["causes"].items()) if k != "returned")
        part = "" if e.get("complete", True) else " (incomplete)"
        lines.append(f"{name:<17}{e['return_rate'] * 100:.1f} % of {e['n']} serves returned{part}; "
                     f"J_γ {e['J_gamma_batch']:.3f}; not returned: {causes or 'none'}")
    lines.append("")
    lines.append(f"best training samples (of {sum(1 for _ in v['best_samples'])} shown, by reward):")
    lines += [_sample_line(r) for r in v["best_samples"]] or ["  none"]
    if "final_missed" in v:
        shown = len(v["final_missed"])
        lines.append("")
        lines.append(f"final evaluation: serves not returned ({v['final_missed_total']}"
                     + (f", first {shown} shown" if shown < v["final_missed_total"] else "") + "):")
        lines += [_sample_line(r) + f"  (noise seed {r['noise_seed']})" for r in v["final_missed"]] or ["  none"]
        if v.get("final_missed_why"):
            lines.append(f"  why the racket missed (early or late, over, under or wide of the face, from the trace): "
                         f"{v['final_missed_why']}")
    lines.append("")
    rej = v["train_rejected_by_limit"]
    lines.append(f"rejected or faulted training samples: {sum(g['count'] for g in rej)}, by the limit they hit")
    for g in rej:
        ids = ", ".join(map(str, g["sample_ids"][:8])) + (" …" if g["count"] > 8 else "")
        lines.append(f"  {g['count']:>5} × {g['limit']}")
        lines.append(f"          samples {ids}")
    for r in v["train_rejected_first"][:3]:
        lines.append(_sample_line(r))
    lines.append("")
    lines.append("replay one: learner play RUN --sample ID --out DIR (inside scripts/netns_run.sh)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    for name in ("best", "misses"):
        if not 0 <= getattr(args, name) <= 10000:
            print(f"learner show: --{name} {getattr(args, name)}: must be in 0..10000", file=sys.stderr)
            return 2
    try:
        v = run_view(Path(args.run), best=args.best, misses=args.misses)
    except ShowError as exc:
        print(f"learner show: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(v, indent=1) if args.json else format_view(v))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("show", help="a run at a glance: settings, iterations, final evaluation, best and missed samples",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog="examples:\n  learner show runs/latest\n  learner show runs/latest --json | jq .final_missed\n")
    p.add_argument("run", metavar="RUN", help="run directory (or its run.sqlite)")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of the text")
    p.add_argument("--best", type=int, default=5, metavar="K", help="best training samples to list (default 5)")
    p.add_argument("--misses", type=int, default=20, metavar="K",
                   help="missed final-evaluation serves and rejected samples to list (default 20)")
    p.set_defaults(func=run)
    return p
