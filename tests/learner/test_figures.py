"""Every figure the project draws, rendered from a small stored run, checked for what can be
checked without eyes: legends clear of every axes (so of every data point), axis limits,
labels, integer ticks where counts are counted, and file sizes.

The data (tests/learner/data/small_run) is a real run: `learner train --iterations 4
--rollouts 8 --eval-rollouts 12 --eval-initial 4 --workers 1 --no-lcm-log` and
`learner play RUN --serves 3` on it (serve 0 and 2 missed, serve 1 returned), its traces
thinned to every 4th control cycle; absolute paths removed.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from learner import plot_style as ps

DATA = Path(__file__).parent / "data" / "small_run"


@pytest.fixture()
def run_dir(tmp_path: Path) -> Path:
    d = tmp_path / "small_run"
    shutil.copytree(DATA, d)
    return d


@pytest.fixture()
def figures(monkeypatch: pytest.MonkeyPatch) -> dict:
    """Every figure ps.save writes, by file stem, kept open for inspection after saving."""
    seen: dict = {}
    real = ps.save

    def save(fig, stem, **kwargs):  # type: ignore[no-untyped-def]
        paths = real(fig, stem, **kwargs)
        seen[Path(stem).with_suffix("").name] = fig
        return paths

    monkeypatch.setattr(ps, "save", save)
    return seen


def _axes(fig):  # type: ignore[no-untyped-def]
    return [a for a in fig.axes if a.get_visible()]


def _legends(fig):  # type: ignore[no-untyped-def]
    out = list(fig.legends)
    out += [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    return out


def check_figure(fig, png: Path, *, min_kb: float = 20, max_kb: float = 2500) -> None:  # type: ignore[no-untyped-def]
    """Legends overlap no axes; every visible axes has its labels; the PNG and PDF exist
    with plausible sizes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # the figure was closed after saving: a canvas again
    canvas.draw()
    r = canvas.get_renderer()
    boxes = [a.get_window_extent(r) for a in _axes(fig)]
    for leg in _legends(fig):
        lb = leg.get_window_extent(r)
        for a, ab in zip(_axes(fig), boxes):
            inter = lb.intersection(lb, ab)
            assert inter is None or inter.width * inter.height < 1.0, \
                f"{png.name}: legend {[t.get_text() for t in leg.get_texts()][:3]} over axes {a.get_ylabel()!r}"
    for a in _axes(fig):
        if a.get_label() == "<colorbar>":
            assert a.get_ylabel() or a.get_xlabel(), f"{png.name}: colour bar without a label"
            continue
        if a.name == "3d":
            assert a.get_xlabel() and a.get_ylabel() and a.get_zlabel(), png.name
            continue
        assert a.get_ylabel(), f"{png.name}: an axes without a y label"
        shares_x = any(a in g and a is not g[-1] for g in [list(a.get_shared_x_axes().get_siblings(a))])
        if not shares_x:
            assert a.get_xlabel() or any(b.get_xlabel() for b in a.get_shared_x_axes().get_siblings(a)), png.name
    assert png.is_file() and png.with_suffix(".pdf").is_file()
    kb = png.stat().st_size / 1024
    assert min_kb < kb < max_kb, f"{png.name}: {kb:.0f} kB"


def _int_ticks(values: np.ndarray, lo: float, hi: float) -> None:
    shown = [v for v in values if lo <= v <= hi]
    assert shown and all(float(v).is_integer() for v in shown), shown


def test_learning_curve_and_landing_points(run_dir: Path, figures: dict) -> None:
    from learner.wam.play.run_figures import main

    assert main([str(run_dir)]) == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    n_its, final = summary["iterations"], summary["final_evaluation"]

    fig = figures["learning_curve"]
    check_figure(fig, run_dir / "learning_curve.png")
    top, bottom = fig.axes[0], fig.axes[1]
    assert top.get_ylim() == (-2, 102)
    _int_ticks(bottom.get_xticks(), *bottom.get_xlim())
    # The final evaluation is one point after the last iteration, not a line across them.
    diamonds = [ln for ln in top.lines if ln.get_marker() == "D"]
    assert len(diamonds) == 1 and list(diamonds[0].get_xdata()) == [n_its + 1]
    assert np.isclose(diamonds[0].get_ydata()[0], 100 * final["return_rate"])
    assert not [ln for ln in top.lines if len(ln.get_xdata()) == 2 and np.isclose(ln.get_ydata()[0],
                                                                                  100 * final["return_rate"])]
    assert bottom.get_xlim()[1] >= n_its + 2  # the diamond and its interval's caps inside the axes, off the edge
    assert max(bottom.get_xticks()) <= n_its  # no iteration tick past the last iteration

    fig = figures["landing_points"]
    check_figure(fig, run_dir / "landing_points.png")
    ax = fig.axes[0]
    court = tomllib.loads((run_dir / "config" / "task.toml").read_text())["court"]
    x0, x1 = ax.get_xlim()
    assert court["net_x"] - 1.0 < x0 < court["net_x"] and court["net_x"] + court["half_length"] < x1 < \
        court["net_x"] + court["half_length"] + 1.0  # the opponent's court, not down to the far baseline
    missed = final["n"] - round(final["return_rate"] * final["n"])
    assert f"{missed} of {final['n']} serves not returned" in ax.get_title(loc="left")
    cbar = [a for a in fig.axes if a.get_label() == "<colorbar>"][0]
    _int_ticks(cbar.get_yticks(), *cbar.get_ylim())


def test_play_figures(run_dir: Path, figures: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    from learner.wam.play import play_figures
    from learner.wam.play.play_figures import render_dir

    monkeypatch.setattr(play_figures, "GIF_FRAMES", 24)  # the animation is the slow part; its checks hold

    paths = render_dir(run_dir / "play", run_dir)
    doc = json.loads((run_dir / "play" / "play.json").read_text())

    fig = figures["strike_3d"]
    check_figure(fig, Path(paths["strike_3d"]))
    labels = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert {"shuttle, incoming", "racket path", "net"} <= labels
    assert any(s.startswith("arm at t") for s in labels)
    d0 = doc["serves"][0]["min_racket_distance"]
    assert not doc["serves"][0]["hit"] and f"closest approach {100 * d0:.1f} cm" in labels  # serve 0 missed
    text = "\n".join(t.get_text() for t in fig.texts)
    for k, o in enumerate(doc["serves"]):
        assert f"serve {k}: " + ("returned" if o["returned"] else "missed") in text
    ax3 = fig.axes[0]
    # why serve 0 was missed (learner.wam.play.miss): the face's rim then and the label
    assert any(s.startswith("face at t = ") for s in labels)
    assert any(t.get_text().startswith("missed: ") and " cm " in t.get_text() for t in ax3.texts)
    arm = [ln for ln in ax3.lines if ln.get_label().startswith("arm")][0]
    net = [ln for ln in ax3.lines if ln.get_label() == "net"][0]
    assert arm.get_color() != net.get_color() and arm.get_linestyle() != net.get_linestyle()
    for axis_lim in (ax3.get_xlim3d(), ax3.get_ylim3d()):  # the lines drawn stay inside the box
        lo, hi = axis_lim
        for ln in ax3.lines:
            xs = np.asarray(ln.get_data_3d()[0 if axis_lim is ax3.get_xlim3d() else 1], float)
            xs = xs[np.isfinite(xs)]
            assert xs.size == 0 or (xs.min() >= lo - 1e-9 and xs.max() <= hi + 1e-9), ln.get_label()

    fig = figures["tracking"]
    check_figure(fig, Path(paths["tracking"]))
    robot = tomllib.loads((run_dir / "config" / "robot.toml").read_text())
    tau_max = robot["limits"]["torque_max"]
    torque_axes = [a for a in fig.axes if a.get_ylabel().startswith("τ")]
    assert len(torque_axes) == 7
    for j, a in enumerate(torque_axes):
        labels = [ln.get_label() for ln in a.lines]
        assert "commanded τ" in labels and "measured τ" in labels
        limits = sorted(ln.get_ydata()[0] for ln in a.lines if ln.get_linestyle() != "-" and
                        len(set(np.asarray(ln.get_ydata(), float))) == 1 and abs(ln.get_ydata()[0]) == tau_max[j])
        assert limits == [-tau_max[j], tau_max[j]], (j, limits)
        lo, hi = a.get_ylim()
        assert lo < -tau_max[j] and hi > tau_max[j]  # both limits in view

    gif = Path(paths["animation"])
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames >= 20 and im.size[0] >= 400
    assert 20 < gif.stat().st_size / 1024 < 3000


def _records(run_dir: Path) -> list[dict]:
    """Records of `learner compare` for the stored run and two more at other γ (its copies
    with other seeds and values: enough to draw every part of the sweep figures)."""
    from learner.sweep.aggregate import load_runs

    runs, _ = load_runs([run_dir])
    base = runs[0]
    out = []
    for gi, g in enumerate((-1.0, 0.0, 1.0)):
        for seed in (1, 2, 3):
            r = json.loads(json.dumps(base))
            r["settings"].pop("run", None)
            r["settings"].update(gamma=g, seed=seed, algo="rsnpg")
            r["settings"] = {k: v for k, v in r["settings"].items() if not k.startswith("reps.")}
            r["id"] = f"g{g}s{seed}"
            curve = np.clip(np.array(r["metrics"]["curves"]["return_rate"]) + 0.3 * (seed - 2) + 0.2 * gi, 0, 1)
            r["metrics"]["curves"]["return_rate"] = curve.tolist()
            r["metrics"]["final"]["return_rate"] = float(min(1.0, 0.9 + 0.05 * seed))  # sd past 100 % unclipped
            r["metrics"]["final"]["rollouts_to_95"] = float(100 * seed)
            out.append(r)
    return out


def test_sweep_figures(run_dir: Path, figures: dict, tmp_path: Path) -> None:
    from learner.sweep.aggregate import write_aggregate

    doc = write_aggregate(_records(run_dir), ["gamma"], tmp_path / "cmp", "wam-badminton")
    fig = figures["learning_curves"]
    check_figure(fig, Path(doc["figures"]["learning_curves"]["png"]))
    rate = [a for a in fig.axes if a.get_ylabel().startswith("return rate")][0]
    assert rate.get_ylim() == (-2, 102)
    for band in rate.collections:  # ± 1 sd bands end at 0 and 100 %
        ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
        assert ys.min() >= 0.0 - 1e-9 and ys.max() <= 100.0 + 1e-9
    styles = {str(ln.get_linestyle()) for ln in rate.lines}
    assert len(styles) == 3  # three γ apart without colour too

    fig = figures["final_vs_gamma"]
    check_figure(fig, Path(doc["figures"]["final_vs_gamma"]["png"]))
    for a in _axes(fig):
        assert [t.get_text() for t in a.get_xticklabels()] == ["-1", "0", "1"]
        if a.get_ylabel().startswith("return rate"):
            assert a.get_ylim() == (-2, 102)
            for c in a.collections:  # the error bars end at 100 %
                if hasattr(c, "get_segments"):
                    segs = c.get_segments()
                    if segs:
                        assert max(float(s[:, 1].max()) for s in segs) <= 100.0 + 1e-9
        dots = [c for c in a.collections if c.get_offsets().shape[0] and c.get_zorder() > 2]
        assert dots, "seed dots drawn above the mean markers"


def test_a_grid_point_without_gamma_is_named_under_the_final_figure(run_dir: Path, figures: dict,
                                                                     tmp_path: Path) -> None:
    from learner.sweep.aggregate import write_aggregate

    recs = _records(run_dir)
    for r in recs[:3]:  # one point of another algorithm, which takes no γ (REPS)
        r["settings"] = {k: v for k, v in r["settings"].items() if k != "gamma"}
        r["settings"].update(algo="reps", epsilon=0.5)
    write_aggregate(recs, ["algo", "gamma", "epsilon"], tmp_path / "cmp", "wam-badminton")
    texts = [t.get_text() for t in figures["final_vs_gamma"].texts]
    assert any("not drawn (no γ): algo = reps, ε = 0.5" in t for t in texts), texts


def test_censored_values_are_drawn_and_counted_apart(tmp_path: Path, figures: dict) -> None:
    from learner.sweep.aggregate import CENSORED_LABEL, write_aggregate

    def rec(g: float, seed: int, conv: float, censored: bool) -> dict:
        return {"id": f"{g}-{seed}", "settings": {"algo": "rsnpg", "gamma": g, "seed": seed},
                "metrics": {"curves": {"J_gamma": [0.0, 1.0, 1.0]}, "rollouts_per_iteration": 10, "gamma": g,
                            "x_des": 4.0, "final": {"J_gamma": 1.0, "landing_x": 3.9 + 0.01 * seed,
                                                    "rollouts_to_converge": conv,
                                                    "rollouts_to_converge_censored": censored}}}

    runs = [rec(g, s, 30.0 if g > 0 else 10.0 * s, g > 0) for g in (-1.0, 0.0, 2.0, 10.0) for s in (0, 1, 2)]
    doc = write_aggregate(runs, ["gamma"], tmp_path / "sw", "toy-badminton")
    rows = {r["point"]["gamma"]: r for r in doc["rows"]}
    assert rows[2.0]["rollouts_to_converge"]["mean"] is None and rows[2.0]["rollouts_to_converge"]["n_censored"] == 3
    assert rows[0.0]["rollouts_to_converge"]["mean"] == pytest.approx(10.0)
    assert "not reached within the budget" in (tmp_path / "sw" / "sweep.md").read_text()
    fig = figures["final_vs_gamma"]
    check_figure(fig, Path(doc["figures"]["final_vs_gamma"]["png"]))
    conv = [a for a in fig.axes if a.get_ylabel() == "rollouts to converge"][0]
    assert [c for c in conv.collections if c.get_label() == CENSORED_LABEL]
    land = [a for a in fig.axes if a.get_ylabel().startswith("landing x")][0]
    assert any(ln.get_label().startswith("x_des") and ln.get_ydata()[0] == 4.0 for ln in land.lines)


def test_gamma_shades_stay_apart_in_greyscale() -> None:
    cols = ps.gamma_colors([-10.0, -2.0, 0.0, 2.0, 10.0])
    grey = [ps.luminance(c) for c in cols]
    assert abs(grey[3] - grey[4]) > 0.2 and abs(grey[0] - grey[1]) > 0.15  # γ = 2 vs 10, −2 vs −10
    assert np.linalg.norm(np.subtract(cols[3], cols[4])) > 0.35


def test_the_checks_catch_a_legend_over_the_data_and_a_missing_label(tmp_path: Path) -> None:
    fig, ax = ps.figure()
    ax.plot([0, 1], [0, 1], label="data")
    ax.legend(loc="center")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ps.save(fig, tmp_path / "inside")
    with pytest.raises(AssertionError, match="legend"):
        check_figure(fig, tmp_path / "inside.png", min_kb=1)
    fig, ax = ps.figure()
    ax.plot([0, 1], [0, 1], label="data")
    ps.legend_outside(ax)
    ax.set_xlabel("x")
    ps.save(fig, tmp_path / "unlabelled")
    with pytest.raises(AssertionError, match="y label"):
        check_figure(fig, tmp_path / "unlabelled.png", min_kb=1)


def test_a_long_legend_goes_under_the_axes_not_beside_them(run_dir: Path, figures: dict, tmp_path: Path) -> None:
    from learner.sweep.aggregate import write_aggregate

    recs = _records(run_dir)
    for i, r in enumerate(recs):  # labels of four settings each: too long to sit beside the axes
        r["settings"].update({"rsnpg.kl_bound": 0.05 * (1 + i % 3), "rsnpg.lr_schedule": f"schedule-{i % 3}"})
    doc = write_aggregate(recs, ["gamma", "rsnpg.kl_bound", "rsnpg.lr_schedule"], tmp_path / "long", "wam-badminton")
    fig = figures["learning_curves"]
    check_figure(fig, Path(doc["figures"]["learning_curves"]["png"]))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    for a in _axes(fig):
        assert a.get_position().width > 0.6, "the axes were squeezed by the legend"
