"""GA operators over one padded chromosome ``(points[n_max, 3], count)``; vmap them.

Every operator is pure, branch-free (``jnp.where`` on masks, gathers with clipped indices) and
never reads padding rows: rows ``>= count`` may hold anything finite. Row 0 is the source and
row ``count - 1`` the destination; neither is ever moved.

Randomness comes in as uniforms in [0, 1) drawn by the caller (:func:`jaxpath.ga.draws`, a
block of generations at a time): a PRNG call per operator would add its own random-bits
kernel to the compiled program and multiply the compile time.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxpath.costs.segments import point_costs, segment_sums
from jaxpath.terrain import Terrain, height_at

__all__ = [
    "OP_DELETE",
    "OP_INSERT",
    "OP_NONE",
    "OP_SMOOTH",
    "OP_UPDATE",
    "MUTATION_UNIFORMS",
    "band_z",
    "crossover",
    "delete_point",
    "insert_point",
    "tournament",
    "update_point",
    "worst_index",
]

OP_NONE, OP_UPDATE, OP_INSERT, OP_DELETE, OP_SMOOTH = 0, 1, 2, 3, 4


def tournament(u: jax.Array, cost: jax.Array, start: jax.Array | int = 0,
               size: int | None = None) -> jax.Array:
    """Tournament winners ``(num,)``: for each row of uniforms ``u`` ``(num, entrants)``,
    the lowest-cost of the entrants drawn uniformly (with replacement) from the population,
    or from its ``size`` individuals from ``start`` (``(num,)`` or one; an island's)."""
    n = cost.shape[0] if size is None else size
    entrants = jnp.reshape(start, (-1, 1)) + jnp.minimum((u * n).astype(jnp.int32), n - 1)
    return jnp.take_along_axis(entrants, jnp.argmin(cost[entrants], axis=1)[:, None], 1)[:, 0]


def _row(a: jax.Array, i: jax.Array) -> jax.Array:
    """``a[i]`` for a traced index in range (clamped like ``a[i]``; traces 3x faster)."""
    return jax.lax.dynamic_index_in_dim(a, i, keepdims=False)


def _shift_rows(points: jax.Array, src: jax.Array) -> jax.Array:
    """``points[clip(src)]`` row by row: the gather every length-changing operator uses."""
    return jnp.take(points, src, axis=0, mode="clip")


def crossover(
    u: jax.Array,
    a: jax.Array,
    na: jax.Array,
    b: jax.Array,
    nb: jax.Array,
    min_points: int,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """One-point crossover on variable lengths.

    Cuts ``a`` after its first ``i`` points and ``b`` after its first ``j``; the children are
    ``a[:i] + b[j:]`` and ``b[:j] + a[i:]``. ``(i, j)`` is uniform over the cuts with
    ``1 <= i <= na - 1``, ``1 <= j <= nb - 1`` that keep both counts in
    ``[min_points, n_max]`` (``i = j`` always qualifies), so the source stays first and the
    destination last.

    Returns:
      ``(child1, n1, child2, n2)``.
    """
    n_max = a.shape[0]
    cut = jnp.arange(n_max)
    i, j = cut[:, None], cut[None, :]
    n1 = i + nb - j
    n2 = j + na - i
    ok = (
        (i >= 1) & (i <= na - 1) & (j >= 1) & (j <= nb - 1)
        & (n1 >= min_points) & (n1 <= n_max) & (n2 >= min_points) & (n2 <= n_max)
    )
    flat = _pick(u, ok.ravel())
    ci, cj = flat // n_max, flat % n_max
    k = jnp.arange(n_max)
    child1 = jnp.where((k < ci)[:, None], a, _shift_rows(b, k - ci + cj))
    child2 = jnp.where((k < cj)[:, None], b, _shift_rows(a, k - cj + ci))
    return child1, ci + nb - cj, child2, cj + na - ci


def insert_point(
    points: jax.Array, count: jax.Array, segment: jax.Array, new: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Insert ``new`` ``(3,)`` between control points ``segment`` and ``segment + 1``.

    A no-op when the chromosome is full (``count == n_max``).
    """
    n_max = points.shape[0]
    k = jnp.arange(n_max)
    out = jnp.where((k <= segment)[:, None], points, _shift_rows(points, k - 1))
    out = jnp.where((k == segment + 1)[:, None], new[None, :], out)
    full = count >= n_max
    return jnp.where(full, points, out), jnp.where(full, count, count + 1)


def delete_point(
    points: jax.Array, count: jax.Array, index: jax.Array, min_points: int
) -> tuple[jax.Array, jax.Array]:
    """Remove interior control point ``index``; a no-op at ``count == min_points``."""
    k = jnp.arange(points.shape[0])
    out = jnp.where((k < index)[:, None], points, _shift_rows(points, k + 1))
    keep = (count <= min_points) | (index < 1) | (index > count - 2)
    return jnp.where(keep, points, out), jnp.where(keep, count, count - 1)


def update_point(points: jax.Array, index: jax.Array, new: jax.Array) -> jax.Array:
    """Replace control point ``index`` by ``new`` ``(3,)`` (callers pick an interior index)."""
    return points.at[index].set(new)


def band_z(
    u: jax.Array, terrain: Terrain, x: jax.Array, y: jax.Array, d_min: float, d_max: float
) -> jax.Array:
    """z uniform in the feasible band ``[h + d_min, h + d_max]`` above ``(x, y)``, from
    uniforms ``u`` of the shape of ``x``.

    The same distribution as the paper's re-draw-until-feasible, without the loop.
    """
    return height_at(terrain, x, y) + d_min + u * (d_max - d_min)


def _pick(u: jax.Array, allowed: jax.Array) -> jax.Array:
    """Uniform choice among the ``True`` entries of ``allowed`` by one uniform ``u``
    (inverse CDF; the first entry when none is allowed)."""
    cdf = jnp.cumsum(allowed.astype(jnp.int32))
    target = jnp.minimum((u * cdf[-1]).astype(jnp.int32), cdf[-1] - 1)
    return jnp.argmax(cdf > target)


def worst_index(u: jax.Array, cost: jax.Array) -> jax.Array:
    """``argmax`` of ``cost`` with ties broken uniformly at random by the uniform ``u``
    (``-inf`` never wins unless every entry is ``-inf``).

    Ties matter: a feasible path has all-zero segment costs, and a fixed tie-break would
    always pick the first point.
    """
    return _pick(u, cost >= jnp.max(cost))


#: worst point, worst segment, worst sample, 2 x ε, 2 x z; smoothing: point, pull, 3 x jitter
MUTATION_UNIFORMS = 12


def mutate(
    u: jax.Array,
    terrain: Terrain,
    points: jax.Array,
    count: jax.Array,
    sample_cost: jax.Array,
    curve: jax.Array,
    segments: jax.Array,
    op: jax.Array,
    *,
    step: jax.Array,
    noise: jax.Array,
    d_min: float,
    d_max: float,
    lower: jax.Array,
    upper: jax.Array,
    min_points: int,
) -> tuple[jax.Array, jax.Array]:
    """The paper's knowledge-based mutations, one chromosome, ``op`` chosen per call.

    Args:
      u: ``(MUTATION_UNIFORMS,)`` uniforms in [0, 1).
      sample_cost: ``(S,)`` hard-constraint cost per curve sample (length excluded).
      curve: ``(S, 3)`` the chromosome's curve samples.
      segments: ``(S,)`` segment index of each sample (for this ``count``).
      op: ``OP_NONE``, ``OP_UPDATE`` (eqs. 15-16 on the worst interior point), ``OP_INSERT``
        (a new point at the worst segment's worst sample), ``OP_DELETE`` (the worst
        interior point) or ``OP_SMOOTH`` (not in the paper: a uniformly chosen interior
        point pulled a uniform fraction of the way to its neighbours' midpoint, plus a
        jitter uniform in ``[-ε, ε]^3``; it shortens and fine-tunes feasible paths, whose
        segment costs are all zero and give the knowledge-based operators no direction).
      step, noise: ``k`` and ``ε`` of eqs. 15-16 (ε in world units; the offset is uniform
        in ``[-ε, ε]`` per axis).
      lower, upper: ``(3,)`` the flight box; new points are clipped into it.
    Returns:
      ``(points, count)``.
    """
    n_max = points.shape[0]
    u_pt, u_seg, u_smp, u_eps, u_z1, u_z2 = u[0], u[1], u[2], u[3:5], u[5], u[6]
    raw = segment_sums(sample_cost, segments, n_max - 1)
    seg_cost = jnp.where(jnp.arange(n_max - 1) <= count - 2, raw, -jnp.inf)
    worst_pt = worst_index(u_pt, point_costs(raw[None], count[None])[0])

    # Update (eqs. 15-16): move along the neighbours' difference plus noise, z in the band.
    delta = _row(points, worst_pt + 1)[:2] - _row(points, worst_pt - 1)[:2]
    eps = (2.0 * u_eps - 1.0) * noise
    xy = jnp.clip(_row(points, worst_pt)[:2] + step * delta + eps, lower[:2], upper[:2])
    z = jnp.clip(band_z(u_z1, terrain, xy[0], xy[1], d_min, d_max), lower[2], upper[2])
    updated = update_point(points, worst_pt, jnp.concatenate([xy, z[None]]))

    # Insertion at the worst segment's worst sample.
    worst_seg = worst_index(u_seg, seg_cost)
    in_seg = segments == worst_seg
    s_star = worst_index(u_smp, jnp.where(in_seg, sample_cost, -jnp.inf))
    sxy = jnp.clip(_row(curve, s_star)[:2], lower[:2], upper[:2])
    sz = jnp.clip(band_z(u_z2, terrain, sxy[0], sxy[1], d_min, d_max), lower[2], upper[2])
    inserted, n_ins = insert_point(points, count, worst_seg, jnp.concatenate([sxy, sz[None]]))

    deleted, n_del = delete_point(points, count, worst_pt, min_points)

    # Smoothing: pull a random interior point towards its neighbours' midpoint, jittered.
    i = 1 + jnp.minimum((u[7] * (count - 2)).astype(jnp.int32), count - 3)
    mid = 0.5 * (_row(points, i - 1) + _row(points, i + 1))
    jitter = (2.0 * u[9:12] - 1.0) * noise
    here = _row(points, i)
    smoothed = update_point(points, i, jnp.clip(here + u[8] * (mid - here) + jitter,
                                                lower, upper))

    cases = [op == OP_UPDATE, op == OP_INSERT, op == OP_DELETE, op == OP_SMOOTH]
    out = jnp.select(cases, [updated, inserted, deleted, smoothed], points)
    n = jnp.select(cases, [count, n_ins, n_del, count], count)
    return out, n
