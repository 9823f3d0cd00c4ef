"""Polish: shorten planned paths by gradient descent on their control points, inside the band.

The GA finds a feasible path of the right shape (over a ridge or around it) but rarely the
shortest one. :func:`polish` takes B such paths and minimises, with Adam (optax) over the
interior control points, a smooth objective on a fine curve of S samples (4 a grid cell):

    length + weight * ds * sum_s [(v_s / band)**2 + sum_k fade_sk * (u_sk / band)**2]

    v_s  = max(0, lo - g_s) + max(0, g_s - hi)    the height above the ground out of band
    u_sk = max(0, lo - |c_s - t_k|)               too near the grid point t_k = (x, y, H)

with ``[lo, hi] = [d_min + margin, d_max - margin]``, ``band = d_max - d_min``, ``g_s =
z_s - h(x_s, y_s)`` over the bilinear terrain, ``length`` the sum of the sample steps and
``ds`` its mean. The second part is the clearance term's f21 (:mod:`jaxpath.costs.clearance`:
``d_min`` from the grid points within ``neighbourhood`` cells of the one nearest below),
which the dense re-check applies: ``fade`` weighs each grid point by how far inside that
neighbourhood it lies, so the objective does not jump as points come into view. With
``zones`` (a no-fly term's zones and buffer), the sum also holds ``(depth_s / band)**2``, each
sample's depth in the zones grown by ``buffer + margin``. With ``limits`` (the flight limits
:class:`~jaxpath.costs.limits.TurnRadius` and :class:`~jaxpath.costs.limits.Climb`), it also
holds, on L curve samples of their own (:func:`limit_sample_count`), ``(max(0, kappa_l r (1 +
m) - 1))**2`` for a turn radius ``r`` and ``(max(0, |gamma_l| - (1 - m) a) / a)**2`` for a
climb or descent limit ``a``, times ``weight * ds_L`` (``kappa`` and ``gamma`` from
:func:`jaxpath.costs.limits.curvature` and :func:`~jaxpath.costs.limits.flight_path_angle`,
``m`` = :data:`LIMIT_MARGIN`). The source
and the destination (rows 0 and ``counts - 1``) stay where they are, padding rows are
untouched, x and y stay over the terrain. All B paths run as one compiled program (their
objectives are independent, so one Adam over their sum is B separate Adams), the steps as
one ``lax.scan``; only the shapes, ``steps`` and ``neighbourhood`` compile, every number is
traced.

It returns, per path, the shortest iterate whose samples all lie inside the band narrowed
by half the margin, ``[d_min + margin / 2, d_max - margin / 2]``, keep ``buffer`` from the
zones, meet the flight limits narrowed by half their margin at the L samples, and keep as
far from the grid points the dense re-check's f21 sees from anywhere between two samples
(the input when no iterate is): a polished path is never longer than a sample-feasible
input. Samples
are not the curve: **the caller keeps a polished path only where it is certified**
(:func:`jaxpath.certify.certify`, with the cost's terms) **and passes the dense re-check**
(:func:`jaxpath.dense_check`: the f21 between the samples and the turning, resolution, limit
and zone constraints the objective does not see) **and is no longer than the original**
(:func:`curve_length`), unless the original is not safe. :func:`jaxpath.run` does this for
each run's best path when ``GASettings.polish_steps`` is set (the safe mode's 200), in two
passes at the margins :data:`PASSES_BAND`.

Example:
  >>> import jaxpath
  >>> t = jaxpath.Terrain.from_array(np.zeros((32, 32)))
  >>> p = np.array([[[2, 16, 15], [10, 24, 20], [20, 8, 10], [29, 16, 15]]], np.float32)
  >>> q, n = polish(t, p, np.array([4]), d_min=5.0, d_max=30.0)
  >>> bool(curve_length(q, n)[0] < curve_length(p, n)[0])
  True
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.backend import jit
from jaxpath.costs.limits import Climb, TurnRadius, curvature, flight_path_angle
from jaxpath.costs.zones import depth
from jaxpath.terrain import Terrain, grid_coords, height_at
from jaxpath.zones import ZoneArrays

__all__ = ["LIMIT_MARGIN", "LR_CELLS", "MARGIN_BAND", "PASSES_BAND", "SAMPLES_PER_CELL", "WEIGHT",
           "curve_length", "limit_sample_count", "polish", "polish_samples", "refined"]

SAMPLES_PER_CELL = 4
"""Default curve samples per grid cell of the longest control polygon (it bounds the
curve's length, so samples lie at most a quarter cell apart)."""
MIN_SAMPLES, SAMPLE_QUANTUM = 256, 256
"""The default sample count is at least ``MIN_SAMPLES``, rounded up to a multiple of
``SAMPLE_QUANTUM`` so that few distinct shapes compile."""
WEIGHT = 1e3
"""Default weight of the band penalty: a sample a whole band outside the narrowed band costs
``WEIGHT`` times its share of the length (on the bump of tests/test_polish.py, 1e3 leaves
the polished paths 0.4-0.8% longer than the reference, 1e4 0.7-1.0%)."""
LR_CELLS = 0.25
"""Default Adam learning rate, in grid cells (the smaller spacing)."""
MARGIN_BAND = 0.1
"""Default margin on each side, as a fraction of the band ``d_max - d_min``: ten times the
certificate's default tolerance, so that the accepted iterates (at least half the margin
inside) keep well clear of the band's edges where the GA's path is rough (with a
twentieth, 5, 7 and 4 of 8 polished paths on the Jacksboro missions were certified)."""
PASSES_BAND = (MARGIN_BAND, 0.03, 0.015)
"""The margins, as shares of the band, of the polish passes :func:`jaxpath.run` makes, each
from the path the last one kept (the GA's, on :func:`refined` control points, where none
was): the first keeps a wide margin,
the later ones bring the path nearer the band's edges once it is smooth (``python
scripts/quality.py --runs 40``, terrain 2: the safe mode's mean excess over the reference
+0.63% with the first pass alone, +0.04% after two, before the refinement and the seed; on
the hill terrain of seed 7, 16 runs, against the exact two-step lattice reference, +0.53%
after two, +0.31% after the third, +0.50% with two of 400 steps instead; the margin is
traced, so the later passes compile nothing)."""
LIMIT_MARGIN = 0.1
"""The flight limits' margin, a share of each limit: the penalty aims at a turn radius of
``(1 + LIMIT_MARGIN) r`` and angles within ``(1 - LIMIT_MARGIN) a``; an iterate counts where
its L samples keep half of it (the dense re-check, at more samples, sees the curve between
them)."""
LIMIT_SAMPLES_PER_SPAN, LIMIT_QUANTUM = 8, 64
"""The default limit sample count: :data:`LIMIT_SAMPLES_PER_SPAN` per B-spline span of the
capacity (``max_points - 3``), rounded up to a multiple of :data:`LIMIT_QUANTUM`."""
FADE = (-0.25, 0.25)
"""The penalty weighs a grid point 1 up to ``neighbourhood + 1/2 + FADE[0]`` cells
(Chebyshev) from a sample, falling linearly to 0 at ``neighbourhood + 1/2 + FADE[1]``."""


def _number(name: str, value, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}={value!r} must be a finite number")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name}={value!r} must be finite{' and > 0' if positive else ''}")
    return v


def _integer(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name}={value!r} must be an integer >= {minimum}")
    return int(value)


def _check_paths(points, counts) -> tuple[np.ndarray, np.ndarray]:
    """``(B, M, 3)`` finite float32 points and ``(B,)`` int32 counts in ``[4, M]``."""
    pts = np.asarray(points)
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[0] < 1 or pts.shape[1] < 4:
        raise ValueError(f"points must have shape (B >= 1, max_points >= 4, 3), got "
                         f"{pts.shape}")
    if not np.issubdtype(pts.dtype, np.number) or not np.isfinite(pts).all():
        raise ValueError("points must be finite numbers")
    cnt = np.asarray(counts)
    if cnt.shape != (pts.shape[0],) or not np.issubdtype(cnt.dtype, np.integer):
        raise ValueError(f"counts must be {pts.shape[0]} integers (shape ({pts.shape[0]},)), "
                         f"got {cnt.dtype} of shape {cnt.shape}")
    bad = (cnt < spline.DEGREE + 1) | (cnt > pts.shape[1])
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"counts[{i}]={int(cnt[i])} must lie in [4, max_points={pts.shape[1]}]")
    return pts.astype(np.float32), cnt.astype(np.int32)


def _check_terrain(terrain, paths: int) -> bool:
    """Whether ``terrain`` is a batch (one terrain per path)."""
    if not isinstance(terrain, Terrain):
        raise ValueError(f"terrain must be a jaxpath.Terrain, got {type(terrain).__name__}")
    ndim = np.ndim(terrain.heights)
    if ndim == 3 and np.shape(terrain.heights)[0] != paths:
        raise ValueError(f"a batch of {np.shape(terrain.heights)[0]} terrains needs as many "
                         f"paths, got {paths}")
    if ndim not in (2, 3):
        raise ValueError(f"terrain.heights must be (ny, nx) or (B, ny, nx), got "
                         f"{np.shape(terrain.heights)}")
    return ndim == 3


def _cell(terrain: Terrain) -> float:
    """The smallest grid spacing (of every terrain in a batch)."""
    return float(np.min(np.asarray(terrain.spacing)))


def _polygons(points: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``(B,)`` control-polygon lengths (each bounds its curve's length)."""
    legs = np.linalg.norm(np.diff(np.asarray(points, np.float64), axis=1), axis=-1)
    live = np.arange(legs.shape[1])[None, :] < (np.asarray(counts)[:, None] - 1)
    return (legs * live).sum(axis=1)


def polish_samples(terrain: Terrain, points, counts) -> int:
    """Default sample count: :data:`SAMPLES_PER_CELL` per grid cell of the longest control
    polygon, at least :data:`MIN_SAMPLES`, rounded up to a multiple of
    :data:`SAMPLE_QUANTUM`."""
    poly = float(_polygons(points, counts).max())
    need = max(MIN_SAMPLES, math.ceil(SAMPLES_PER_CELL * poly / _cell(terrain)) + 1)
    return int(math.ceil(need / SAMPLE_QUANTUM) * SAMPLE_QUANTUM)


def _planes(p: jax.Array, basis: jax.Array, valid: jax.Array) -> jax.Array:
    """``(3, B, S)`` curve samples of control points ``p`` ``(B, M, 3)`` with per-path bases
    ``(B, M, S)``, relative to the source (as :func:`jaxpath.spline.curve_xyz`)."""
    src = p[:, :1]
    rel = jnp.where(valid[..., None], p - src, 0.0)
    return jnp.einsum("bms,bmd->dbs", basis, rel) + jnp.moveaxis(src, -1, 0)


def _neighbours(terrain: Terrain, x: jax.Array, y: jax.Array, z: jax.Array, r: int,
                reach: jax.Array):
    """Each sample's distances to the grid points ``(x_k, y_k, H_k)`` around it and how much
    each counts: ``(distance, seen, fade)``, each ``(..., 2r + 2, 2r + 2)``.

    The clearance term's f21 (:mod:`jaxpath.costs.clearance`) keeps ``d_min`` from the grid
    points within ``r`` cells (Chebyshev) of the grid point nearest below a sample: those
    less than ``r + 1/2`` cells from the sample, a set that jumps where the sample crosses a
    cell's midline. The window holds every grid point less than ``r + 1`` cells away;
    ``seen`` marks those within ``r + 1/2 + reach`` cells (``reach`` broadcasting to ``x``:
    half the sample spacing, < 1/2), which hold the f21 sets of every point between two
    samples; ``fade`` (see :data:`FADE`) weighs them in the penalty, so that it does not
    jump as points come into view.
    """
    h = terrain.heights
    ny, nx = h.shape
    n = 2 * r + 2
    fx, fy = grid_coords(terrain, x, y)
    # The window's corner, moved inside the grid at its edges (it then still holds every
    # grid point less than r + 1 cells away).
    sx = jnp.clip(jnp.floor(fx).astype(jnp.int32) - r, 0, nx - n)
    sy = jnp.clip(jnp.floor(fy).astype(jnp.int32) - r, 0, ny - n)
    # One (n, n) slice per sample: a gather of contiguous rows, 4x faster on XLA:CPU than
    # gathering the n^2 heights one by one.
    win = jax.vmap(lambda a, b: jax.lax.dynamic_slice(h, (a, b), (n, n)))(
        sy.reshape(-1), sx.reshape(-1)).reshape(*x.shape, n, n)
    jx, jy = sx[..., None] + jnp.arange(n), sy[..., None] + jnp.arange(n)  # (..., n)
    dx2 = (x[..., None] - (terrain.origin[0] + jx * terrain.spacing[0])) ** 2
    dy2 = (y[..., None] - (terrain.origin[1] + jy * terrain.spacing[1])) ** 2
    d2 = dy2[..., :, None] + dx2[..., None, :] + (z[..., None, None] - win) ** 2
    cheb = jnp.maximum(jnp.abs(jy - fy[..., None])[..., :, None],
                       jnp.abs(jx - fx[..., None])[..., None, :])
    fade = jnp.clip((r + 0.5 + FADE[1] - cheb) / (FADE[1] - FADE[0]), 0.0, 1.0)
    return jnp.sqrt(d2 + 1e-12), cheb <= (r + 0.5 + reach)[..., None, None], fade


def _clearances(terrain: Terrain, c: jax.Array, r: int, reach: jax.Array, batched: bool):
    """``(height above the bilinear ground (B, S), (distance, seen, fade) (B, S, n, n))`` of
    the samples ``c`` ``(3, B, S)`` (see :func:`_neighbours`; ``reach`` ``(B,)``)."""
    def one(t, x, y, z, reach):
        return z - height_at(t, x, y), _neighbours(t, x, y, z, r, reach)

    if batched:  # path i on terrain i
        return jax.vmap(one)(terrain, c[0], c[1], c[2], reach)
    return one(terrain, c[0], c[1], c[2], reach[:, None])


def _extent(terrain: Terrain, batched: bool) -> tuple[jax.Array, jax.Array]:
    """``(lo, hi)`` ``(B or 1, 1, 2)``: the grid's x-y extent, where control points stay."""
    shape = jnp.asarray(terrain.heights.shape[-1:-3:-1], jnp.float32)  # (nx, ny)
    lo = terrain.origin
    hi = terrain.origin + (shape - 1.0) * terrain.spacing
    if not batched:
        lo, hi = lo[None], hi[None]
    return lo[:, None, :], hi[:, None, :]


@functools.partial(jit, static_argnames=("steps", "neighbourhood", "batched",
                                                "limit_samples"))
def _polish(terrain, points, counts, table, reach, d_min, d_max, margin, learning_rate,
            weight, z_limits, zones, zone_buffers, radii, climbs, *, steps: int,
            neighbourhood: int, batched: bool, limit_samples: int):
    """The compiled polish of :func:`polish` (validated inputs; ``table`` the padded bases
    ``(K, M, S)``, ``reach`` ``(B,)`` half the sample spacing in cells, ``z_limits`` ``(2,)``,
    ``zones`` a tuple of :class:`~jaxpath.zones.ZoneArrays` with ``zone_buffers`` ``(Z,)``,
    ``radii`` ``(R,)`` minimum turn radii, ``climbs`` ``(C, 2)`` (climb, descent) limits in
    radians, on ``limit_samples`` samples)."""
    b, m, _ = points.shape
    samples = table.shape[-1]
    basis = table[counts - (spline.DEGREE + 1)]  # (B, M, S)
    rows = jnp.arange(m)[None, :]
    valid = rows < counts[:, None]
    free = ((rows > 0) & (rows < counts[:, None] - 1))[..., None]  # interior rows move
    lo, hi, band = d_min + margin, d_max - margin, d_max - d_min
    tiny = (1e-6 * jnp.min(terrain.spacing)) ** 2  # keeps the length smooth at a stop

    def objective(p):
        c = _planes(p, basis, valid)
        d = jnp.diff(c, axis=-1)
        length = jnp.sum(jnp.sqrt(jnp.sum(d * d, axis=0) + tiny), axis=-1)  # (B,)
        g, (dist, seen, fade) = _clearances(terrain, c, neighbourhood, reach, batched)
        v = jnp.maximum(lo - g, 0.0) + jnp.maximum(g - hi, 0.0)  # (B, S)
        u = jnp.maximum(lo - dist, 0.0)  # (B, S, n, n) each grid point's, faded in
        ds = jax.lax.stop_gradient(length) / (samples - 1)  # the penalty is a line integral
        square = (jnp.sum(jnp.square(v / band), axis=-1)
                  + jnp.sum(fade * jnp.square(u / band), axis=(-3, -2, -1)))
        clear = jnp.ones(g.shape, bool)
        limit = 0.0
        if radii.shape[0] or climbs.shape[0]:  # on their own L samples
            excess, over = _limit_excess(p, counts, radii, climbs, limit_samples)
            limit = jax.lax.stop_gradient(length) / (limit_samples - 1) * excess
            clear = clear & ~over[:, None]
        for k, zs in enumerate(zones):  # each zone set grown by its buffer and the margin
            square = square + jnp.sum(jnp.square(
                depth(zs, c[0], c[1], c[2], zone_buffers[k] + margin) / band), axis=-1)
            clear = clear & (depth(zs, c[0], c[1], c[2], zone_buffers[k]) <= 0.0)
        penalty = weight * (ds * square + limit)
        near = jnp.min(jnp.where(seen, dist, jnp.inf), axis=(-2, -1))
        low = jnp.minimum(g, near)
        inside = jnp.all((low >= d_min + 0.5 * margin) & (g <= d_max - 0.5 * margin) & clear,
                         axis=-1)
        return jnp.sum(length + penalty), (length, inside)

    import optax  # 0.1-0.2 s of import, for polished runs only (as ga.py's annealing)

    schedule = optax.cosine_decay_schedule(learning_rate, steps)
    opt = optax.chain(optax.scale_by_adam(), optax.scale_by_schedule(lambda i: -schedule(i)))
    xy_lo, xy_hi = _extent(terrain, batched)
    grad = jax.value_and_grad(objective, has_aux=True)

    def keep_best(p, length, inside, best, best_len):
        better = inside & (length < best_len)
        return jnp.where(better[:, None, None], p, best), jnp.where(better, length, best_len)

    def step(carry, _):
        p, state, best, best_len = carry
        (_, (length, inside)), g = grad(p)
        best, best_len = keep_best(p, length, inside, best, best_len)
        update, state = opt.update(jnp.where(free, g, 0.0), state, p)
        # Control points inside the flight box keep the curve there (its convex hull).
        moved = jnp.concatenate([jnp.clip(p[..., :2] + update[..., :2], xy_lo, xy_hi),
                                 jnp.clip(p[..., 2:] + update[..., 2:], *z_limits)], axis=-1)
        p = jnp.where(free, moved, p)
        return (p, state, best, best_len), None

    start = (points, opt.init(points), points, jnp.full((b,), jnp.inf, jnp.float32))
    (p, _, best, best_len), _ = jax.lax.scan(step, start, None, length=steps)
    _, (length, inside) = objective(p)
    best, _ = keep_best(p, length, inside, best, best_len)
    return best


def _limit_angles(p: jax.Array, counts: jax.Array, samples: int):
    """``(kappa, gamma)`` ``(B, L)``: :func:`~jaxpath.costs.limits.curvature` and
    :func:`~jaxpath.costs.limits.flight_path_angle` of the padded paths ``p`` at ``samples``
    samples. Their gradient is not finite where they are not differentiable (``sqrt`` at 0:
    a straight stretch, ``|c' x c''| = 0``; a stop), where the penalty's hinges ask for none
    (0 times inf); those entries of the gradient are set to 0."""
    m = p.shape[1]

    def angles(q):
        return (curvature(q, counts, spline.DEGREE + 1, m, samples),
                flight_path_angle(q, counts, spline.DEGREE + 1, m, samples))

    @jax.custom_vjp
    def f(q):
        return angles(q)

    def fwd(q):
        return jax.vjp(angles, q)

    def bwd(vjp, ct):
        ct = jax.tree.map(lambda c: jnp.where(jnp.isfinite(c), c, 0.0), ct)
        (dq,) = vjp(ct)
        return (jnp.where(jnp.isfinite(dq), dq, 0.0),)

    f.defvjp(fwd, bwd)
    return f(p)


def _limit_excess(p: jax.Array, counts: jax.Array, radii: jax.Array, climbs: jax.Array,
                  samples: int) -> tuple[jax.Array, jax.Array]:
    """``(sum of the squared excesses (B,), over (B,) bool)`` of the flight limits (see the
    module docstring): the penalty aims :data:`LIMIT_MARGIN` inside them, ``over`` marks a
    path whose samples break them narrowed by half of it."""
    kappa, gamma = _limit_angles(p, counts, samples)  # (B, L)
    excess = jnp.zeros(p.shape[0], jnp.float32)
    over = jnp.zeros(p.shape[0], bool)
    if radii.shape[0]:  # kappa r <= 1 / (1 + m): a radius (1 + m) r; capped (a stop: inf)
        k = jnp.minimum(kappa[:, None, :] * radii[None, :, None], TURN_CAP)  # (B, R, L)
        excess += jnp.sum(jnp.square(jnp.maximum(0.0, k * (1 + LIMIT_MARGIN) - 1.0)),
                          axis=(1, 2))
        over |= jnp.any(k * (1 + 0.5 * LIMIT_MARGIN) > 1.0, axis=(1, 2))
    if climbs.shape[0]:  # -(1 - m) descent <= gamma <= (1 - m) climb
        up, down = climbs[None, :, 0, None], climbs[None, :, 1, None]  # (1, C, 1)
        g = gamma[:, None, :]
        excess += jnp.sum(jnp.square(jnp.maximum(0.0, g - (1 - LIMIT_MARGIN) * up) / up)
                          + jnp.square(jnp.maximum(0.0, -g - (1 - LIMIT_MARGIN) * down) / down),
                          axis=(1, 2))
        half = 1 - 0.5 * LIMIT_MARGIN
        over |= jnp.any((g > half * up) | (-g > half * down), axis=(1, 2))
    return excess, over


TURN_CAP = 10.0
"""``kappa * r`` is capped here in the penalty (as :class:`~jaxpath.costs.limits.TurnRadius`'s
``cap``): a stop's infinite curvature gives a finite penalty and no gradient."""


def limit_sample_count(max_points: int) -> int:
    """Default flight-limit sample count of paths of capacity ``max_points``: 8 a span,
    a multiple of 64 (see :data:`LIMIT_SAMPLES_PER_SPAN`)."""
    need = LIMIT_SAMPLES_PER_SPAN * (max_points - spline.DEGREE) + 1
    return int(math.ceil(need / LIMIT_QUANTUM) * LIMIT_QUANTUM)


def polish(terrain: Terrain, points, counts, *, d_min: float, d_max: float, steps: int = 200,
           learning_rate: float | None = None, samples: int | None = None,
           margin: float | None = None, weight: float | None = None, neighbourhood: int = 1,
           z_limits: tuple[float, float] | None = None,
           zones: Sequence[tuple[ZoneArrays, float]] = (),
           limits: Sequence[TurnRadius | Climb] = (),
           limit_samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shorten B padded paths inside the band ``[d_min, d_max]`` (see the module docstring).

    Args:
      terrain: a :class:`~jaxpath.terrain.Terrain`, or a batch of B same-shaped terrains
        (path i on terrain i).
      points: ``(B, max_points, 3)`` control points (terrain units); counts: ``(B,)`` in
        ``[4, max_points]``. Rows 0 and ``counts - 1`` stay fixed, padding rows untouched.
      d_min, d_max: the clearance band above the ground, ``0 < d_min < d_max``.
      steps: Adam steps (default 200; static: a new value compiles once).
      learning_rate: Adam's step, terrain units, cosine-decayed to 0 over the steps (default
        a quarter of the smaller grid spacing).
      samples: curve samples per path (static; default :func:`polish_samples`: 4 per cell of
        the longest control polygon, a multiple of 256).
      margin: how far inside the band the penalty starts on each side, terrain units
        (default :data:`MARGIN_BAND`: a tenth of ``d_max - d_min``), ``d_min + margin <
        d_max - margin``.
      weight: the band penalty's weight (default :data:`WEIGHT`), > 0.
      neighbourhood: the clearance term's f21 radius r in cells (default 1, as
        :class:`~jaxpath.CostSettings`; static): every sample also keeps ``d_min + margin``
        from the grid points within r cells, so the dense re-check's f21 passes.
      z_limits: ``(z_floor, z_ceiling)`` the control points' z stays in (the flight box's,
        :func:`jaxpath.mission.box`); default None: no limit but the band.
      zones: ``(packed zones, buffer)`` pairs (:func:`jaxpath.zones.pack`, metres >= 0; a
        :class:`~jaxpath.costs.zones.NoFly` term's ``zones`` and ``buffer``): the penalty
        adds each sample's depth in the zones grown by ``buffer + margin``, squared over the
        band, and an iterate counts only where every sample keeps ``buffer`` from them (the
        GA's constraint; the certificate then checks the whole curve). Traced: other zones of
        the same capacities compile nothing. Default none.
      limits: :class:`~jaxpath.costs.limits.TurnRadius` and
        :class:`~jaxpath.costs.limits.Climb` terms (their numbers; the weights are not
        used): the penalty adds their squared excess over the limits narrowed by
        :data:`LIMIT_MARGIN`, and an iterate counts only where its samples keep them
        narrowed by half of it. Traced: other radii and angles compile nothing. Default
        none.
      limit_samples: curve samples the limits are measured at (static; default
        :func:`limit_sample_count`: 8 a span of ``max_points``, a multiple of 64), >= 8.

    Returns:
      ``(points (B, max_points, 3) float32, counts (B,) int32)``: per path the shortest
      iterate whose samples lie in ``[d_min + margin / 2, d_max - margin / 2]`` and keep
      ``d_min + margin / 2`` from the grid points f21 sees from anywhere between them, else
      the input. Keep it only where it is certified, dense-feasible and no longer than a
      safe original (as :func:`jaxpath.run` does).

    Raises:
      ValueError: a bad argument (named), before any compiled work.
    """
    pts, cnt = _check_paths(points, counts)
    batched = _check_terrain(terrain, pts.shape[0])
    d_min, d_max, margin = _check_band(d_min, d_max, margin)
    steps = _integer("steps", steps, 1)
    lr = LR_CELLS * _cell(terrain) if learning_rate is None else _number(
        "learning_rate", learning_rate, positive=True)
    weight = WEIGHT if weight is None else _number("weight", weight, positive=True)
    neighbourhood = _integer("neighbourhood", neighbourhood, 0)
    if min(np.shape(terrain.heights)[-2:]) < 2 * neighbourhood + 2:
        raise ValueError(f"neighbourhood={neighbourhood} needs a grid of at least "
                         f"{2 * neighbourhood + 2} points a side, got "
                         f"{np.shape(terrain.heights)[-2:]}")
    z_lim = _check_z_limits(z_limits)
    zone_sets, zone_buffers = _check_zones(zones)
    radii, climbs = _check_limits(limits)
    n_limit = (limit_sample_count(pts.shape[1]) if limit_samples is None
               else _integer("limit_samples", limit_samples, 8))
    samples = (polish_samples(terrain, pts, cnt) if samples is None
               else _integer("samples", samples, 16))
    reach = _reach(terrain, pts, cnt, samples)
    table = spline.basis_table_t(spline.DEGREE + 1, pts.shape[1], samples)
    numbers = (np.float32(v) for v in (d_min, d_max, margin, lr, weight))
    out = _polish(terrain, jnp.asarray(pts), jnp.asarray(cnt), jnp.asarray(table),
                  jnp.asarray(reach), *numbers, jnp.asarray(z_lim), zone_sets,
                  jnp.asarray(zone_buffers), jnp.asarray(radii), jnp.asarray(climbs),
                  steps=steps, neighbourhood=neighbourhood, batched=batched,
                  limit_samples=n_limit)
    return np.asarray(out), cnt.copy()


def _check_band(d_min, d_max, margin) -> tuple[float, float, float]:
    """``(d_min, d_max, margin)`` as floats, the margin defaulted (:data:`MARGIN_BAND`)."""
    d_min = _number("d_min", d_min, positive=True)
    d_max = _number("d_max", d_max)
    if d_max <= d_min:
        raise ValueError(f"d_max={d_max!r} must be > d_min={d_min!r}")
    margin = MARGIN_BAND * (d_max - d_min) if margin is None else _number("margin", margin)
    if margin < 0 or d_min + margin >= d_max - margin:
        raise ValueError(f"margin={margin!r} must be >= 0 and leave a band: d_min + margin < "
                         f"d_max - margin (d_min={d_min}, d_max={d_max})")
    return d_min, d_max, margin


def _check_zones(zones) -> tuple[tuple[ZoneArrays, ...], np.ndarray]:
    """The zone sets and ``(Z,)`` float32 buffers of ``zones`` (``(ZoneArrays, buffer)``
    pairs)."""
    sets, buffers = [], []
    for i, pair in enumerate(zones):
        if not (isinstance(pair, tuple) and len(pair) == 2
                and isinstance(pair[0], ZoneArrays)):
            raise ValueError(f"zones[{i}]={pair!r} must be a (ZoneArrays, buffer) pair "
                             "(jaxpath.zones.pack)")
        buffer = _number(f"zones[{i}] buffer", pair[1])
        if buffer < 0:
            raise ValueError(f"zones[{i}] buffer={pair[1]!r} must be >= 0")
        sets.append(pair[0])
        buffers.append(buffer)
    return tuple(sets), np.asarray(buffers, np.float32)


def _check_limits(limits) -> tuple[np.ndarray, np.ndarray]:
    """``(radii (R,), climbs (C, 2))`` float32 of the flight-limit terms: each
    :class:`~jaxpath.costs.limits.TurnRadius`'s ``min_radius``, each
    :class:`~jaxpath.costs.limits.Climb`'s (climb, descent) in radians."""
    radii, climbs = [], []
    for i, t in enumerate(limits):
        if isinstance(t, TurnRadius):
            t.check()
            radii.append(float(t.min_radius))
        elif isinstance(t, Climb):
            t.check()
            down = t.max_climb_deg if t.max_descent_deg is None else t.max_descent_deg
            climbs.append((math.radians(float(t.max_climb_deg)), math.radians(float(down))))
        else:
            raise ValueError(f"limits[{i}]={t!r} must be a TurnRadius or a Climb "
                             "(jaxpath.costs.limits)")
    return (np.asarray(radii, np.float32).reshape(-1),
            np.asarray(climbs, np.float32).reshape(-1, 2))


def _check_z_limits(z_limits) -> np.ndarray:
    """``(2,)`` float32 ``(z_floor, z_ceiling)``; ``(-inf, inf)`` for None."""
    if z_limits is None:
        return np.array([-np.inf, np.inf], np.float32)
    try:
        z = np.array([_number(f"z_limits[{i}]", v) for i, v in enumerate(z_limits)],
                     np.float32)
    except TypeError:
        raise ValueError(f"z_limits={z_limits!r} must be two numbers or None") from None
    if z.shape != (2,) or not z[0] < z[1]:
        raise ValueError(f"z_limits={z_limits!r} must be (z_floor, z_ceiling), "
                         "z_floor < z_ceiling")
    return z


def _reach(terrain: Terrain, pts: np.ndarray, cnt: np.ndarray, samples: int) -> np.ndarray:
    """``(B,)`` float32 half the longest possible sample step, in cells: every point of a
    curve lies that close to one of its samples (traced, so it compiles nothing)."""
    cells = np.min(np.asarray(terrain.spacing, np.float64), axis=-1)
    poly = _polygons(pts, cnt) / cells
    reach = 0.5 * poly / (samples - 1)
    if reach.max() >= 0.5:  # the window of _neighbours would miss grid points f21 sees
        raise ValueError(f"samples={samples} are too few for these paths: at least "
                         f"{math.ceil(float(poly.max())) + 2}, one a grid cell of the longest "
                         "control polygon")
    return reach.astype(np.float32)


def refined(points, counts, capacity: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """B padded paths on the most control points that keep each curve exactly
    (:func:`jaxpath.spline.refined_count` within ``capacity``, default ``max_points``;
    :func:`jaxpath.spline.refine`), the rows they gain padded with copies of the last point
    (the others as given): the same curves, with more control points for :func:`polish` to
    move (terrain 2 of seed 7, 16 runs: polished paths on the GA's 7-9 points +0.33-0.50%
    over the reference, on 13-15 +0.17-0.32%).

    Returns ``(points (B, max_points, 3) float32, counts (B,) int32)``.
    """
    pts, cnt = np.asarray(points), np.asarray(counts)
    capacity = pts.shape[1] if capacity is None else int(capacity)
    out = np.array(pts, np.float32)
    m = np.array([spline.refined_count(int(n), capacity) for n in cnt], np.int32)
    for i in np.flatnonzero(m > cnt):
        out[i, :m[i]] = spline.refine(pts[i, :cnt[i]], int(m[i]))
        out[i, m[i]:] = pts[i, cnt[i] - 1]
    return out, m


def curve_length(points, counts, samples: int = 4096) -> np.ndarray:
    """``(B,)`` float64 lengths of the padded paths' curves, as the sum of ``samples`` (default
    4096) sample steps (host NumPy; a chord sum, so at most the true length)."""
    pts, cnt = _check_paths(points, counts)
    out = np.zeros(pts.shape[0])
    for n in np.unique(cnt):  # one basis per count
        rows = np.flatnonzero(cnt == n)
        c = np.einsum("sm,bmd->bsd", spline.basis_matrix(int(n), samples),
                      pts[rows, :n].astype(np.float64))
        out[rows] = np.linalg.norm(np.diff(c, axis=1), axis=-1).sum(axis=1)
    return out
