"""Sweeping flights: a target area on the terrain grid, the share of it a path sees, and a
terrain-following lawn-mower path to seed the GA with.

The frame is the planner's: ``x`` east and ``y`` north in metres (terrain units). The area
is a set of the terrain's grid cells: cell ``(iy, ix)`` is the square of the grid's spacing
around grid point ``(origin[0] + ix * dx, origin[1] + iy * dy)``, its *centre*. A cell is
in the area when its centre lies inside the polygon (even-odd rule over all rings, so holes
are holes; a centre exactly on an edge may fall either way) or its mask entry is True.

A cell is *seen* by a path when some curve sample lies within ``footprint`` metres of its
centre horizontally (the sensor looks straight down with a fixed ground radius; how high
the sample flies does not widen it). Optionally a sample sees only while it flies at most
``max_height`` metres above the ground under it (default: no limit). The share of the area
a curve sees is :func:`coverage`; the cost term :class:`jaxpath.costs.coverage.Coverage`
is its traced twin (the share *not* seen).

Coverage is measured at curve samples, not along the continuous curve: a cell whose centre
is ``d < footprint`` from the curve is seen when a sample lies within
``sqrt(footprint^2 - d^2)`` of its nearest point, so samples should lie well under a
footprint apart (``CostSettings.samples`` of at least ``2 * length / footprint``).

:func:`lawnmower` plans the classic boustrophedon: lanes ``2 * footprint * overlap`` apart
along the area's longer side, each clipped to the area, flown alternately, ``altitude``
above the ground at every waypoint. Its waypoints, used as B-spline control points (the
clamped spline stays near its control polygon), seed the GA's initial population through
``jaxpath.run(..., initial_paths=[waypoints])``; ``CostSettings.max_points`` must hold
them (``max_points >= len(waypoints)``, with room for the GA's insertions). A sweep,
as ``tests/test_sweep.py`` plans one (the mission's ends are the lawn-mower's)::

    way, length = lawnmower(area, terrain, footprint=4.0, altitude=10.0)
    term = jaxpath.costs.coverage.Coverage(area=area, footprint=4.0, weight=4.0)
    cs = jaxpath.presets.SAFE_COST.replace(samples=200, max_points=len(way) + 6,
                                           extra_terms=(term,))
    r = jaxpath.run(terrain, way[0], way[-1], cs, ga_settings, seeds, initial_paths=[way])
    term.done(r.best_points, r.best_counts)  # coverage >= term.target, per run

Example:
  >>> import jaxpath
  >>> t = jaxpath.Terrain.from_array(np.zeros((48, 48)))
  >>> mask = np.zeros((48, 48), bool)
  >>> mask[4:44, 4:44] = True
  >>> area = area_from_mask(mask, t)
  >>> area.count, area.capacity
  (1600, 1792)
  >>> way, length = lawnmower(area, t, footprint=4.0, altitude=10.0, overlap=1.0)
  >>> len(way), round(length, 1), coverage(area, densify(way, 0.25), 4.0)
  (30, 227.0, 1.0)
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from jaxpath import geojson
from jaxpath.checks import points3
from jaxpath.terrain.geo import Georef
from jaxpath.terrain.grid import Terrain

__all__ = ["AREA_BLOCK", "Area", "area_from_geojson", "area_from_mask", "area_from_polygons",
           "coverage", "densify", "lawnmower", "polyline_length", "seen"]

AREA_BLOCK = 256
"""Area capacity is rounded up to a multiple of this (areas a few cells apart in size share
one compiled program)."""
_CHUNK = 1 << 21
"""Cell-sample pairs measured at a time on the host (float64 temporaries of 32 MiB)."""


# ------------------------------------------------------------------------------ the area


_FIELDS = ("centres", "live")


@jax.tree_util.register_pytree_node_class
class Area:
    """A target area: the centres of its terrain grid cells, padded to a capacity M, a
    pytree whose two leaves are traced.

    Attributes:
      centres: ``(M, 2)`` float32 cell centres ``(x, y)``, metres (padding: the first
        live centre, so padding stays on the grid).
      live: ``(M,)`` bool, False for padding.

    Immutable; compared and hashed by identity; its short ``repr`` (counts and a digest)
    keeps settings records short. Made on the host by :func:`area_from_mask`,
    :func:`area_from_polygons` or :func:`area_from_geojson`.
    """

    __slots__ = _FIELDS

    def __init__(self, centres, live) -> None:
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "live", live)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Area is immutable (cannot set {name})")

    def __reduce__(self):
        return Area, (self.centres, self.live)

    def tree_flatten(self) -> tuple[tuple[Any, ...], None]:
        return (self.centres, self.live), None

    @classmethod
    def tree_unflatten(cls, aux: None, leaves) -> Area:
        del aux
        return cls(*leaves)  # leaves may be tracers or placeholders: no checks

    @property
    def capacity(self) -> int:
        """M, the shape that compiles."""
        return int(np.shape(self.live)[0])

    @property
    def count(self) -> int:
        """Live cells (host)."""
        return int(np.asarray(self.live).sum())

    def cells(self) -> np.ndarray:
        """``(count, 2)`` float64 centres of the live cells (host)."""
        return np.asarray(self.centres, np.float64)[np.asarray(self.live, bool)]

    def __repr__(self) -> str:
        try:  # host arrays: counts and a digest of the numbers (not inside traced code)
            c, live = np.asarray(self.centres), np.asarray(self.live)
            digest = hashlib.sha1(c.tobytes() + live.tobytes()).hexdigest()[:16]
            return f"Area({int(live.sum())}/{self.capacity} cells, sha1 {digest})"
        except Exception:  # tracers
            return f"Area(capacity={self.capacity})"


def _grid(terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """``(xs (nx,), ys (ny,))`` float64 grid-point (cell-centre) coordinates."""
    if not isinstance(terrain, Terrain) or np.ndim(terrain.heights) != 2:
        raise ValueError("the area needs one jaxpath.Terrain (heights (ny, nx))")
    ny, nx = terrain.shape
    (ox, oy), (dx, dy) = (np.asarray(terrain.origin, np.float64),
                          np.asarray(terrain.spacing, np.float64))
    return ox + dx * np.arange(nx), oy + dy * np.arange(ny)


def _pack(cells: np.ndarray, capacity: int | None) -> Area:
    need = len(cells)
    if need == 0:
        raise ValueError("the area holds no cell centre of the terrain grid")
    if capacity is None:
        capacity = -(-need // AREA_BLOCK) * AREA_BLOCK
    elif (isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer))
          or capacity < need):
        raise ValueError(f"area capacity={capacity!r} must be an integer >= {need} (its cells)")
    centres = np.empty((int(capacity), 2), np.float32)
    centres[:] = cells[0]
    centres[:need] = cells
    return Area(centres=centres, live=np.arange(capacity) < need)


def area_from_mask(mask: Any, terrain: Terrain, *, capacity: int | None = None) -> Area:
    """The area of the True entries of a boolean ``mask`` ``(ny, nx)`` on the terrain grid
    (``mask[iy, ix]``: the cell around grid point ``(ix, iy)``, as ``terrain.heights``).

    Args:
      capacity: M (default the cell count rounded up to a multiple of :data:`AREA_BLOCK`).

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((4, 5)), spacing=10.0)
      >>> m = np.zeros((4, 5), bool)
      >>> m[1, 2:4] = True
      >>> area_from_mask(m, t, capacity=4).cells().tolist()
      [[20.0, 10.0], [30.0, 10.0]]
    """
    xs, ys = _grid(terrain)
    m = np.asarray(mask)
    if m.dtype != bool:
        raise ValueError(f"the area mask must be boolean, got dtype {m.dtype}")
    if m.shape != (len(ys), len(xs)):
        raise ValueError(f"the area mask has shape {m.shape}, the terrain grid "
                         f"{(len(ys), len(xs))}")
    iy, ix = np.nonzero(m)
    return _pack(np.column_stack([xs[ix], ys[iy]]), capacity)


def _crossings(x: np.ndarray, y: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """``(P,)`` int: edges of the closed ``ring`` ``(V, 2)`` a ray from each point towards
    +x crosses (odd: inside, by the even-odd rule)."""
    a, b = ring, np.roll(ring, -1, axis=0)
    out = np.zeros(len(x), np.int64)
    for (ax, ay), (bx, by) in zip(a, b, strict=True):  # per edge: memory O(P)
        if ay == by:
            continue  # horizontal edges never straddle
        straddle = (ay > y) != (by > y)
        out += straddle & (x < ax + (y - ay) * (bx - ax) / (by - ay))
    return out


def _ring(ring: Any, where: str) -> np.ndarray:
    try:
        v = np.array([[p[0], p[1]] for p in ring], np.float64).reshape(-1, 2)
    except (TypeError, IndexError, ValueError):
        raise ValueError(f"{where}: a ring must be [x, y] positions, got {ring!r}") from None
    if not np.isfinite(v).all():
        raise ValueError(f"{where}: ring coordinates must be finite")
    if len(v) > 1 and (v[0] == v[-1]).all():
        v = v[:-1]  # GeoJSON closes its rings
    if len(v) < 3:
        raise ValueError(f"{where}: a ring needs at least 3 distinct vertices, got {len(v)}")
    return v


def area_from_polygons(polygons: Sequence[Sequence[Any]], terrain: Terrain, *,
                       capacity: int | None = None) -> Area:
    """The area of the grid cells whose centres lie inside any of ``polygons``.

    Args:
      polygons: a list of polygons, each a list of rings (the outer ring, then any holes),
        each ring ``[(x, y), ...]`` metres in the planning frame, closed or not. A cell
        centre is inside a polygon by the even-odd rule over its rings.
      terrain: the grid (cells outside its extent do not exist).
      capacity: M (default the cell count rounded up to a multiple of :data:`AREA_BLOCK`).

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((10, 10)))
      >>> square = [[(1.5, 1.5), (4.5, 1.5), (4.5, 4.5), (1.5, 4.5)]]
      >>> area_from_polygons([square], t).count
      9
    """
    xs, ys = _grid(terrain)
    inside = np.zeros((len(ys), len(xs)), bool)
    for j, rings in enumerate(polygons):
        if isinstance(rings, (str, bytes)) or not len(rings):
            raise ValueError(f"polygon {j}: needs a list of rings (outer first)")
        rings = [_ring(r, f"polygon {j}, ring {k}") for k, r in enumerate(rings)]
        lo, hi = rings[0].min(axis=0), rings[0].max(axis=0)  # the outer ring's box
        cx = np.flatnonzero((xs >= lo[0]) & (xs <= hi[0]))
        cy = np.flatnonzero((ys >= lo[1]) & (ys <= hi[1]))
        if not (cx.size and cy.size):
            continue
        gx, gy = np.meshgrid(xs[cx], ys[cy])
        odd = sum(_crossings(gx.ravel(), gy.ravel(), r) for r in rings) % 2 == 1
        inside[np.ix_(cy, cx)] |= odd.reshape(gx.shape)
    return area_from_mask(inside, terrain, capacity=capacity)


def _geojson_polygons(f: Any, georef: Georef | None, where: str) -> list[list[np.ndarray]]:
    if not isinstance(f, dict) or f.get("type") != "Feature":
        raise ValueError(f"{where}: not a GeoJSON Feature")
    geom = f.get("geometry")
    if not isinstance(geom, dict):
        raise ValueError(f"{where}: needs a geometry object")
    kind, coords = geom.get("type"), geom.get("coordinates")
    if kind == "Polygon":
        polys = [coords]
    elif kind == "MultiPolygon":
        polys = coords
    else:
        raise ValueError(f"{where}: geometry type {kind!r} is not an area (Polygon or "
                         "MultiPolygon)")
    if not isinstance(polys, list) or not polys:
        raise ValueError(f"{where}: {kind} needs coordinates, got {coords!r}")
    out = []
    for j, rings in enumerate(polys):
        if not isinstance(rings, list) or not rings:
            raise ValueError(f"{where}, polygon {j}: needs a list of rings, got {rings!r}")
        local = []
        for k, r in enumerate(rings):
            v = _ring(r, f"{where}, polygon {j}, ring {k}")
            if georef is not None:
                x, y = georef.from_lonlat(v[:, 0], v[:, 1])
                v = np.column_stack([np.asarray(x, np.float64), np.asarray(y, np.float64)])
            local.append(v)
        out.append(local)
    return out


def area_from_geojson(path: str | os.PathLike[str], terrain: Terrain,
                      georef: Georef | None = None, *, capacity: int | None = None) -> Area:
    """The area of a GeoJSON FeatureCollection (or Feature) of Polygons and MultiPolygons:
    the grid cells whose centres lie inside any of them (holes are holes).

    Coordinates are lon/lat degrees converted with ``georef.from_lonlat`` when ``georef``
    is given (any object with ``from_lonlat(lon, lat) -> (x, y)``, such as a georeferenced
    terrain's), else the planning frame's x, y (metres). Properties are ignored.

    Errors (``ValueError``) name the file, the feature and the problem.

    Example:
      >>> import json, tempfile, jaxpath
      >>> f = {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon",
      ...      "coordinates": [[[1.5, 1.5], [4.5, 1.5], [4.5, 4.5], [1.5, 4.5], [1.5, 1.5]]]}}
      >>> p = os.path.join(tempfile.mkdtemp(), "area.geojson")
      >>> _ = open(p, "w").write(json.dumps(f))
      >>> area_from_geojson(p, jaxpath.Terrain.from_array(np.zeros((10, 10)))).count
      9
    """
    found = geojson.features(path)
    polygons = [poly for i, f in enumerate(found)
                for poly in _geojson_polygons(f, georef, f"{path}: feature {i}")]
    if not polygons:
        raise ValueError(f"{path}: no polygon")
    try:
        return area_from_polygons(polygons, terrain, capacity=capacity)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


# ------------------------------------------------------------------------------ coverage


def _footprint(footprint: Any) -> float:
    f = float(footprint)
    if not (0.0 < f < math.inf):
        raise ValueError(f"footprint={footprint!r} must be a finite number > 0 (metres)")
    return f


def seen(area: Area, curve: Any, footprint: float, *, terrain: Terrain | None = None,
         max_height: float | None = None) -> np.ndarray:
    """``(M,)`` bool: each area cell is seen by some sample of ``curve`` ``(S, 3)`` (within
    ``footprint`` metres horizontally, and, when ``max_height`` is given, at most that high
    above ``terrain``'s ground under it); padding cells are False. Host side, float64.

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((4, 4)))
      >>> a = area_from_mask(np.ones((4, 4), bool), t, capacity=16)
      >>> int(seen(a, [(0.0, 0.0, 5.0)], 1.0).sum())
      3
    """
    c = points3(curve, "curve")
    r2 = _footprint(footprint) ** 2
    if max_height is not None:
        if terrain is None:
            raise ValueError("seen: max_height needs the terrain (heights above the ground)")
        c = c[c[:, 2] - terrain.height(c[:, 0], c[:, 1]) <= float(max_height)]
    live = np.asarray(area.live, bool)
    cells = np.asarray(area.centres, np.float64)
    out = np.zeros(len(live), bool)
    if not len(c):
        return out
    step = max(1, _CHUNK // len(c))
    for i in range(0, len(cells), step):  # blocks of cells: (block, S) temporaries
        d = cells[i:i + step, None, :] - c[None, :, :2]
        out[i:i + step] = (np.einsum("msk,msk->ms", d, d) <= r2).any(axis=1)
    return out & live


def coverage(area: Area, curve: Any, footprint: float, *, terrain: Terrain | None = None,
             max_height: float | None = None) -> float:
    """The share of the area's cells (in [0, 1]) seen by the samples of ``curve`` ``(S, 3)``
    (see :func:`seen`): the exact host reference of
    :class:`jaxpath.costs.coverage.Coverage` (which scores ``1 - coverage``).

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((4, 4)))
      >>> a = area_from_mask(np.ones((4, 4), bool), t)
      >>> coverage(a, [(0.0, 0.0, 5.0)], 1.0)
      0.1875
    """
    return float(seen(area, curve, footprint, terrain=terrain, max_height=max_height).sum()
                 / max(area.count, 1))


# ------------------------------------------------------------------------------ lawn-mower


def polyline_length(points: Any) -> float:
    """Length (metres) of the polyline ``points`` ``(K, 3)``."""
    p = np.asarray(points, np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def densify(points: Any, step: float) -> np.ndarray:
    """``(K', 3)`` the polyline ``points`` ``(K, 3)`` resampled at most ``step`` metres
    apart (its vertices kept): the straight legs as curve samples, for :func:`coverage`.

    Example:
      >>> densify([(0, 0, 0), (1, 0, 0)], 0.5).tolist()
      [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]
    """
    p = np.asarray(points, np.float64)
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        m = max(1, math.ceil(np.linalg.norm(b - a) / step))
        out.append(a + np.outer(np.arange(1, m + 1) / m, b - a))
    return np.concatenate(out)


def _lanes(cells: np.ndarray, spacing: float) -> list[tuple[float, float, float]]:
    """``[(across, along_start, along_end), ...]`` the lanes over ``cells`` ``(M, 2)``
    given as ``(along, across)``: centred across the cells' extent, ``spacing`` apart, each
    from the first to the last cell of its strip (``|across - lane| <= spacing / 2``);
    empty strips (gaps of a non-convex area) get no lane."""
    lo, hi = cells[:, 1].min(), cells[:, 1].max()
    n = max(1, math.ceil((hi - lo) / spacing - 1e-9))
    mid = (lo + hi) / 2.0
    out = []
    for k in range(n):
        c = mid + (k - (n - 1) / 2.0) * spacing
        strip = cells[np.abs(cells[:, 1] - c) <= spacing / 2.0 + 1e-9 * spacing, 0]
        if strip.size:
            out.append((c, float(strip.min()), float(strip.max())))
    return out


def lawnmower(area: Area, terrain: Terrain, footprint: float, altitude: float, *,
              overlap: float = 0.9, step: float | None = None, source: Any = None,
              destination: Any = None) -> tuple[np.ndarray, float]:
    """A terrain-following boustrophedon over the area: ``(waypoints (K, 3), length)``.

    Lanes run parallel to the longer side of the area cells' bounding box, ``2 * footprint
    * overlap`` metres apart and centred across it (so every cell lies within ``footprint
    * overlap`` of a lane, and within ``footprint`` when ``overlap <= 1``); each lane spans
    the cells of its strip, from the first to the last, and they are flown alternately,
    joined by straight legs. Waypoints lie along every lane at most ``step`` metres apart
    and at each lane's ends, each ``altitude`` metres above the ground under it.

    Args:
      area: the target area; terrain: its terrain.
      footprint: the sensor's ground radius, metres (> 0).
      altitude: metres above the ground (> 0; keep it inside the clearance band).
      overlap: lane spacing as a share of the footprint's diameter (default 0.9: swaths
        overlap by a tenth, room for a B-spline through the waypoints to cut corners and
        for the curve's samples); > 0.
      step: the largest waypoint spacing along a lane, metres (default the lane spacing).
        Waypoints follow the ground; finer steps follow rough ground closer, at more
        control points.
      source, destination: optional ``(3,)`` points flown first and last (else the first
        lane's start and the last lane's end are the path's ends).

    Returns:
      ``(waypoints, length)``: ``(K, 3)`` float64 metres, and the polyline's length in
      metres. As B-spline control points (``jaxpath.run(..., initial_paths=[waypoints])``)
      the path needs ``CostSettings.max_points >= K``.

    Example:
      >>> import jaxpath
      >>> t = jaxpath.Terrain.from_array(np.zeros((20, 30)))
      >>> a = area_from_mask(np.ones((20, 30), bool), t)
      >>> way, length = lawnmower(a, t, footprint=5.0, altitude=10.0, overlap=1.0, step=29.0)
      >>> way[:3].tolist(), length
      ([[0.0, 4.5, 10.0], [29.0, 4.5, 10.0], [29.0, 14.5, 10.0]], 68.0)
    """
    f = _footprint(footprint)
    for name, v in (("altitude", altitude), ("overlap", overlap)):
        if not (0.0 < float(v) < math.inf):
            raise ValueError(f"lawnmower: {name}={v!r} must be a finite number > 0")
    spacing = 2.0 * f * float(overlap)
    step = spacing if step is None else float(step)
    if not (0.0 < step < math.inf):
        raise ValueError(f"lawnmower: step={step!r} must be a finite number > 0")
    cells = area.cells()
    along_x = np.ptp(cells[:, 0]) >= np.ptp(cells[:, 1])
    order = (0, 1) if along_x else (1, 0)  # (along, across) axes
    way = []
    for k, (c, a0, a1) in enumerate(_lanes(cells[:, order], spacing)):
        if k % 2:
            a0, a1 = a1, a0  # boustrophedon: every other lane backwards
        m = max(1, math.ceil(abs(a1 - a0) / step))
        along = a0 + (a1 - a0) * np.arange(m + 1) / m
        lane = np.empty((m + 1, 2))
        lane[:, order[0]], lane[:, order[1]] = along, c
        way.append(lane)
    xy = np.concatenate(way)
    pts = np.column_stack([xy, terrain.height(xy[:, 0], xy[:, 1]) + float(altitude)])
    if source is not None:
        pts = np.vstack([np.reshape(np.asarray(source, np.float64), (1, 3)), pts])
    if destination is not None:
        pts = np.vstack([pts, np.reshape(np.asarray(destination, np.float64), (1, 3))])
    return pts, polyline_length(pts)
