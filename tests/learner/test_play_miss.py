"""The why of a miss (learner.wam.play.miss) on synthetic traces with known answers: a
racket face swinging on an arc about a vertical axis (its normal along its motion, as a
forehand) against a shuttle flying straight at it, early, late, or on time past the rim."""

from __future__ import annotations

import numpy as np
import pytest

from learner.wam.play.miss import classify_miss, miss_text

R = 0.13         # m, face radius (config/racket.toml)
L = 1.0          # m, arc radius of the face centre
OMEGA = 20.0     # rad/s, swing rate (20 m/s at the centre)
U = 10.0         # m/s, shuttle speed
Z = 1.5          # m, height of the face centre
DT = 0.002       # s
T_SHUTTLE = 0.6  # s, the shuttle at the arc's tangent point (x = L, y = 0)


def arc_trace(t_face: float, *, dx: float = 0.0, dz: float = 0.0) -> dict[str, np.ndarray]:
    """The face centre passes (L, 0, Z) at t_face, facing +y; the shuttle flies along -y
    through (L + dx, 0, Z + dz) at T_SHUTTLE, waiting at its launch point until 0.3 s."""
    t = np.arange(0.0, 1.0, DT)
    phi = np.clip(OMEGA * (t - t_face), -1.2, 1.2)  # the swing, then held
    c = np.c_[L * np.cos(phi), L * np.sin(phi), np.full_like(t, Z)]
    n = np.c_[-np.sin(phi), np.cos(phi), np.zeros_like(t)]
    ts = np.maximum(t, 0.3)
    p = np.c_[np.full_like(t, L + dx), U * (T_SHUTTLE - ts), np.full_like(t, Z + dz)]
    return {"t": t, "racket_pos": c, "racket_normal": n, "racket_vel": np.gradient(c, DT, axis=0),
            "shuttle_pos": p, "has_scene": np.bool_(True)}


def covered_offset(t_face: float) -> float:
    """The answer for a shuttle through the arc's tangent point: the face's plane passes
    path point y when tan φ = y / L, at in-plane distance L / cos φ − L from its centre;
    among the points within the rim, the one with the least time offset (the rim)."""
    y = np.linspace(-0.6, 0.6, 200001)
    y = y[np.hypot(L, y) - L <= R]
    off = (t_face + np.arctan(y / L) / OMEGA) - (T_SHUTTLE - y / U)
    return float(off[np.argmin(np.abs(off))])


@pytest.mark.parametrize("dz, place, word", [(R + 0.03, "over", "above"), (-(R + 0.03), "under", "below")])
def test_on_time_over_and_under_the_rim(dz: float, place: str, word: str) -> None:
    m = classify_miss(arc_trace(T_SHUTTLE, dz=dz), R)
    assert m is not None
    assert m["place"] == place and m["edge_distance"] == pytest.approx(0.03, abs=2e-4)
    assert abs(m["normal_distance"]) < 2e-3 and m["distance"] == pytest.approx(0.03, abs=3e-4)
    assert m["timing"] == "on time" and abs(m["time_offset"]) < 1e-4
    assert m["text"] == f"on time, shuttle 3.0 cm {word} the face edge"
    # the segment drawn: from the rim's nearest point to the shuttle, 3 cm long
    assert np.linalg.norm(np.subtract(m["shuttle_point"], m["face_point"])) == pytest.approx(m["distance"], abs=1e-9)


def test_on_time_wide_of_the_tip() -> None:
    m = classify_miss(arc_trace(T_SHUTTLE, dx=R + 0.03), R)
    assert m["place"] == "wide" and m["edge_distance"] == pytest.approx(0.03, abs=2e-4)
    assert m["timing"] == "on time"
    assert m["text"].startswith("on time, shuttle 3.0 cm wide of the face edge")


@pytest.mark.parametrize("shift, timing", [(-0.15, "early"), (0.15, "late")])
def test_early_and_late(shift: float, timing: str) -> None:
    m = classify_miss(arc_trace(T_SHUTTLE + shift), R)
    want = covered_offset(T_SHUTTLE + shift)
    assert m["timing"] == timing and np.sign(m["time_offset"]) == np.sign(shift)
    assert m["time_offset"] == pytest.approx(want, abs=2e-4)
    assert m["path_covered"] and m["path_radius"] == pytest.approx(R, abs=1e-4)
    assert m["text"].startswith(f"{timing} by {1e3 * abs(want):.0f} ms, shuttle ")
    # the face swept the path at its rim, beyond the tip: the shuttle passed wide of it
    assert m["place"] == "wide" and m["edge_distance"] > 0.01


def test_small_offsets_print_finer() -> None:
    m = {"timing": "late", "time_offset": 0.0024, "place": "over", "edge_distance": 0.0004, "normal_distance": 0.0}
    assert miss_text(m) == "late by 2.4 ms, shuttle 0.04 cm above the face edge"
    m = {"timing": "early", "time_offset": -0.012, "place": "in front", "edge_distance": -0.05, "normal_distance": 0.021}
    assert miss_text(m) == "early by 12 ms, shuttle 2.1 cm in front of the face, within its rim"
    m = {"timing": None, "time_offset": None, "place": "wide", "edge_distance": 0.2, "normal_distance": -0.01}
    assert miss_text(m) == "the face never swept the shuttle's path, shuttle 20.0 cm wide of the face edge, 1.0 cm behind its plane"


def test_no_scene_or_no_flight_has_no_why() -> None:
    tr = arc_trace(T_SHUTTLE, dz=0.2)
    assert classify_miss(dict(tr, has_scene=np.bool_(False)), R) is None
    tr["shuttle_pos"] = np.repeat(tr["shuttle_pos"][:1], len(tr["t"]), axis=0)  # never launched
    assert classify_miss(tr, R) is None


def test_a_parked_face_never_sweeps_the_path() -> None:
    tr = arc_trace(T_SHUTTLE, dz=0.2)
    for k in ("racket_pos", "racket_normal"):
        tr[k] = np.repeat(tr[k][:1], len(tr["t"]), axis=0)  # held at φ = −1.2 rad
    tr["racket_vel"] = np.zeros_like(tr["racket_pos"])
    m = classify_miss(tr, R)
    assert m["timing"] is None and m["text"].startswith("the face never swept the shuttle's path")
