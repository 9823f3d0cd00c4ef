"""Sweeping coverage as an objective cost term: the share of a target area no sample sees.

Per path, the penalty is the share of the area's live cells (:class:`jaxpath.sweep.Area`)
whose centre lies farther than ``footprint`` metres, horizontally, from every curve sample
(counting, when ``max_height`` is set, only samples at most that high above the ground):
0 when the path sees every cell, 1 when it sees none, which is also the bound. The host
reference is :func:`jaxpath.sweep.coverage` (``penalty = 1 - coverage``).

The distances are ``N x S x M`` (population, samples, area cells); the samples are taken
in blocks, as many as keep a block's ``N x block x M`` under :data:`BLOCK_FLOATS` floats
(16 MiB), with the nearest distance per path and cell, ``N x M`` floats, carried between
them (a loop whose trip count is static: no recompile for new numbers). The population of
64 paths at S = 160 over a 40 x 40-cell area (M = 1792) is five blocks of 36 samples.

The share is a step function of the control points (a cell is seen or not), which the GA
handles as it is: selection only compares costs. The term itself stays the exact share;
``target`` only says when a path is *done* (:meth:`Coverage.done`, for reporting), it does
not change the cost.

Example:
  >>> import jaxpath
  >>> from jaxpath.sweep import area_from_mask
  >>> t = jaxpath.Terrain.from_array(np.zeros((16, 16)))
  >>> area = area_from_mask(np.ones((16, 16), bool), t)
  >>> term = Coverage(area=area, footprint=2.0)
  >>> cs = jaxpath.CostSettings(samples=32, min_points=4, max_points=8, extra_terms=(term,))
  >>> cs.terms()[-1].name, term.constraint, term.target
  ('coverage', False, 0.95)
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.costs.base import Samples, term
from jaxpath.sweep import Area, coverage

__all__ = ["BLOCK_FLOATS", "Coverage", "nearest_squared", "unseen_share"]

BLOCK_FLOATS = 1 << 22
"""Most distances one block of samples computes (``N x block x M`` float32: 16 MiB)."""
DENSE_PER_FOOTPRINT = 8
"""Host checks (:meth:`Coverage.shares`) sample the curve at least this many times per
footprint radius of its control polygon's length (about continuous coverage)."""


def nearest_squared(area: Area, x: jax.Array, y: jax.Array,
                    counted: jax.Array | None = None) -> jax.Array:
    """``(N, M)`` squared horizontal distance from each area cell to the nearest counted
    sample of each path (inf where no sample counts), for samples ``x``, ``y`` and
    ``counted`` ``(N, S)`` (default None: every sample counts). Traceable; memory: see the
    module docstring.

    Example:
      >>> import jaxpath
      >>> from jaxpath.sweep import area_from_mask
      >>> a = area_from_mask(np.ones((2, 2), bool), jaxpath.Terrain.from_array(np.zeros((2, 2))),
      ...                    capacity=4)
      >>> d = nearest_squared(a, jnp.zeros((1, 2)), jnp.array([[0.0, 9.0]]),
      ...                     jnp.array([[True, False]]))
      >>> d.tolist()
      [[0.0, 1.0, 1.0, 2.0]]
    """
    n, s = x.shape
    m = np.shape(area.live)[0]
    block = int(max(1, min(s, BLOCK_FLOATS // max(1, n * m))))
    blocks = -(-s // block)
    if blocks * block > s:  # pad with copies of the last sample: they change no minimum
        pad = ((0, 0), (0, blocks * block - s))
        x, y = jnp.pad(x, pad, mode="edge"), jnp.pad(y, pad, mode="edge")
        counted = None if counted is None else jnp.pad(counted, pad, mode="edge")
    cx, cy = area.centres[:, 0], area.centres[:, 1]

    def nearest(xb, yb, ok):  # (N, block) -> (N, M)
        d2 = (xb[..., None] - cx) ** 2 + (yb[..., None] - cy) ** 2
        return jnp.min(d2 if ok is None else jnp.where(ok[..., None], d2, jnp.inf), axis=1)

    if blocks == 1:
        return nearest(x, y, counted)

    def body(i, best):
        def cut(a):
            return None if a is None else jax.lax.dynamic_slice_in_dim(a, i * block, block,
                                                                      axis=1)

        return jnp.minimum(best, nearest(cut(x), cut(y), cut(counted)))

    # The carry is made from the samples, so under shard_map it varies over the runs as
    # they do.
    start = jax.lax.full_like(x, jnp.inf, shape=(n, m))
    return jax.lax.fori_loop(0, blocks, body, start)


def unseen_share(area: Area, nearest2: jax.Array, footprint) -> jax.Array:
    """``(N,)`` share of the live cells farther than ``footprint`` from every sample, from
    :func:`nearest_squared`'s ``(N, M)``."""
    unseen = (nearest2 > jnp.asarray(footprint, jnp.float32) ** 2) & area.live
    return jnp.sum(unseen, axis=-1) / jnp.maximum(jnp.sum(area.live), 1)


def _number(v):
    """A Python int as a float, so ``1`` and ``1.0`` trace alike (tracers pass)."""
    return float(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else v


@term(name="coverage", constraint=False)
class Coverage:
    """Sweep a target area: per path, the share of its cells no sample sees (0..1).

    Attributes:
      area: the target area (:class:`jaxpath.sweep.Area`; traced, so another area of the
        same capacity compiles nothing).
      footprint: the sensor's ground radius, metres (traced): a cell is seen when a sample
        lies within it horizontally.
      weight: the term's weight (default 1). The term's bound is 1, so a weight of a few
        against the length's 1 makes coverage come first; the length term's bound grows
        with ``max_points``, which a sweep sets high.
      target: the share at which a path is done (default 0.95; traced; reporting only,
        see :meth:`done`).
      max_height: a sample sees only while at most this many metres above the ground under
        it (default None: no limit). A number is traced (another compiles nothing); None
        and a number are two programs.

    Curve samples should lie well under a footprint apart: ``CostSettings.samples`` of at
    least ``2 * length / footprint`` for a path of ``length`` metres.
    """

    area: Area
    footprint: float
    weight: float = 1.0
    target: float = 0.95
    max_height: float | None = None

    def __post_init__(self) -> None:
        for name in ("footprint", "weight", "target", "max_height"):
            object.__setattr__(self, name, _number(getattr(self, name)))

    def check(self) -> None:
        a = self.area
        if not isinstance(a, Area):
            raise ValueError(f"Coverage.area must be a jaxpath.sweep.Area, got "
                             f"{type(a).__name__}")
        m = a.capacity
        if np.shape(a.centres) != (m, 2):
            raise ValueError(f"Coverage.area.centres has shape {np.shape(a.centres)}, "
                             f"expected {(m, 2)}")
        if a.count == 0:
            raise ValueError("Coverage.area has no live cell")
        checks = (("footprint", 0.0 < float(self.footprint) < math.inf, "finite and > 0"),
                  ("target", 0.0 < float(self.target) <= 1.0, "in (0, 1]"),
                  ("max_height", self.max_height is None or float(self.max_height) > 0.0,
                   "> 0 or None (no limit)"))
        for name, ok, why in checks:
            if not ok:
                raise ValueError(f"Coverage.{name}={getattr(self, name)!r} must be {why}")

    def penalty(self, s: Samples) -> jax.Array:
        counted = None if self.max_height is None else s.clearance <= self.max_height
        return unseen_share(self.area, nearest_squared(self.area, s.x, s.y, counted),
                            self.footprint)

    def bound(self, s: Samples) -> jax.Array:
        del s
        return jnp.float32(1.0)

    def shares(self, points, counts, *, terrain=None, samples: int | None = None) -> np.ndarray:
        """``(B,)`` the share of the area each padded path ``points`` ``(B, n_max, 3)``,
        ``counts`` ``(B,)`` sees (host, :func:`jaxpath.sweep.coverage`, float64).

        Args:
          terrain: the plan's terrain (needed when ``max_height`` is set).
          samples: curve samples per path, evenly in the spline's parameter as the GA's
            (default: dense, :data:`DENSE_PER_FOOTPRINT` per footprint of the control
            polygon's length, at least 1000: about what a continuously recording sensor
            sees).
        """
        pts, cnt = np.asarray(points, np.float64), np.asarray(counts)
        f = float(self.footprint)
        limit = None if self.max_height is None else float(self.max_height)
        out = np.zeros(len(cnt))
        for i, n in enumerate(cnt):  # host check of a few chosen paths
            p = pts[i, :n]
            m = samples
            if m is None:
                poly = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
                m = max(1000, math.ceil(DENSE_PER_FOOTPRINT * poly / f) + 1)
            out[i] = coverage(self.area, spline.basis_matrix(int(n), int(m)) @ p, f,
                              terrain=terrain, max_height=limit)
        return out

    def done(self, points, counts, *, terrain=None, samples: int | None = None) -> np.ndarray:
        """``(B,)`` bool: each padded path's coverage reaches ``target`` (host; see
        :meth:`shares` for the arguments)."""
        return self.shares(points, counts, terrain=terrain, samples=samples) >= float(
            self.target)
