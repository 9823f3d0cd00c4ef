"""No-fly zones in the planning frame: the zone solids, GeoJSON, fixed-capacity packing and
an exact host-side clearance check of polylines.

The frame is the planner's: ``x`` east and ``y`` north in metres (terrain units), ``z`` in
metres above mean sea level (the terrain heights' datum). A zone is a vertical solid:

- :class:`Cylinder`: a disc ``|(x, y) - centre| <= radius`` between ``floor`` and
  ``ceiling``;
- :class:`Prism`: a simple polygon (inside by the even-odd rule, boundary included) between
  ``floor`` and ``ceiling``.

``floor=None`` is unbounded below (the zone reaches the ground and under it), ``ceiling=None``
unbounded above. The solids are closed: a point on the surface is in the zone.

:func:`pack` turns zones into :class:`ZoneArrays`, padded to fixed capacities, the traced
data of the cost term :class:`jaxpath.costs.zones.NoFly` (:func:`jaxpath.costs.zones.no_fly`).
:func:`clear_of_zones` checks a polyline (a dense curve sample, or straight waypoint legs)
against the zones exactly, keeping a stated distance from every solid.

Example:
  >>> zs = [Cylinder(centre=(50.0, 50.0), radius=10.0, ceiling=120.0),
  ...       Prism(vertices=[(0, 0), (20, 0), (20, 10)], floor=30.0)]
  >>> pack(zs).circles.shape, pack(zs).polygons.shape
  ((4, 3), (4, 8, 2))
  >>> ok, depth, at = clear_of_zones([(30, 30, 50), (70, 30, 50)], zs, deviation=1.0)
  >>> ok, round(depth, 6), at
  (True, -9.0, 0)
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxpath import geojson
from jaxpath.checks import points3
from jaxpath.terrain.geo import Georef

__all__ = ["Cylinder", "Prism", "Zone", "ZoneArrays", "clear_of_zones",
           "pack", "point_distances", "read_geojson", "segment_distances", "unpack"]

CYLINDER_BLOCK = 4
"""Cylinder capacity is rounded up to a multiple of this."""
POLYGON_BLOCK = 4
"""Polygon capacity is rounded up to a multiple of this."""
VERTEX_BLOCK = 8
"""Vertices per polygon are rounded up to a multiple of this."""
_GOLDEN_STEPS = 90
"""Golden-section steps of the exact segment distance: 0.618^90 ~ 1e-19 of the segment."""


# ------------------------------------------------------------------------------ the zones


def _number(owner: str, name: str, v: Any) -> float:
    """``v`` as a finite float, else a ValueError naming ``owner.name``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{owner}.{name}={v!r} must be a number")
    if not math.isfinite(float(v)):
        raise ValueError(f"{owner}.{name}={v!r} must be finite")
    return float(v)


def _vertical(owner: str, floor: Any, ceiling: Any) -> tuple[float | None, float | None]:
    """Validated ``(floor, ceiling)``: finite or None, ``floor < ceiling``."""
    lo = None if floor is None else _number(owner, "floor", floor)
    hi = None if ceiling is None else _number(owner, "ceiling", ceiling)
    if lo is not None and hi is not None and lo >= hi:
        raise ValueError(f"{owner}.floor={lo!r} must be below ceiling={hi!r}")
    return lo, hi


def _point(owner: str, name: str, v: Any) -> tuple[float, float]:
    """``v`` as a finite ``(x, y)`` pair."""
    try:
        pair = tuple(v)
    except TypeError:
        raise ValueError(f"{owner}.{name}={v!r} must be an (x, y) pair") from None
    if len(pair) != 2:
        raise ValueError(f"{owner}.{name}={v!r} must be an (x, y) pair")
    return _number(owner, name, pair[0]), _number(owner, name, pair[1])


@dataclasses.dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder zone (metres; z above mean sea level).

    Attributes:
      centre: ``(x, y)`` of the axis; radius: > 0.
      floor, ceiling: the zone's bottom and top z (None: unbounded below / above;
        default both None, a zone from the ground up without limit).
      name: an optional label for messages.

    Example:
      >>> Cylinder(centre=(10, 20), radius=5.0, ceiling=150).ceiling
      150.0
    """

    centre: tuple[float, float]
    radius: float
    floor: float | None = None
    ceiling: float | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", _point("Cylinder", "centre", self.centre))
        r = _number("Cylinder", "radius", self.radius)
        if r <= 0:
            raise ValueError(f"Cylinder.radius={self.radius!r} must be > 0")
        object.__setattr__(self, "radius", r)
        lo, hi = _vertical("Cylinder", self.floor, self.ceiling)
        object.__setattr__(self, "floor", lo)
        object.__setattr__(self, "ceiling", hi)


def _clean_ring(vertices: Any) -> np.ndarray:
    """``(n, 2)`` float64 ring without repeated consecutive vertices nor the closing one."""
    v = np.array([_point("Prism", "vertices", p) for p in vertices], np.float64).reshape(-1, 2)
    keep = np.any(v != np.roll(v, -1, axis=0), axis=1) if len(v) > 1 else np.ones(len(v), bool)
    return v[keep]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2-D cross product of ``(..., 2)`` arrays."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _edges_meet(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Whether segments ``p-q`` and ``r-s`` (``(..., 2)`` each) share a point."""
    d1, d2 = _cross(q - p, r - p), _cross(q - p, s - p)
    d3, d4 = _cross(s - r, p - r), _cross(s - r, q - r)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on(a, b, c, d):  # c collinear with a-b and inside its box
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return (d == 0) & np.all((c >= lo) & (c <= hi), axis=-1)

    return proper | on(p, q, r, d1) | on(p, q, s, d2) | on(r, s, p, d3) | on(r, s, q, d4)


def _simple(v: np.ndarray) -> bool:
    """Whether the closed ring ``v`` ``(n, 2)`` is simple: no two edges meet except
    neighbours at their shared vertex (and no neighbour folds back over the other)."""
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    e = b - a
    fold = (_cross(e, np.roll(e, -1, axis=0)) == 0) & (np.sum(e * np.roll(e, -1, axis=0), -1) < 0)
    if fold.any():
        return False
    i, j = np.triu_indices(n, k=2)
    apart = ~((i == 0) & (j == n - 1))  # edges 0 and n - 1 are neighbours too
    i, j = i[apart], j[apart]
    return not _edges_meet(a[i], b[i], a[j], b[j]).any()


@dataclasses.dataclass(frozen=True)
class Prism:
    """A vertical prism zone over a simple polygon (metres; z above mean sea level).

    Attributes:
      vertices: ``[(x, y), ...]`` the polygon's ring, either orientation, closed or not
        (a repeated closing vertex and repeated consecutive vertices are dropped); at
        least 3 distinct vertices, non-zero area, no self-intersection (refused).
      floor, ceiling: the zone's bottom and top z (None: unbounded below / above).
      name: an optional label for messages.

    Example:
      >>> len(Prism(vertices=[(0, 0), (10, 0), (10, 10), (0, 0)]).vertices)
      3
    """

    vertices: tuple[tuple[float, float], ...]
    floor: float | None = None
    ceiling: float | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        try:
            raw = list(self.vertices)
        except TypeError:
            raise ValueError(f"Prism.vertices={self.vertices!r} must be a list of (x, y)") from None
        v = _clean_ring(raw)
        if len(v) < 3:
            raise ValueError(f"Prism.vertices has {len(v)} distinct vertices, needs >= 3: {raw!r}")
        if not _cross(v[1:] - v[0], v[1] - v[0]).any():  # all on one line
            raise ValueError(f"Prism.vertices={raw!r} enclose no area")
        if not _simple(v):
            raise ValueError(f"Prism.vertices={raw!r} self-intersect (the polygon must be simple)")
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in v))
        lo, hi = _vertical("Prism", self.floor, self.ceiling)
        object.__setattr__(self, "floor", lo)
        object.__setattr__(self, "ceiling", hi)


Zone = Cylinder | Prism


def _span(z: Zone) -> tuple[float, float]:
    """``(floor, ceiling)`` with -inf / inf for unbounded."""
    return (-math.inf if z.floor is None else z.floor, math.inf if z.ceiling is None
            else z.ceiling)


# ------------------------------------------------------------------------------ GeoJSON


def _local(ring: Any, georef: Georef | None, where: str) -> list[tuple[float, float]]:
    """GeoJSON positions (``[x, y]`` or ``[lon, lat]``, altitude ignored) in the frame."""
    try:
        xy = np.array([[p[0], p[1]] for p in ring], np.float64).reshape(-1, 2)
    except (TypeError, IndexError, ValueError):
        raise ValueError(f"{where}: coordinates must be [x, y] positions, got {ring!r}") from None
    if not np.isfinite(xy).all():
        raise ValueError(f"{where}: coordinates must be finite, got {ring!r}")
    if georef is not None:
        x, y = georef.from_lonlat(xy[:, 0], xy[:, 1])
        xy = np.stack([np.asarray(x, np.float64), np.asarray(y, np.float64)], axis=-1)
    return [(float(a), float(b)) for a, b in xy.reshape(-1, 2)]


def _name(props: dict) -> str | None:
    return None if props.get("name") is None else str(props["name"])


def _polygon(rings: Any, props: dict, georef: Georef | None, where: str) -> Prism:
    if not isinstance(rings, list) or not rings:
        raise ValueError(f"{where}: a Polygon needs a list of rings, got {rings!r}")
    if len(rings) > 1:
        raise ValueError(f"{where}: a Polygon with holes ({len(rings) - 1} inner rings) is not "
                         "supported; give the outer ring only")
    try:
        return Prism(vertices=_local(rings[0], georef, where), floor=props.get("floor"),
                     ceiling=props.get("ceiling"), name=_name(props))
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def _feature(f: Any, georef: Georef | None, where: str) -> list[Zone]:
    """The zones of one GeoJSON Feature."""
    if not isinstance(f, dict) or f.get("type") != "Feature":
        raise ValueError(f"{where}: not a GeoJSON Feature")
    geom, props = f.get("geometry"), f.get("properties") or {}
    if not isinstance(geom, dict) or not isinstance(props, dict):
        raise ValueError(f"{where}: needs a geometry object and a properties object")
    kind, coords = geom.get("type"), geom.get("coordinates")
    try:
        if kind == "Point":
            if "radius" not in props:
                raise ValueError("a Point zone needs a 'radius' property (metres)")
            (centre,) = _local([coords], georef, where)
            return [Cylinder(centre=centre, radius=props["radius"], floor=props.get("floor"),
                             ceiling=props.get("ceiling"), name=_name(props))]
        if kind == "Polygon":
            return [_polygon(coords, props, georef, where)]
        if kind == "MultiPolygon":
            if not isinstance(coords, list) or not coords:
                raise ValueError(f"a MultiPolygon needs a list of polygons, got {coords!r}")
            return [_polygon(p, props, georef, f"{where}, polygon {j}")
                    for j, p in enumerate(coords)]
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    raise ValueError(f"{where}: geometry type {kind!r} is not a zone (Point with a radius, "
                     "Polygon or MultiPolygon)")


def read_geojson(path: str | Path, georef: Georef | None = None) -> list[Zone]:
    """No-fly zones from a GeoJSON FeatureCollection (or a single Feature).

    A ``Point`` with a ``radius`` property (metres) is a :class:`Cylinder`; a ``Polygon``
    (outer ring only: holes are refused) a :class:`Prism`; a ``MultiPolygon`` one prism per
    polygon. Optional properties ``floor`` and ``ceiling`` (metres above mean sea level;
    absent or null: unbounded) and ``name``. Coordinates are lon/lat degrees converted with
    ``georef.from_lonlat`` when ``georef`` is given, else the planning frame's x, y (metres).

    Errors (``ValueError``) name the file, the feature's index and the problem.

    Example:
      >>> import json, tempfile, os
      >>> f = {"type": "Feature", "properties": {"radius": 50, "ceiling": 400},
      ...      "geometry": {"type": "Point", "coordinates": [100.0, 200.0]}}
      >>> p = os.path.join(tempfile.mkdtemp(), "zones.geojson")
      >>> _ = open(p, "w").write(json.dumps(f))
      >>> read_geojson(p)[0].centre
      (100.0, 200.0)
    """
    path = Path(path)
    found = geojson.features(path)
    return [z for i, f in enumerate(found) for z in _feature(f, georef, f"{path}: feature {i}")]


# ------------------------------------------------------------------------------ packing


_FIELDS = ("circles", "circle_span", "circle_live", "polygons", "polygon_span", "polygon_live")


@jax.tree_util.register_pytree_node_class
class ZoneArrays:
    """Zones padded to fixed capacities (C cylinders, P polygons of V vertices), a pytree
    whose six leaves are traced.

    Attributes:
      circles: ``(C, 3)`` float32 centre x, y and radius (padding: zeros).
      circle_span: ``(C, 2)`` float32 floor and ceiling z (-inf / inf: unbounded).
      circle_live: ``(C,)`` bool, False for padding.
      polygons: ``(P, V, 2)`` float32 vertices; a polygon of n < V vertices repeats its first
        vertex, so the extra edges have zero length and change neither the inside test nor
        the distance to the boundary (padding polygons: zeros).
      polygon_span: ``(P, 2)`` float32 floor and ceiling z; polygon_live: ``(P,)`` bool.

    Immutable; compared and hashed by identity (arrays are not hashable). Not a dataclass on
    purpose: a term's settings record (``CostSettings.to_dict``) then shows its short
    ``repr``, counts and a digest of the numbers, rather than every array.
    """

    __slots__ = _FIELDS

    def __init__(self, circles, circle_span, circle_live, polygons, polygon_span,
                 polygon_live) -> None:
        for name, v in zip(_FIELDS, (circles, circle_span, circle_live, polygons, polygon_span,
                                     polygon_live), strict=True):
            object.__setattr__(self, name, v)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"ZoneArrays is immutable (cannot set {name})")

    def __reduce__(self):
        return ZoneArrays, self.tree_flatten()[0]

    def tree_flatten(self) -> tuple[tuple[Any, ...], None]:
        return tuple(getattr(self, f) for f in _FIELDS), None

    @classmethod
    def tree_unflatten(cls, aux: None, leaves: Sequence[Any]) -> ZoneArrays:
        return cls(*leaves)

    @property
    def capacity(self) -> tuple[int, int, int]:
        """``(C, P, V)``: the shapes that compile."""
        p, v = np.shape(self.polygons)[:2]
        return int(np.shape(self.circles)[0]), int(p), int(v)

    def __repr__(self) -> str:
        c, p, v = self.capacity
        try:  # host arrays: counts and a digest of the numbers (not inside traced code)
            leaves = [np.asarray(x) for x in self.tree_flatten()[0]]
            digest = hashlib.sha1(b"".join(x.tobytes() for x in leaves)).hexdigest()[:16]
            live = f"{int(leaves[2].sum())}/{c} cylinders, {int(leaves[5].sum())}/{p} polygons"
            return f"ZoneArrays({live}, {v} vertices, sha1 {digest})"
        except Exception:  # tracers
            return f"ZoneArrays(capacity={(c, p, v)})"


def _round_up(n: int, block: int) -> int:
    return -(-n // block) * block


def _capacity(name: str, asked: int | None, need: int, block: int) -> int:
    if asked is None:
        return _round_up(need, block)
    if isinstance(asked, bool) or not isinstance(asked, (int, np.integer)) or asked < need:
        raise ValueError(f"pack: {name}={asked!r} must be an integer >= {need}")
    return int(asked)


def pack(zones: Sequence[Zone], *, cylinders: int | None = None, polygons: int | None = None,
         vertices: int | None = None) -> ZoneArrays:
    """Pad ``zones`` to fixed capacities: :class:`ZoneArrays` (host NumPy arrays).

    Defaults: the cylinder and polygon counts rounded up to multiples of 4 and the largest
    vertex count to a multiple of 8 (at least 8 when there are polygons), so plans with a
    few more or fewer zones mostly share one compiled program; pass ``cylinders``,
    ``polygons`` and ``vertices`` to fix the shapes across plans.

    Example:
      >>> z = pack([Cylinder((0, 0), 5.0)], polygons=4)
      >>> z.capacity, z.circle_live.tolist()
      ((4, 4, 8), [True, False, False, False])
    """
    zones = list(zones)
    for i, z in enumerate(zones):
        if not isinstance(z, (Cylinder, Prism)):
            raise ValueError(f"pack: zones[{i}]={z!r} is not a Cylinder or Prism")
    cyl = [z for z in zones if isinstance(z, Cylinder)]
    pri = [z for z in zones if isinstance(z, Prism)]
    c = _capacity("cylinders", cylinders, len(cyl), CYLINDER_BLOCK)
    p = _capacity("polygons", polygons, len(pri), POLYGON_BLOCK)
    most = max((len(z.vertices) for z in pri), default=0)
    v = _capacity("vertices", vertices, most, VERTEX_BLOCK)
    if p and not v:
        v = VERTEX_BLOCK
    circles = np.zeros((c, 3), np.float32)
    circle_span = np.zeros((c, 2), np.float32)
    for i, z in enumerate(cyl):
        circles[i] = (*z.centre, z.radius)
        circle_span[i] = _span(z)
    polys = np.zeros((p, v, 2), np.float32)
    poly_span = np.zeros((p, 2), np.float32)
    for i, z in enumerate(pri):
        ring = np.asarray(z.vertices, np.float32)
        polys[i] = ring[0]  # padding vertices repeat the first: zero-length edges
        polys[i, :len(ring)] = ring
        poly_span[i] = _span(z)
    return ZoneArrays(circles=circles, circle_span=circle_span,
                      circle_live=np.arange(c) < len(cyl), polygons=polys,
                      polygon_span=poly_span, polygon_live=np.arange(p) < len(pri))


def unpack(arrays: ZoneArrays) -> list[Zone]:
    """The live zones of packed ``arrays`` as :class:`Cylinder` and :class:`Prism` objects
    (float32 numbers, as the GA sees them; for the host-side checks)."""
    def bound(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    out: list[Zone] = []
    for c, span in zip(np.asarray(arrays.circles, np.float64)[np.asarray(arrays.circle_live)],
                       np.asarray(arrays.circle_span, np.float64)[
                           np.asarray(arrays.circle_live)], strict=True):
        out.append(Cylinder((c[0], c[1]), c[2], floor=bound(span[0]), ceiling=bound(span[1])))
    live = np.asarray(arrays.polygon_live)
    for ring, span in zip(np.asarray(arrays.polygons, np.float64)[live],
                          np.asarray(arrays.polygon_span, np.float64)[live], strict=True):
        out.append(Prism([tuple(v) for v in ring], floor=bound(span[0]),
                         ceiling=bound(span[1])))
    return out


# ------------------------------------------------------------------------------ distances
# Host side, float64. A zone is R x I: a plane region R (disc or polygon) times a z-interval
# I, so the distance from a point is hypot(distance to R in the plane, distance to I).


def _gap(z: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Distance from ``z`` to the interval ``[lo, hi]`` (either end may be infinite)."""
    return np.maximum(0.0, np.maximum(lo - z, z - hi))


def _to_edges(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Plane distance from points ``q`` ``(..., 1, 2)`` to edges ``a-b`` ``(V, 2)``:
    ``(..., V)``."""
    e = b - a
    ee = np.sum(e * e, axis=-1)
    t = np.clip(np.sum((q - a) * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    return np.linalg.norm(q - a - t[..., None] * e, axis=-1)


def _inside(q: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``q`` ``(..., 2)`` against the ring ``(V, 2)``: ``(...)``."""
    x, y = q[..., 0, None], q[..., 1, None]
    a, b = ring, np.roll(ring, -1, axis=0)
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    dy = np.where(b[:, 1] != a[:, 1], b[:, 1] - a[:, 1], 1.0)
    x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / dy
    return np.sum(straddle & (x < x_cross), axis=-1) % 2 == 1


def _plane_distance(q: np.ndarray, z: Zone) -> np.ndarray:
    """Distance from points ``q`` ``(..., 2)`` to the zone's plane region R."""
    if isinstance(z, Cylinder):
        return np.maximum(0.0, np.linalg.norm(q - np.asarray(z.centre), axis=-1) - z.radius)
    ring = np.asarray(z.vertices)
    d = np.min(_to_edges(q[..., None, :], ring, np.roll(ring, -1, axis=0)), axis=-1)
    return np.where(_inside(q, ring), 0.0, d)


def point_distances(points: Any, zones: Sequence[Zone]) -> np.ndarray:
    """``(M, Z)`` Euclidean distance from each point ``(M, 3)`` to each zone solid (0 inside).

    Example:
      >>> point_distances([(0, 13, 0)], [Cylinder((0, 0), 5.0, ceiling=-6.0)]).round(6)
      array([[10.]])
    """
    p = points3(points)
    out = np.zeros((len(p), len(zones)))
    for j, z in enumerate(zones):
        lo, hi = _span(z)
        out[:, j] = np.hypot(_plane_distance(p[:, :2], z), _gap(p[:, 2], lo, hi))
    return out


def _golden_min(f: Callable[[np.ndarray], np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """Elementwise ``min over t in [0, 1] of f(t)`` for ``f`` convex in ``t``, by golden
    section (exact up to rounding: the bracket shrinks to ~1e-19)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    lo, hi = np.zeros(shape), np.ones(shape)
    c, d = hi - g, lo + g
    fc, fd = f(c), f(d)
    for _ in range(_GOLDEN_STEPS):
        left = fc <= fd  # the minimum lies in [lo, d]
        lo, hi = np.where(left, lo, c), np.where(left, d, hi)
        fresh = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        ff = f(fresh)
        c, d, fc, fd = (np.where(left, fresh, d), np.where(left, c, fresh),
                        np.where(left, ff, fd), np.where(left, fc, ff))
    return np.minimum(np.minimum(fc, fd), np.minimum(f(np.zeros(shape)), f(np.ones(shape))))


def _cylinder_segments(a: np.ndarray, b: np.ndarray, z: Cylinder) -> np.ndarray:
    """``(K,)`` exact distance from segments ``a-b`` ``(K, 3)`` to the cylinder: the distance
    along the segment is convex (the solid is convex), so golden section finds its min."""
    lo, hi = _span(z)
    centre = np.asarray(z.centre)

    def f(t):
        p = a + t[:, None] * (b - a)
        plane = np.maximum(0.0, np.linalg.norm(p[:, :2] - centre, axis=-1) - z.radius)
        return np.hypot(plane, _gap(p[:, 2], lo, hi))

    return _golden_min(f, (len(a),))


def _prism_segments(a: np.ndarray, b: np.ndarray, z: Prism) -> np.ndarray:
    """``(K,)`` exact distance from segments ``a-b`` ``(K, 3)`` to the prism R x I.

    The distance is the smaller of (1) the vertical gap to I over the parts of the segment
    whose plane projection lies in R (found by cutting the segment where it crosses R's
    edges), and (2) over the whole segment, ``hypot(distance to an edge, gap to I)`` per
    edge, convex in the segment's parameter (golden section). (2) never undercuts the
    true distance, and equals it wherever the projection is outside R.
    """
    lo, hi = _span(z)
    ring = np.asarray(z.vertices)
    e0, e = ring, np.roll(ring, -1, axis=0) - ring  # (V, 2)
    h, dh = a[:, None, :2], (b - a)[:, None, :2]  # (K, 1, 2)
    # (1) where the projection crosses the edges: h + t dh = e0 + s e, t, s in [0, 1]
    den = _cross(dh, e)
    safe = np.where(den != 0, den, 1.0)
    t, s = _cross(e0 - h, e) / safe, _cross(e0 - h, dh) / safe
    cut = (den != 0) & (t >= 0) & (t <= 1) & (s >= 0) & (s <= 1)
    ends = np.zeros((len(a), 2))
    ends[:, 1] = 1.0
    cuts = np.sort(np.concatenate([ends, np.where(cut, t, 0.0)], axis=1), axis=1)  # (K, V + 2)
    mid = (cuts[:, :-1] + cuts[:, 1:]) / 2.0  # inside or outside is constant between cuts
    inside = _inside(h + mid[..., None] * dh, ring)
    dz = (b - a)[:, None, 2]
    z0, z1 = a[:, None, 2] + cuts[:, :-1] * dz, a[:, None, 2] + cuts[:, 1:] * dz
    vertical = np.maximum(0.0, np.maximum(lo - np.maximum(z0, z1), np.minimum(z0, z1) - hi))
    over = np.min(np.where(inside, vertical, np.inf), axis=1)

    # (2) distance to each edge's wall, convex per edge
    def f(u):
        p = a[:, None] + u[..., None] * (b - a)[:, None]  # (K, V, 3)
        w = p[..., :2] - e0
        ee = np.sum(e * e, axis=-1)
        r = np.clip(np.sum(w * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        return np.hypot(np.linalg.norm(w - r[..., None] * e, axis=-1), _gap(p[..., 2], lo, hi))

    walls = np.min(_golden_min(f, (len(a), len(ring))), axis=1)
    return np.minimum(over, walls)


def _segments(points: Any) -> tuple[np.ndarray, np.ndarray]:
    """Segment ends ``(K, 3)``; one point is a zero-length segment."""
    p = points3(points)
    return (p, p) if len(p) == 1 else (p[:-1], p[1:])


_CHUNK = 4096
"""Segments measured at a time (bounds the temporaries: (chunk, V, 3) float64 arrays)."""


def _segment_zone(a: np.ndarray, b: np.ndarray, z: Zone) -> np.ndarray:
    """``(K,)`` exact distances from segments ``a-b`` to one zone, in chunks."""
    f = _cylinder_segments if isinstance(z, Cylinder) else _prism_segments
    parts = [f(a[i:i + _CHUNK], b[i:i + _CHUNK], z) for i in range(0, len(a), _CHUNK)]
    return np.concatenate(parts) if parts else np.zeros(0)


def segment_distances(points: Any, zones: Sequence[Zone]) -> np.ndarray:
    """``(K, Z)`` exact Euclidean distance from each straight segment of the polyline
    ``points`` ``(M, 3)`` (``K = M - 1``; one point: ``K = 1``) to each zone solid, 0 where
    the segment meets it (metres).

    Example:
      >>> d = segment_distances([(-10, 8, 50), (10, 8, 50)], [Cylinder((0, 0), 5.0)])
      >>> d.round(9).tolist()
      [[3.0]]
    """
    a, b = _segments(points)
    return np.stack([_segment_zone(a, b, z) for z in zones], axis=1) if zones else np.zeros(
        (len(a), 0))


def _boxes_apart(a: np.ndarray, b: np.ndarray, z: Zone) -> np.ndarray:
    """``(K,)`` distance between each segment's bounding box and the zone's: a lower bound
    on the segment's distance to the zone."""
    if isinstance(z, Cylinder):
        zlo = np.array([z.centre[0] - z.radius, z.centre[1] - z.radius, _span(z)[0]])
        zhi = np.array([z.centre[0] + z.radius, z.centre[1] + z.radius, _span(z)[1]])
    else:
        ring = np.asarray(z.vertices)
        zlo, zhi = np.append(ring.min(axis=0), _span(z)[0]), np.append(ring.max(axis=0),
                                                                        _span(z)[1])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return np.linalg.norm(np.maximum(0.0, np.maximum(zlo - hi, lo - zhi)), axis=1)


def clear_of_zones(points: Any, zones: Sequence[Zone],
                   deviation: float | np.ndarray = 0.0) -> tuple[bool, float, int]:
    """Exact check that a polyline keeps more than ``deviation`` from every zone solid.

    Args:
      points: ``(M, 3)`` the polyline (a curve's dense samples, or waypoints joined by
        straight legs), metres in the planning frame.
      zones: the :class:`Cylinder` and :class:`Prism` zones.
      deviation: how far the true path may stray from each chord (the caller bounds it for a
        curve; 0 for straight legs), a scalar or one per segment ``(M - 1,)``, >= 0.

    Returns:
      ``(ok, worst_depth, at_index)``: ``worst_depth`` is the largest ``deviation -
      distance(segment, zone)`` over segments and zones (the distance is 0 for a segment
      that meets a solid), so ``ok`` = ``worst_depth < 0``: every segment keeps a distance
      greater than ``deviation`` from every solid (a negative depth is the slack);
      ``at_index`` is that segment's index k (from point k to k + 1). Without zones
      ``(True, -inf, -1)``. Exact up to floating-point rounding.

    Example:
      >>> ok, depth, at = clear_of_zones([(-10, 8, 50), (10, 8, 50)],
      ...                                [Cylinder((0, 0), 5.0)], deviation=2.5)
      >>> ok, round(depth, 9), at
      (True, -0.5, 0)
    """
    a, b = _segments(points)
    dev = np.broadcast_to(np.asarray(deviation, np.float64), (len(a),)) if np.ndim(
        deviation) == 0 else np.asarray(deviation, np.float64)
    if dev.shape != (len(a),) or not (np.isfinite(dev).all() and (dev >= 0).all()):
        raise ValueError(f"deviation must be finite, >= 0, a scalar or ({len(a)},) per "
                         f"segment, got {deviation!r}")
    worst, at = -math.inf, -1
    for z in zones:
        # Cheap bounds first: a segment's depth lies between `high` (its first end's) and
        # `low` (its bounding box's); only segments whose `low` could beat the best `high`,
        # and whose bounds differ, need the exact distance.
        low = dev - _boxes_apart(a, b, z)
        high = dev - point_distances(a, [z])[:, 0]
        best = high.max()
        tol = 1e-12 * (1.0 + abs(best))
        near = np.flatnonzero((low > best + tol) & (low > high + tol))
        depth = high.copy()
        depth[near] = dev[near] - _segment_zone(a[near], b[near], z)
        k = int(np.argmax(depth))
        if depth[k] > worst:
            worst, at = float(depth[k]), k
    return worst < 0, worst, at
