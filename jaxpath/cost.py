"""The paper's path cost (eqs. 7-14) for a whole padded population in one compiled call.

Every hard-constraint term is a *per-sample penalty* ``(N, S)``; a path's raw term is its sum
over samples, and the mutations' per-segment costs are sums of the bound-normalised,
weighted penalties over each segment's samples. A new term (no-fly zones, line of sight)
adds one per-sample penalty, one bound and one weight.

Raw terms (SPEC "Costs"), with ``d_s = z_s - h(x_s, y_s)``:

- ``f1``: samples with ``d_s <= 0`` (collision count).
- ``f21``: ``sum_s max_k max(0, (d_min - |c_s - t_k|) / d_min)`` over the grid points ``t_k``
  within ``neighbourhood`` cells (Chebyshev) of the grid point nearest below ``c_s``.
- ``f22``: ``sum_s max(0, (d_s - d_max) / d_max)``.
- ``f3``: ``sum_{s=1}^{S-2} max(0, (Θ - θ_s) / Θ)``, ``θ_s`` the angle at ``c_s`` (π when straight
  or when a neighbouring step has zero length).
- ``f4``: curve length ``sum_s |c_{s+1} - c_s|``.

Normalisation ``bounds`` (default) divides by each term's largest possible value:
``f1 / S``; ``f2 / (S * (1 + max(0, (z_ceiling - h_min - d_max) / d_max)))`` (each sample's f21
penalty is at most 1 and its f22 penalty at most that of a point at the ceiling over the
lowest ground); ``f3 / (S - 2)`` (each angle penalty is at most 1);
``clip((f4 - L0) / (L_max - L0), 0, 1)`` with ``L0`` the source-destination distance and
``L_max = (n_max - 1) * box diagonal`` (a clamped B-spline is never longer than its control
polygon, whose points lie in the box). ``population`` normalises each term by the
population's min and max (eq. 14 over the population; 0 where max = min).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import chex
import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.compiler import jit, reduce_together
from jaxpath.terrain import Terrain, bilinear, grid_coords

__all__ = [
    "CostSettings",
    "Evaluation",
    "box",
    "evaluate",
    "evaluate_population",
    "sample_curve",
    "segment_costs",
]

Normalisation = Literal["bounds", "population"]
NORMALISATIONS = ("bounds", "population")


@dataclasses.dataclass(frozen=True)
class CostSettings:
    """Frozen, hashable cost settings (static under ``jit``).

    Attributes:
      d_min: safety distance to the ground, same unit as the terrain (default 5).
      d_max: maximum height above ground (default 30), ``> d_min``.
      min_angle_deg: smallest allowed angle Θ between consecutive curve steps, degrees in
        (0, 180) (default 120; 180 would demand a straight line).
      samples: curve samples S (default 100, the paper's discretisation is unstated).
      neighbourhood: radius r, in cells, of the f21 neighbour grid points (default 1: 3 x 3).
      weights: ``(w1, w2, w3, w4)`` for f1, f2, f3, f4 (default equal, as in the paper).
      normalisation: ``"bounds"`` (default) or ``"population"`` (eq. 14 over the population).
      min_points, max_points: control-point count range, ``4 <= min_points <= max_points``
        (default 5..16). Chromosome capacity is ``max_points``.
      z_floor, z_ceiling: the flight box in z; ``None`` means the lowest terrain height and
        the highest terrain height + 2 * d_max.
      margin: safety margin (terrain units, default 0 = the paper) by which the GA narrows
        the band to ``[d_min + margin, d_max - margin]``, so that a path feasible at
        ``samples`` samples stays inside the true band between them too. The dense
        re-check (:func:`jaxpath.dense_check`) always uses the true band.
      stop_turns: a turn made at a stop (coincident curve samples, e.g. from repeated
        control points) is measured between the arriving and the leaving direction
        (default True). False is SPEC's literal rule (θ = π next to a zero-length step),
        which a GA exploits by stacking control points to hide sharp corners.

    Example:
      >>> s = CostSettings(d_min=5.0, d_max=30.0, samples=64)
      >>> hash(s) == hash(CostSettings(d_min=5.0, d_max=30.0, samples=64))
      True
    """

    d_min: float = 5.0
    d_max: float = 30.0
    min_angle_deg: float = 120.0
    samples: int = 100
    neighbourhood: int = 1
    weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    normalisation: Normalisation = "bounds"
    min_points: int = 5
    max_points: int = 16
    z_floor: float | None = None
    z_ceiling: float | None = None
    margin: float = 0.0
    stop_turns: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"CostSettings.{name}={getattr(self, name)!r}: {why}")

        for name in ("d_min", "d_max", "min_angle_deg", "margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad(name, "must be a finite number")
        if self.d_min <= 0:
            raise bad("d_min", "must be > 0")
        if self.d_max <= self.d_min:
            raise bad("d_max", f"must be > d_min={self.d_min!r}")
        if self.margin < 0 or self.d_min + self.margin >= self.d_max - self.margin:
            raise bad("margin", f"must be >= 0 and leave a band: d_min + margin < d_max - margin "
                                f"(d_min={self.d_min}, d_max={self.d_max})")
        if not 0 < self.min_angle_deg < 180:
            raise bad("min_angle_deg", "must lie in (0, 180) degrees")
        for name in ("samples", "neighbourhood", "min_points", "max_points"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise bad(name, "must be an integer")
        if self.samples < 3:
            raise bad("samples", "must be >= 3 (the angle term needs three samples)")
        if self.neighbourhood < 0:
            raise bad("neighbourhood", "must be >= 0")
        if self.min_points < spline.DEGREE + 1:
            raise bad("min_points", "must be >= 4 (degree + 1 of a cubic B-spline)")
        if self.max_points < self.min_points:
            raise bad("max_points", f"must be >= min_points={self.min_points!r}")
        try:
            w = tuple(float(x) for x in self.weights)
        except TypeError as e:
            raise bad("weights", "must be four numbers") from e
        if len(w) != 4 or not all(math.isfinite(x) and x >= 0 for x in w):
            raise bad("weights", "must be four finite numbers >= 0 (f1, f2, f3, f4)")
        object.__setattr__(self, "weights", w)
        if not isinstance(self.stop_turns, bool):
            raise bad("stop_turns", "must be True or False")
        if self.normalisation not in NORMALISATIONS:
            raise bad("normalisation", f"must be one of {NORMALISATIONS}")
        for name in ("z_floor", "z_ceiling"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise bad(name, "must be None or a finite number")
        if (
            self.z_floor is not None
            and self.z_ceiling is not None
            and self.z_ceiling <= self.z_floor
        ):
            raise bad("z_ceiling", f"must be > z_floor={self.z_floor!r}")
        # Normalise numeric types so equal settings hash equal.
        for name in ("samples", "neighbourhood", "min_points", "max_points"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("d_min", "d_max", "min_angle_deg", "margin"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def replace(self, **changes) -> CostSettings:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Costs of a population of N paths (all arrays lead with N).

    Attributes:
      f1, f21, f22, f2, f3, f4: ``(N,)`` raw terms (f1 a count, f4 a length).
      normalised: ``(N, 4)`` the normalised f1, f2, f3, f4.
      cost: ``(N,)`` ``sum_i w_i * normalised_i``; the paper's fitness is ``1 / cost``.
      feasible: ``(N,)`` bool, f1 = f2 = f3 = 0.
      sample_cost: ``(N, S)`` per-sample hard-constraint cost (bounds-normalised, weighted,
        length excluded), from which the mutations' segment costs are summed.
      planes: ``(3, N, S)`` the curve samples, coordinate-major (the cost's own layout;
        :attr:`curve` is the point-major view).
    """

    f1: jax.Array
    f21: jax.Array
    f22: jax.Array
    f2: jax.Array
    f3: jax.Array
    f4: jax.Array
    normalised: jax.Array
    cost: jax.Array
    feasible: jax.Array
    sample_cost: jax.Array
    planes: jax.Array

    @property
    def curve(self) -> jax.Array:
        """``(N, S, 3)`` the curve samples (leading batch axes kept)."""
        return jnp.moveaxis(self.planes, -3, -1)

    def terms(self) -> jax.Array:
        """``(N, 4)`` raw f1, f2, f3, f4."""
        return jnp.stack([self.f1, self.f2, self.f3, self.f4], axis=-1)


def _height_range(terrain: Terrain) -> tuple[jax.Array, jax.Array]:
    """The lowest and highest terrain heights (scalars), in one reduce."""
    h = terrain.heights.ravel()
    return reduce_together((h, h), ("min", "max"), axis=0)


def box(terrain: Terrain, settings: CostSettings) -> tuple[jax.Array, jax.Array]:
    """``(lower, upper)`` corners ``(3,)`` of the flight box (traceable)."""
    ny, nx = terrain.heights.shape
    h_min, h_max = _height_range(terrain)
    z_lo = h_min if settings.z_floor is None else jnp.float32(settings.z_floor)
    z_hi = h_max + 2.0 * settings.d_max if settings.z_ceiling is None else jnp.float32(
        settings.z_ceiling)
    lo = jnp.stack([terrain.origin[0], terrain.origin[1], z_lo])
    hi = jnp.stack(
        [
            terrain.origin[0] + (nx - 1) * terrain.spacing[0],
            terrain.origin[1] + (ny - 1) * terrain.spacing[1],
            z_hi,
        ]
    )
    return lo.astype(jnp.float32), hi.astype(jnp.float32)


def check_population(points, counts, settings: CostSettings) -> None:
    """Host-side checks of a padded population, before any compiled work.

    Shapes are always checked; values only when they are concrete (not traced).
    """
    shape = np.shape(points)
    n_max = settings.max_points
    if len(shape) != 3 or shape[1:] != (n_max, 3):
        raise ValueError(
            f"points must have shape (N, max_points={n_max}, 3), got {tuple(shape)}"
        )
    if np.shape(counts) != (shape[0],):
        raise ValueError(f"counts must have shape (N,) = ({shape[0]},), got {np.shape(counts)}")
    if shape[0] < 1:
        raise ValueError("the population is empty (N = 0)")
    if isinstance(counts, jax.core.Tracer) or isinstance(points, jax.core.Tracer):
        return
    c = np.asarray(counts)
    if not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"counts must be integers, got dtype {c.dtype}")
    if c.min() < settings.min_points or c.max() > n_max:
        out = (c < settings.min_points) | (c > n_max)
        i = int(np.argmax(out))
        raise ValueError(
            f"counts[{i}]={int(c[i])} outside [min_points={settings.min_points}, "
            f"max_points={n_max}]"
        )
    p = np.asarray(points)
    # Fast path: a NaN or inf anywhere makes the sum non-finite, so a finite sum clears every
    # value; only a non-finite one (or an overflow) needs the masked check (padding may hold
    # anything).
    if np.isfinite(p.sum()):
        return
    valid = np.arange(n_max)[None, :] < c[:, None]
    bad = valid & ~np.isfinite(p).all(axis=-1)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        raise ValueError(f"points[{i}, {k}] = {p[i, k]} is not finite")


def sample_curve(points, counts, settings: CostSettings) -> jax.Array:
    """Curve samples ``(N, samples, 3)`` (float32) of a padded population.

    Args:
      points: ``(N, max_points, 3)`` control points; rows ``>= counts`` are ignored.
      counts: ``(N,)`` control-point counts in ``[min_points, max_points]``.
      settings: supplies ``samples``, ``min_points`` and ``max_points``.

    Example:
      >>> s = CostSettings(samples=8, min_points=4, max_points=4)
      >>> sample_curve(np.zeros((1, 4, 3)), np.array([4]), s).shape
      (1, 8, 3)
    """
    check_population(points, counts, settings)
    return _sample_curve(jnp.asarray(points, jnp.float32), jnp.asarray(counts, jnp.int32),
                         settings)


@jit(static_argnames="settings")
def _sample_curve(points: jax.Array, counts: jax.Array, settings: CostSettings) -> jax.Array:
    return spline.curve(points, counts, settings.min_points, settings.max_points,
                        settings.samples)


def _angle_penalty(
    c: jax.Array, scale2: jax.Array, min_angle: float, stop_turns: bool
) -> jax.Array:
    """``max(0, (Θ - θ_s) / Θ)`` at the interior samples, zero at both ends: ``(N, S)``.

    ``c`` is the curve's ``(3, N, S)`` coordinate planes and ``scale2`` ``(N, 1)`` the
    squared extent of each path's control points. A step no longer than ``1e-5`` of that
    extent counts as zero length: in float32 "coincident" samples differ by rounding noise,
    whose angles mean nothing. SPEC's rule (``stop_turns=False``) gives a sample next to a
    zero-length step θ = π. With ``stop_turns=True`` a run of coincident samples is one stop,
    and its first sample gets the angle between the direction arriving at the stop and the
    direction leaving it, so repeated control points cannot hide a sharp turn.
    """
    def steps(c):
        x, y, z = c[0], c[1], c[2]  # sliced inside each branch: no copies as operands
        vx, vy, vz = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1], z[:, 1:] - z[:, :-1]
        vv = vx * vx + vy * vy + vz * vz  # (N, S - 1) squared step lengths
        return vx, vy, vz, vv, vv > 1e-10 * scale2  # moving: |step| > 1e-5 * extent

    def penalty(vx, vy, vz, vv, bx, by, bz, bb, degenerate):
        dot = -(vx[:, :-1] * bx + vy[:, :-1] * by + vz[:, :-1] * bz)
        cos = dot * jax.lax.rsqrt(jnp.where(degenerate, 1.0, vv[:, :-1] * bb))
        theta = jnp.where(degenerate, jnp.pi, arccos(cos))
        pen = jnp.maximum(0.0, (min_angle - theta) / min_angle)
        zero = jnp.zeros_like(pen[:, :1])
        return jnp.concatenate([zero, pen, zero], axis=1)

    # Each rule computes the whole penalty from the planes: a branch's outputs are
    # materialised, so returning the steps from it would copy four (N, S - 2) arrays.
    def straight(c):  # leaving step: the next one
        vx, vy, vz, vv, moving = steps(c)
        return penalty(vx, vy, vz, vv, vx[:, 1:], vy[:, 1:], vz[:, 1:], vv[:, 1:],
                       ~moving[:, :-1] | ~moving[:, 1:])

    def through_stops(c):  # leaving step: the next moving one
        vx, vy, vz, vv, moving = steps(c)
        idx = jnp.arange(vv.shape[1])
        big = vv.shape[1]
        nxt = jax.lax.cummin(jnp.where(moving, idx, big), axis=1, reverse=True)[:, 1:]
        stopped = nxt != idx[None, 1:]
        far = jnp.minimum(nxt, big - 1)
        bx, by, bz = (jnp.where(stopped, jnp.take_along_axis(v, far, axis=1), v[:, 1:])
                      for v in (vx, vy, vz))
        return penalty(vx, vy, vz, vv, bx, by, bz, bx * bx + by * by + bz * bz,
                       ~moving[:, :-1] | (nxt >= big))

    if not stop_turns:
        return straight(c)
    # Both rules agree when nothing stops, the common case: skip the gathers then.
    return jax.lax.cond(jnp.all(steps(c)[4]), straight, through_stops, c)


def arccos(x: jax.Array) -> jax.Array:
    """``arccos`` by Abramowitz & Stegun 4.4.46 (|error| <= 2e-8 rad, float32-exact here).

    ``jnp.arccos`` lowers to a slow sequence on XLA CPU; this is a few fused multiply-adds.
    """
    ax = jnp.minimum(jnp.abs(x), 1.0)
    poly = jnp.float32(-0.0012624911)
    for coef in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874,
                 -0.2145988016, 1.5707963050):
        poly = poly * ax + coef
    r = jnp.sqrt(1.0 - ax) * poly
    return jnp.where(x < 0, jnp.pi - r, r)


TABLE_ELEMENTS = 2**18
"""Largest neighbour table (terrain cells x (2r + 1)^2 heights) that the large-batch cost
builds (:func:`_ground`), every call; above it, each neighbour is gathered on its own. The
table pays when a call has more samples than it has entries: the paper's 128 x 128 terrains
at r = 1 (147k entries) at N = 4096, S = 100 (410k samples) run 10-15% faster, and one path
takes 0.2 ms longer; 512 x 512 (2.4M) would halve N = 4096's throughput."""


def _ground(terrain: Terrain, x: jax.Array, y: jax.Array, d_min: float, r: int,
            table: bool):
    """Bilinear ground height under ``(x, y)`` and the f21 penalty of points at ``z``.

    Returns ``(h, clearance)`` where ``clearance(z)`` is
    ``max_k max(0, (d_min - |c - t_k|) / d_min)`` over the grid points ``t_k`` within ``r``
    cells (Chebyshev, clipped to the grid) of the grid point nearest ``(x, y)``, computed as
    one square root of the smallest squared distance.

    ``table``: read a sample's ``(2r + 1)^2`` neighbour heights as one row of a table of
    every grid point's neighbours, built here when it has at most :data:`TABLE_ELEMENTS`
    entries, instead of one gather each. On large batches that is faster (N = 4096,
    S = 100, 128 x 128: the cost's kernel about 10%); for a handful of paths (the GA's
    children) the table costs more than it saves. The two ways round the squared distances
    differently in the last bit.
    """
    h = terrain.heights
    ny, nx = h.shape
    fx, fy = grid_coords(terrain, x, y)
    ground = bilinear(terrain, fx, fy)
    cx = jnp.round(fx).astype(jnp.int32)
    cy = jnp.round(fy).astype(jnp.int32)
    offsets = [(a, b) for a in range(-r, r + 1) for b in range(-r, r + 1)]

    def penalty(best: jax.Array) -> jax.Array:
        return jnp.maximum(0.0, (d_min - jnp.sqrt(best)) / d_min)

    if table and ny * nx * len(offsets) <= TABLE_ELEMENTS:
        edged = jnp.pad(h, r, mode="edge")  # a neighbour off the grid: its nearest edge
        near = jnp.stack([edged[r + a:r + a + ny, r + b:r + b + nx] for a, b in offsets],
                         axis=-1).reshape(ny * nx, len(offsets))
        a_off, b_off = (np.asarray(v, np.int32) for v in zip(*offsets, strict=True))

        def clearance(z: jax.Array) -> jax.Array:
            heights = jnp.take(near, cy * nx + cx, axis=0, mode="clip")  # (..., K)
            jy = jnp.clip(cy[..., None] + a_off, 0, ny - 1)
            jx = jnp.clip(cx[..., None] + b_off, 0, nx - 1)
            dy2 = (y[..., None] - (terrain.origin[1] + jy * terrain.spacing[1])) ** 2
            dx2 = (x[..., None] - (terrain.origin[0] + jx * terrain.spacing[0])) ** 2
            return penalty(jnp.min(dx2 + dy2 + (z[..., None] - heights) ** 2, axis=-1))

        return ground, clearance

    flat = h.reshape(-1)

    def clearance(z: jax.Array) -> jax.Array:
        best = None
        for a in range(-r, r + 1):  # (2r + 1)^2 neighbours, unrolled: r is static
            jy = jnp.clip(cy + a, 0, ny - 1)
            dy2 = (y - (terrain.origin[1] + jy * terrain.spacing[1])) ** 2
            for b in range(-r, r + 1):
                jx = jnp.clip(cx + b, 0, nx - 1)
                dx2 = (x - (terrain.origin[0] + jx * terrain.spacing[0])) ** 2
                d2 = dx2 + dy2 + (z - jnp.take(flat, jy * nx + jx, mode="clip")) ** 2
                best = d2 if best is None else jnp.minimum(best, d2)
        return penalty(best)

    return ground, clearance


def _raw(terrain: Terrain, points: jax.Array, counts: jax.Array, s: CostSettings,
         table: bool):
    """Per-sample penalties and the raw per-path terms (traceable; ``table``: see
    :func:`_ground`)."""
    c = jax.lax.optimization_barrier(
        spline.curve_xyz(points, counts, s.min_points, s.max_points, s.samples))
    x, y, z = c[0], c[1], c[2]
    d_min, d_max = s.d_min + s.margin, s.d_max - s.margin
    ground, clearance = _ground(terrain, x, y, d_min, s.neighbourhood, table)
    d = z - ground
    p1 = (d <= 0).astype(jnp.float32)
    p21 = clearance(z)
    p22 = jnp.maximum(0.0, (d - d_max) / d_max)
    valid = (jnp.arange(s.max_points) < counts[:, None])[..., None]
    scale2 = jnp.max(jnp.sum(jnp.where(valid, points - points[:, :1], 0.0) ** 2, axis=-1),
                     axis=1, keepdims=True)
    p3 = _angle_penalty(c, scale2, math.radians(s.min_angle_deg), s.stop_turns)
    dx, dy, dz = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1], z[:, 1:] - z[:, :-1]
    step = jnp.sqrt(dx * dx + dy * dy + dz * dz)  # (N, S - 1): f4 is their sum
    return c, p1, p21, p22, p3, step


def _bounds(terrain: Terrain, points: jax.Array, counts: jax.Array, s: CostSettings):
    """Largest possible values of f1, f2, f3 (scalars) and ``(L0, L_max)`` per path."""
    lo, hi = box(terrain, s)
    S = s.samples
    b1 = jnp.float32(S)
    d_max = s.d_max - s.margin  # the box uses the true d_max; the f22 bound the narrowed one
    b2 = S * (1.0 + jnp.maximum(0.0, (hi[2] - _height_range(terrain)[0] - d_max) / d_max))
    b3 = jnp.float32(S - 2)
    src = points[:, 0]
    dst = jnp.take_along_axis(points, (counts - 1)[:, None, None], axis=1)[:, 0]
    l0 = jnp.linalg.norm(dst - src, axis=-1)
    l_max = (s.max_points - 1) * jnp.linalg.norm(hi - lo)
    return b1, b2, b3, l0, l_max


def normalise(terms: jax.Array, bounds, settings: CostSettings) -> jax.Array:
    """Normalise raw ``(N, 4)`` terms f1, f2, f3, f4 as ``settings.normalisation`` says."""
    if settings.normalisation == "population":
        # Along rows: XLA:CPU emits a column reduction as several times the code (compile).
        lo, top = reduce_together((terms.T, terms.T), ("min", "max"), axis=1)
        span = top - lo
        return jnp.where(span > 0, (terms - lo) / jnp.where(span > 0, span, 1.0), 0.0)
    b1, b2, b3, l0, l_max = bounds
    f4 = jnp.clip((terms[:, 3] - l0) / (l_max - l0), 0.0, 1.0)
    return jnp.stack([terms[:, 0] / b1, terms[:, 1] / b2, terms[:, 2] / b3, f4], axis=-1)


def evaluate_population(
    terrain: Terrain, points: jax.Array, counts: jax.Array, settings: CostSettings,
    *, few_kernels: bool = False,
) -> Evaluation:
    """:func:`evaluate` without validation or ``jit``, for use inside traced code.

    ``few_kernels``: sum the per-sample terms in one variadic reduce
    (:func:`jaxpath.compiler.reduce_together`) and gather the clearance's neighbours one
    by one, as the GA does for its handful of children a generation; the default sums each
    term separately and reads the neighbours from a table (:func:`_ground`), faster on
    large batches. The two modes round differently in the last bits; in either, a path's
    terms do not depend on the batch it is scored in.
    """
    s = settings
    chex.assert_shape(points, (None, s.max_points, 3))
    chex.assert_shape(counts, (points.shape[0],))
    c, p1, p21, p22, p3, step = _raw(terrain, points, counts, s, table=not few_kernels)
    # Materialise the per-sample penalties once: left to itself XLA fuses them into each of
    # their consumers (sums, sample cost) and recomputes the gathers for each.
    p1, p21, p22, p3 = jax.lax.optimization_barrier((p1, p21, p22, p3))
    if few_kernels:
        f1, f21, f22, f3, f4 = reduce_together(
            (p1, p21, p22, p3, jnp.pad(step, ((0, 0), (0, 1)))), ("sum",) * 5, axis=1)
    else:
        f1, f21, f22, f3, f4 = (jnp.sum(p, axis=1) for p in (p1, p21, p22, p3, step))
    f2 = f21 + f22
    terms = jnp.stack([f1, f2, f3, f4], axis=-1)
    bounds = _bounds(terrain, points, counts, s)
    normalised = normalise(terms, bounds, s)
    w = jnp.asarray(s.weights, jnp.float32)
    b1, b2, b3 = bounds[:3]
    sample_cost = w[0] * p1 / b1 + w[1] * (p21 + p22) / b2 + w[2] * p3 / b3
    return Evaluation(
        f1=f1,
        f21=f21,
        f22=f22,
        f2=f2,
        f3=f3,
        f4=f4,
        normalised=normalised,
        cost=jnp.sum(normalised * w, axis=-1),  # not a dot: batched dots round differently
        feasible=(f1 == 0) & (f2 == 0) & (f3 == 0),
        sample_cost=sample_cost,
        planes=c,
    )


_evaluate = jit(evaluate_population, static_argnames="settings")


def evaluate(terrain: Terrain, points, counts, settings: CostSettings) -> Evaluation:
    """Score a padded population of paths in one compiled call.

    Args:
      terrain: the :class:`~jaxpath.terrain.Terrain`.
      points: ``(N, max_points, 3)`` control points (world units); row 0 the source, row
        ``counts - 1`` the destination, later rows padding (never read).
      counts: ``(N,)`` int control-point counts in ``[min_points, max_points]``.
      settings: :class:`CostSettings` (static: one compile per settings and shapes).
    Returns:
      :class:`Evaluation` with ``(N,)`` raw terms, ``cost`` and ``feasible``.

    NumPy inputs are copied to the device unless 64-byte aligned (as arrays that come from
    JAX are), which on the CPU costs about 8% at N = 4096; JAX arrays are used in place.

    Example:
      >>> t = Terrain.from_array(np.zeros((16, 16)))
      >>> s = CostSettings(min_points=4, max_points=4)
      >>> p = np.array([[[0, 0, 10], [5, 5, 10], [10, 10, 10], [15, 15, 10]]], float)
      >>> float(evaluate(t, p, np.array([4]), s).f1[0])
      0.0
    """
    check_population(points, counts, settings)
    return _evaluate(terrain, _typed(points, jnp.float32), _typed(counts, jnp.int32), settings)


def _typed(x, dtype) -> jax.Array | np.ndarray:
    """``x`` as ``dtype``: host arrays stay NumPy, for the compiled call to transfer in its
    C++ dispatch (faster than ``jnp.asarray`` first: 3-5% of a call at N = 4096)."""
    if isinstance(x, jax.Array):
        return x if x.dtype == dtype else x.astype(dtype)
    return np.asarray(x, dtype)


def segment_costs(sample_cost: jax.Array, counts: jax.Array, settings: CostSettings) -> jax.Array:
    """Per-segment hard-constraint cost ``(N, max_points - 1)`` (0 for absent segments).

    Segment ``j`` lies between control points ``j`` and ``j + 1`` and owns the samples between
    their Greville abscissae (:func:`jaxpath.spline.sample_segments`).
    """
    s = settings
    seg = jnp.asarray(spline.segment_table(s.min_points, s.max_points, s.samples))[
        counts - s.min_points
    ]  # (N, S)
    return segment_sums(sample_cost, seg, s.max_points - 1)


def segment_sums(sample_cost: jax.Array, segments: jax.Array, n_segments: int) -> jax.Array:
    """Sum ``sample_cost`` ``(..., S)`` per segment index ``segments`` ``(..., S)``:
    ``(..., n_segments)``."""
    owned = segments[..., None] == jnp.arange(n_segments)
    return jnp.sum(jnp.where(owned, sample_cost[..., None], 0.0), axis=-2)


def point_costs(segment_cost: jax.Array, counts: jax.Array) -> jax.Array:
    """Cost of each control point, the sum of its two segments: ``(N, max_points)``.

    Only interior points ``1 .. counts - 2`` get a cost; the ends and padding get ``-inf`` so
    an ``argmax`` picks an interior point.
    """
    n_max = segment_cost.shape[1] + 1
    pad = jnp.zeros_like(segment_cost[:, :1])
    left = jnp.concatenate([pad, segment_cost], axis=1)  # segment i - 1
    right = jnp.concatenate([segment_cost, pad], axis=1)  # segment i
    k = jnp.arange(n_max)
    interior = (k[None, :] >= 1) & (k[None, :] <= counts[:, None] - 2)
    return jnp.where(interior, left + right, -jnp.inf)
