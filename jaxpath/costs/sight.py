"""Line of sight to ground stations as a cost term: how deep each sample's best ray is
buried in the terrain.

For a sample ``p`` and a station's antenna ``a`` the ray is ``r(t) = a + t (q - a)``,
``t`` in [0, 1], to the sample lowered by the term's buffer, ``q = p - buffer * z_hat``. The
ray is marched at ``t = j / steps``, ``j = 1 .. steps`` (the end included), and its *depth*
is ``max_j (h(r_xy(t_j)) - r_z(t_j))_+``, metres (0: every marched point above the ground).
A station with a range adds ``(|p - a| - max_range)_+``. The sample's penalty is the
smallest over the live stations: covered by any one is enough. The march is one
``lax.fori_loop`` over the steps, so the memory is ``N * S * K`` floats whatever ``steps``
(K stations, population N, S samples).

The march can miss terrain between its points (they lie ``|q - a| / steps`` apart, about
a cell with :func:`default_steps`), and the curve moves between its samples. The buffer
leaves room for both: it lowers the ray's end, so the GA keeps a clearance of
``t * buffer`` at the ray's fraction ``t`` (0 at the antenna, ``buffer`` at the sample), and
a path that skirts a shadow can still be certified. :meth:`Sight.certify` checks the rays
exactly, without the buffer, over the whole curve.

Bound: ``S`` times, at the station that allows the least, the deepest a ray can lie (the
highest terrain minus the lower of the antenna and the flight box's floor lowered by the
buffer) plus the largest range excess over the flight box's corners.

Hard or soft: :class:`Sight` (name ``"sight"``) is a hard constraint; :class:`SightObjective`
(the same name, numbers and penalty) is an objective that only prefers paths in sight.
:func:`sight` makes either.

Example:
  >>> import jaxpath
  >>> from jaxpath.stations import Station
  >>> t = jaxpath.Terrain.from_array(np.zeros((48, 48)))
  >>> term = sight([Station((24.0, 2.0), height=3.0, max_range=60.0)], t, buffer=1.0)
  >>> cs = jaxpath.CostSettings(extra_terms=(term,))
  >>> cs.terms()[-1].name, term.constraint, term.stations.capacity, term.steps
  ('sight', True, 4, 72)
"""

from __future__ import annotations

import hashlib
import itertools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath.costs.base import Samples, term
from jaxpath.stations import Station, StationArrays, covered, pack
from jaxpath.terrain import Terrain, height_at

__all__ = ["MAX_STEPS", "Sight", "SightObjective", "TerrainRef", "default_steps", "ray_depth",
           "sight"]

_CORNERS = np.array(list(itertools.product((False, True), repeat=3)))
MAX_STEPS = 256
"""Most march points :func:`default_steps` picks (the buffer covers coarser marches)."""


def default_steps(terrain: Terrain) -> int:
    """March points per ray: about one per cell along the grid's diagonal (the longest ray
    inside it), rounded up to a multiple of 8, from 8 to :data:`MAX_STEPS`. It depends on
    the grid only, so moving the stations compiles nothing.

    Example:
      >>> import jaxpath
      >>> default_steps(jaxpath.Terrain.from_array(np.zeros((48, 48))))
      72
    """
    ny, nx = np.shape(terrain.heights)[-2:]
    dx, dy = (float(v) for v in np.asarray(terrain.spacing, np.float64))
    cells = math.hypot((nx - 1) * dx, (ny - 1) * dy) / min(dx, dy)
    return int(min(MAX_STEPS, max(8, 8 * math.ceil(cells / 8))))


def ray_depth(stations: StationArrays, terrain: Terrain, x: jax.Array, y: jax.Array,
              z: jax.Array, steps: int, buffer=0.0) -> jax.Array:
    """Per point ``x, y, z`` (same shape ``(...)``, metres): the smallest over the live
    stations of its ray's depth (marched at ``steps`` points, static) plus its range
    excess, with the ray's end lowered by ``buffer`` metres (traceable; see the module
    docstring). Memory: ``(..., K)`` floats, the march is a loop.

    Example:
      >>> import jaxpath
      >>> from jaxpath.stations import Station, pack
      >>> t = jaxpath.Terrain.from_array(np.zeros((8, 8)))
      >>> a = pack([Station((0.0, 0.0), height=1.0, max_range=5.0)], t)
      >>> ray_depth(a, t, jnp.array([3.0, 7.0]), jnp.zeros(2), jnp.ones(2), 8).tolist()
      [0.0, 2.0]
    """
    a = jnp.asarray(stations.antenna, jnp.float32)  # (K, 3)
    dx, dy = x[..., None] - a[:, 0], y[..., None] - a[:, 1]  # (..., K)
    dz = z[..., None] - a[:, 2]
    drop = dz - buffer  # the lowered end's z minus the antenna's

    def march(j, deepest):
        t = j.astype(jnp.float32) / steps
        ground = height_at(terrain, a[:, 0] + t * dx, a[:, 1] + t * dy)
        return jnp.maximum(deepest, ground - (a[:, 2] + t * drop))

    # The carry starts from the inputs (not a constant), so under shard_map it varies over
    # the runs as the points do.
    deepest = jax.lax.fori_loop(1, steps + 1, march, jnp.zeros_like(dx, jnp.float32))
    reach = jnp.asarray(stations.max_range, jnp.float32)
    excess = jnp.maximum(0.0, jnp.sqrt(dx * dx + dy * dy + dz * dz) - reach)  # 0 for inf
    each = jnp.where(stations.live, deepest + excess, jnp.inf)
    return jnp.min(each, axis=-1)


@jax.tree_util.register_pytree_node_class
class TerrainRef:
    """A term's terrain and its highest height, a pytree whose leaves are traced.

    Attributes:
      terrain: the :class:`~jaxpath.terrain.Terrain` (its leaves, never a compile key).
      top: ``()`` float32, the highest height (metres), computed once on the host so the
        bound does not reduce the grid at every evaluation.

    Compared and hashed by identity (arrays are not hashable), so cost settings that hold
    the term stay hashable; its short ``repr`` (shape and a digest) keeps settings records
    short.
    """

    __slots__ = ("terrain", "top")

    def __init__(self, terrain: Terrain, top=None) -> None:
        if top is None:  # host side, once
            top = np.float32(np.max(np.asarray(terrain.heights)))
        object.__setattr__(self, "terrain", terrain)
        object.__setattr__(self, "top", top)

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError(f"TerrainRef is immutable (cannot set {name})")

    def __reduce__(self):
        return TerrainRef, (self.terrain, self.top)

    def tree_flatten(self):
        return (self.terrain, self.top), None

    @classmethod
    def tree_unflatten(cls, aux, children) -> TerrainRef:
        del aux
        out = object.__new__(cls)  # the leaves may be tracers or placeholders: no checks
        object.__setattr__(out, "terrain", children[0])
        object.__setattr__(out, "top", children[1])
        return out

    def __repr__(self) -> str:
        try:  # host arrays (not inside traced code)
            h = np.asarray(self.terrain.heights)
            digest = hashlib.sha1(h.tobytes()).hexdigest()[:16]
            return f"Terrain({h.shape[0]} x {h.shape[1]}, sha1 {digest})"
        except Exception:  # tracers, or not a terrain
            return "TerrainRef(...)"


@term(name="sight", constraint=True, static=("steps",))
class Sight:
    """Stay in line of sight of a ground station: per sample, its best ray's depth in the
    terrain plus the range excess (metres, 0 in sight).

    Attributes:
      stations: the packed stations (:func:`jaxpath.stations.pack`; traced, so other
        stations of the same capacity compile nothing).
      terrain: the one terrain the stations stand on and the rays are checked against, a
        :class:`~jaxpath.terrain.Terrain` (kept as a :class:`TerrainRef`: traced leaves,
        its heights are numbers, never a compile key). Plan over the same terrain; the term
        does not follow a batch of terrains.
      weight: the term's weight (default 1).
      buffer: metres the ray's end is lowered in the GA's march (default 0; traced; see the
        module docstring). :meth:`certify` checks the rays without it.
      steps: march points per ray (static; default 64; :func:`sight` picks
        :func:`default_steps`).
    """

    stations: StationArrays
    terrain: TerrainRef
    weight: float = 1.0
    buffer: float = 0.0
    steps: int = 64

    def __post_init__(self) -> None:
        if isinstance(self.terrain, Terrain):
            object.__setattr__(self, "terrain", TerrainRef(self.terrain))

    def check(self) -> None:
        a = self.stations
        if not isinstance(a, StationArrays):
            raise ValueError(f"{type(self).__name__}.stations must be "
                             f"jaxpath.stations.StationArrays (see pack), got {type(a).__name__}")
        k = a.capacity
        for name, shape in {"antenna": (k, 3), "max_range": (k,), "live": (k,)}.items():
            if np.shape(getattr(a, name)) != shape:
                raise ValueError(f"{type(self).__name__}.stations.{name} has shape "
                                 f"{np.shape(getattr(a, name))}, expected {shape}")
        if not np.asarray(a.live).any():
            raise ValueError(f"{type(self).__name__}.stations has no live station")
        t = self.terrain
        if not (isinstance(t, TerrainRef) and isinstance(t.terrain, Terrain)
                and np.ndim(t.terrain.heights) == 2):
            raise ValueError(f"{type(self).__name__}.terrain must be one jaxpath.Terrain "
                             "(heights (ny, nx))")
        b = float(self.buffer)
        if not (0.0 <= b < math.inf):
            raise ValueError(f"{type(self).__name__}.buffer={self.buffer!r} must be finite "
                             "and >= 0")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"{type(self).__name__}.steps={self.steps!r} must be an integer "
                             ">= 1")

    def penalty(self, s: Samples) -> jax.Array:
        return ray_depth(self.stations, self.terrain.terrain, s.x, s.y, s.z, self.steps,
                         self.buffer)

    def bound(self, s: Samples) -> jax.Array:
        a = jnp.asarray(self.stations.antenna, jnp.float32)  # (K, 3)
        floor = jnp.minimum(a[:, 2], s.lower[2] - self.buffer)  # the lowest a ray can be
        deepest = jnp.maximum(0.0, self.terrain.top - floor)
        corners = jnp.where(_CORNERS, s.upper, s.lower)  # (8, 3) the flight box's
        far = jnp.max(jnp.linalg.norm(corners[:, None] - a, axis=-1), axis=0)  # (K,)
        excess = jnp.maximum(0.0, far - self.stations.max_range)
        most = jnp.min(jnp.where(self.stations.live, deepest + excess, jnp.inf))
        return s.samples * jnp.maximum(most, 1e-6)

    def certify(self, points: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """``(B,)`` bool: every point of each padded path's curve is in sight of a station
        (host side, exact rays; the buffer is not asked for).

        Each curve is sampled by :func:`jaxpath.certify.chords` (M samples, each point of
        the curve within ``dev`` of its chord), so every curve point lies within
        ``delta_i = max(adjacent chord lengths) / 2 + dev`` of some sample ``p_i``. For a
        point ``p'`` with ``|p' - p_i| <= delta``, the ray to ``p'`` at its fraction ``t``
        lies ``t |p' - p_i|`` from the ray to ``p_i``, where the terrain differs by at most
        ``L_h`` times the horizontal part (``L_h``:
        :func:`jaxpath.certify.slope_bound`), so its clearance is at least the ray to
        ``p_i``'s minus ``t c_i``, ``c_i = delta_i sqrt(1 + L_h^2)``. A sample therefore
        counts when, for some station, the segment from the antenna to ``p_i - c_i z_hat``
        clears the terrain exactly (:func:`jaxpath.stations.covered`, ``lower=c_i``) and
        ``|p_i - a| + delta_i <= max_range``. The verdict holds for the whole curve, not
        only the samples (to float64 rounding, on the float32 numbers the GA sees).
        """
        from jaxpath.certify import chords, slope_bound

        terrain = jax.device_get(self.terrain.terrain)
        slope = math.sqrt(1.0 + slope_bound(terrain.heights, terrain.spacing) ** 2)
        out = np.ones(len(counts), bool)
        for i, n in enumerate(np.asarray(counts)):  # host check of a few chosen paths
            curve, dev = chords(np.asarray(points[i][:n], np.float64))
            half = np.linalg.norm(np.diff(curve, axis=0), axis=1) / 2.0  # (M - 1,)
            delta = np.maximum(np.r_[half, 0.0], np.r_[0.0, half]) + dev  # (M,)
            out[i] = covered(self.stations, terrain, curve, lower=delta * slope,
                             slack=delta).all()
        return out


@term(name="sight", constraint=False, static=("steps",))
class SightObjective(Sight):
    """:class:`Sight` as an objective: the same penalty and bound, summed into the cost
    with its weight, but never a reason to call a path infeasible (nor certified).

    Example:
      >>> import jaxpath
      >>> from jaxpath.stations import Station
      >>> t = jaxpath.Terrain.from_array(np.zeros((16, 16)))
      >>> sight([Station((1.0, 1.0))], t, constraint=False).constraint
      False
    """


def sight(stations: Sequence[Station] | StationArrays, terrain: Terrain, *,
          weight: float = 1.0, buffer: float = 0.0, steps: int | None = None,
          constraint: bool = True, capacity: int | None = None) -> Sight:
    """The line-of-sight term of ``stations`` over ``terrain``.

    Args:
      stations: a list of :class:`~jaxpath.stations.Station` (packed with ``capacity``,
        see :func:`jaxpath.stations.pack`) or already packed
        :class:`~jaxpath.stations.StationArrays` (packed on this terrain).
      terrain: the one terrain of the plan.
      weight: the term's weight (default 1); buffer: metres (default 0; see the module
        docstring).
      steps: march points per ray (default :func:`default_steps` of the terrain).
      constraint: a hard constraint (:class:`Sight`, default) or an objective
        (:class:`SightObjective`).

    Example:
      >>> import jaxpath
      >>> from jaxpath.stations import Station
      >>> t = jaxpath.Terrain.from_array(np.zeros((16, 16)))
      >>> sight([Station((1.0, 1.0))], t, weight=2.0, steps=16).steps
      16
    """
    if isinstance(stations, StationArrays):
        if capacity is not None:
            raise ValueError("sight: capacity applies to a list of stations, not to packed "
                             "StationArrays")
    else:
        stations = pack(stations, terrain, capacity=capacity)
    if not isinstance(terrain, Terrain) or np.ndim(terrain.heights) != 2:
        raise ValueError("sight: terrain must be one jaxpath.Terrain (heights (ny, nx))")
    cls = Sight if constraint else SightObjective
    t = cls(stations=stations, terrain=terrain, weight=weight, buffer=buffer,
            steps=default_steps(terrain) if steps is None else steps)
    t.check()
    return t
