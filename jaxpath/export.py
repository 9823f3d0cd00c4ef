"""A planned path as waypoints an autopilot loads (host-side NumPy, compiles nothing).

The dense curve of a plan (``(M, 3)`` samples, terrain units = metres) becomes a short list
of straight legs in three steps:

- :func:`waypoints`: Douglas-Peucker simplification, every dense sample within
  ``max_deviation`` of the polyline through the picked samples;
- :func:`leg_clearance`: the exact least and greatest height above the bilinear terrain
  along each straight leg (an autopilot flies the legs, not the spline);
- :func:`safe_waypoints`: the two together, legs refined with more curve samples until each
  leg's exact clearance lies in ``[d_min, d_max]`` (and a caller's ``leg_ok``, e.g. a
  no-fly-zone check, accepts it).

The writers take ``(K, 3)`` arrays of (longitude deg, latitude deg, altitude m) the caller
has already converted from the terrain's frame: :func:`write_wpl` (QGroundControl WPL 110,
``.waypoints``), :func:`write_plan` (QGroundControl ``.plan`` JSON, with exclusion fences),
:func:`write_geojson` (a LineString) and :func:`export`, which picks one by the extension.
Every file is written atomically (:func:`jaxpath.io.write_atomic`): a crash never leaves a
half-written mission, and never destroys an earlier one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxpath.checks import points3
from jaxpath.io import write_atomic
from jaxpath.terrain.grid import Terrain

__all__ = [
    "FORMATS",
    "export",
    "leg_clearance",
    "safe_waypoints",
    "waypoints",
    "write_geojson",
    "write_plan",
    "write_wpl",
]

MAV_FRAME_GLOBAL = 0
"""Altitude in metres above mean sea level."""
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
"""Altitude in metres above the terrain (the autopilot's own terrain data)."""
MAV_CMD_NAV_WAYPOINT = 16
FRAMES = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_TERRAIN_ALT)
FORMATS = (".waypoints", ".plan", ".geojson")
_ALTITUDE_REFERENCE = {MAV_FRAME_GLOBAL: "metres above mean sea level",
                       MAV_FRAME_GLOBAL_TERRAIN_ALT: "metres above terrain"}


# ---------------------------------------------------------------------------------------------
# Validation


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not v > 0:  # NaN too
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _lonlatalt(a) -> np.ndarray:
    """``(K, 3)`` (lon, lat, alt), K >= 1, finite, lon in [-180, 180], lat in [-90, 90]."""
    p = points3(a, "lonlatalt", 1)
    bad = (np.abs(p[:, 0]) > 180) | (np.abs(p[:, 1]) > 90)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(f"lonlatalt must be (lon deg in [-180, 180], lat deg in [-90, 90], "
                         f"alt m): row {row} = {p[row].tolist()} (lat and lon swapped?)")
    return p


def _frame(frame) -> int:
    if frame not in FRAMES:
        raise ValueError(f"frame must be {MAV_FRAME_GLOBAL} (MAV_FRAME_GLOBAL, metres above "
                         f"mean sea level) or {MAV_FRAME_GLOBAL_TERRAIN_ALT} "
                         f"(MAV_FRAME_GLOBAL_TERRAIN_ALT, metres above terrain), got {frame!r}")
    return int(frame)


# ---------------------------------------------------------------------------------------------
# Simplification


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N,)`` 3-D distance of points ``p`` to segments ``[a, b]`` (all ``(N, 3)``)."""
    ab, ap = b - a, p - a
    den = np.einsum("ij,ij->i", ab, ab)
    # A zero-length segment (a hover, a closed loop's ends) is its point: t = 0.
    t = np.clip(np.einsum("ij,ij->i", ap, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return np.linalg.norm(ap - t[:, None] * ab, axis=1)


def _farthest(curve: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """For each span ``lo[j] < hi[j] - 1`` of sample indices: the sample strictly between its
    ends farthest from the chord ``curve[lo[j]] -> curve[hi[j]]`` (the first of equals) and
    that distance. All spans at once: one ``(sum of lengths,)`` pass, no loop per span."""
    counts = hi - lo - 1
    span = np.repeat(np.arange(lo.size), counts)
    starts = np.cumsum(counts) - counts
    inner = lo[span] + 1 + np.arange(span.size) - starts[span]
    d = _segment_distance(curve[inner], curve[lo[span]], curve[hi[span]])
    best = np.lexsort((-d, span))[starts]  # spans are contiguous; each group's largest first
    return inner[best], d[best]


def _split(curve: np.ndarray, tol: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Douglas-Peucker on the spans ``lo[j] -> hi[j]``, iterative and breadth-first: each
    round splits every span still farther than ``tol`` from its chord at its farthest
    sample. Returns the indices it adds (unsorted)."""
    added = []
    while True:
        open_ = hi - lo > 1
        lo, hi = lo[open_], hi[open_]
        if lo.size == 0:
            return np.concatenate(added, dtype=np.int64) if added else np.zeros(0, np.int64)
        far, dist = _farthest(curve, lo, hi)
        split = dist > tol
        added.append(far[split])
        lo = np.concatenate([lo[split], far[split]])
        hi = np.concatenate([far[split], hi[split]])


def _simplify(curve: np.ndarray, tol: float) -> np.ndarray:
    """Sorted indices of the samples Douglas-Peucker keeps (first and last included)."""
    m = curve.shape[0]
    ends = np.array([0, m - 1])
    return np.sort(np.concatenate([ends, _split(curve, tol, ends[:1], ends[1:])]))


def waypoints(curve: np.ndarray, max_deviation: float) -> np.ndarray:
    """A subset of the dense curve's samples whose polyline stays near the whole curve.

    Args:
      curve: ``(M, 3)`` dense curve samples in order, M >= 2 (terrain units, metres).
      max_deviation: > 0, metres: every sample lies within this 3-D distance of the polyline
        through the returned ones (of the leg between the two picked samples around it).

    Returns:
      ``(K, 3)`` rows of ``curve`` in order, 2 <= K <= M, the first and last always included
      (Douglas-Peucker, iterative).

    Example:
      >>> c = np.array([[0, 0, 0], [1, 0.01, 0], [2, 0, 0], [2, 1, 0]], float)
      >>> waypoints(c, 0.1).tolist()
      [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]]
    """
    c = points3(curve, "curve", 2)
    return c[_simplify(c, _positive(max_deviation, "max_deviation"))]


# ---------------------------------------------------------------------------------------------
# Exact clearance of straight legs


def _crossings(f0: np.ndarray, f1: np.ndarray, top: int):
    """Leg parameters ``s`` in (0, 1) where the grid coordinate ``f0 + s (f1 - f0)`` crosses
    an integer in ``[0, top]`` (a grid line, or an edge where clamping starts), with their
    legs' indices. Vectorised over legs and crossings."""
    lo, hi = np.minimum(f0, f1), np.maximum(f0, f1)
    k0 = np.maximum(np.floor(lo) + 1, 0)
    k1 = np.minimum(np.ceil(hi) - 1, top)
    counts = np.maximum(k1 - k0 + 1, 0).astype(np.int64)  # 0 where f0 == f1
    leg = np.repeat(np.arange(f0.size), counts)
    k = k0[leg] + np.arange(leg.size) - np.repeat(np.cumsum(counts) - counts, counts)
    return (k - f0[leg]) / (f1[leg] - f0[leg]), leg


def _pieces(terrain: Terrain, v: np.ndarray):
    """Split each leg ``v[j] -> v[j+1]`` where it crosses a grid line: returns per piece its
    leg, its parameter range ``[sa, sb]`` on the leg and its clearance quadratic
    ``g(u) = c0 + c1 u + c2 u^2`` over the piece's own parameter ``u`` in [0, 1]."""
    h = np.asarray(terrain.heights, np.float64)
    if h.ndim != 2:
        raise ValueError(f"leg_clearance needs one terrain; got heights of shape {h.shape}")
    ny, nx = h.shape
    (ox, oy), (dx, dy) = (np.asarray(terrain.origin, np.float64),
                          np.asarray(terrain.spacing, np.float64))
    fx, fy = (v[:, 0] - ox) / dx, (v[:, 1] - oy) / dy  # unclamped grid coordinates
    n = v.shape[0] - 1
    sx, lx = _crossings(fx[:-1], fx[1:], nx - 1)
    sy, ly = _crossings(fy[:-1], fy[1:], ny - 1)
    s = np.concatenate([np.zeros(n), np.ones(n), sx, sy])
    leg = np.concatenate([np.arange(n), np.arange(n), lx, ly])
    order = np.lexsort((s, leg))
    s, leg = s[order], leg[order]
    same = leg[1:] == leg[:-1]
    sa, sb, leg = s[:-1][same], s[1:][same], leg[:-1][same]

    def grid(f, top, at):  # clamped grid coordinate at leg parameter ``at``: linear per piece
        return np.clip(f[leg] + at * (f[leg + 1] - f[leg]), 0.0, top)

    # Any cell holding the piece gives the same heights (bilinear is continuous): the one
    # of its midpoint, clamped to the last cell like Terrain.height.
    ix = np.clip(np.floor(grid(fx, nx - 1.0, (sa + sb) / 2)), 0, nx - 2).astype(np.int64)
    iy = np.clip(np.floor(grid(fy, ny - 1.0, (sa + sb) / 2)), 0, ny - 2).astype(np.int64)
    # tx = ax + bx u and ty = ay + by u on the piece.
    ax, ay = grid(fx, nx - 1.0, sa) - ix, grid(fy, ny - 1.0, sa) - iy
    bx, by = grid(fx, nx - 1.0, sb) - ix - ax, grid(fy, ny - 1.0, sb) - iy - ay
    h00, h01, h10, h11 = h[iy, ix], h[iy, ix + 1], h[iy + 1, ix], h[iy + 1, ix + 1]
    # h = h00 + e1 tx + e2 ty + e3 tx ty, with tx, ty linear in u: a quadratic in u.
    e1, e2, e3 = h01 - h00, h10 - h00, h00 - h01 - h10 + h11
    z = v[:, 2]
    za = z[leg] + sa * (z[leg + 1] - z[leg])
    zb = z[leg] + sb * (z[leg + 1] - z[leg])
    c0 = za - (h00 + e1 * ax + e2 * ay + e3 * ax * ay)
    c1 = (zb - za) - (e1 * bx + e2 * by + e3 * (ax * by + bx * ay))
    c2 = -e3 * bx * by
    return leg, sa, sb, c0, c1, c2


def _per_leg(values: np.ndarray, where: np.ndarray, leg: np.ndarray, reduce):
    """Per leg: the reduced value over its pieces and the first piece's ``where`` holding it
    (pieces sorted by leg, every leg has at least one)."""
    starts = np.flatnonzero(np.r_[True, leg[1:] != leg[:-1]])
    best = reduce.reduceat(values, starts)
    hit = np.flatnonzero(values == best[leg])
    first = hit[np.r_[True, leg[hit][1:] != leg[hit][:-1]]]
    return best, where[first]


def leg_clearance(terrain: Terrain,
                  vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact least and greatest height above the bilinear terrain along each straight leg.

    The terrain is :class:`~jaxpath.terrain.grid.Terrain`'s bilinear height (clamped outside
    the grid, as :meth:`Terrain.height`). Each leg is split where it crosses a grid line
    ``x = const`` or ``y = const`` (and where it leaves the grid); on each piece the height
    is a quadratic in the leg's parameter and the leg's z linear, so the clearance is a
    quadratic whose extrema lie at the piece's ends or its vertex. All pieces of all legs
    are evaluated at once (a leg may cross thousands of cells).

    Args:
      terrain: one terrain (heights ``(ny, nx)``).
      vertices: ``(K, 3)`` waypoints, K >= 2, world coordinates (metres).

    Returns:
      ``(lo, hi, at_lo)``, each ``(K-1,)`` float64: per leg ``vertices[j] -> vertices[j+1]``
      the least and greatest ``z - h(x, y)`` (metres) and the 3-D distance from the leg's
      start where the least lies.

    Example:
      >>> t = Terrain.from_array(np.zeros((4, 4)))
      >>> lo, hi, at = leg_clearance(t, np.array([[0, 0, 5.0], [3, 0, 2.0]]))
      >>> float(lo[0]), float(hi[0]), round(float(at[0]), 4)  # at the end, 3-D length
      (2.0, 5.0, 4.2426)
    """
    v = points3(vertices, "vertices", 2)
    leg, sa, sb, c0, c1, c2 = _pieces(terrain, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        u_vertex = -c1 / (2 * c2)
    inside = (c2 != 0) & (u_vertex > 0) & (u_vertex < 1)
    u_vertex = np.where(inside, u_vertex, 0.0)
    # Candidates per piece: its two ends and, where it lies inside, the vertex.
    u = np.stack([np.zeros_like(c0), np.ones_like(c0), u_vertex], axis=1)
    g = c0[:, None] + u * (c1[:, None] + u * c2[:, None])
    valid = np.stack([np.ones_like(inside), np.ones_like(inside), inside], axis=1)
    s = sa[:, None] + u * (sb - sa)[:, None]
    rows = np.arange(c0.size)
    g_lo, g_hi = np.where(valid, g, np.inf), np.where(valid, g, -np.inf)
    pick_lo, pick_hi = np.argmin(g_lo, axis=1), np.argmax(g_hi, axis=1)
    lo, s_lo = _per_leg(g_lo[rows, pick_lo], s[rows, pick_lo], leg, np.minimum)
    hi, _ = _per_leg(g_hi[rows, pick_hi], s[rows, pick_hi], leg, np.maximum)
    length = np.linalg.norm(v[1:] - v[:-1], axis=1)
    return lo, hi, s_lo * length


# ---------------------------------------------------------------------------------------------
# Safe waypoints


def _bad_legs(terrain, v, d_min, d_max, leg_ok):
    """Per leg: whether it fails (band or ``leg_ok``), and its exact clearance."""
    lo, hi, at_lo = leg_clearance(terrain, v)
    ok = (lo >= d_min) & (hi <= d_max)
    if leg_ok is not None:
        verdict = np.asarray(leg_ok(v))
        if verdict.shape != ok.shape or verdict.dtype != np.bool_:
            raise ValueError(f"leg_ok must return a ({ok.size},) bool array (one per leg), "
                             f"got {verdict.dtype} of shape {verdict.shape}")
        ok &= verdict
    return ~ok, lo, hi, at_lo


def _failure(j, i0, arclen, lo, hi, at_lo, d_min, d_max) -> str:
    start = arclen[i0]
    where = f"leg {j} (curve samples {i0} to {i0 + 1}, from {start:.6g} m along the path)"
    if lo < d_min:
        what = (f"its clearance dips to {lo:.6g} m at {start + at_lo:.6g} m along the path, "
                f"{d_min - lo:.6g} m below d_min={d_min:g}; the dense curve itself leaves "
                "the band there")
    elif hi > d_max:
        what = (f"its clearance reaches {hi:.6g} m, {hi - d_max:.6g} m above d_max="
                f"{d_max:g}; the dense curve itself leaves the band there")
    else:
        what = "leg_ok rejects it"
    return f"no safe waypoints: {where} joins adjacent curve samples and still fails: {what}"


def safe_waypoints(terrain: Terrain, curve: np.ndarray, *, d_min: float, d_max: float,
                   max_deviation: float,
                   leg_ok: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """:func:`waypoints`, refined until every straight leg is safe.

    While a leg's exact clearance (:func:`leg_clearance`) leaves ``[d_min, d_max]``, or
    ``leg_ok`` rejects it, the dense curve sample between the leg's ends farthest from the
    leg is inserted (every failing leg at once per round), and the two new legs are split
    again where a sample lies farther than ``max_deviation`` from them, so the deviation
    bound of :func:`waypoints` still holds.

    Args:
      terrain: one terrain.
      curve: ``(M, 3)`` dense curve samples (metres), M >= 2.
      d_min, d_max: the clearance band, metres above the terrain, ``d_min < d_max``
        (infinite ends allowed).
      max_deviation: > 0, metres, as in :func:`waypoints`.
      leg_ok: optional ``leg_ok(vertices (K, 3)) -> (K-1,) bool``, True where leg
        ``vertices[j] -> vertices[j+1]`` is acceptable (how no-fly zones plug in).

    Returns:
      ``(K, 3)`` rows of ``curve``, first and last included.

    Raises:
      ValueError: a failing leg already joins adjacent curve samples (no sample left to
        insert): the message names the leg, where it lies along the path (metres along the
        dense curve) and by how much it fails.

    Example:
      >>> t = Terrain.from_array(np.zeros((4, 4)))
      >>> c = np.stack([np.linspace(0, 3, 31), np.zeros(31), np.full(31, 10.0)], axis=1)
      >>> safe_waypoints(t, c, d_min=5, d_max=50, max_deviation=1.0).shape
      (2, 3)
    """
    c = points3(curve, "curve", 2)
    d_min, d_max = float(d_min), float(d_max)
    if math.isnan(d_min) or math.isnan(d_max) or not d_min < d_max:
        raise ValueError(f"the band needs d_min < d_max, got d_min={d_min!r}, d_max={d_max!r}")
    tol = _positive(max_deviation, "max_deviation")
    idx = _simplify(c, tol)
    while True:
        bad, lo, hi, at_lo = _bad_legs(terrain, c[idx], d_min, d_max, leg_ok)
        if not bad.any():
            return c[idx]
        legs = np.flatnonzero(bad)
        stuck = legs[idx[legs + 1] - idx[legs] == 1]
        if stuck.size:
            j = int(stuck[0])
            arclen = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
            raise ValueError(_failure(j, int(idx[j]), arclen, lo[j], hi[j], at_lo[j], d_min,
                                      d_max))
        a, b = idx[legs], idx[legs + 1]
        far, _ = _farthest(c, a, b)
        # The new vertex moves its leg: split the two new legs again where samples now lie
        # farther than max_deviation from them.
        more = _split(c, tol, np.concatenate([a, far]), np.concatenate([far, b]))
        idx = np.sort(np.concatenate([idx, far, more]))


# ---------------------------------------------------------------------------------------------
# Writers


def _wpl_line(index: int, current: int, frame: int, lon: float, lat: float, alt: float) -> str:
    # P1 hold 0 s, P2 acceptance radius 0 (the autopilot's default), P3 pass-through, P4 yaw
    # 0: the value GCSs write in this format (ArduPilot ignores it; .plan writes null).
    fields = [str(index), str(current), str(frame), str(MAV_CMD_NAV_WAYPOINT), "0", "0", "0",
              "0", f"{lat:.8f}", f"{lon:.8f}", f"{alt:.3f}", "1"]
    return "\t".join(fields) + "\n"


def write_wpl(path: str | Path, lonlatalt: np.ndarray, *, frame: int,
              home_alt: float | None = None) -> Path:
    """Write a QGroundControl WPL 110 mission (``.waypoints``; ArduPilot, MAVProxy, QGC).

    Line 1 is ``QGC WPL 110``; then one tab-separated line per item, ``INDEX CURRENT FRAME
    COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE``. Item 0 is the home position (the first
    waypoint; current 1, frame 0); items 1..K are all K waypoints as MAV_CMD_NAV_WAYPOINT (16)
    in ``frame``. The first waypoint appears twice because readers (QGC, ArduPilot) take
    item 0 as home only and fly from item 1.

    Args:
      path: the file (its folder is created).
      lonlatalt: ``(K, 3)`` longitude deg, latitude deg, altitude m, K >= 1.
      frame: 0 (MAV_FRAME_GLOBAL: altitudes above mean sea level) or 10
        (MAV_FRAME_GLOBAL_TERRAIN_ALT: altitudes above the terrain).
      home_alt: home's altitude above mean sea level (default the first waypoint's altitude;
        with frame 10 pass it, or home holds a height above terrain; autopilots replace
        home at arming).

    Returns:
      The path. Lat/lon are written with 8 decimals (about 1 mm), altitudes with 3.

    Example:
      >>> write_wpl(tmp / "m.waypoints", [[8.5, 47.4, 500.0], [8.6, 47.4, 510.0]], frame=0).name
      'm.waypoints'
    """
    p, frame = _lonlatalt(lonlatalt), _frame(frame)
    alt0 = p[0, 2] if home_alt is None else float(home_alt)
    lines = ["QGC WPL 110\n", _wpl_line(0, 1, MAV_FRAME_GLOBAL, p[0, 0], p[0, 1], alt0)]
    lines += [_wpl_line(i + 1, 0, frame, *row) for i, row in enumerate(p.tolist())]
    text = "".join(lines)
    return write_atomic(path, lambda f: f.write(text.encode()))


def _circles(fence_circles) -> list[dict[str, Any]]:
    out = []
    for i, c in enumerate(fence_circles):
        lon, lat, r = _check_lonlat(c, f"fence_circles[{i}]", 3)
        if not r > 0:
            raise ValueError(f"fence_circles[{i}] radius must be > 0 metres, got {r!r}")
        out.append({"circle": {"center": [lat, lon], "radius": r}, "inclusion": False,
                    "version": 1})
    return out


def _check_lonlat(values, name: str, size: int) -> list[float]:
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (size,) or not np.isfinite(v).all() or abs(v[0]) > 180 or abs(v[1]) > 90:
        what = "(lon deg, lat deg, radius m)" if size == 3 else "(lon deg, lat deg)"
        raise ValueError(f"{name} must be a finite {what} with |lon| <= 180 and |lat| <= 90, "
                         f"got {values!r}")
    return v.tolist()


def _polygons(fence_polygons) -> list[dict[str, Any]]:
    out = []
    for i, poly in enumerate(fence_polygons):
        pts = [_check_lonlat(q, f"fence_polygons[{i}][{k}]", 2) for k, q in enumerate(poly)]
        if len(pts) > 1 and pts[0] == pts[-1]:
            pts = pts[:-1]  # a closed ring: QGC closes polygons itself
        if len(pts) < 3:
            raise ValueError(f"fence_polygons[{i}] needs at least 3 distinct vertices, got "
                             f"{len(pts)}")
        lon, lat = np.asarray(pts).T
        area2 = np.dot(lon, np.roll(lat, -1)) - np.dot(np.roll(lon, -1), lat)
        if area2 > 0:  # counter-clockwise (lon east, lat north); QGC's format is clockwise
            pts = pts[::-1]
        out.append({"polygon": [[lat, lon] for lon, lat in pts], "inclusion": False,
                    "version": 1})
    return out


def write_plan(path: str | Path, lonlatalt: np.ndarray, *, frame: int,
               fence_circles: Sequence[Sequence[float]] = (),
               fence_polygons: Sequence[Sequence[Sequence[float]]] = (),
               cruise_speed: float = 15.0, home_alt: float | None = None) -> Path:
    """Write a QGroundControl ``.plan`` (JSON): the mission, exclusion fences, no rally points.

    ``fileType`` "Plan", version 1, ``groundStation`` "jaxpath"; the mission (version 2,
    firmwareType 0 = MAV_AUTOPILOT_GENERIC, vehicleType 0, cruise speed ``cruise_speed`` m/s,
    hover speed 5 m/s) has ``plannedHomePosition`` [lat, lon, alt] at the first waypoint and
    one SimpleItem per waypoint: command 16, params ``[0, 0, 0, null, lat, lon, alt]`` (null:
    yaw unchanged), ``frame``, autoContinue, doJumpId 1..K. The geoFence (version 2) holds
    the circles ``{"circle": {"center": [lat, lon], "radius": r}, "inclusion": false,
    "version": 1}`` and the polygons ``{"polygon": [[lat, lon], ...], "inclusion": false,
    "version": 1}`` (vertices reordered clockwise, as the format asks).

    Args:
      path: the file.
      lonlatalt: ``(K, 3)`` longitude deg, latitude deg, altitude m, K >= 1.
      frame: 0 (above mean sea level) or 10 (above terrain), as in :func:`write_wpl`.
      fence_circles: ``(lon deg, lat deg, radius m)`` triples, no-fly circles.
      fence_polygons: sequences of at least 3 ``(lon deg, lat deg)``, no-fly polygons.
      cruise_speed: m/s, > 0 (default 15).
      home_alt: the planned home's altitude above mean sea level (default the first
        waypoint's altitude).

    Example:
      >>> write_plan(tmp / "m.plan", [[8.5, 47.4, 500.0], [8.6, 47.4, 510.0]], frame=0,
      ...            fence_circles=[(8.55, 47.41, 80.0)]).name
      'm.plan'
    """
    p, frame = _lonlatalt(lonlatalt), _frame(frame)
    speed = _positive(cruise_speed, "cruise_speed")
    alt0 = float(p[0, 2]) if home_alt is None else float(home_alt)
    items = [{"type": "SimpleItem", "command": MAV_CMD_NAV_WAYPOINT, "frame": frame,
              "params": [0, 0, 0, None, lat, lon, alt], "autoContinue": True,
              "doJumpId": i + 1} for i, (lon, lat, alt) in enumerate(p.tolist())]
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "jaxpath",
        "mission": {"version": 2, "firmwareType": 0, "vehicleType": 0,
                    "cruiseSpeed": speed, "hoverSpeed": 5.0, "items": items,
                    "plannedHomePosition": [float(p[0, 1]), float(p[0, 0]), alt0]},
        "geoFence": {"version": 2, "circles": _circles(fence_circles),
                     "polygons": _polygons(fence_polygons)},
        "rallyPoints": {"version": 2, "points": []},
    }
    text = json.dumps(plan, indent=2) + "\n"
    return write_atomic(path, lambda f: f.write(text.encode()))


def write_geojson(path: str | Path, lonlatalt: np.ndarray, *,
                  properties: dict[str, Any] | None = None) -> Path:
    """Write the waypoints as a GeoJSON FeatureCollection of one LineString Feature.

    Coordinates are ``[lon, lat, alt]``. The Feature's properties are ``{"altitude": "metres
    above mean sea level"}`` updated with ``properties`` (pass ``{"altitude": ...}`` to name
    another reference; GeoJSON readers otherwise assume heights above the WGS 84 ellipsoid).

    Args:
      path: the file.
      lonlatalt: ``(K, 3)`` longitude deg, latitude deg, altitude m, K >= 1 (a LineString
        needs two positions, so one waypoint is written twice).
      properties: JSON-able extra properties (default none).

    Example:
      >>> write_geojson(tmp / "m.geojson", [[8.5, 47.4, 500.0], [8.6, 47.4, 510.0]],
      ...               properties={"name": "plan 1"}).name
      'm.geojson'
    """
    p = _lonlatalt(lonlatalt)
    if p.shape[0] == 1:
        p = np.repeat(p, 2, axis=0)
    props = {"altitude": _ALTITUDE_REFERENCE[MAV_FRAME_GLOBAL], **(properties or {})}
    doc = {"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": props,
        "geometry": {"type": "LineString", "coordinates": p.tolist()}}]}
    text = json.dumps(doc, indent=2) + "\n"
    return write_atomic(path, lambda f: f.write(text.encode()))


def export(path: str | Path, lonlatalt: np.ndarray, *, frame: int = 0,
           fence_circles: Sequence[Sequence[float]] = (),
           fence_polygons: Sequence[Sequence[Sequence[float]]] = (),
           properties: dict[str, Any] | None = None, home_alt: float | None = None) -> Path:
    """Write the waypoints in the format the extension names (case-insensitive).

    ``.waypoints`` -> :func:`write_wpl`, ``.plan`` -> :func:`write_plan`, ``.geojson`` ->
    :func:`write_geojson` (its ``altitude`` property follows ``frame`` unless ``properties``
    names one). Fences need ``.plan``: the other two formats cannot hold them, and a no-fly
    zone is never dropped silently (ValueError).

    Args:
      path: the file; its suffix picks the format.
      lonlatalt: ``(K, 3)`` longitude deg, latitude deg, altitude m.
      frame: 0 (above mean sea level, default) or 10 (above terrain).
      fence_circles, fence_polygons: as in :func:`write_plan`.
      properties: GeoJSON properties (``.geojson`` only).
      home_alt: as in :func:`write_wpl` (``.waypoints``, ``.plan``).

    Example:
      >>> export(tmp / "m.plan", [[8.5, 47.4, 500.0], [8.6, 47.4, 510.0]]).suffix
      '.plan'
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"unknown export format {Path(path).suffix!r} ({path}); use one of "
                         f"{', '.join(FORMATS)}")
    frame = _frame(frame)
    if suffix != ".plan" and (len(fence_circles) or len(fence_polygons)):
        raise ValueError(f"{suffix} files cannot hold fences: write a .plan to keep the "
                         f"{len(fence_circles)} circles and {len(fence_polygons)} polygons")
    if suffix == ".waypoints":
        return write_wpl(path, lonlatalt, frame=frame, home_alt=home_alt)
    if suffix == ".plan":
        return write_plan(path, lonlatalt, frame=frame, fence_circles=fence_circles,
                          fence_polygons=fence_polygons, home_alt=home_alt)
    props = {"altitude": _ALTITUDE_REFERENCE[frame], **(properties or {})}
    return write_geojson(path, lonlatalt, properties=props)
