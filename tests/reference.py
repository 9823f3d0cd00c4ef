"""Plain, per-path reference implementation of the path costs (the test oracle).

Written from docs/model.md ("Terrain", "Path and chromosome", "Cost") and the team's
fixed definitions, independently of ``jaxpath.spline`` / ``jaxpath.costs``. Clarity over speed:
explicit Python loops over samples, float64 throughout, scipy for the B-spline and the
bilinear lookup.

Conventions:

* ``heights[iy, ix]`` is the height of grid point ``(ox + ix * dx, oy + iy * dy)``.
* ``h(x, y)``: bilinear interpolation of the 4 surrounding grid points, with ``x, y`` clamped to
  the grid extent ``[ox, ox + (nx-1) dx] x [oy, oy + (ny-1) dy]``.
* Curve: clamped uniform cubic B-spline, knots ``0,0,0,0, 1/(n-3), ..., (n-4)/(n-3), 1,1,1,1``,
  sampled at ``u_s = s / (S - 1)``.
* Bounds (``bounds`` normalisation): ``B1 = S``,
  ``B2 = S * (1 + max(0, (z_ceiling - h_min - d_max) / d_max))``, ``B3 = S - 2``, length
  ``f4_hat = clip((f4 - L0) / (L_max - L0), 0, 1)`` with ``L0 = |P_{n-1} - P_0|`` and
  ``L_max = (n_max - 1) * box diagonal`` (0 where ``L_max <= L0``).
* f3: a vector between neighbouring samples shorter than ``ZERO_TOL_REL * (1 + max |ctrl|)``
  counts as zero length (theta = pi, no penalty); exact zero is unusable because coincident
  control points give samples that differ by rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from scipy.interpolate import BSpline, RegularGridInterpolator

DEGREE = 3
#: Vectors between samples shorter than this times (1 + max |ctrl|) count as zero length
#: (theta = pi) in f3: float64 rounding of coincident control points leaves ~1e-15.
ZERO_TOL_REL = 1e-9


# --------------------------------------------------------------------------------------------
# Curve
# --------------------------------------------------------------------------------------------
def _knots_exact(n: int) -> list[Fraction]:
    """The clamped uniform cubic knot vector as exact fractions (length n + 4)."""
    if n < DEGREE + 1:
        raise ValueError(f"need at least {DEGREE + 1} control points, got {n}")
    inner = [Fraction(j, n - 3) for j in range(1, n - 3)]
    return [Fraction(0)] * 4 + inner + [Fraction(1)] * 4


def knots(n: int) -> np.ndarray:
    """Clamped uniform cubic knots ``[0,0,0,0, 1/(n-3), ..., (n-4)/(n-3), 1,1,1,1]``."""
    t = np.array([float(k) for k in _knots_exact(n)], dtype=np.float64)
    assert t.shape == (n + 4,)
    return t


def sample_params(samples: int) -> np.ndarray:
    """``u_s = s / (S - 1)``, s = 0..S-1."""
    if samples < 3:
        raise ValueError(f"need at least 3 samples, got {samples}")
    return np.array([s / (samples - 1) for s in range(samples)], dtype=np.float64)


def curve(ctrl: np.ndarray, samples: int) -> np.ndarray:
    """Sample the clamped cubic B-spline of control points ``ctrl`` (n, 3) -> (S, 3)."""
    ctrl = np.asarray(ctrl, dtype=np.float64)
    n = ctrl.shape[0]
    spline = BSpline(knots(n), ctrl, DEGREE)
    c = spline(sample_params(samples))
    # The clamped spline interpolates its end points (scipy evaluates u = 1 on the last
    # non-degenerate interval, so this holds to rounding).
    assert np.allclose(c[0], ctrl[0], rtol=0, atol=1e-9 * (1 + np.abs(ctrl).max()))
    assert np.allclose(c[-1], ctrl[-1], rtol=0, atol=1e-9 * (1 + np.abs(ctrl).max()))
    return c


def greville(n: int) -> np.ndarray:
    """Greville abscissae ``xi_j = (t_{j+1} + t_{j+2} + t_{j+3}) / 3``, j = 0..n-1."""
    return np.array([float(x) for x in _greville_exact(n)], dtype=np.float64)


def _greville_exact(n: int) -> list[Fraction]:
    t = _knots_exact(n)
    return [(t[j + 1] + t[j + 2] + t[j + 3]) / 3 for j in range(n)]


def sample_segments(n: int, samples: int) -> np.ndarray:
    """Segment index (0..n-2) of every sample: ``xi_j <= u_s < xi_{j+1}``; u = 1 -> n - 2.

    Comparisons are exact (rational arithmetic), so samples that land exactly on a Greville
    abscissa go to the segment that starts there.
    """
    xi = _greville_exact(n)
    seg = np.empty(samples, dtype=np.int64)
    for s in range(samples):
        u = Fraction(s, samples - 1)
        if u == 1:
            seg[s] = n - 2
            continue
        owner = None
        for j in range(n - 1):
            if xi[j] <= u < xi[j + 1]:
                owner = j
                break
        assert owner is not None
        seg[s] = owner
    return seg


# --------------------------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------------------------
def _grid_axes(heights: np.ndarray, spacing, origin) -> tuple[np.ndarray, np.ndarray]:
    ny, nx = np.shape(heights)
    dx, dy = float(spacing[0]), float(spacing[1])
    ox, oy = float(origin[0]), float(origin[1])
    xs = ox + dx * np.arange(nx, dtype=np.float64)
    ys = oy + dy * np.arange(ny, dtype=np.float64)
    return xs, ys


def height(heights, spacing, origin, x, y):
    """Bilinear terrain height at world (x, y), coordinates clamped to the grid extent."""
    h = np.asarray(heights, dtype=np.float64)
    xs, ys = _grid_axes(h, spacing, origin)
    interp = RegularGridInterpolator((ys, xs), h, method="linear", bounds_error=True)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    xc = np.clip(x, xs[0], xs[-1])
    yc = np.clip(y, ys[0], ys[-1])
    out = interp(np.stack([yc, xc], axis=-1).reshape(-1, 2)).reshape(np.shape(xc))
    return float(out) if out.ndim == 0 else out


def box(heights, spacing, *, d_max, z_floor=None, z_ceiling=None) -> dict:
    """Flight box: z range (defaults min(h) and max(h) + 2 d_max) and its 3-D diagonal."""
    h = np.asarray(heights, dtype=np.float64)
    ny, nx = h.shape
    zf = float(h.min()) if z_floor is None else float(z_floor)
    zc = float(h.max()) + 2.0 * d_max if z_ceiling is None else float(z_ceiling)
    wx = (nx - 1) * float(spacing[0])
    wy = (ny - 1) * float(spacing[1])
    diag = math.sqrt(wx * wx + wy * wy + (zc - zf) ** 2)
    return {"z_floor": zf, "z_ceiling": zc, "diagonal": diag}


def bounds(heights, spacing, *, samples, d_max, n_max, z_floor=None, z_ceiling=None) -> dict:
    """The largest possible values used by the ``bounds`` normalisation."""
    h = np.asarray(heights, dtype=np.float64)
    b = box(h, spacing, d_max=d_max, z_floor=z_floor, z_ceiling=z_ceiling)
    h_min = float(h.min())
    b1 = float(samples)
    b2 = samples * (1.0 + max(0.0, (b["z_ceiling"] - h_min - d_max) / d_max))
    b3 = float(samples - 2)
    l_max = (n_max - 1) * b["diagonal"]
    return {"B1": b1, "B2": b2, "B3": b3, "L_max": l_max, **b}


# --------------------------------------------------------------------------------------------
# Costs of one path
# --------------------------------------------------------------------------------------------
def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return math.sqrt(sum((float(p) - float(q)) ** 2 for p, q in zip(a, b, strict=True)))


def _f21_sample(h: np.ndarray, spacing, origin, c: np.ndarray, d_min: float, r: int) -> float:
    """max_k max(0, (d_min - |c - t_k|) / d_min) over the grid points near the cell below c."""
    ny, nx = h.shape
    dx, dy = float(spacing[0]), float(spacing[1])
    ox, oy = float(origin[0]), float(origin[1])
    cx = int(np.clip(np.rint((c[0] - ox) / dx), 0, nx - 1))
    cy = int(np.clip(np.rint((c[1] - oy) / dy), 0, ny - 1))
    best = 0.0
    for jy0 in range(cy - r, cy + r + 1):
        for jx0 in range(cx - r, cx + r + 1):
            jy = min(max(jy0, 0), ny - 1)
            jx = min(max(jx0, 0), nx - 1)
            t = (ox + jx * dx, oy + jy * dy, float(h[jy, jx]))
            val = max(0.0, (d_min - _dist(c, t)) / d_min)
            best = max(best, val)
    return best


def _angle(prev: np.ndarray, here: np.ndarray, nxt: np.ndarray, zero_tol: float = 0.0) -> float:
    """Angle at ``here`` between ``prev - here`` and ``nxt - here``.

    pi (no penalty) when either vector has length ``<= zero_tol`` (coincident samples).
    """
    a = [float(p) - float(q) for p, q in zip(prev, here, strict=True)]
    b = [float(p) - float(q) for p, q in zip(nxt, here, strict=True)]
    na = math.sqrt(sum(v * v for v in a))
    nb = math.sqrt(sum(v * v for v in b))
    if na <= zero_tol or nb <= zero_tol:
        return math.pi
    cos = sum(p * q for p, q in zip(a, b, strict=True)) / (na * nb)
    return math.acos(min(1.0, max(-1.0, cos)))


def path_terms(
    heights,
    spacing,
    origin,
    ctrl,
    *,
    d_min: float,
    d_max: float,
    min_angle_deg: float,
    samples: int,
    neighbourhood: int,
    weights: Sequence[float],
    n_max: int,
    z_floor: float | None = None,
    z_ceiling: float | None = None,
    margin: float = 0.0,
    stop_turns: bool = True,
) -> dict:
    """Every cost term of one path (control points ``ctrl`` (n, 3)), bounds-normalised.

    Returns a dict with f1, f21, f22, f2, f3, f4 (floats), the per-sample ``d``, ``q`` (S,),
    ``curve`` (S, 3), ``segment`` (S,) sample owners, ``segment_cost`` (n-1,), ``point_cost``
    (n,) (0 at both end points), ``feasible``, ``L0``, the hats f1_hat..f4_hat, and ``cost``
    (bounds normalisation).

    ``margin`` narrows the band to [d_min + margin, d_max - margin]. With ``stop_turns`` a
    run of coincident samples is one stop whose first sample gets the angle between the step
    arriving at the stop and the first step leaving it (the literal rule, θ = π next to
    any zero-length step, when False).
    """
    d_min, d_max = d_min + margin, d_max - margin
    h = np.asarray(heights, dtype=np.float64)
    ctrl = np.asarray(ctrl, dtype=np.float64)
    n = ctrl.shape[0]
    S = samples
    w1, w2, w3, w4 = (float(w) for w in weights)
    theta_min = math.radians(min_angle_deg)
    b = bounds(h, spacing, samples=S, d_max=d_max + margin, n_max=n_max, z_floor=z_floor,
               z_ceiling=z_ceiling)
    # The box comes from the true d_max; the f22 bound from the narrowed one.
    b["B2"] = S * (1.0 + max(0.0, (b["z_ceiling"] - float(h.min()) - d_max) / d_max))

    c = curve(ctrl, S)
    d = np.zeros(S)
    f1_s = np.zeros(S)
    f21_s = np.zeros(S)
    f22_s = np.zeros(S)
    f3_s = np.zeros(S)
    for s in range(S):
        x, y, z = c[s]
        d[s] = z - height(h, spacing, origin, x, y)
        f1_s[s] = 1.0 if d[s] <= 0 else 0.0
        f21_s[s] = _f21_sample(h, spacing, origin, c[s], d_min, neighbourhood)
        f22_s[s] = max(0.0, (d[s] - d_max) / d_max)
    # Coincident control points give samples that coincide only up to rounding (~1e-15
    # relative), so "zero length" means <= ZERO_TOL_REL * (1 + max |ctrl|).
    zero_tol = ZERO_TOL_REL * (1.0 + float(np.abs(ctrl).max()))
    for s in range(1, S - 1):
        if stop_turns:
            if _dist(c[s], c[s - 1]) <= zero_tol:
                continue  # inside a stop: its turn was counted at its first sample
            t = s
            while t < S - 1 and _dist(c[t + 1], c[t]) <= zero_tol:
                t += 1
            if t == S - 1:
                continue  # stopped until the end: no turn
            theta = _angle(c[s - 1], c[s], c[s] + (c[t + 1] - c[t]), zero_tol)
        else:
            theta = _angle(c[s - 1], c[s], c[s + 1], zero_tol)
        f3_s[s] = max(0.0, (theta_min - theta) / theta_min)
    f4 = 0.0
    for s in range(S - 1):
        f4 += _dist(c[s + 1], c[s])

    f1 = float(f1_s.sum())
    f21 = float(f21_s.sum())
    f22 = float(f22_s.sum())
    f2 = f21 + f22
    f3 = float(f3_s.sum())

    q = np.zeros(S)
    for s in range(S):
        q[s] = (w1 * f1_s[s] / b["B1"] + w2 * (f21_s[s] + f22_s[s]) / b["B2"]
                + w3 * f3_s[s] / b["B3"])
    seg = sample_segments(n, S)
    segment_cost = np.zeros(n - 1)
    for s in range(S):
        segment_cost[seg[s]] += q[s]
    point_cost = np.zeros(n)
    for i in range(1, n - 1):
        point_cost[i] = segment_cost[i - 1] + segment_cost[i]

    l0 = _dist(ctrl[-1], ctrl[0])
    f1_hat = f1 / b["B1"]
    f2_hat = f2 / b["B2"]
    f3_hat = f3 / b["B3"]
    denom = b["L_max"] - l0
    f4_hat = 0.0 if denom <= 0 else min(1.0, max(0.0, (f4 - l0) / denom))
    cost = w1 * f1_hat + w2 * f2_hat + w3 * f3_hat + w4 * f4_hat
    return {
        "f1": f1, "f21": f21, "f22": f22, "f2": f2, "f3": f3, "f4": f4,
        "d": d, "q": q, "curve": c, "segment": seg,
        "segment_cost": segment_cost, "point_cost": point_cost,
        "feasible": bool(f1 == 0 and f2 == 0 and f3 == 0),
        "L0": l0,
        "f1_hat": f1_hat, "f2_hat": f2_hat, "f3_hat": f3_hat, "f4_hat": f4_hat,
        "cost": cost,
    }


# --------------------------------------------------------------------------------------------
# Population
# --------------------------------------------------------------------------------------------
def _minmax(f: np.ndarray) -> np.ndarray:
    lo, hi = float(f.min()), float(f.max())
    if hi == lo:
        return np.zeros_like(f)
    return (f - lo) / (hi - lo)


def population_cost(
    heights,
    spacing,
    origin,
    list_of_ctrl: Sequence[np.ndarray],
    *,
    d_min: float,
    d_max: float,
    min_angle_deg: float,
    samples: int,
    neighbourhood: int,
    weights: Sequence[float],
    n_max: int,
    normalisation: str = "bounds",
    z_floor: float | None = None,
    z_ceiling: float | None = None,
    margin: float = 0.0,
    stop_turns: bool = True,
) -> dict:
    """Costs of a list of paths (each (n_i, 3)): dict of (N,) arrays.

    Keys: f1, f21, f22, f2, f3, f4, f1_hat..f4_hat, cost, feasible. ``normalisation`` is
    ``'bounds'`` (each term over its bound, see :func:`bounds`) or ``'population'``
    (``(f - min) / (max - min)`` of f1, f2, f3, f4 over the paths, 0 where max == min).
    """
    if normalisation not in ("bounds", "population"):
        raise ValueError(f"unknown normalisation {normalisation!r}")
    per = [
        path_terms(heights, spacing, origin, ctrl, d_min=d_min, d_max=d_max,
                   min_angle_deg=min_angle_deg, samples=samples, neighbourhood=neighbourhood,
                   weights=weights, n_max=n_max, z_floor=z_floor, z_ceiling=z_ceiling,
                   margin=margin, stop_turns=stop_turns)
        for ctrl in list_of_ctrl
    ]
    keys = ["f1", "f21", "f22", "f2", "f3", "f4", "f1_hat", "f2_hat", "f3_hat", "f4_hat"]
    out = {k: np.array([p[k] for p in per], dtype=np.float64) for k in keys}
    out["feasible"] = np.array([p["feasible"] for p in per], dtype=bool)
    if normalisation == "population":
        for i in (1, 2, 3, 4):
            out[f"f{i}_hat"] = _minmax(out[f"f{i}"])
    w1, w2, w3, w4 = (float(w) for w in weights)
    out["cost"] = (w1 * out["f1_hat"] + w2 * out["f2_hat"] + w3 * out["f3_hat"]
                   + w4 * out["f4_hat"])
    return out
