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

Example:
  >>> h = np.zeros((16, 16))
  >>> ref = shortest(h, 1.0, (0.0, 0.0), (1, 8, 15), (14, 8, 15), d_min=5, d_max=30)
  >>> round(ref.length, 3)
  13.0
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["Reference", "bilinear", "polyline_in_band", "polyline_length", "shortest"]

CHECKS_PER_CELL = 16
"""Samples per grid cell along each checked segment."""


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


class _Band:
    """Checks straight segments against the band, many at once."""

    def __init__(self, heights, spacing, origin, d_min, d_max, neighbourhood=None):
        self.h, self.origin = np.asarray(heights, np.float64), origin
        self.spacing = _pair(spacing)
        self.sx, self.sy = self.spacing
        self.d_min, self.d_max, self.r = d_min, d_max, neighbourhood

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

    def segments_ok(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(E,)`` bool: segment ``a[e] -> b[e]`` (``(E, 3)`` each) stays in the band."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        out = np.ones(len(a), bool)
        run = np.linalg.norm(b[:, :2] - a[:, :2], axis=1) / min(self.sx, self.sy)
        k = np.maximum(2, np.ceil(run * CHECKS_PER_CELL).astype(np.int64) + 1)
        for m in np.unique(k):  # one batch per sample count
            rows = np.flatnonzero(k == m)
            t = np.linspace(0.0, 1.0, m)[None, :, None]
            p = a[rows, None] + t * (b[rows, None] - a[rows, None])
            out[rows] = self.points_ok(p).all(axis=1)
        return out


def _lattice(band: _Band, stride: int, levels: int, inset: float):
    """Nodes ``(V, 3)`` at every ``stride``-th grid point and ``levels`` heights between
    ``ground + d_min + inset`` and ``ground + d_max - inset``, with their index grid."""
    ny, nx = band.h.shape
    ix, iy = np.arange(0, nx, stride), np.arange(0, ny, stride)
    gx, gy = np.meshgrid(band.origin[0] + ix * band.sx, band.origin[1] + iy * band.sy)
    ground = bilinear(band.h, band.spacing, band.origin, gx, gy)
    frac = np.linspace(0.0, 1.0, levels)
    lo, hi = band.d_min + inset, band.d_max - inset
    z = ground[..., None] + lo + (hi - lo) * frac  # (Y, X, L)
    xyz = np.stack(np.broadcast_arrays(gx[..., None], gy[..., None], z), axis=-1)
    return xyz.reshape(-1, 3), (len(iy), len(ix), levels)


def _edges(nodes: np.ndarray, shape: tuple[int, int, int], band: _Band):
    """26-neighbour edges whose segments stay in the band: ``(i, j, length)`` arrays."""
    idx = np.arange(nodes.shape[0]).reshape(shape)
    src, dst = [], []
    for dy, dx, dl in itertools.product((-1, 0, 1), repeat=3):
        if (dy, dx, dl) <= (0, 0, 0):  # each undirected move once
            continue
        d = (dy, dx, dl)
        a = idx[tuple(slice(max(0, -o), n - max(0, o)) for o, n in zip(d, shape, strict=True))]
        b = idx[tuple(slice(max(0, o), n + min(0, o)) for o, n in zip(d, shape, strict=True))]
        src.append(a.ravel())
        dst.append(b.ravel())
    i, j = np.concatenate(src), np.concatenate(dst)
    ok = band.segments_ok(nodes[i], nodes[j])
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
        ok = band.segments_ok(np.repeat(path[i][None], later.size, 0), path[later])
        # i + 1 is reachable (the segment is the path's own), unless a grazing segment's
        # pieces are sampled at points the whole's samples missed: keep it then.
        j = int(later[ok].max()) if ok.any() else i + 1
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


def _subdivide(path: np.ndarray, parts: int) -> np.ndarray:
    """Each segment split into ``parts`` equal pieces (same polyline, more vertices)."""
    t = np.arange(parts)[None, :, None] / parts
    inner = path[:-1, None] + t * (path[1:, None] - path[:-1, None])
    return np.concatenate([inner.reshape(-1, 3), path[-1:]])


def polyline_in_band(heights, spacing, origin, polyline, *, d_min: float,
                     d_max: float, neighbourhood: int | None = None) -> bool:
    """Whether every segment of ``polyline`` ``(K, 3)`` stays in the band (checked at
    :data:`CHECKS_PER_CELL` samples per cell; ``neighbourhood`` as in :func:`shortest`)."""
    band = _Band(heights, spacing, tuple(float(v) for v in origin), d_min, d_max,
                 neighbourhood)
    p = np.asarray(polyline, np.float64)
    return bool(band.segments_ok(p[:-1], p[1:]).all())


def shortest(heights, spacing, origin, source, destination, *, d_min: float,
             d_max: float, neighbourhood: int | None = None, stride: int = 2, levels: int = 6,
             passes: int = 4, sweeps: int = 12) -> Reference:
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
        vertices (``sweeps`` times, default 12), pull the string.

    Raises ``ValueError`` when the lattice joins no path between the endpoints.
    """
    band = _Band(heights, spacing, tuple(float(v) for v in origin), d_min, d_max,
                 neighbourhood)
    src, dst = np.asarray(source, np.float64), np.asarray(destination, np.float64)
    straight = float(np.linalg.norm(dst - src))
    if band.segments_ok(src, dst)[0]:  # the lower bound is reachable
        line = np.stack([src, dst])
        return Reference(polyline=line, length=straight, lattice_length=straight,
                         straight=straight)
    nodes, shape = _lattice(band, stride, levels, inset=(d_max - d_min) / 100.0)
    i, j, w = _edges(nodes, shape, band)
    v = nodes.shape[0]
    radius = 1.5 * stride * max(band.sx, band.sy)
    (si, sw), (di, dw) = (_connect(p, nodes, band, radius) for p in (src, dst))
    rows = np.concatenate([i, np.full(si.size, v), np.full(di.size, v + 1)])
    cols = np.concatenate([j, si, di])
    graph = coo_matrix((np.concatenate([w, sw, dw]), (rows, cols)), shape=(v + 2, v + 2))
    dist, pred = dijkstra(graph.tocsr(), directed=False, indices=v, return_predecessors=True)
    if not np.isfinite(dist[v + 1]):
        raise ValueError("the lattice joins no path inside the band between the endpoints")
    order, k = [], v + 1
    while k >= 0:
        order.append(k)
        k = pred[k]
    points = np.concatenate([nodes, src[None], dst[None]])[order[::-1]]
    lattice_length = polyline_length(points)
    path = _pull(points, band)
    for _ in range(passes):
        path = _pull(_relax(_subdivide(path, 4), band, sweeps), band)
    return Reference(polyline=path, length=polyline_length(path), lattice_length=lattice_length,
                     straight=straight)
