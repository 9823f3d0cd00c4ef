"""Vectorised NumPy population cost: the benchmark baseline (no JAX, no SciPy).

``numpy_population_cost`` scores a whole padded population with the cost of docs/model.md
("Cost"), vectorised over individuals and curve samples with plain NumPy in float32, so
that ``scripts/bench.py`` can compare the float32 JAX implementation against an honest
CPU baseline. It is tested against the float64 per-path oracle in ``tests/reference.py``.
It is a benchmark's module, not the library's: it lives beside ``scripts/bench.py``, which
imports it from this folder (as tests do, with ``scripts/`` on ``sys.path``).

Definitions (the same as the oracle):

* Curve: clamped uniform cubic B-spline of the ``n`` live control points, knots
  ``0,0,0,0, 1/(n-3), ..., (n-4)/(n-3), 1,1,1,1``, sampled at ``u_s = s / (S - 1)``. The
  ``(S, n)`` basis matrix of every distinct count is built once by the Cox-de Boor recursion
  (in float64, stored as float32; ``u = 1`` is evaluated on the last non-empty knot span).
* ``h(x, y)``: bilinear, coordinates clamped to the grid extent; ``d_s = z_s - h(x_s, y_s)``.
* ``f1 = #{d_s <= 0}``; ``f21 = sum_s max_k max(0, (d_min - |c_s - t_k|) / d_min)`` over the
  grid points ``t_k`` within ``neighbourhood`` cells (Chebyshev, indices clipped to the grid)
  of the nearest grid point to ``(x_s, y_s)``; ``f22 = sum_s max(0, (d_s - d_max) / d_max)``;
  ``f3 = sum_{s=1}^{S-2} max(0, (Theta - theta_s) / Theta)`` (``theta_s = pi`` when a
  neighbouring sample coincides, i.e. is within ``ZERO_TOL_REL`` times the path's extent);
  ``f4`` the polyline length. The curve is evaluated relative to the source point.
* ``bounds`` normalisation: ``f1 / S``, ``f2 / B2`` with
  ``B2 = S (1 + max(0, (z_ceiling - h_min - d_max) / d_max))``, ``f3 / (S - 2)``,
  ``clip((f4 - L0) / (L_max - L0), 0, 1)`` with ``L0 = |P_{n-1} - P_0|`` and
  ``L_max = (n_max - 1) * box diagonal``. ``population``: min-max of f1, f2, f3, f4 over the
  population (0 where max == min). ``cost = sum_i w_i * f_i_hat``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ZERO_TOL_REL", "bspline_basis", "numpy_population_cost"]

_F = np.float32
#: In f3, a vector between neighbouring samples no longer than this times the path's extent
#: (max |P_i - P_0|) counts as zero length (theta = pi): float32 rounding is ~1e-7.
ZERO_TOL_REL = 1e-5


def _clamped_knots(n: int) -> NDArray[np.float64]:
    inner = np.arange(1, n - 3, dtype=np.float64) / (n - 3)
    return np.concatenate([np.zeros(4), inner, np.ones(4)])


def bspline_basis(n: int, samples: int) -> NDArray[np.float64]:
    """``(S, n)`` clamped uniform cubic B-spline basis at ``u_s = s / (S - 1)`` (Cox-de Boor)."""
    if n < 4:
        raise ValueError(f"need at least 4 control points, got {n}")
    t = _clamped_knots(n)
    u = np.arange(samples, dtype=np.float64) / (samples - 1)
    # Degree 0: the knot span holding u (half open; u = 1 goes to the last span, n - 1).
    span = np.clip(np.searchsorted(t, u, side="right") - 1, 3, n - 1)
    basis = np.zeros((samples, n + 3))
    basis[np.arange(samples), span] = 1.0
    for p in range(1, 4):
        m = n + 3 - p  # number of degree-p functions
        t_i, t_ip = t[:m], t[p : p + m]
        t_i1, t_ip1 = t[1 : 1 + m], t[p + 1 : p + 1 + m]
        left_den = t_ip - t_i
        right_den = t_ip1 - t_i1
        left = np.where(
            left_den > 0, (u[:, None] - t_i) / np.where(left_den > 0, left_den, 1.0), 0.0
        )
        right = np.where(
            right_den > 0, (t_ip1 - u[:, None]) / np.where(right_den > 0, right_den, 1.0), 0.0
        )
        basis = left * basis[:, :m] + right * basis[:, 1 : m + 1]
    return basis


def _bilinear(
    heights: NDArray[np.float32], dx: np.float32, dy: np.float32, ox: np.float32,
    oy: np.float32, x: NDArray[np.float32], y: NDArray[np.float32],
) -> NDArray[np.float32]:
    ny, nx = heights.shape
    fx = np.clip((x - ox) / dx, _F(0), _F(nx - 1))
    fy = np.clip((y - oy) / dy, _F(0), _F(ny - 1))
    ix = np.clip(np.floor(fx).astype(np.int64), 0, nx - 2)
    iy = np.clip(np.floor(fy).astype(np.int64), 0, ny - 2)
    tx = fx - ix.astype(_F)
    ty = fy - iy.astype(_F)
    h00 = heights[iy, ix]
    h01 = heights[iy, ix + 1]
    h10 = heights[iy + 1, ix]
    h11 = heights[iy + 1, ix + 1]
    one = _F(1)
    return (one - ty) * ((one - tx) * h00 + tx * h01) + ty * ((one - tx) * h10 + tx * h11)


def _minmax(f: NDArray[np.float32]) -> NDArray[np.float32]:
    lo, hi = f.min(), f.max()
    if hi == lo:
        return np.zeros_like(f)
    return (f - lo) / (hi - lo)


def numpy_population_cost(
    heights: ArrayLike,
    spacing: ArrayLike,
    origin: ArrayLike,
    points: ArrayLike,
    counts: ArrayLike,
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
) -> dict[str, NDArray]:
    """Score a padded population in float32 NumPy.

    Args:
      heights: ``(ny, nx)`` terrain, ``heights[iy, ix]`` at ``origin + (ix * dx, iy * dy)``.
      spacing: ``(dx, dy)``. origin: world ``(x, y)`` of grid point ``(0, 0)``.
      points: ``(N, capacity, 3)`` control points; rows ``>= counts[i]`` are padding and are
        ignored. counts: ``(N,)`` live control points per individual, in ``[4, n_max]``.
      d_min, d_max: clearance band. min_angle_deg: smallest turning angle Theta (degrees).
      samples: curve samples S (>= 3). neighbourhood: r for f21 (Chebyshev radius, cells).
      weights: ``(w1, w2, w3, w4)``. n_max: largest count (sets the length bound).
      normalisation: ``'bounds'`` or ``'population'``.
      z_floor, z_ceiling: flight box in z (defaults ``min(heights)`` and
        ``max(heights) + 2 d_max``).

    Returns:
      dict of ``(N,)`` arrays: f1, f21, f22, f2, f3, f4, f1_hat..f4_hat, cost (float32) and
      feasible (bool).
    """
    if normalisation not in ("bounds", "population"):
        raise ValueError(f"unknown normalisation {normalisation!r}")
    if samples < 3:
        raise ValueError(f"need at least 3 samples, got {samples}")
    h = np.asarray(heights, dtype=_F)
    ny, nx = h.shape
    pts = np.asarray(points, dtype=_F)
    cnt = np.asarray(counts, dtype=np.int64)
    n_pop, cap, _ = pts.shape
    if cnt.shape != (n_pop,) or cnt.min() < 4 or cnt.max() > min(cap, n_max):
        raise ValueError(f"counts must be (N,) in [4, min(capacity, n_max)], got {cnt}")
    dx, dy = (_F(v) for v in np.asarray(spacing, dtype=np.float64).reshape(2))
    ox, oy = (_F(v) for v in np.asarray(origin, dtype=np.float64).reshape(2))
    S = samples
    r = int(neighbourhood)
    dmin, dmax = _F(d_min), _F(d_max)
    theta_min = _F(np.deg2rad(min_angle_deg))
    w = np.asarray(weights, dtype=_F).reshape(4)

    # Curve samples: (N, S, cap) basis (zero columns past each count) @ masked points.
    table = np.zeros((n_max + 1, S, cap), dtype=_F)
    for n in np.unique(cnt):
        table[n, :, :n] = bspline_basis(int(n), S).astype(_F)
    # Evaluated relative to the source: rounding then scales with the path's extent, not its
    # absolute coordinates, and coincident control points give exactly coincident samples.
    live = np.arange(cap)[None, :] < cnt[:, None]
    src = pts[:, 0]
    rel_pts = np.where(live[:, :, None], pts - src[:, None, :], _F(0))
    rel = np.matmul(table[cnt], rel_pts)  # (N, S, 3), curve minus source
    c = rel + src[:, None, :]
    x, y, z = c[..., 0], c[..., 1], c[..., 2]
    extent = np.abs(rel_pts).max(axis=(1, 2))  # (N,)

    # Clearance.
    d = z - _bilinear(h, dx, dy, ox, oy, x, y)
    f1 = np.sum(d <= 0, axis=1).astype(_F)
    f22 = np.sum(np.maximum(_F(0), (d - dmax) / dmax), axis=1)

    # Nearness to the grid points around the nearest grid point.
    cx = np.clip(np.rint((x - ox) / dx), 0, nx - 1).astype(np.int64)
    cy = np.clip(np.rint((y - oy) / dy), 0, ny - 1).astype(np.int64)
    off = np.arange(-r, r + 1)
    off_y, off_x = (a.reshape(-1) for a in np.meshgrid(off, off, indexing="ij"))
    jx = np.clip(cx[..., None] + off_x, 0, nx - 1)  # (N, S, K)
    jy = np.clip(cy[..., None] + off_y, 0, ny - 1)
    ex = ox + jx.astype(_F) * dx - x[..., None]
    ey = oy + jy.astype(_F) * dy - y[..., None]
    ez = h[jy, jx] - z[..., None]
    dist = np.sqrt(ex * ex + ey * ey + ez * ez)
    near = np.maximum(_F(0), (dmin - dist) / dmin).max(axis=2)
    f21 = near.sum(axis=1)
    f2 = f21 + f22

    # Turning angles at the interior samples; a vector no longer than ZERO_TOL_REL * extent
    # (rounding of coincident samples) counts as zero length: theta = pi.
    a = rel[:, :-2] - rel[:, 1:-1]
    b = rel[:, 2:] - rel[:, 1:-1]
    na = np.sqrt(np.sum(a * a, axis=2))
    nb = np.sqrt(np.sum(b * b, axis=2))
    nab = na * nb
    tol = (_F(ZERO_TOL_REL) * extent)[:, None]
    ok = (na > tol) & (nb > tol) & (nab > 0)
    cos = np.sum(a * b, axis=2) / np.where(ok, nab, _F(1))
    theta = np.where(ok, np.arccos(np.clip(cos, _F(-1), _F(1))), _F(np.pi))
    f3 = np.sum(np.maximum(_F(0), (theta_min - theta) / theta_min), axis=1)

    # Length.
    seg = rel[:, 1:] - rel[:, :-1]
    f4 = np.sum(np.sqrt(np.sum(seg * seg, axis=2)), axis=1)

    feasible = (f1 == 0) & (f2 == 0) & (f3 == 0)

    if normalisation == "bounds":
        zf = h.min() if z_floor is None else _F(z_floor)
        zc = h.max() + _F(2) * dmax if z_ceiling is None else _F(z_ceiling)
        wx, wy, wz = _F(nx - 1) * dx, _F(ny - 1) * dy, zc - zf
        l_max = _F(n_max - 1) * np.sqrt(wx * wx + wy * wy + wz * wz)
        b2 = _F(S) * (_F(1) + np.maximum(_F(0), (zc - h.min() - dmax) / dmax))
        dst = pts[np.arange(n_pop), cnt - 1]
        l0 = np.sqrt(np.sum((dst - src) ** 2, axis=1))
        denom = l_max - l0
        f4_hat = np.where(
            denom > 0, np.clip((f4 - l0) / np.where(denom > 0, denom, _F(1)), 0, 1), _F(0)
        ).astype(_F)
        f1_hat = f1 / _F(S)
        f2_hat = f2 / b2
        f3_hat = f3 / _F(S - 2)
    else:
        f1_hat, f2_hat, f3_hat, f4_hat = (_minmax(f) for f in (f1, f2, f3, f4))

    cost = w[0] * f1_hat + w[1] * f2_hat + w[2] * f3_hat + w[3] * f4_hat
    return {
        "f1": f1, "f21": f21, "f22": f22, "f2": f2, "f3": f3, "f4": f4,
        "f1_hat": f1_hat, "f2_hat": f2_hat, "f3_hat": f3_hat, "f4_hat": f4_hat,
        "cost": cost.astype(_F), "feasible": feasible,
    }
