"""Why the racket missed a serve, from a `learner play` trace (racket centre and normal,
shuttle position, one sample per control cycle).

The racket face is the simulator's: a disc of the tool file's `head_radius` around the
string-bed centre, perpendicular to the face normal (sim/shuttle/contact.c); a hit is the
shuttle crossing that disc. A miss is told in two parts (docs/training.md, "Why a serve
was missed"):

- where, at the closest approach (the instant the shuttle came nearest the disc, the
  distance of contact_disc_distance, refined between samples): the shuttle's offset from
  the face split along the face normal (in front of the face: on the side the face moves
  to; behind: the other) and in the face plane beyond the rim, and the direction of that
  in-plane offset: *over* (within 45° of the in-plane upward direction), *under* (within
  45° of downward), *wide* (sideways, or any direction when the face lies flat); inside
  the rim the place is *in front* or *behind*;
- when: at the point of the shuttle's path the face swept nearest its centre (among the
  points the face covered, the one with the smallest time offset), the time the face's
  plane passed that point minus the time the shuttle was there: *early* below zero (the
  face went through the path before the shuttle arrived), *late* above, *on time* within
  0.1 ms. The racket moves against the shuttle, so its centre's path runs
  along the shuttle's and has no crossing of its own; the face's sweep has.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["classify_miss", "miss_text", "ON_TIME_S"]

ON_TIME_S = 1e-4       # s: a smaller time offset is on time (the sweep resolves a few µs)
PATH_DENSITY = 8       # shuttle path points per trace sample (sub-mm spacing at serve speeds)
REFINE_POINTS = 201    # closest-approach grid over the two samples around the nearest one
FLOOR_Z = 1e-3         # m: a shuttle this low has landed (as play_figures' flight)
FLAT_FACE = 0.25       # |in-plane up| below this: the face lies flat, no over or under
MIN_SPEED = 0.05       # m/s: slower along the normal does not say which side leads


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _at(a: np.ndarray, fi: np.ndarray) -> np.ndarray:
    """Rows of `a` at fractional indices (linear between samples)."""
    i = np.clip(np.floor(fi).astype(int), 0, len(a) - 2)
    s = (fi - i)[..., None] if a.ndim > 1 else fi - i
    return a[i] + s * (a[i + 1] - a[i])


def _flight_span(p: np.ndarray) -> tuple[int, int] | None:
    """First and last sample of the shuttle in flight: from the launch (it waits at the
    launch point until then) to the first sample on the floor."""
    moved = np.flatnonzero(np.any(p != p[0], axis=1))
    if moved.size == 0:
        return None
    i0 = max(int(moved[0]) - 1, 0)
    down = np.flatnonzero(p[i0:, 2] <= FLOOR_Z)
    i1 = i0 + int(down[0]) if down.size else len(p) - 1
    return (i0, i1) if i1 - i0 >= 2 else None


def _disc_offsets(c: np.ndarray, n: np.ndarray, p: np.ndarray, radius: float) -> tuple[np.ndarray, ...]:
    """Offset along the normal h, in-plane offset vector ρ, beyond-the-rim e and the
    distance to the disc (contact_disc_distance)."""
    r = p - c
    h = np.sum(r * n, axis=-1)
    rho = r - h[..., None] * n
    e = np.linalg.norm(rho, axis=-1) - radius
    return h, rho, e, np.where(e <= 0, np.abs(h), np.hypot(h, np.maximum(e, 0.0)))


def _closest(c: np.ndarray, n: np.ndarray, p: np.ndarray, radius: float, span: tuple[int, int]) -> float:
    """Fractional sample index of the closest approach within the flight."""
    i0, i1 = span
    d = _disc_offsets(c[i0:i1 + 1], n[i0:i1 + 1], p[i0:i1 + 1], radius)[3]
    k = i0 + int(np.argmin(d))
    fi = np.linspace(max(k - 1, i0), min(k + 1, i1), REFINE_POINTS)
    d = _disc_offsets(_at(c, fi), _unit(_at(n, fi)), _at(p, fi), radius)[3]
    return float(fi[int(np.argmin(d))])


def _crossings(t: np.ndarray, c: np.ndarray, n: np.ndarray, q: np.ndarray, tau: np.ndarray,
               radius: float) -> tuple[np.ndarray, ...] | None:
    """Every pass of the face's plane through a path point q[j] (the shuttle there at
    tau[j]), linear between racket samples: the face's time, the point's index, the
    in-plane distance from the face centre."""
    g = n @ q.T - np.sum(c * n, axis=1)[:, None]  # signed distance of path point j to the plane at sample i
    a, b = g[:-1], g[1:]
    ii, jj = np.nonzero(((a > 0) & (b <= 0)) | ((a < 0) & (b >= 0)))
    if ii.size == 0:
        return None
    s = a[ii, jj] / (a[ii, jj] - b[ii, jj])
    cs = c[ii] + s[:, None] * (c[ii + 1] - c[ii])
    ns = _unit(n[ii] + s[:, None] * (n[ii + 1] - n[ii]))
    rho = np.linalg.norm(_disc_offsets(cs, ns, q[jj], radius)[1], axis=1)
    return t[ii] + s * (t[ii + 1] - t[ii]), ii, jj, rho


def _pick(T: np.ndarray, tau: np.ndarray, rho: np.ndarray, radius: float) -> int:
    """Among the points the face covered, the smallest time offset; else the nearest pass."""
    covered = np.flatnonzero(rho <= radius)
    if covered.size:
        return int(covered[np.argmin(np.abs(T[covered] - tau[covered]))])
    return int(np.argmin(rho))


def _sweep(t: np.ndarray, c: np.ndarray, n: np.ndarray, p: np.ndarray, radius: float,
           span: tuple[int, int]) -> dict[str, Any] | None:
    """Where and when the face's plane passed the shuttle's path (the rule of the module
    docstring): over the whole path, then again finely around the point it picked."""
    i0, i1 = span
    fj = np.linspace(i0, i1, (i1 - i0) * PATH_DENSITY + 1)
    got = _crossings(t, c, n, _at(p, fj), _at(t, fj), radius)
    if got is None:
        return None
    T, ii, jj, rho = got
    m = _pick(T, _at(t, fj[jj]), rho, radius)
    step = 1.0 / PATH_DENSITY
    fine = np.linspace(max(fj[jj[m]] - step, i0), min(fj[jj[m]] + step, i1), REFINE_POINTS)
    lo, hi = max(int(ii[m]) - 2, 0), min(int(ii[m]) + 4, len(t))
    sub = _crossings(t[lo:hi], c[lo:hi], n[lo:hi], _at(p, fine), _at(t, fine), radius)
    if sub is not None:
        T2, _, jj2, rho2 = sub
        k = _pick(T2, _at(t, fine[jj2]), rho2, radius)
        if (rho2[k] <= radius) == (rho[m] <= radius):
            T, rho, fj, jj, m = T2, rho2, fine, jj2, k
    return {"t_racket": float(T[m]), "t_shuttle": float(_at(t, fj[jj[m]])), "path_point": _at(p, fj[jj[m]]).tolist(),
            "path_covered": bool(rho[m] <= radius), "path_radius": float(rho[m])}


def classify_miss(tr: dict[str, np.ndarray], radius: float) -> dict[str, Any] | None:
    """The why of a miss from one serve's trace arrays (trace.npz's names) and the face's
    radius (m); None without a scene or a shuttle flight. Lengths in m, times in s."""
    if not bool(tr.get("has_scene", True)):
        return None
    t = np.asarray(tr["t"], float)
    c, n, p = (np.asarray(tr[k], float) for k in ("racket_pos", "racket_normal", "shuttle_pos"))
    if len(t) < 3:
        return None
    span = _flight_span(p)
    if span is None:
        return None
    n = _unit(n)
    fi = _closest(c, n, p, radius, span)
    ck, nk, pk = _at(c, fi), _unit(_at(n, fi)), _at(p, fi)
    hv, rho, ev, dv = _disc_offsets(ck, nk, pk, radius)
    h, e, dist = float(hv), float(ev), float(dv)
    vr = _at(np.asarray(tr["racket_vel"], float), fi) if "racket_vel" in tr else np.zeros(3)
    vs = (p[min(int(fi) + 1, len(p) - 1)] - p[max(int(fi) - 1, 0)]) / max(float(t[1] - t[0]), 1e-9)
    lead = float(vr @ nk) if abs(float(vr @ nk)) >= MIN_SPEED else -float(vs @ nk)
    front = 1.0 if lead >= 0 else -1.0  # the side of the face it moves to
    rho_len = float(np.linalg.norm(rho))
    if e > 0:
        up = np.array([0.0, 0.0, 1.0]) - nk[2] * nk
        cos_up = float(_unit(up) @ (rho / rho_len)) if np.linalg.norm(up) >= FLAT_FACE else 0.0
        place = "over" if cos_up > np.sqrt(0.5) else "under" if cos_up < -np.sqrt(0.5) else "wide"
        face_point = ck + rho / rho_len * radius
    else:
        place = "in front" if h * front >= 0 else "behind"
        face_point = ck + rho
    out: dict[str, Any] = {
        "place": place, "edge_distance": float(e), "normal_distance": float(h * front), "distance": float(dist),
        "t": float(_at(t, np.array(fi))), "shuttle_point": pk.tolist(), "face_point": face_point.tolist(),
        "face_center": ck.tolist(), "face_normal": nk.tolist(), "radius": float(radius)}
    sweep = _sweep(t, c, n, p, radius, span)
    if sweep is None:
        out.update(timing=None, time_offset=None)
    else:
        dt = sweep["t_racket"] - sweep["t_shuttle"]
        out.update(sweep, time_offset=dt, timing="on time" if abs(dt) < ON_TIME_S else "late" if dt > 0 else "early")
    out["text"] = miss_text(out)
    return out


def miss_text(m: dict[str, Any]) -> str:
    """`late by 12 ms, shuttle 3.1 cm above the face edge` (and the offset off the face's
    plane when it is 1 mm or more)."""
    if m.get("timing") is None:
        when = "the face never swept the shuttle's path"
    elif m["timing"] == "on time":
        when = "on time"
    else:
        ms = 1e3 * abs(m["time_offset"])
        when = f"{m['timing']} by {ms:.1f} ms" if ms < 10 else f"{m['timing']} by {ms:.0f} ms"
    h = float(m["normal_distance"])

    def cm(x: float) -> str:  # a tenth of a millimetre shows below 1 mm
        return f"{100 * x:.2f}" if abs(x) < 1e-3 else f"{100 * x:.1f}"

    side = "in front of" if h >= 0 else "behind"
    if m["place"] in ("in front", "behind"):
        where = f"shuttle {cm(abs(h))} cm {side} the face, within its rim"
    else:
        rel = {"over": "above", "under": "below", "wide": "wide of"}[m["place"]]
        where = f"shuttle {cm(m['edge_distance'])} cm {rel} the face edge"
        if abs(h) >= 1e-3:
            where += f", {cm(abs(h))} cm {side} its plane"
    return f"{when}, {where}"
