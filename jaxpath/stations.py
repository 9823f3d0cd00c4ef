"""Ground stations for line of sight: the stations, GeoJSON, fixed-capacity packing and an
exact host-side ray check.

The frame is the planner's: ``x`` east and ``y`` north in metres (terrain units), ``z`` in
metres above the terrain heights' datum. A :class:`Station` stands on the ground at
``position`` with its antenna ``height`` metres above the terrain there; a point is *in
sight* of it when the straight segment from the antenna to the point clears the terrain
(bilinear, as :meth:`jaxpath.terrain.Terrain.height`; touching counts as clear) and, when
the station has a ``max_range``, the point lies within that 3-D distance of the antenna.

:func:`pack` turns stations into :class:`StationArrays`, padded to a fixed capacity, the
traced data of the cost term :class:`jaxpath.costs.sight.Sight`
(:func:`jaxpath.costs.sight.sight`). :func:`ray_clearance` and :func:`covered` check rays
exactly with :func:`jaxpath.export.leg_clearance`.

Example:
  >>> import jaxpath
  >>> t = jaxpath.Terrain.from_array(np.zeros((16, 16)))
  >>> arrays = pack([Station((2.0, 2.0), height=3.0, max_range=10.0)], t)
  >>> arrays.capacity, arrays.antenna[0].tolist(), arrays.live.tolist()
  (4, [2.0, 2.0, 3.0], [True, False, False, False])
  >>> covered(arrays, t, [(8.0, 2.0, 5.0), (14.0, 2.0, 5.0)]).tolist()
  [True, False]
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxpath import geojson
from jaxpath.checks import points3
from jaxpath.terrain.geo import Georef
from jaxpath.terrain.grid import Terrain

__all__ = ["STATION_BLOCK", "Station", "StationArrays", "covered", "pack", "ray_clearance",
           "read_geojson"]

STATION_BLOCK = 4
"""Station capacity is rounded up to a multiple of this."""
_RAYS = 1024
"""Rays checked exactly at a time (bounds the per-piece temporaries of leg_clearance)."""


# ------------------------------------------------------------------------------ stations


def _number(name: str, v: Any) -> float:
    """``v`` as a finite float, else a ValueError naming ``Station.name``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"Station.{name}={v!r} must be a number")
    if not math.isfinite(float(v)):
        raise ValueError(f"Station.{name}={v!r} must be finite")
    return float(v)


@dataclasses.dataclass(frozen=True)
class Station:
    """A ground station (metres, in the planning frame).

    Attributes:
      position: ``(x, y)`` where it stands.
      height: the antenna's height above the ground there, >= 0 (default 2).
      max_range: the largest 3-D antenna-to-point distance it covers, > 0 (default None:
        unlimited).
      name: an optional label for messages.

    Example:
      >>> Station(position=(10, 20), max_range=500).position
      (10.0, 20.0)
    """

    position: tuple[float, float]
    height: float = 2.0
    max_range: float | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        try:
            pair = tuple(self.position)
        except TypeError:
            pair = ()
        if len(pair) != 2:
            raise ValueError(f"Station.position={self.position!r} must be an (x, y) pair")
        object.__setattr__(self, "position", tuple(_number("position", v) for v in pair))
        h = _number("height", self.height)
        if h < 0:
            raise ValueError(f"Station.height={self.height!r} must be >= 0 (metres above the "
                             "ground)")
        object.__setattr__(self, "height", h)
        if self.max_range is not None:
            r = _number("max_range", self.max_range)
            if r <= 0:
                raise ValueError(f"Station.max_range={self.max_range!r} must be > 0 (or None)")
            object.__setattr__(self, "max_range", r)
        if self.name is not None and not isinstance(self.name, str):
            raise ValueError(f"Station.name={self.name!r} must be a string or None")


# ------------------------------------------------------------------------------ GeoJSON


def _station(f: Any, georef: Georef | None, where: str) -> Station:
    """The station of one GeoJSON Feature (a Point)."""
    if not isinstance(f, dict) or f.get("type") != "Feature":
        raise ValueError(f"{where}: not a GeoJSON Feature")
    geom, props = f.get("geometry"), f.get("properties") or {}
    if not isinstance(geom, dict) or not isinstance(props, dict):
        raise ValueError(f"{where}: needs a geometry object and a properties object")
    if geom.get("type") != "Point":
        raise ValueError(f"{where}: geometry type {geom.get('type')!r} is not a station "
                         "(a Point)")
    c = geom.get("coordinates")
    try:
        xy = np.array([c[0], c[1]], np.float64)  # a third (altitude) value is ignored
    except (TypeError, IndexError, KeyError, ValueError):
        raise ValueError(f"{where}: coordinates must be an [x, y] position, got {c!r}") from None
    if not np.isfinite(xy).all():
        raise ValueError(f"{where}: coordinates must be finite, got {c!r}")
    if georef is not None:
        x, y = georef.from_lonlat(xy[:1], xy[1:])
        xy = np.array([np.asarray(x, np.float64).ravel()[0], np.asarray(y, np.float64).ravel()[0]])
    name, height = props.get("name"), props.get("height")
    try:
        return Station(position=(float(xy[0]), float(xy[1])),
                       height=2.0 if height is None else height,
                       max_range=props.get("range"), name=None if name is None else str(name))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def read_geojson(path: str | Path, georef: Georef | None = None) -> list[Station]:
    """Ground stations from a GeoJSON FeatureCollection (or a single Feature) of Points.

    Optional properties: ``height`` (antenna metres above the ground; absent or null: 2),
    ``range`` (metres; absent or null: unlimited) and ``name``. Coordinates are lon/lat degrees
    converted with ``georef.from_lonlat`` when ``georef`` is given (any object with
    ``from_lonlat(lon, lat) -> (x, y)``, such as a georeferenced terrain's), else the
    planning frame's x, y (metres). A position's altitude, if any, is ignored: the antenna
    stands ``height`` above the terrain (:func:`pack`).

    Errors (``ValueError``) name the file, the feature's index and the problem.

    Example:
      >>> import json, os, tempfile
      >>> f = {"type": "Feature", "properties": {"height": 10, "range": 800},
      ...      "geometry": {"type": "Point", "coordinates": [100.0, 200.0]}}
      >>> p = os.path.join(tempfile.mkdtemp(), "stations.geojson")
      >>> _ = open(p, "w").write(json.dumps(f))
      >>> read_geojson(p)
      [Station(position=(100.0, 200.0), height=10.0, max_range=800.0, name=None)]
    """
    path = Path(path)
    found = geojson.features(path)
    return [_station(f, georef, f"{path}: feature {i}") for i, f in enumerate(found)]


# ------------------------------------------------------------------------------ packing


_FIELDS = ("antenna", "max_range", "live")


@jax.tree_util.register_pytree_node_class
class StationArrays:
    """Stations padded to a fixed capacity K, a pytree whose three leaves are traced.

    Attributes:
      antenna: ``(K, 3)`` float32 antenna positions: the station's x, y and the terrain
        height there plus its antenna height (metres; padding: zeros).
      max_range: ``(K,)`` float32 range in metres (inf: unlimited; padding: inf).
      live: ``(K,)`` bool, False for padding.

    Immutable; compared and hashed by identity (arrays are not hashable). Not a dataclass on
    purpose: a term's settings record (``CostSettings.to_dict``) shows its short ``repr``
    (counts and a digest of the numbers) rather than every array.
    """

    __slots__ = _FIELDS

    def __init__(self, antenna, max_range, live) -> None:
        for name, v in zip(_FIELDS, (antenna, max_range, live), strict=True):
            object.__setattr__(self, name, v)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"StationArrays is immutable (cannot set {name})")

    def __reduce__(self):
        return StationArrays, self.tree_flatten()[0]

    def tree_flatten(self) -> tuple[tuple[Any, ...], None]:
        return tuple(getattr(self, f) for f in _FIELDS), None

    @classmethod
    def tree_unflatten(cls, aux: None, leaves) -> StationArrays:
        del aux
        return cls(*leaves)

    @property
    def capacity(self) -> int:
        """K, the shape that compiles."""
        return int(np.shape(self.antenna)[0])

    def __repr__(self) -> str:
        try:  # host arrays: counts and a digest of the numbers (not inside traced code)
            leaves = [np.asarray(x) for x in self.tree_flatten()[0]]
            digest = hashlib.sha1(b"".join(x.tobytes() for x in leaves)).hexdigest()[:16]
            return f"StationArrays({int(leaves[2].sum())}/{self.capacity} stations, sha1 {digest})"
        except Exception:  # tracers
            return f"StationArrays(capacity={self.capacity})"


def pack(stations: Sequence[Station], terrain: Terrain, *,
         capacity: int | None = None) -> StationArrays:
    """Pad ``stations`` to a fixed capacity: :class:`StationArrays` (host NumPy arrays).

    Each antenna's z is the terrain's bilinear height at the station plus its ``height``,
    computed here on the host (float64, stored float32). Stations must stand inside the
    terrain's extent (outside it the height would be the clamped edge's, not the ground's).

    Args:
      stations: at least one :class:`Station`.
      terrain: the one terrain (heights ``(ny, nx)``) they stand on.
      capacity: K (default the station count rounded up to a multiple of
        :data:`STATION_BLOCK`, so plans with a few more or fewer stations mostly share one
        compiled program); pass it to fix the shape across plans.

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.full((8, 8), 100.0))
      >>> a = pack([Station((3.0, 4.0), height=5.0)], t, capacity=2)
      >>> a.antenna.tolist(), a.max_range.tolist()
      ([[3.0, 4.0, 105.0], [0.0, 0.0, 0.0]], [inf, inf])
    """
    stations = list(stations)
    if not stations:
        raise ValueError("pack: needs at least one station")
    for i, s in enumerate(stations):
        if not isinstance(s, Station):
            raise ValueError(f"pack: stations[{i}]={s!r} is not a Station")
    if not isinstance(terrain, Terrain) or np.ndim(terrain.heights) != 2:
        raise ValueError("pack: terrain must be one jaxpath.Terrain (heights (ny, nx))")
    for i, s in enumerate(stations):
        if not terrain.contains(*s.position):
            raise ValueError(f"pack: stations[{i}].position={s.position} lies outside the "
                             f"terrain's extent {terrain.extent}")
    need = len(stations)
    if capacity is None:
        capacity = -(-need // STATION_BLOCK) * STATION_BLOCK
    elif (isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer))
          or capacity < need):
        raise ValueError(f"pack: capacity={capacity!r} must be an integer >= {need}")
    xy = np.array([s.position for s in stations], np.float64)
    ground = terrain.height(xy[:, 0], xy[:, 1])
    antenna = np.zeros((capacity, 3), np.float32)
    antenna[:need] = np.column_stack([xy, ground + [s.height for s in stations]])
    reach = np.full(capacity, np.inf, np.float32)
    reach[:need] = [np.inf if s.max_range is None else s.max_range for s in stations]
    return StationArrays(antenna=antenna, max_range=reach, live=np.arange(capacity) < need)


# ------------------------------------------------------------------------------ exact rays


def ray_clearance(terrain: Terrain, antenna: Any, points: Any) -> np.ndarray:
    """``(M,)`` exact least height (metres) above the bilinear terrain of each straight
    segment from ``antenna`` ``(3,)`` to ``points`` ``(M, 3)`` (>= 0: in sight, range
    aside). Host side, float64, :func:`jaxpath.export.leg_clearance` on a zigzag polyline
    ``antenna, p0, antenna, p1, ...`` (its even legs), :data:`_RAYS` rays at a time.

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((8, 8)))
      >>> ray_clearance(t, (0, 0, 4.0), [(7, 0, 2.0)]).tolist()
      [2.0]
    """
    from jaxpath.export import leg_clearance  # export imports io; keep this module light

    a = np.asarray(antenna, np.float64).reshape(3)
    p = points3(points)
    out = np.empty(len(p))
    for i in range(0, len(p), _RAYS):
        q = p[i:i + _RAYS]
        zigzag = np.empty((2 * len(q), 3))
        zigzag[0::2], zigzag[1::2] = a, q
        out[i:i + _RAYS] = leg_clearance(terrain, zigzag)[0][0::2]
    return out


def covered(arrays: StationArrays, terrain: Terrain, points: Any, *, lower: Any = 0.0,
            slack: Any = 0.0) -> np.ndarray:
    """``(M,)`` bool: each point is in sight of some live station (exact, host side).

    A point ``p`` is covered by a station with antenna ``a`` when the segment from ``a`` to
    ``p - lower * z_hat`` clears the terrain (:func:`ray_clearance` >= 0) and
    ``|p - a| + slack <= max_range``.

    Args:
      arrays: the packed stations (:func:`pack`, on this terrain).
      terrain: the terrain.
      points: ``(M, 3)`` metres.
      lower: how far each ray's end is lowered, metres, a scalar or ``(M,)`` >= 0 (default
        0). Lowering the end by ``c`` asks the ray for a clearance of ``t c`` at its
        fraction ``t`` from the antenna: a margin that grows towards the point.
      slack: range kept in reserve, metres, a scalar or ``(M,)`` (default 0).

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((8, 8)))
      >>> a = pack([Station((0.0, 0.0), height=1.0, max_range=6.0)], t)
      >>> covered(a, t, [(5, 0, 1.0), (7, 0, 1.0), (5, 0, 0.5)], lower=0.6).tolist()
      [True, False, False]
    """
    p = points3(points)
    low = np.broadcast_to(np.asarray(lower, np.float64), (len(p),))
    spare = np.broadcast_to(np.asarray(slack, np.float64), (len(p),))
    live = np.asarray(arrays.live, bool)
    antenna = np.asarray(arrays.antenna, np.float64)[live]
    reach = np.asarray(arrays.max_range, np.float64)[live]
    end = p - np.outer(low, [0.0, 0.0, 1.0])
    ok = np.zeros(len(p), bool)
    for a, r in zip(antenna, reach, strict=True):
        todo = np.flatnonzero(~ok)  # only points no station has covered yet
        near = todo[np.linalg.norm(p[todo] - a, axis=1) + spare[todo] <= r]
        if near.size:
            ok[near] = ray_clearance(terrain, a, end[near]) >= 0.0
    return ok
