"""The clearance certificate: a path's height above the ground over its whole curve, with a
stated bound on what can lie between two checked samples.

Validity is checked apart from the cost (as OMPL checks motions at a stated resolution):
the GA's terms see S samples, so a path they call feasible can still clip the ground between
them. For a path ``c(u) = (x, y, z)(u)``, ``u`` in [0, 1], its height above the ground is
``g(u) = z(u) - h(x(u), y(u))`` with ``h`` the terrain's bilinear interpolation. Then

- ``|h(p) - h(q)| <= L_h |p - q|`` with ``L_h`` the largest gradient of ``h`` over the grid's
  cells (bilinear: within a cell ``|dh/dx|`` is at most the larger of the cell's two x-edge
  slopes, likewise y), so ``L_h = max over cells of sqrt(sx^2 + sy^2)``;
- the curve's derivative is a quadratic B-spline whose control points are
  ``Q_i = 3 (P_{i+1} - P_i) / (t_{i+4} - t_{i+1})``; by the convex hull property
  ``|z'| <= max_i |Q_i,z|`` and ``|(x', y')| <= max_i |Q_i,xy|``;
- so ``|g'| <= L_g = max |Q_z| + L_h max |Q_xy|``, and between samples ``u_k``, ``u_{k+1}``
  ``Δu`` apart, ``g`` lies within ``bound = L_g Δu / 2`` of the nearer sample's value.

A path is *certified* when the smallest sampled height minus the bound is at least ``d_min``
and the largest plus the bound at most ``d_max``: then every point of the curve, not only
the samples, flies inside the band (and above the ground). The sample count is chosen per
batch so that the bound is at most ``tolerance`` (default a hundredth of the band's width),
from 1000 up to :data:`MAX_SAMPLES`. The count is traced: the curve is evaluated by de Boor's
algorithm at the block's parameters, :data:`BLOCK` samples at a time, so no count compiles
anew.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.backend import XLA_DEFAULTS, Program
from jaxpath.terrain import Terrain, height_at

__all__ = ["MAX_SAMPLES", "TOLERANCE_BAND", "Certificate", "certify", "chords",
           "clearance_rates", "compile_ahead", "sample_count", "slope_bound", "speed_bounds"]

MAX_SAMPLES = 1_000_000
"""Most samples per path the certificate takes (the bound grows beyond it, and is reported)."""
TOLERANCE_BAND = 0.01
"""The default tolerance on the bound, as a share of the band's width ``d_max - d_min``."""


@functools.partial(jax.tree_util.register_dataclass,
                   data_fields=["clearance_min", "clearance_max", "at_min", "at_max", "bound",
                                "checks", "certified"], meta_fields=["samples"])
@dataclasses.dataclass(frozen=True)
class Certificate:
    """The certified clearance of B paths (NumPy arrays lead with B).

    Attributes:
      samples: curve samples per path that were checked.
      clearance_min, clearance_max: ``(B,)`` the smallest and largest sampled height above
        the ground (terrain units).
      at_min, at_max: ``(B,)`` the distance along the path (terrain units) where they lie.
      bound: ``(B,)`` between two samples the height lies within ``bound`` of the nearer
        sample's: over the whole curve it is in ``[clearance_min - bound, clearance_max +
        bound]``.
      checks: ``(B,)`` bool, every constraint term's own certificate holds (a term with a
        host-side ``certify(points, counts)`` method, such as the no-fly zones; all True
        where there is none).
      certified: ``(B,)`` bool, that interval lies inside ``[d_min, d_max]`` and ``checks``.
    """

    samples: int
    clearance_min: np.ndarray
    clearance_max: np.ndarray
    at_min: np.ndarray
    at_max: np.ndarray
    bound: np.ndarray
    checks: np.ndarray
    certified: np.ndarray


def slope_bound(heights: np.ndarray, spacing) -> float:
    """The largest gradient ``|∇h|`` of the bilinear terrain over its cells (see above)."""
    h = np.asarray(heights, np.float64)
    dx, dy = (float(v) for v in np.asarray(spacing, np.float64))
    sx = np.abs(np.diff(h, axis=1)) / dx  # (ny, nx - 1): slopes along the x-edges
    sy = np.abs(np.diff(h, axis=0)) / dy  # (ny - 1, nx)
    cell_x = np.maximum(sx[:-1], sx[1:])  # (ny - 1, nx - 1): a cell's two x-edges
    cell_y = np.maximum(sy[:, :-1], sy[:, 1:])
    return float(np.sqrt(cell_x**2 + cell_y**2).max())


def speed_bounds(points: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``(B, 2)``: bounds on ``|(x', y')(u)|`` and ``|z'(u)|`` of each path's curve, from the
    derivative's control points."""
    pts = np.asarray(points, np.float64)
    out = np.zeros((pts.shape[0], 2))
    for n in np.unique(counts):  # one knot vector per count
        rows = np.flatnonzero(counts == n)
        t = spline.knots(int(n))
        p = pts[rows, :n]
        q = 3.0 * np.diff(p, axis=1) / (t[4:n + 3] - t[1:n])[None, :, None]  # (R, n - 1, 3)
        out[rows, 0] = np.linalg.norm(q[..., :2], axis=-1).max(axis=1)
        out[rows, 1] = np.abs(q[..., 2]).max(axis=1)
    return out


CHORD_SAMPLES = (1000, 100_000)
"""Fewest and most samples :func:`chords` takes."""


def chords(points: np.ndarray, tolerance: float | None = None) -> tuple[np.ndarray, float]:
    """One path's curve as chords, and how far the curve can stray from them.

    For a clamped cubic B-spline with control points ``points`` ``(n, 3)`` (float64), the
    second derivative ``c''`` is piecewise linear in ``u`` (continuous: simple knots), so
    ``A = max |c''|`` is its largest value at the knots, exactly; between two samples
    ``Δu`` apart the curve lies within ``A Δu^2 / 8`` of the chord joining them. The sample
    count makes that at most ``tolerance`` (default a thousandth of the control points'
    extent), from 1000 to 100 000 samples.

    Returns:
      ``(curve (M, 3), deviation)``: the samples at ``u = k / (M - 1)``, and the bound on
      every point's distance from its chord (terrain units).
    """
    p = np.asarray(points, np.float64)
    n = p.shape[0]
    knots_u = spline.derivative_matrix(n, n - 2, 2)  # c'' at u = j / (n - 3), the knots
    accel = float(np.linalg.norm(knots_u @ p, axis=1).max())
    if tolerance is None:
        tolerance = 1e-3 * max(float(np.ptp(p, axis=0).max()), 1e-9)
    m = int(np.clip(math.ceil(math.sqrt(accel / (8.0 * tolerance))) + 1, *CHORD_SAMPLES))
    curve = spline.basis_matrix(n, m) @ p
    return curve, accel / (8.0 * (m - 1) ** 2)


PATHS = 8
"""Paths certified per compiled call (a batch is padded to a multiple of it, so any batch
size runs the same program). Eight, as a plan's runs: with 64, a plan of 8 runs checked 56
padding copies, and the paper grid's certificates took 0.22-0.24 and 0.50 s a terrain
instead of 0.16 and 0.22-0.24 s."""
BLOCK = 2048
"""Curve samples per path evaluated at a time (the loop over blocks runs as many trips as the
sample count needs, so any count runs the same compiled program)."""


def _curve_at(points: jax.Array, counts: jax.Array, u: jax.Array) -> jax.Array:
    """``(B, K, 3)``: each path's clamped cubic B-spline at its parameters ``u`` ``(B, K)``,
    by de Boor's algorithm on the knots ``t_i = clip((i - 3) / (n - 3), 0, 1)``."""
    n = counts[:, None].astype(jnp.float32)  # (B, 1)
    span = jnp.clip(jnp.floor(u * (n - 3)).astype(jnp.int32) + 3, 3, counts[:, None] - 1)

    def knot(i):
        return jnp.clip((i - 3).astype(jnp.float32) / (n - 3), 0.0, 1.0)

    d = [jnp.take_along_axis(points, (span - 3 + k)[..., None], axis=1) for k in range(4)]
    for r in range(1, 4):
        for k in range(3, r - 1, -1):  # d_k over the control points span - 3 + k
            i = span - 3 + k
            lo, hi = knot(i), knot(i + 4 - r)
            a = ((u - lo) / jnp.where(hi > lo, hi - lo, 1.0))[..., None]
            d[k] = (1.0 - a) * d[k - 1] + a * d[k]
    return d[3]


def _clearance_range(terrain, points, counts, samples, *, batched):
    """Per path: min and max height above the ground over ``samples`` (traced) evenly spaced
    parameters, and the distance along the sampled curve where each lies."""
    b = points.shape[0]
    k = jnp.arange(BLOCK)
    inf = jnp.full((b,), jnp.inf, jnp.float32)

    def ground(c):
        if batched:  # path i on terrain i
            return jax.vmap(lambda t, x, y: height_at(t, x, y))(terrain, c[..., 0], c[..., 1])
        return height_at(terrain, c[..., 0], c[..., 1])

    def block(i, carry):
        lo, at_lo, hi, at_hi, last, dist = carry
        idx = i * BLOCK + k
        live = idx < samples
        u = jnp.minimum(idx, samples - 1).astype(jnp.float32) / (samples - 1)
        c = _curve_at(points, counts, jnp.broadcast_to(u, (b, BLOCK)))
        steps = jnp.linalg.norm(jnp.diff(jnp.concatenate([last[:, None], c], 1), axis=1), axis=-1)
        along = dist[:, None] + jnp.cumsum(jnp.where(live, steps, 0.0), axis=1)
        g = c[..., 2] - ground(c)
        g_lo, g_hi = jnp.where(live, g, jnp.inf), jnp.where(live, g, -jnp.inf)
        j_lo, j_hi = jnp.argmin(g_lo, axis=1), jnp.argmax(g_hi, axis=1)
        pick = functools.partial(jnp.take_along_axis, axis=1)
        b_lo, b_hi = pick(g_lo, j_lo[:, None])[:, 0], pick(g_hi, j_hi[:, None])[:, 0]
        at_b_lo, at_b_hi = pick(along, j_lo[:, None])[:, 0], pick(along, j_hi[:, None])[:, 0]
        return (jnp.minimum(lo, b_lo), jnp.where(b_lo < lo, at_b_lo, at_lo),
                jnp.maximum(hi, b_hi), jnp.where(b_hi > hi, at_b_hi, at_hi),
                c[:, -1], along[:, -1])

    start = (inf, jnp.zeros_like(inf), -inf, jnp.zeros_like(inf), points[:, 0],
             jnp.zeros_like(inf))
    lo, at_lo, hi, at_hi, _, _ = jax.lax.fori_loop(0, -(-samples // BLOCK), block, start)
    return lo, hi, at_lo, at_hi


# XLA's own options (backend.XLA_DEFAULTS): 1.7-2.4x faster than jaxpath's others.
_clearance_range = Program(_clearance_range, static_argnames=("batched",), options=XLA_DEFAULTS)


def compile_ahead(terrain: Terrain, max_points: int) -> None:
    """Compile the program :func:`certify` runs on paths of ``max_points`` control points
    over ``terrain`` (or a batch of terrains), so that a thread can compile it while other
    work runs; the later :func:`certify` call then finds it in jit's cache.

    The inputs are of the very kinds :func:`certify` passes (NumPy arrays; a batch's
    terrains as NumPy rows), so that a kept program (:class:`jaxpath.backend.Program`) is
    the same one too.
    """
    batched = np.ndim(terrain.heights) == 3
    rows = np.zeros(PATHS, np.int64)
    t = jax.tree.map(lambda x: np.asarray(x)[rows], terrain) if batched else terrain
    _clearance_range.lower(t, np.zeros((PATHS, max_points, 3), np.float32),
                           np.zeros(PATHS, np.int32), np.int32(1000),
                           batched=batched).compile()


def clearance_rates(terrain: Terrain, points, counts) -> np.ndarray:
    """``(B,)`` bound ``L_g`` on ``|dg/du|`` of each path (terrain i for path i in a batch)."""
    heights, spacing = np.asarray(terrain.heights), np.asarray(terrain.spacing)
    if heights.ndim == 3:
        slope = np.array([slope_bound(h, s) for h, s in zip(heights, spacing, strict=True)])
    else:
        slope = slope_bound(heights, spacing)
    speed = speed_bounds(points, np.asarray(counts))
    return speed[:, 1] + slope * speed[:, 0]


def sample_count(rates, *, d_min: float, d_max: float, tolerance: float | None = None) -> int:
    """Samples per path for a bound of at most ``tolerance`` (default ``(d_max - d_min) *``
    :data:`TOLERANCE_BAND`) on paths of these :func:`clearance_rates`, from 1000 to
    :data:`MAX_SAMPLES`."""
    tol = (d_max - d_min) * TOLERANCE_BAND if tolerance is None else float(tolerance)
    if not tol > 0:
        raise ValueError(f"tolerance={tolerance!r} must be > 0")
    need = math.ceil(float(np.max(rates, initial=0.0)) / (2.0 * tol)) + 1
    return min(MAX_SAMPLES, max(1000, need))


def certify(terrain: Terrain, points, counts, *, d_min: float, d_max: float,
            tolerance: float | None = None, samples: int | None = None,
            terms: tuple = ()) -> Certificate:
    """Certify B padded paths ``points`` ``(B, max_points, 3)``, ``counts`` ``(B,)`` against
    the band ``[d_min, d_max]`` (``terrain`` may be a batch of B terrains, path i on
    terrain i).

    ``samples``: the curve samples to check (default: enough for a bound of at most
    ``tolerance``, default ``(d_max - d_min) *`` :data:`TOLERANCE_BAND`, from 1000 to
    :data:`MAX_SAMPLES`; the count is traced, so any count runs the same compiled
    program). ``terms``: cost terms whose host-side ``certify(points, counts) -> (B,)
    bool`` is checked as well.
    """
    points = np.asarray(points, np.float32)
    counts = np.asarray(counts, np.int32)
    rate = clearance_rates(terrain, points, counts)
    if samples is None:
        samples = sample_count(rate, d_min=d_min, d_max=d_max, tolerance=tolerance)
    batched = np.ndim(terrain.heights) == 3
    if batched:  # each block's terrains indexed on the host: NumPy, as compile_ahead's
        terrain = jax.device_get(terrain)
    b = points.shape[0]
    size = -(-b // PATHS) * PATHS
    take = np.minimum(np.arange(size), b - 1)  # padded with copies of the last path
    parts = []
    for start in range(0, size, PATHS):  # fixed-size blocks of paths: one program for any B
        rows = take[start:start + PATHS]
        t = jax.tree.map(lambda x, rows=rows: x[rows], terrain) if batched else terrain
        # NumPy in (an eager jnp.asarray compiles a program of its own); every block is
        # dispatched before the first is fetched.
        parts.append(_clearance_range(t, points[rows], counts[rows], np.int32(samples),
                                      batched=batched))
    lo, hi, at_lo, at_hi = (np.concatenate(v)[:b].astype(np.float64)
                            for v in zip(*jax.device_get(parts), strict=True))
    bound = rate / (2.0 * (samples - 1))
    checks = np.ones(b, bool)
    for t in terms:
        if getattr(t, "constraint", False) and callable(getattr(t, "certify", None)):
            checks &= np.asarray(t.certify(points, counts), bool)
    certified = (lo - bound >= d_min) & (hi + bound <= d_max) & checks
    return Certificate(samples=int(samples), clearance_min=lo, clearance_max=hi, at_min=at_lo,
                       at_max=at_hi, bound=bound, checks=checks, certified=certified)
