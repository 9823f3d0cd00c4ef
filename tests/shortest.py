"""An independent near-shortest feasible path, for tests: NumPy and scipy only (no GA, no
polish, no jaxpath code).

On a height grid with bilinear interpolation, a path is feasible when every point of it lies
in the clearance band ``[d_min, d_max]`` above the ground. :func:`shortest` builds a 3-D
lattice over the band (grid columns at a stride, ``levels`` altitude levels per column
between ``ground + d_min`` and ``ground + d_max``), finds the shortest lattice path by
Dijkstra (``scipy.sparse.csgraph``) over 26-neighbour moves whose straight segments stay in
the band, and then pulls the string: it replaces runs of vertices by straight segments that
stay in the band, subdividing between passes so that the corners can move off the lattice.
Every segment is checked at :data:`CHECKS_PER_CELL` samples per grid cell, so the result is
a feasible polyline (up to what the terrain does between those samples), and its length an
upper bound on the shortest feasible length; the straight line's length is a lower bound.

With ``stations`` (:class:`Stations`: antenna points and ranges) a path must also stay in
line of sight: every point of it sees some antenna, the straight ray from the antenna to
the point clearing the bilinear ground (touching counts) and the point within that
antenna's range. :func:`in_sight` marches each ray at :attr:`Stations.steps_per_cell`
points per grid cell of its run; lattice nodes must be in sight, lattice edges are checked
at their ends and :data:`LATTICE_SIGHT_CHECKS` points per cell, and string pulling keeps
every segment in sight at :attr:`Stations.checks_per_cell` points per cell. A path that
hugs a shadow's edge may cut into it between those checks by a few centimetres, which only
makes the reference shorter.

Example:
  >>> h = np.zeros((16, 16))
  >>> ref = shortest(h, 1.0, (0.0, 0.0), (1, 8, 15), (14, 8, 15), d_min=5, d_max=30)
  >>> round(ref.length, 3)
  13.0
  >>> wall = np.zeros((16, 16))
  >>> wall[:, 7] = 100.0  # behind it at x = 12, in sight from z = 150 (the ray at x = 7)
  >>> st = Stations(antennas=[(2.0, 8.0, 50.0)])
  >>> in_sight(wall, 1.0, (0.0, 0.0), st, [(12, 8, 5), (12, 8, 160), (4, 8, 1)]).tolist()
  [False, True, True]
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from scipy.ndimage import map_coordinates
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["Reference", "Stations", "bilinear", "in_sight", "polyline_in_band",
           "polyline_length", "shortest"]

CHECKS_PER_CELL = 16
"""Samples per grid cell along each checked segment."""
SLIDE_ROUNDS, SLIDE_TRIES = 8, 6
"""With stations, :func:`_slide`'s step halvings (from half a cell) and the candidates it
checks per vertex and step."""
LATTICE_SIGHT_CHECKS = 1
"""Sight-checked points per grid cell inside each lattice edge (besides its ends)."""
_MARCH_BLOCK = 1 << 21
"""Most ray-march points evaluated at once."""


@dataclasses.dataclass(frozen=True)
class Stations:
    """Antennas a path must stay in line of sight of (any one at a time).

    Attributes:
      antennas: ``(K, 3)`` world points (the station's ground plus its mast).
      ranges: ``(K,)`` largest 3-D antenna-to-point distance each covers (default None:
        unlimited).
      steps_per_cell: ray-march points per grid cell of a ray's horizontal run (default 8).
      checks_per_cell: sight-checked points per grid cell along a segment while pulling
        the string (default 16, as the band).
    """

    antennas: np.ndarray
    ranges: np.ndarray | None = None
    steps_per_cell: int = 8
    checks_per_cell: int = 16

    def __post_init__(self) -> None:
        a = np.asarray(self.antennas, np.float64).reshape(-1, 3)
        r = (np.full(len(a), np.inf) if self.ranges is None
             else np.broadcast_to(np.asarray(self.ranges, np.float64), (len(a),)))
        object.__setattr__(self, "antennas", a)
        object.__setattr__(self, "ranges", r)


@dataclasses.dataclass(frozen=True)
class Reference:
    """A near-shortest feasible path.

    Attributes:
      polyline: ``(K, 3)`` vertices, source first, destination last (terrain units).
      length: its length; lattice_length: the Dijkstra path's length before string pulling.
      straight: the source-destination distance (a lower bound).
    """

    polyline: np.ndarray
    length: float
    lattice_length: float
    straight: float


def _pair(spacing) -> tuple[float, float]:
    """``(dx, dy)`` of one spacing or a pair."""
    sx, sy = np.broadcast_to(np.asarray(spacing, np.float64), (2,))
    return float(sx), float(sy)


def bilinear(heights: np.ndarray, spacing, origin, x, y) -> np.ndarray:
    """Bilinear height of ``heights[iy, ix]`` at world ``(x, y)``, clamped to the grid;
    ``spacing`` one number or ``(dx, dy)``."""
    h = np.asarray(heights, np.float64)
    ny, nx = h.shape
    sx, sy = _pair(spacing)
    fx = np.clip((np.asarray(x, np.float64) - origin[0]) / sx, 0.0, nx - 1.0)
    fy = np.clip((np.asarray(y, np.float64) - origin[1]) / sy, 0.0, ny - 1.0)
    ix = np.minimum(np.floor(fx).astype(np.int64), nx - 2)
    iy = np.minimum(np.floor(fy).astype(np.int64), ny - 2)
    tx, ty = fx - ix, fy - iy
    return ((h[iy, ix] * (1 - tx) + h[iy, ix + 1] * tx) * (1 - ty)
            + (h[iy + 1, ix] * (1 - tx) + h[iy + 1, ix + 1] * tx) * ty)


def polyline_length(p: np.ndarray) -> float:
    """Length of a polyline ``(K, 3)``."""
    return float(np.linalg.norm(np.diff(np.asarray(p, np.float64), axis=0), axis=1).sum())


class _Sight:
    """Line of sight by a plain ray march, many points at once."""

    def __init__(self, heights, spacing, origin, stations: Stations):
        self.h, self.origin, self.st = np.asarray(heights, np.float64), origin, stations
        self.spacing = _pair(spacing)

    def _ground(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear height at world ``x, y``, clamped to the grid (scipy's ``map_coordinates``,
        order 1: the same surface as :func:`bilinear`, faster for long marches)."""
        ny, nx = self.h.shape
        fx = np.clip((x - self.origin[0]) / self.spacing[0], 0.0, nx - 1.0)
        fy = np.clip((y - self.origin[1]) / self.spacing[1], 0.0, ny - 1.0)
        return map_coordinates(self.h, [fy.ravel(), fx.ravel()], order=1,
                               mode="nearest").reshape(fx.shape)

    def _marches(self, a: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``(M,)`` march points (``t = 0 .. 1``) of the rays from ``a`` to ``xy`` ``(M, 2+)``:
        :attr:`Stations.steps_per_cell` per cell of the run, rounded up to a multiple of 16
        (few distinct lengths to batch); they depend on ``x, y`` alone."""
        run = np.hypot((xy[:, 0] - a[0]) / self.spacing[0], (xy[:, 1] - a[1]) / self.spacing[1])
        n = np.maximum(2, np.ceil(run * self.st.steps_per_cell).astype(np.int64) + 1)
        return 16 * np.ceil(n / 16).astype(np.int64)

    def _clear(self, a: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``(M,)`` bool: the rays from antenna ``a`` to points ``p`` ``(M, 3)`` stay on or
        above the ground at every marched point (the antenna and the point included)."""
        n = self._marches(a, p)
        out = np.ones(len(p), bool)
        for m in np.unique(n):
            rows = np.flatnonzero(n == m)
            t = np.linspace(0.0, 1.0, m)[None, :]
            block = max(1, _MARCH_BLOCK // m)
            for lo in range(0, rows.size, block):
                d = p[rows[lo:lo + block]] - a  # (R, 3)
                x, y, z = (a[c] + t * d[:, c, None] for c in range(3))  # (R, m) each
                out[rows[lo:lo + block]] = (z - self._ground(x, y) >= -1e-9).all(axis=1)
        return out

    def floor(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The lowest ``z`` in sight above each world ``(x, y)``, the least over the
        antennas (ranges aside): on the march of :meth:`_clear`, ``(x, y, z)`` is clear of
        antenna ``a`` exactly when ``z >= a_z + max_t (h(t) - a_z) / t`` over the marched
        ``t > 0`` (the ray at ``t`` rises with ``z``)."""
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        flat = np.stack([x.ravel(), y.ravel()], axis=1)
        out = np.full(len(flat), np.inf)
        for a in self.st.antennas:
            n = self._marches(a, flat)
            for m in np.unique(n):
                rows = np.flatnonzero(n == m)
                t = np.linspace(0.0, 1.0, m)[None, 1:]
                d = flat[rows] - a[:2]
                h = self._ground(a[0] + t * d[:, :1], a[1] + t * d[:, 1:])
                out[rows] = np.minimum(out[rows], a[2] + ((h - a[2]) / t).max(axis=1))
        return out.reshape(x.shape)

    def points_ok(self, p: np.ndarray) -> np.ndarray:
        """``p`` ``(..., 3)`` in sight of some antenna (and in its range)."""
        flat = np.asarray(p, np.float64).reshape(-1, 3)
        ok = np.zeros(len(flat), bool)
        for a, reach in zip(self.st.antennas, self.st.ranges, strict=True):
            todo = np.flatnonzero(~ok & (np.linalg.norm(flat - a, axis=1) <= reach))
            if todo.size:
                ok[todo] = self._clear(a, flat[todo])
        return ok.reshape(np.shape(p)[:-1])


class _Band:
    """Checks straight segments against the band (and the sight, when given), many at
    once."""

    def __init__(self, heights, spacing, origin, d_min, d_max, neighbourhood=None,
                 stations: Stations | None = None, exact: bool = False):
        self.h, self.origin = np.asarray(heights, np.float64), origin
        self.spacing = _pair(spacing)
        self.sx, self.sy = self.spacing
        self.d_min, self.d_max, self.r = d_min, d_max, neighbourhood
        self.sight = None if stations is None else _Sight(heights, spacing, origin, stations)
        self.exact = exact

    def _pieces(self, a: np.ndarray, b: np.ndarray):
        """Each segment ``a[e] -> b[e]`` cut where its grid coordinates cross a multiple of
        a half (a cell's edge or midline): ``(segment (K,), t0 (K,), t1 (K,))`` of the
        pieces, inside each of which the bilinear cell and the nearest grid point hold."""
        ends = []
        for c, step in ((0, self.sx), (1, self.sy)):
            f0 = 2.0 * (a[:, c] - self.origin[c]) / step
            f1 = 2.0 * (b[:, c] - self.origin[c]) / step
            lo, hi = np.ceil(np.minimum(f0, f1)), np.floor(np.maximum(f0, f1))
            n = np.maximum(hi - lo + 1, 0).astype(np.int64)
            seg = np.repeat(np.arange(len(a)), n)
            k = lo[seg] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (k - f0[seg]) / (f1 - f0)[seg]
            ok = np.isfinite(t) & (t > 0) & (t < 1)
            ends.append((seg[ok], t[ok]))
        seg = np.concatenate([np.arange(len(a)), np.arange(len(a))] + [e[0] for e in ends])
        t = np.concatenate([np.zeros(len(a)), np.ones(len(a))] + [e[1] for e in ends])
        order = np.lexsort((t, seg))
        seg, t = seg[order], t[order]
        same = seg[1:] == seg[:-1]
        return seg[:-1][same], t[:-1][same], t[1:][same]

    def segments_exact(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(E,)`` bool: the whole of each segment stays in the band (and, with ``r``,
        ``d_min`` from the grid points within ``r`` cells of the nearest one), exactly:
        within a piece of :meth:`_pieces` the height above the bilinear ground is a
        quadratic in the segment's parameter, and the distance to a grid point is least at
        the piece's point nearest to it."""
        seg, t0, t1 = self._pieces(a, b)
        d = b - a
        p0, p1 = a[seg] + t0[:, None] * d[seg], a[seg] + t1[:, None] * d[seg]
        pm = 0.5 * (p0 + p1)
        # The height above the ground at both ends and the middle fixes the quadratic.
        ground = [p[:, 2] - self._cell_height(p, pm) for p in (p0, pm, p1)]
        g0, gm, g1 = ground
        c2, c1 = 2.0 * (g0 - 2.0 * gm + g1), -3.0 * g0 + 4.0 * gm - g1
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(c2 != 0, -c1 / (2.0 * c2), 0.0)
        s = np.clip(np.nan_to_num(s), 0.0, 1.0)
        gs = g0 + c1 * s + c2 * s * s
        lo = np.minimum(np.minimum(g0, g1), gs)
        hi = np.maximum(np.maximum(g0, g1), gs)
        ok = (lo >= self.d_min) & (hi <= self.d_max)
        if self.r is not None:
            ok &= self._near_piece(p0, p1, pm) >= self.d_min
        out = np.ones(len(a), bool)
        np.logical_and.at(out, seg, ok)
        return out

    def _cell_height(self, p: np.ndarray, inside: np.ndarray) -> np.ndarray:
        """The bilinear height at ``p`` ``(K, 3)`` over the cell that holds ``inside``."""
        ny, nx = self.h.shape
        fx = (p[:, 0] - self.origin[0]) / self.sx
        fy = (p[:, 1] - self.origin[1]) / self.sy
        ix = np.clip(np.floor((inside[:, 0] - self.origin[0]) / self.sx), 0, nx - 2).astype(int)
        iy = np.clip(np.floor((inside[:, 1] - self.origin[1]) / self.sy), 0, ny - 2).astype(int)
        tx, ty = fx - ix, fy - iy
        h = self.h
        return ((h[iy, ix] * (1 - tx) + h[iy, ix + 1] * tx) * (1 - ty)
                + (h[iy + 1, ix] * (1 - tx) + h[iy + 1, ix + 1] * tx) * ty)

    def _near_piece(self, p0: np.ndarray, p1: np.ndarray, pm: np.ndarray) -> np.ndarray:
        """Least distance from the pieces ``p0 -> p1`` to the grid points :meth:`near` sees
        (those within ``r`` of the grid point nearest to the piece's middle ``pm``)."""
        ny, nx = self.h.shape
        fx = np.clip((pm[:, 0] - self.origin[0]) / self.sx, 0.0, nx - 1.0)
        fy = np.clip((pm[:, 1] - self.origin[1]) / self.sy, 0.0, ny - 1.0)
        cx, cy = np.rint(fx).astype(np.int64), np.rint(fy).astype(np.int64)
        d = p1 - p0
        dd = np.maximum((d * d).sum(axis=1), 1e-300)
        best = np.full(len(p0), np.inf)
        for oy, ox in itertools.product(range(-self.r, self.r + 1), repeat=2):
            jx, jy = np.clip(cx + ox, 0, nx - 1), np.clip(cy + oy, 0, ny - 1)
            g = np.stack([self.origin[0] + jx * self.sx, self.origin[1] + jy * self.sy,
                          self.h[jy, jx]], axis=1)
            u = np.clip(((g - p0) * d).sum(axis=1) / dd, 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(p0 + u[:, None] * d - g, axis=1))
        return best

    def near(self, p: np.ndarray) -> np.ndarray:
        """Distance from points ``p`` ``(..., 3)`` to the nearest grid point ``(x, y, H)``
        within ``r`` cells of the grid point nearest below (the paper's f21 neighbours)."""
        ny, nx = self.h.shape
        fx = np.clip((p[..., 0] - self.origin[0]) / self.sx, 0.0, nx - 1.0)
        fy = np.clip((p[..., 1] - self.origin[1]) / self.sy, 0.0, ny - 1.0)
        cx, cy = np.rint(fx).astype(np.int64), np.rint(fy).astype(np.int64)
        best = np.full(p.shape[:-1], np.inf)
        for a, b in itertools.product(range(-self.r, self.r + 1), repeat=2):
            jx, jy = np.clip(cx + b, 0, nx - 1), np.clip(cy + a, 0, ny - 1)
            d2 = ((p[..., 0] - self.origin[0] - jx * self.sx) ** 2
                  + (p[..., 1] - self.origin[1] - jy * self.sy) ** 2
                  + (p[..., 2] - self.h[jy, jx]) ** 2)
            best = np.minimum(best, d2)
        return np.sqrt(best)

    def points_ok(self, p: np.ndarray) -> np.ndarray:
        """``p`` ``(..., 3)`` in the band (and, with ``r``, ``d_min`` from its neighbours)."""
        g = p[..., 2] - bilinear(self.h, self.spacing, self.origin, p[..., 0], p[..., 1])
        ok = (g >= self.d_min) & (g <= self.d_max)
        return ok if self.r is None else ok & (self.near(p) >= self.d_min)

    @staticmethod
    def _along(a, b, per_cell: float, cell: float, test) -> np.ndarray:
        """``(E,)`` bool: ``test`` holds at ``per_cell`` points per grid cell of each
        segment's horizontal run (its ends included)."""
        out = np.ones(len(a), bool)
        run = np.linalg.norm(b[:, :2] - a[:, :2], axis=1) / cell
        k = np.maximum(2, np.ceil(run * per_cell).astype(np.int64) + 1)
        for m in np.unique(k):  # one batch per sample count
            rows = np.flatnonzero(k == m)
            t = np.linspace(0.0, 1.0, m)[None, :, None]
            p = a[rows, None] + t * (b[rows, None] - a[rows, None])
            out[rows] = test(p).all(axis=1)
        return out

    def segments_ok(self, a: np.ndarray, b: np.ndarray,
                    sight_per_cell: float | None = None) -> np.ndarray:
        """``(E,)`` bool: segment ``a[e] -> b[e]`` (``(E, 3)`` each) stays in the band, and
        in sight at ``sight_per_cell`` points per cell (default the stations'
        ``checks_per_cell``; 0: the band alone) where there are stations."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        cell = min(self.sx, self.sy)
        if self.exact:
            out = self.segments_exact(a, b)
        else:
            out = self._along(a, b, CHECKS_PER_CELL, cell, self.points_ok)
        if self.sight is not None and sight_per_cell != 0 and out.any():
            per = self.sight.st.checks_per_cell if sight_per_cell is None else sight_per_cell
            for each in sorted({min(per, 1), per}):  # a coarse pass rejects most failures
                rows = np.flatnonzero(out)
                out[rows] = self._along(a[rows], b[rows], each, cell, self.sight.points_ok)
        return out


def _lattice(band: _Band, stride: int, levels: int, inset: float):
    """Nodes ``(V, 3)`` at every ``stride``-th grid point and ``levels`` heights between
    ``floor + inset`` and ``ground + d_max - inset``, with their index grid. The floor is
    ``ground + d_min``, raised with stations to the lowest point in sight
    (:meth:`_Sight.floor`), so that the lowest level follows the shadows' edge, where a
    shortest path hugs them; a column whose floor lies above its top keeps its nodes there
    (out of sight; :func:`_edges` drops them)."""
    ny, nx = band.h.shape
    ix, iy = np.arange(0, nx, stride), np.arange(0, ny, stride)
    gx, gy = np.meshgrid(band.origin[0] + ix * band.sx, band.origin[1] + iy * band.sy)
    ground = bilinear(band.h, band.spacing, band.origin, gx, gy)
    lo, hi = ground + band.d_min + inset, ground + band.d_max - inset
    if band.sight is not None:
        lo = np.maximum(lo, band.sight.floor(gx, gy) + inset)
    frac = np.linspace(0.0, 1.0, levels)
    z = lo[..., None] + np.maximum(hi - lo, 0.0)[..., None] * frac  # (Y, X, L)
    xyz = np.stack(np.broadcast_arrays(gx[..., None], gy[..., None], z), axis=-1)
    return xyz.reshape(-1, 3), (len(iy), len(ix), levels)


def _edges(nodes: np.ndarray, shape: tuple[int, int, int], band: _Band, reach: int = 1):
    """Edges of moves of up to ``reach`` lattice steps along each axis (1: the 26
    neighbours) whose segments stay in the band (between nodes in sight, in sight at
    :data:`LATTICE_SIGHT_CHECKS` points per cell): ``(i, j, length)`` arrays."""
    idx = np.arange(nodes.shape[0]).reshape(shape)
    src, dst = [], []
    for dy, dx, dl in itertools.product(range(-reach, reach + 1), repeat=3):
        if (dy, dx, dl) <= (0, 0, 0):  # each undirected move once
            continue
        if math.gcd(dy, dx, dl) > 1:  # the same line as a shorter move, twice
            continue
        d = (dy, dx, dl)
        a = idx[tuple(slice(max(0, -o), n - max(0, o)) for o, n in zip(d, shape, strict=True))]
        b = idx[tuple(slice(max(0, o), n + min(0, o)) for o, n in zip(d, shape, strict=True))]
        src.append(a.ravel())
        dst.append(b.ravel())
    i, j = np.concatenate(src), np.concatenate(dst)
    if band.sight is not None:  # each node's sight once
        seen = band.sight.points_ok(nodes)
        i, j = i[seen[i] & seen[j]], j[seen[i] & seen[j]]
    ok = band.segments_ok(nodes[i], nodes[j], sight_per_cell=LATTICE_SIGHT_CHECKS)
    i, j = i[ok], j[ok]
    return i, j, np.linalg.norm(nodes[j] - nodes[i], axis=1)


def _connect(point: np.ndarray, nodes: np.ndarray, band: _Band, radius: float):
    """Edges from ``point`` to the nodes within ``radius`` (horizontally) it sees."""
    near = np.flatnonzero(np.linalg.norm(nodes[:, :2] - point[:2], axis=1) <= radius)
    ok = band.segments_ok(np.repeat(point[None], near.size, 0), nodes[near])
    near = near[ok]
    return near, np.linalg.norm(nodes[near] - point, axis=1)


def _pull(path: np.ndarray, band: _Band) -> np.ndarray:
    """Greedy string pulling: from each kept vertex, jump to the farthest vertex that the
    straight segment reaches inside the band."""
    out, i = [path[0]], 0
    while i < len(path) - 1:
        later = np.arange(i + 1, len(path))
        ok = band.segments_ok(np.repeat(path[i][None], later.size, 0), path[later],
                              sight_per_cell=0)
        later = later[ok]
        if band.sight is not None:  # the farthest in sight too, in blocks from the far end
            found = np.zeros(0, np.int64)
            for lo in range(0, later.size, 8):
                block = later[::-1][lo:lo + 8]
                found = block[band.segments_ok(np.repeat(path[i][None], block.size, 0),
                                               path[block])]
                if found.size:
                    break
            later = found
        # i + 1 is reachable (the segment is the path's own), unless a grazing segment's
        # pieces are sampled at points the whole's samples missed: keep it then.
        j = int(later.max()) if later.size else i + 1
        out.append(path[j])
        i = j
    return np.asarray(out)


def _relax(path: np.ndarray, band: _Band, sweeps: int) -> np.ndarray:
    """Move every interior vertex towards the midpoint of its neighbours, as far as (a
    halving of) the way that keeps both its segments in the band. The length never grows
    (``|a - v| + |v - b|`` is convex in ``v`` and least on the segment ``ab``); odd and even
    vertices move in turn, so a vertex's neighbours hold still while it moves."""
    p = path.copy()
    inner = np.arange(1, len(p) - 1)
    for _ in range(sweeps):
        for parity in (0, 1):
            idx = inner[inner % 2 == parity]
            if idx.size == 0:
                continue
            mid = 0.5 * (p[idx - 1] + p[idx + 1])
            todo = np.ones(idx.size, bool)
            for step in 0.5 ** np.arange(7):
                rows = np.flatnonzero(todo)
                if rows.size == 0:
                    break
                i = idx[rows]
                cand = p[i] + step * (mid[rows] - p[i])
                ok = band.segments_ok(p[i - 1], cand) & band.segments_ok(cand, p[i + 1])
                p[i[ok]] = cand[ok]
                todo[rows[ok]] = False
    return p


_DIRECTIONS = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)],
                       np.float64)
_DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)


def _slide(path: np.ndarray, band: _Band, step: float, rounds: int) -> np.ndarray:
    """Pattern search: move each interior vertex ``step`` along whichever of the 26 lattice
    directions shortens its two segments most and keeps them feasible (the
    :data:`SLIDE_TRIES` most shortening checked), the step halving ``rounds`` times, odd
    and even vertices in turn. Where :func:`_relax` stops on a curved boundary (a range's
    sphere: the midpoint lies outside), this slides along it. The length never grows."""
    p = path.copy()
    inner = np.arange(1, len(p) - 1)
    for s in step * 0.5 ** np.arange(rounds):
        for parity in (0, 1, 0, 1):
            idx = inner[inner % 2 == parity]
            if idx.size == 0:
                continue
            a, b, v = p[idx - 1], p[idx + 1], p[idx]
            cand = v[:, None] + s * _DIRECTIONS  # (I, 26, 3)
            gain = (np.linalg.norm(v - a, axis=1) + np.linalg.norm(b - v, axis=1))[:, None] - (
                np.linalg.norm(cand - a[:, None], axis=2)
                + np.linalg.norm(b[:, None] - cand, axis=2))
            order = np.argsort(-gain, axis=1)
            moved = np.zeros(idx.size, bool)
            for r in range(SLIDE_TRIES):  # the most shortening first, until one is feasible
                rows = np.flatnonzero(~moved & (gain[np.arange(idx.size), order[:, r]] > 1e-12))
                if rows.size == 0:
                    break
                c = cand[rows, order[rows, r]]
                ok = band.segments_ok(a[rows], c) & band.segments_ok(c, b[rows])
                p[idx[rows[ok]]] = c[ok]
                moved[rows[ok]] = True
    return p


def _subdivide(path: np.ndarray, parts: int) -> np.ndarray:
    """Each segment split into ``parts`` equal pieces (same polyline, more vertices)."""
    t = np.arange(parts)[None, :, None] / parts
    inner = path[:-1, None] + t * (path[1:, None] - path[:-1, None])
    return np.concatenate([inner.reshape(-1, 3), path[-1:]])


def polyline_in_band(heights, spacing, origin, polyline, *, d_min: float,
                     d_max: float, neighbourhood: int | None = None,
                     exact: bool = False) -> bool:
    """Whether every segment of ``polyline`` ``(K, 3)`` stays in the band (checked at
    :data:`CHECKS_PER_CELL` samples per cell, or ``exact`` (:meth:`_Band.segments_exact`);
    ``neighbourhood`` as in :func:`shortest`)."""
    band = _Band(heights, spacing, tuple(float(v) for v in origin), d_min, d_max,
                 neighbourhood, exact=exact)
    p = np.asarray(polyline, np.float64)
    return bool(band.segments_ok(p[:-1], p[1:]).all())


def in_sight(heights, spacing, origin, stations: Stations, points) -> np.ndarray:
    """``(M,)`` bool: each point ``(M, 3)`` is in sight of some antenna of ``stations``."""
    sight = _Sight(heights, spacing, tuple(float(v) for v in origin), stations)
    return sight.points_ok(np.atleast_2d(np.asarray(points, np.float64)))


def shortest(heights, spacing, origin, source, destination, *, d_min: float,
             d_max: float, neighbourhood: int | None = None, stride: int = 2, levels: int = 6,
             passes: int = 4, sweeps: int = 12, stations: Stations | None = None,
             reach: int = 1, exact: bool = False) -> Reference:
    """A near-shortest polyline from ``source`` to ``destination`` inside the band.

    Args:
      heights: ``(ny, nx)`` grid heights; spacing: the grid spacing (one number, or
        ``(dx, dy)``);
        origin: world ``(x, y)`` of grid point ``(0, 0)``.
      source, destination: ``(3,)`` world points inside the band.
      d_min, d_max: the clearance band (terrain units): the height above the bilinear
        ground lies in it.
      neighbourhood: also keep ``d_min`` from the grid points ``(x, y, H)`` within this many
        cells of the grid point nearest below (the paper's f21, as jaxpath's clearance term
        and dense re-check see it); default None: the height above the ground alone.
      stride: lattice columns every ``stride`` grid points (default 2).
      levels: altitude levels per column (default 6), inset a hundredth of the band.
      passes: string-pulling passes (default 4): split every segment in four, relax the
        vertices (``sweeps`` times, default 12), with stations slide them (:func:`_slide`),
        pull the string.
      stations: also stay in line of sight of these (default None: no sight).
      reach: lattice moves of up to this many steps along each axis (default 1: the 26
        neighbours; 2 finds routes whose diagonals the 26 overstate).
      exact: check each segment over its whole length (:meth:`_Band.segments_exact`: the
        band and the grid-point distance, in closed form per piece of a cell) instead of at
        :data:`CHECKS_PER_CELL` samples a cell; not with ``stations``.

    Raises ``ValueError`` when the lattice joins no path between the endpoints.
    """
    if exact and stations is not None:
        raise ValueError("exact checks cover the band, not the sight")
    band = _Band(heights, spacing, tuple(float(v) for v in origin), d_min, d_max,
                 neighbourhood, stations, exact=exact)
    src, dst = np.asarray(source, np.float64), np.asarray(destination, np.float64)
    if band.sight is not None and not band.sight.points_ok(np.stack([src, dst])).all():
        raise ValueError("an endpoint is out of the stations' sight")
    straight = float(np.linalg.norm(dst - src))
    if band.segments_ok(src, dst)[0]:  # the lower bound is reachable
        line = np.stack([src, dst])
        return Reference(polyline=line, length=straight, lattice_length=straight,
                         straight=straight)
    nodes, shape = _lattice(band, stride, levels, inset=(d_max - d_min) / 100.0)
    i, j, w = _edges(nodes, shape, band, reach)
    v = nodes.shape[0]
    radius = 1.5 * stride * max(band.sx, band.sy)
    (si, sw), (di, dw) = (_connect(p, nodes, band, radius) for p in (src, dst))
    rows = np.concatenate([i, np.full(si.size, v), np.full(di.size, v + 1)])
    cols = np.concatenate([j, si, di])
    graph = coo_matrix((np.concatenate([w, sw, dw]), (rows, cols)), shape=(v + 2, v + 2))
    dist, pred = dijkstra(graph.tocsr(), directed=False, indices=v, return_predecessors=True)
    if not np.isfinite(dist[v + 1]):
        raise ValueError("the lattice joins no path inside the band (and in sight) between "
                         "the endpoints")
    order, k = [], v + 1
    while k >= 0:
        order.append(k)
        k = pred[k]
    points = np.concatenate([nodes, src[None], dst[None]])[order[::-1]]
    lattice_length = polyline_length(points)
    path = _pull(points, band)
    for _ in range(passes):
        path = _relax(_subdivide(path, 4), band, sweeps)
        if band.sight is not None:  # (the band alone keeps its former references)
            path = _slide(path, band, 0.5 * min(band.sx, band.sy), SLIDE_ROUNDS)
        path = _pull(path, band)
    return Reference(polyline=path, length=polyline_length(path), lattice_length=lattice_length,
                     straight=straight)
