"""One look for every figure the project draws (train, experiment, sweep, compare, play).

Figures are saved as PNG (≥ 200 dpi) and PDF side by side, with a colour-blind-safe
palette (Okabe & Ito, 2008) in which every colour, γ = 0 included, stands out on white.
Risk parameters get a diverging but never-white colour scale, ticks at the values that
were actually swept, and legends that sit outside the data.

Use:

    from learner import plot_style as ps
    fig, ax = ps.figure()
    ax.plot(x, y, color=ps.PALETTE[0])
    ps.legend_outside(ax)
    paths = ps.save(fig, out / "curve", caption="5 seeds, ε = 0.5, N = 30")
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import numpy as np

from learner.files import write_atomic

__all__ = ["PALETTE", "DPI", "figure", "save", "gamma_colors", "gamma_axis", "legend_outside", "caption",
           "band", "series_style", "luminance", "legend_below"]

DPI = 200

# Okabe-Ito, without yellow (too light on white) and black first for the reference line.
PALETTE: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")

# The γ scale: risk-seeking (γ < 0) from orange to a dark red-brown, risk-averse (γ > 0)
# from sky blue to navy, by the rank of |γ| on its side; γ = 0 black. The shades differ in
# hue and in lightness, so neighbours stay apart in greyscale too. None fades into the page.
_SEEKING = np.array([[0xE6, 0x9F, 0x00], [0xD5, 0x5E, 0x00], [0x7A, 0x28, 0x00]]) / 255.0
_NEUTRAL = np.array([0.0, 0.0, 0.0])
_AVERSE = np.array([[0x4B, 0xA3, 0xDB], [0x00, 0x72, 0xB2], [0x1A, 0x2A, 0x6C]]) / 255.0
LINESTYLES: tuple = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 2)))
MARKERS: tuple[str, ...] = ("o", "s", "^", "D", "v", "P", "X", "*")


def _matplotlib():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({
        "figure.dpi": 100,
        "savefig.dpi": DPI,
        "font.size": 10,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "axes.prop_cycle": matplotlib.cycler(color=list(PALETTE)),
        "legend.frameon": False,
        "pdf.fonttype": 42,  # TrueType in PDFs, so journals accept them
    })
    return plt


def figure(nrows: int = 1, ncols: int = 1, *, width: float = 7.0, height: float = 4.5,
           **kwargs: object):  # type: ignore[no-untyped-def]
    """`plt.subplots` with the project's style applied."""
    plt = _matplotlib()
    return plt.subplots(nrows, ncols, figsize=(width, height), **kwargs)


def caption(fig, text: str) -> None:  # type: ignore[no-untyped-def]
    """A one-line caption under the axes (seed count, ε or kl_bound, N…)."""
    fig.text(0.5, 0.005, text, ha="center", va="bottom", fontsize=8, color="0.25")


def save(fig, stem: str | Path, *, caption_text: str | None = None, tight: bool = True) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """Save `stem`.png (DPI) and `stem`.pdf; returns {"png": path, "pdf": path}. `tight =
    False` keeps a layout placed by hand (fig.add_axes) instead of tight_layout's."""
    plt = _matplotlib()
    stem = Path(stem)
    if stem.suffix in (".png", ".pdf"):
        stem = stem.with_suffix("")
    stem.parent.mkdir(parents=True, exist_ok=True)
    if caption_text:
        caption(fig, caption_text)
        if tight:
            fig.tight_layout(rect=(0, 0.02 + 0.02 * (caption_text.count("\n") + 1), 1, 1))
    elif tight:
        fig.tight_layout()
    paths = {}
    for ext in ("png", "pdf"):
        p = stem.with_suffix("." + ext)
        buf = io.BytesIO()  # then a temporary file beside p and os.replace (learner.files)
        fig.savefig(buf, format=ext, dpi=DPI, bbox_inches="tight")
        write_atomic(p, buf.getvalue())
        paths[ext] = str(p)
    plt.close(fig)
    return paths


def _ramp(anchors: np.ndarray, rank: int, count: int) -> np.ndarray:
    """The colour of rank (0-based) of count along three anchors (light, middle, dark)."""
    if count == 1:
        return anchors[1]
    t = 2.0 * rank / (count - 1)
    i = min(int(t), 1)
    f = t - i
    return (1 - f) * anchors[i] + f * anchors[i + 1]


def gamma_colors(gammas: Sequence[float]) -> list[tuple[float, float, float]]:
    """One colour per γ: orange to dark red for risk-seeking, black at 0, sky blue to navy
    for risk-averse; the shade darkens with the rank of |γ| among the swept values on its
    side (not with |γ| itself, so a small γ next to a large one is not lost). Never white;
    neighbours differ in lightness as well as hue (they stay apart in greyscale)."""
    g = np.asarray(list(gammas), dtype=float)
    neg = sorted({-v for v in g if v < 0})
    pos = sorted({v for v in g if v > 0})
    out = []
    for v in g:
        if v < 0:
            c = _ramp(_SEEKING, neg.index(-v), len(neg))
        elif v > 0:
            c = _ramp(_AVERSE, pos.index(v), len(pos))
        else:
            c = _NEUTRAL
        out.append(tuple(float(x) for x in c))
    return out


def series_style(i: int) -> dict:
    """Line style and marker of series i, so series stay apart without colour (greyscale)."""
    return {"ls": LINESTYLES[i % len(LINESTYLES)], "marker": MARKERS[i % len(MARKERS)]}


def luminance(color: Sequence[float]) -> float:
    """Greyscale value (ITU-R BT.601) of an RGB colour in [0, 1]."""
    r, g, b = color[:3]
    return 0.299 * r + 0.587 * g + 0.114 * b


def gamma_axis(ax, gammas: Sequence[float], *, axis: str = "x", label: str = "risk parameter γ") -> None:  # type: ignore[no-untyped-def]
    """Ticks at exactly the swept γ values, printed as plain numbers; symlog when they span
    more than a decade on either side of 0 (and then still labelled with the values)."""
    g = sorted({float(v) for v in gammas})
    nz = [abs(v) for v in g if v != 0]
    set_scale = ax.set_xscale if axis == "x" else ax.set_yscale
    if nz and max(nz) / min(nz) > 10:
        set_scale("symlog", linthresh=min(nz))
    set_ticks = ax.set_xticks if axis == "x" else ax.set_yticks
    set_labels = ax.set_xticklabels if axis == "x" else ax.set_yticklabels
    set_ticks(g)
    set_labels([f"{v:g}" for v in g])
    (ax.set_xlabel if axis == "x" else ax.set_ylabel)(label)
    if axis == "x":
        ax.minorticks_off()


def legend_outside(ax, **kwargs: object) -> None:  # type: ignore[no-untyped-def]
    """A legend to the right of the axes, so it never covers data."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


def legend_below(ax, ncol: int = 2, **kwargs: object) -> None:  # type: ignore[no-untyped-def]
    """A legend under the axes (for many or long labels: the axes keep their width)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), borderaxespad=0.0, ncol=ncol, **kwargs)


def band(ax, x: np.ndarray, values: np.ndarray, *, color: object, label: str | None = None,
         alpha: float = 0.2, lo: float | None = None, hi: float | None = None, ls: object = "-") -> None:  # type: ignore[no-untyped-def]
    """Mean line with a ±1 sd band over the rows of `values` (one row per seed; the sample
    sd, ddof = 1, as sweep.json reports it; no band for one row), the band clipped to
    [lo, hi] where the quantity cannot go further (a rate: [0, 100] %)."""
    v = np.atleast_2d(np.asarray(values, dtype=float))
    mean = np.nanmean(v, axis=0)
    sd = np.nanstd(v, axis=0, ddof=1) if v.shape[0] > 1 else np.zeros_like(mean)
    ax.plot(x, mean, color=color, label=label, ls=ls)
    ax.fill_between(x, np.clip(mean - sd, lo, hi), np.clip(mean + sd, lo, hi), color=color, alpha=alpha, linewidth=0)
