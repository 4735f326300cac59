"""The shared figure style: files, resolution, palette and γ ticks."""

from __future__ import annotations

import colorsys
import struct
from pathlib import Path

import numpy as np

from learner import plot_style as ps


def _png_dpi(path: Path) -> float:
    """Pixels per inch from the PNG's pHYs chunk."""
    data = path.read_bytes()
    i = data.index(b"pHYs")
    ppu_x, _ppu_y, unit = struct.unpack(">IIB", data[i + 4:i + 13])
    assert unit == 1  # metre
    return ppu_x * 0.0254


def test_save_writes_png_at_dpi_and_pdf(tmp_path: Path) -> None:
    fig, ax = ps.figure()
    ax.plot([0, 1], [0, 1], label="a")
    ps.legend_outside(ax)
    paths = ps.save(fig, tmp_path / "sub" / "curve.png", caption_text="3 seeds, N = 30")
    assert Path(paths["png"]).name == "curve.png" and Path(paths["pdf"]).name == "curve.pdf"
    assert Path(paths["pdf"]).read_bytes()[:5] == b"%PDF-"
    assert _png_dpi(Path(paths["png"])) >= ps.DPI - 1


def test_gamma_zero_is_visible_and_sides_differ() -> None:
    cols = ps.gamma_colors([-2.0, -0.5, 0.0, 0.5, 2.0])
    for c in cols:
        _h, lightness, _s = colorsys.rgb_to_hls(*c)
        assert lightness < 0.6, c  # nothing fades into a white page
    assert cols[2] == (0.0, 0.0, 0.0)
    assert cols[0] != cols[4] and cols[0][0] > cols[0][2] and cols[4][2] > cols[4][0]  # seeking red, averse blue
    assert len(set(cols)) == 5


def test_a_small_gamma_beside_a_large_one_stands_apart_from_zero() -> None:
    cols = ps.gamma_colors([-50.0, -2.0, 0.0, 2.0, 50.0])
    black = np.zeros(3)
    for i in (1, 3):  # ±2 next to ±50: by magnitude alone they would be near-black
        assert np.linalg.norm(np.array(cols[i]) - black) > 0.4, cols[i]
        assert np.linalg.norm(np.array(cols[i]) - np.array(cols[i - 1 if i == 1 else i + 1])) > 0.1


def test_gamma_axis_ticks_are_the_swept_values() -> None:
    fig, ax = ps.figure()
    gammas = [-10.0, -1.0, 0.0, 1.0, 10.0]
    ax.plot(gammas, np.arange(5))
    ps.gamma_axis(ax, gammas)
    assert list(ax.get_xticks()) == gammas
    assert [t.get_text() for t in ax.get_xticklabels()] == ["-10", "-1", "0", "1", "10"]
    assert ax.get_xscale() == "linear"  # one decade: no log axis needed
    fig, ax = ps.figure()
    wide = [-100.0, 0.0, 1.0]
    ps.gamma_axis(ax, wide)
    assert ax.get_xscale() == "symlog"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["-100", "0", "1"]


def test_band_is_mean_plus_minus_the_sample_sd() -> None:
    fig, ax = ps.figure()
    vals = np.array([[0.0, 1.0], [2.0, 5.0], [4.0, 6.0]])
    ps.band(ax, np.array([0.0, 1.0]), vals, color=ps.PALETTE[0])
    ys = ax.collections[0].get_paths()[0].vertices[:, 1]
    sd = vals.std(axis=0, ddof=1)
    assert np.isclose(ys.max(), (vals.mean(axis=0) + sd).max()) and np.isclose(ys.min(), (vals.mean(axis=0) - sd).min())
    assert np.allclose(ax.lines[0].get_ydata(), vals.mean(axis=0))


def test_wam_risk_plots_use_the_shared_style(tmp_path: Path) -> None:
    """`learner experiment wam-risk` writes landing.png / speed.png at the style's DPI, each
    with its PDF, like every other experiment."""
    from learner.experiments.wam_risk import _plots

    def seed(s: int, x: float, v: float) -> dict:
        return {"seed": s, "landing_x_mean": x, "impact_speed_mean": v}

    rows = [{"gamma": g, "seeds": [1, 2], "landing_x_mean": x, "landing_x_sd": 0.3, "landing_x_mean_seed_sd": 0.1,
             "impact_speed_mean": v, "impact_speed_mean_seed_sd": None,
             "per_seed": [seed(1, x - 0.1, v), seed(2, x + 0.1, v)]}
            for g, x, v in ((-1.0, 4.2, 9.0), (0.0, 4.0, 8.5), (2.0, 3.7, 8.0))]
    summary = {"task": "wam_badminton_target.toml", "algo": "rsnpg", "risk_over": "system", "iterations": 2,
               "rollouts": 4, "serves_per_sample": 2, "eval_serves": 12, "rows": rows}
    paths = _plots(summary, tmp_path)
    assert [p.name for p in paths] == ["landing.png", "speed.png"]
    for p in paths:
        assert _png_dpi(p) >= ps.DPI - 1
        assert p.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"


def test_wam_risk_landing_draws_the_rewards_target(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The landing figure draws x_des (from the summary, else a target run's task copy)."""
    from learner.experiments import wam_risk as wr

    seen: dict = {}
    real = ps.save

    def save(fig, stem, **kwargs):  # type: ignore[no-untyped-def]
        seen[Path(stem).with_suffix("").name] = [ln.get_ydata()[0] for ln in fig.axes[0].lines
                                                 if ln.get_linestyle() == "--"]
        return real(fig, stem, **kwargs)

    monkeypatch.setattr(ps, "save", save)
    rows = [{"gamma": g, "seeds": [1], "landing_x_mean": x, "landing_x_sd": 0.2, "landing_x_mean_seed_sd": None,
             "impact_speed_mean": 3.0, "impact_speed_mean_seed_sd": None,
             "per_seed": [{"seed": 1, "landing_x_mean": x, "impact_speed_mean": 3.0}]}
            for g, x in ((-3.0, 3.2), (3.0, 2.8))]
    summary = {"task": "t.toml", "algo": "rsnpg", "risk_over": "system", "iterations": 2, "rollouts": 4,
               "serves_per_sample": 2, "eval_serves": 12, "rows": rows}
    task = tmp_path / "runs" / "target_g-3_s1" / "config" / "task.toml"
    task.parent.mkdir(parents=True)
    task.write_text("[reward]\nx_des = 3.2\n")
    wr._plots(summary, tmp_path)
    assert seen["landing"] == [3.2] and seen["speed"] == []
