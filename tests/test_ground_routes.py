"""The ground's ways (``presets.ground_routes``), the seeds' routes, against a plain
Dijkstra search (a heap and a loop over every grid point's 16 moves) and hand-worked
cases."""

from __future__ import annotations

import heapq
import math

import numpy as np

import jaxpath
from jaxpath import presets
from jaxpath.reach import around_disc

MOVES = [(mx, my) for mx in range(-2, 3) for my in range(-2, 3)
         if (mx, my) != (0, 0) and math.gcd(mx, my) == 1]  # 16 directions


def move_length(h, dx, dy, x, y, mx, my) -> float:
    """A move's length on the ground, through the bilinear height at its middle: the
    mean of the grid points around the middle (a diagonal's: its cell's four corners)."""
    fx, fy = x + mx / 2, y + my / 2
    around = {(i, j) for i in (math.floor(fx), math.ceil(fx))
              for j in (math.floor(fy), math.ceil(fy))}
    mid = float(np.mean([h[j, i] for i, j in around]))
    half = 0.5 * math.hypot(mx * dx, my * dy)
    return math.hypot(half, mid - h[y, x]) + math.hypot(half, h[y + my, x + mx] - mid)


def plain_dijkstra(h, dx, dy, start, blocked=None):
    ny, nx = h.shape
    dist = np.full((ny, nx), np.inf)
    dist[start[1], start[0]] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (x, y) = heapq.heappop(heap)
        if d > dist[y, x]:
            continue
        for mx, my in MOVES:
            u, v = x + mx, y + my
            if not (0 <= u < nx and 0 <= v < ny) or (blocked is not None and blocked[v, u]):
                continue
            nd = d + move_length(h, dx, dy, x, y, mx, my)
            if nd < dist[v, u]:
                dist[v, u] = nd
                heapq.heappush(heap, (nd, (u, v)))
    return dist


def ground_length(h, dx, dy, route) -> float:
    """The length of a route's grid moves (its ends, the endpoints themselves, dropped)."""
    ij = np.rint(route[1:-1] / (dx, dy)).astype(int)
    return sum(move_length(h, dx, dy, *p, *(q - p)) for p, q in zip(ij[:-1], ij[1:], strict=True))


RNG = np.random.default_rng(4)
H = np.cumsum(np.cumsum(RNG.normal(0.0, 1.0, (17, 21)), axis=0), axis=1)  # rough hills
DX, DY = 2.0, 3.0
TERRAIN = jaxpath.Terrain.from_array(H, spacing=(DX, DY))
A, B = np.array([0.0, 0.0]), np.array([40.0, 48.0])  # corners: the window is the grid


def test_the_shortest_way_is_the_plain_dijkstras():
    (route,) = presets.ground_routes(TERRAIN, A, B)
    dist = plain_dijkstra(H, DX, DY, (0, 0))
    np.testing.assert_allclose(ground_length(H, DX, DY, route), dist[16, 20], rtol=1e-9)
    np.testing.assert_array_equal(route[0], A)
    np.testing.assert_array_equal(route[-1], B)


def test_the_second_way_is_the_shortest_through_a_point_apart_from_the_first():
    first, second = presets.ground_routes(TERRAIN, A, B, ways=2)
    from_a, from_b = plain_dijkstra(H, DX, DY, (0, 0)), plain_dijkstra(H, DX, DY, (20, 16))
    gy, gx = np.mgrid[0:17, 0:21] * np.array([DY, DX])[:, None, None]
    apart = presets.GEODESIC_APART * float(np.linalg.norm(B - A))
    gap = np.min(np.hypot(gx[..., None] - first[None, None, 1:-1, 0],
                          gy[..., None] - first[None, None, 1:-1, 1]), axis=-1)
    best = (from_a + from_b)[gap >= apart].min()
    np.testing.assert_allclose(ground_length(H, DX, DY, second), best, rtol=1e-9)
    far = np.min(np.hypot(*(second[:, None] - first[None]).transpose(2, 0, 1)), axis=1)
    assert far.max() >= apart


def test_on_flat_ground_the_way_is_the_line_and_round_a_disc_the_tangents():
    flat = jaxpath.Terrain.from_array(np.zeros((41, 41)))
    (line,) = presets.ground_routes(flat, (0, 0), (40, 40))
    np.testing.assert_allclose(line[:, 0], line[:, 1])  # the diagonal, exactly
    disc = (20.0, 19.0, 8.0)
    (way,) = presets.ground_routes(flat, (0, 20), (40, 20), np.array([disc]))
    assert np.hypot(way[:, 0] - 20.0, way[:, 1] - 19.0).min() > 8.0  # outside
    plan = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum())
    # Tangent, arc, tangent; the grid points outside the disc lie within a cell of its
    # circle, and 16 directions make a way at most 2.7% longer.
    assert around_disc((0, 20), (40, 20), disc[:2], disc[2]) <= plan
    assert plan <= 1.027 * around_disc((0, 20), (40, 20), disc[:2], disc[2] + 1.0)
    assert presets.ground_routes(flat, (0, 20), (40, 20), np.array([[20.0, 20.0, 60.0]])) == []


def test_a_ridge_is_crossed_at_its_gap_not_hopped():
    ridge = np.zeros((21, 21))
    ridge[:, 10] = 50.0
    ridge[3, 10] = 0.0  # a one-cell gap: two-cell moves must not hop the ridge elsewhere
    (way,) = presets.ground_routes(jaxpath.Terrain.from_array(ridge), (2, 6), (18, 6))
    at = way[np.argmin(abs(way[:, 0] - 10.0))]
    assert at.tolist() == [10.0, 3.0]


def test_a_diagonal_ridge_is_crossed_at_its_gap_not_stepped_through():
    # Ridge points on a diagonal: a diagonal move between two of its neighbours passes the
    # cell's centre, where the bilinear ground is a quarter of the ridge's height up.
    ridge = np.zeros((21, 21))
    for i in range(21):
        ridge[i, 20 - i] = 50.0
    ridge[3, 17] = 0.0  # the gap
    (way,) = presets.ground_routes(jaxpath.Terrain.from_array(ridge), (4, 4), (16, 16))
    assert np.hypot(*(way - (17.0, 3.0)).T).min() <= 1.0  # through the gap, not (10, 10)


def test_a_large_grid_is_searched_on_every_kth_point():
    big = jaxpath.Terrain.from_array(np.zeros((1201, 1001)), spacing=30.0)
    (way,) = presets.ground_routes(big, (100.0, 200.0), (29000.0, 35000.0))
    k = math.ceil(math.sqrt(1001 * 1201 / presets.GEODESIC_MAX_NODES))
    assert k == 3
    steps = np.diff(way[1:-1], axis=0) / (k * 30.0)  # in strides: whole numbers, not 0
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert (np.abs(steps).max(axis=1) >= 1).all()
    np.testing.assert_array_equal(way[[0, -1]], [(100.0, 200.0), (29000.0, 35000.0)])


def test_a_ground_seed_beside_an_endpoint_near_a_zone_keeps_out_of_it():
    # The source 1 outside a zone: the ground's search keeps its widened circle off the
    # source, so the seed goes round the zone close by (its curve grazes the zone by less
    # than a fiftieth of a cell where the control points cut the corner), not through it.
    from jaxpath import spline
    from jaxpath.zones import Cylinder

    flat = jaxpath.Terrain.from_array(np.zeros((81, 81)))
    zone = Cylinder((24.0, 40.0), 3.0)
    for ground in (0, 1):
        p = presets.terrain_following(flat, (20, 40, 15), (70, 40, 15), presets.SAFE_COST,
                                      zones=[zone], ground=ground)
        c = spline.basis_matrix(len(p), 2000) @ p
        assert np.hypot(c[:, 0] - 24.0, c[:, 1] - 40.0).min() >= 3.0 - 0.02
