"""Clamped uniform cubic B-spline paths stored as padded, fixed-capacity chromosomes.

A population is ``points[N, n_max, 3]`` (float32) with ``counts[N]`` (int32): row 0 is the
source, row ``counts - 1`` the destination, rows ``>= counts`` are padding and never read
(their basis weights are exactly zero). The basis of every count ``n`` in
``[n_min, n_max]`` is precomputed on the host once per ``(n_min, n_max, samples)``, so the
whole population's curves are one batched product.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "DEGREE",
    "basis_at",
    "basis_matrix",
    "basis_table",
    "curve",
    "derivative_matrix",
    "derivative_table_t",
    "derivatives_xyz",
    "greville",
    "knots",
    "refine",
    "refined_count",
    "segment_table",
]

DEGREE = 3


def knots(n: int) -> np.ndarray:
    """Clamped uniform cubic knot vector of ``n >= 4`` control points, shape ``(n + 4,)``.

    ``[0, 0, 0, 0, 1/(n-3), ..., (n-4)/(n-3), 1, 1, 1, 1]`` (float64).
    """
    if n < DEGREE + 1:
        raise ValueError(f"a cubic B-spline needs at least 4 control points, got n={n}")
    inner = np.arange(1, n - DEGREE, dtype=np.float64) / (n - DEGREE)
    return np.concatenate([np.zeros(DEGREE + 1), inner, np.ones(DEGREE + 1)])


def refined_count(n: int, capacity: int) -> int:
    """The most control points, at most ``capacity``, that represent every curve of ``n``
    exactly: ``3 + k (n - 3)`` for the largest whole ``k``, so that the finer uniform
    knots hold the coarser ones (``n`` itself where ``capacity < 2n - 3``)."""
    if not DEGREE + 1 <= n <= capacity:
        raise ValueError(f"n={n} must lie in [4, capacity={capacity}]")
    return DEGREE + (capacity - DEGREE) // (n - DEGREE) * (n - DEGREE)


def refine(points: np.ndarray, m: int) -> np.ndarray:
    """The same curve on ``m`` control points: ``(m, 3)`` float64 from ``points`` ``(n, 3)``,
    where ``m - 3`` is a multiple of ``n - 3`` (:func:`refined_count`; the knots of ``n``
    are then among those of ``m``, so the curve is unchanged, to rounding).

    The least-squares fit of the ``m``-point basis to the curve at ``4 m`` parameters:
    exact, since the curve lies in the finer spline space.

    Example:
      >>> p = np.array([[0.0, 0, 0], [1, 2, 0], [3, 2, 1], [4, 0, 1], [6, 1, 0]])
      >>> q = refine(p, 7)
      >>> bool(np.allclose(basis_matrix(7, 50) @ q, basis_matrix(5, 50) @ p))
      True
    """
    p = np.asarray(points, np.float64)
    n = p.shape[0]
    if m < n or (m - DEGREE) % (n - DEGREE):
        raise ValueError(f"m={m} must be n={n} plus a multiple of n - 3 = {n - DEGREE}")
    if m == n:
        return p.copy()
    u = parameters(4 * m)
    q = np.linalg.lstsq(basis_at(m, u), basis_at(n, u) @ p, rcond=None)[0]
    q[0], q[-1] = p[0], p[-1]  # the endpoints exactly
    return q


def parameters(samples: int) -> np.ndarray:
    """The ``samples`` evenly spaced curve parameters ``u_s = s / (samples - 1)`` (float64)."""
    return np.linspace(0.0, 1.0, samples)


def basis_matrix(n: int, samples: int) -> np.ndarray:
    """Basis values ``N_i(u_s)``, shape ``(samples, n)``, float64, by the Cox-de Boor recursion.

    Rows sum to one; row 0 is ``e_0`` and the last row ``e_{n-1}`` (the curve is clamped to
    the source and the destination).
    """
    return basis_at(n, parameters(samples))


def basis_at(n: int, u: np.ndarray) -> np.ndarray:
    """Basis values ``N_i(u)`` at given parameters ``u`` in ``[0, 1]``, shape ``(len(u), n)``
    float64 (:func:`basis_matrix` at its own evenly spaced parameters)."""
    return _basis_of_degree(knots(n), np.asarray(u, np.float64), DEGREE)


def greville(n: int) -> np.ndarray:
    """Greville abscissae ``xi_j = (t_{j+1} + t_{j+2} + t_{j+3}) / 3``, shape ``(n,)``."""
    t = knots(n)
    return (t[1 : n + 1] + t[2 : n + 2] + t[3 : n + 3]) / 3.0


def sample_segments(n: int, samples: int) -> np.ndarray:
    """Segment index of every sample, shape ``(samples,)`` int32, values in ``[0, n - 2]``.

    Segment ``j`` (between control points ``j`` and ``j + 1``) owns the samples with
    ``xi_j <= u_s < xi_{j+1}``; ``u = 1`` belongs to the last segment.
    """
    xi = greville(n)
    seg = np.searchsorted(xi, parameters(samples), side="right") - 1
    return np.clip(seg, 0, n - 2).astype(np.int32)


@functools.lru_cache(maxsize=64)
def basis_table(min_points: int, max_points: int, samples: int) -> np.ndarray:
    """Padded bases for every count, shape ``(max_points - min_points + 1, samples, max_points)``.

    ``table[n - min_points, :, :n]`` is :func:`basis_matrix` ``(n, samples)``, the rest zero.
    float32; read-only (cached).
    """
    out = np.zeros((max_points - min_points + 1, samples, max_points), dtype=np.float32)
    for n in range(min_points, max_points + 1):
        out[n - min_points, :, :n] = basis_matrix(n, samples)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def basis_table_t(min_points: int, max_points: int, samples: int) -> np.ndarray:
    """:func:`basis_table` with the last two axes swapped: ``(K, max_points, samples)``."""
    out = np.ascontiguousarray(np.swapaxes(basis_table(min_points, max_points, samples), 1, 2))
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def segment_table(min_points: int, max_points: int, samples: int) -> np.ndarray:
    """Sample-to-segment index for every count, shape ``(max_points - min_points + 1, samples)``."""
    out = np.stack([sample_segments(n, samples) for n in range(min_points, max_points + 1)])
    out.setflags(write=False)
    return out


def curve_xyz(
    points: jax.Array, counts: jax.Array, min_points: int, max_points: int, samples: int
) -> jax.Array:
    """Curve samples of a padded population, coordinate-major: ``(3, N, samples)`` float32.

    The cost works on the x, y and z planes separately (contiguous ``(N, S)`` arrays
    vectorise far better on the CPU than the interleaved ``(N, S, 3)`` layout).

    Each sample is its basis row times the control points, computed relative to the source
    so that coincident control points give exactly coincident samples in float32; the end
    samples are the source and destination exactly. Padding rows are masked to zero (and
    their basis weights are zero), so they never contribute.

    Args:
      points: ``(N, max_points, 3)`` control points.
      counts: ``(N,)`` int, each in ``[min_points, max_points]``.
    """
    # The basis is stored sample-minor, (n_max, S) per count: each coordinate is then a
    # 16-term sum of contiguous S-vectors that XLA fuses with the gather of the basis block
    # (a batched einsum runs as N small dots, 5x slower on the CPU).
    basis = jnp.asarray(basis_table_t(min_points, max_points, samples))[counts - min_points]
    s = jnp.arange(samples)[None, :]
    valid = jnp.arange(max_points) < counts[:, None]
    planes = []
    for d in range(3):  # per coordinate plane: contiguous (N, S) results
        p = points[..., d]  # (N, n_max); padding rows meet exact zeros in the basis
        src, dst = p[:, :1], jnp.take_along_axis(p, (counts - 1)[:, None], axis=1)
        rel = jnp.where(valid, p - src, 0.0)
        acc = jnp.sum(basis * rel[:, :, None], axis=1)
        # The clamped ends are exact: the relative form would round dst - src + src.
        planes.append(jnp.where(s == 0, src, jnp.where(s == samples - 1, dst, acc + src)))
    return jnp.stack(planes)


def curve(
    points: jax.Array, counts: jax.Array, min_points: int, max_points: int, samples: int
) -> jax.Array:
    """Curve samples of a padded population, ``(N, samples, 3)`` float32 (traceable; no
    validation); see :func:`curve_xyz`."""
    return jnp.moveaxis(curve_xyz(points, counts, min_points, max_points, samples), 0, -1)


def _basis_of_degree(t: np.ndarray, u: np.ndarray, degree: int) -> np.ndarray:
    """B-spline basis of ``degree`` on the cubic knots ``t`` at ``u``: ``(len(u), len(t) -
    degree - 1)`` float64 (Cox-de Boor, with the spans of :func:`basis_matrix`)."""
    n = len(t) - DEGREE - 1
    # The cubic's spans, so u = 1 lies on the last non-empty span (left limits there).
    span = np.clip(np.searchsorted(t, u, side="right") - 1, DEGREE, n - 1)
    b = np.zeros((len(u), n + DEGREE))
    b[np.arange(len(u)), span] = 1.0
    for k in range(1, degree + 1):
        nxt = np.zeros((len(u), n + DEGREE - k))
        for i in range(n + DEGREE - k):
            left, right = t[i + k] - t[i], t[i + k + 1] - t[i + 1]
            if left > 0:
                nxt[:, i] += (u - t[i]) / left * b[:, i]
            if right > 0:
                nxt[:, i] += (t[i + k + 1] - u) / right * b[:, i + 1]
        b = nxt
    return b


def derivative_matrix(n: int, samples: int, order: int) -> np.ndarray:
    """Basis derivatives ``d^order N_i / du^order (u_s)``, shape ``(samples, n)``, float64.

    ``order`` is 1 or 2; the derivative is with respect to the curve parameter ``u`` in
    ``[0, 1]`` (so ``c'(u) = D @ P`` has units of terrain units per unit ``u``). At ``u = 1``
    it is the left limit, as scipy's ``BSpline(...).derivative(order)`` evaluates it. Rows
    sum to zero (the basis sums to one everywhere).

    Example:
      >>> derivative_matrix(4, 3, 1)[0]  # a cubic Bezier: c'(0) = 3 (P_1 - P_0)
      array([-3.,  3.,  0.,  0.])
    """
    if order not in (1, 2):
        raise ValueError(f"derivative order must be 1 or 2, got order={order!r}")
    t = knots(n)
    d = _basis_of_degree(t, parameters(samples), DEGREE - order)
    # d^r N_{i,k} = k (d^{r-1} N_{i,k-1} / (t_{i+k} - t_i) - d^{r-1} N_{i+1,k-1} / (...)),
    # applied from degree 3 - order up to 3 (an empty span's term is zero).
    for k in range(DEGREE - order + 1, DEGREE + 1):
        nxt = np.zeros((samples, n + DEGREE - k))
        for i in range(n + DEGREE - k):
            left, right = t[i + k] - t[i], t[i + k + 1] - t[i + 1]
            if left > 0:
                nxt[:, i] += k / left * d[:, i]
            if right > 0:
                nxt[:, i] -= k / right * d[:, i + 1]
        d = nxt
    return d


@functools.lru_cache(maxsize=64)
def derivative_table_t(min_points: int, max_points: int, samples: int, order: int) -> np.ndarray:
    """Padded :func:`derivative_matrix` of every count, sample-minor like
    :func:`basis_table_t`: ``(max_points - min_points + 1, max_points, samples)`` float32.

    ``table[n - min_points, :n]`` is ``derivative_matrix(n, samples, order).T``, the padding
    rows zero. Read-only (cached).
    """
    out = np.zeros((max_points - min_points + 1, max_points, samples), dtype=np.float32)
    for n in range(min_points, max_points + 1):
        out[n - min_points, :n] = derivative_matrix(n, samples, order).T
    out.setflags(write=False)
    return out


def derivatives_xyz(
    points: jax.Array, counts: jax.Array, min_points: int, max_points: int, samples: int,
    order: int,
) -> jax.Array:
    """The curve's ``order``-th derivative in ``u`` at the samples, ``(3, N, samples)`` float32.

    Traceable, no validation; the layout of :func:`curve_xyz`. ``order`` is 1 (velocity
    ``c'``) or 2 (``c''``), terrain units per unit ``u`` (``u`` in ``[0, 1]``); as there,
    the control points are taken relative to the source (the rows sum to zero), so
    coincident control points give an exactly zero derivative.

    Args:
      points: ``(N, max_points, 3)`` control points.
      counts: ``(N,)`` int, each in ``[min_points, max_points]``.

    Example:
      >>> p = jnp.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]])
      >>> derivatives_xyz(p, jnp.array([4]), 4, 4, 3, 1)[0, 0]  # straight, even: c' = 3
      Array([3., 3., 3.], dtype=float32)
    """
    table = derivative_table_t(min_points, max_points, samples, order)
    basis = jnp.asarray(table)[counts - min_points]  # (N, max_points, S)
    valid = jnp.arange(max_points) < counts[:, None]
    planes = []
    for d in range(3):  # contiguous (N, S) planes, as in curve_xyz
        p = points[..., d]
        rel = jnp.where(valid, p - p[:, :1], 0.0)
        planes.append(jnp.sum(basis * rel[:, :, None], axis=1))
    return jnp.stack(planes)
