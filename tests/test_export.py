"""jaxpath.export against independent references: a textbook recursive Douglas-Peucker,
brute-force NumPy distances and terrain sampling (Terrain.height), hand-worked clearances,
pymavlink's WPL parser and the plan/GeoJSON documents parsed back with json."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pymavlink import mavwp

from jaxpath.export import (
    export,
    leg_clearance,
    safe_waypoints,
    waypoints,
    write_geojson,
    write_plan,
    write_wpl,
)
from jaxpath.terrain.grid import Terrain

# --------------------------------------------------------------------------------------------
# References


def polyline_distance(points, vertices):
    """``(N,)``: brute force, each point's distance to the nearest segment of the polyline."""
    a, b = vertices[:-1][None], vertices[1:][None]  # (1, S, 3)
    p = points[:, None]  # (N, 1, 3)
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(axis=1)


def dp_recursive(curve, tol, lo=0, hi=None):
    """Textbook recursive Douglas-Peucker: sorted kept indices (first of equal maxima)."""
    hi = len(curve) - 1 if hi is None else hi
    if hi - lo < 2:
        return [lo, hi]
    best, best_d = None, -1.0
    a, b = curve[lo], curve[hi]
    for i in range(lo + 1, hi):
        ab, ap = b - a, curve[i] - a
        den = float(ab @ ab)
        t = 0.0 if den == 0 else min(max(float(ap @ ab) / den, 0.0), 1.0)
        d = float(np.linalg.norm(ap - t * ab))
        if d > best_d:
            best, best_d = i, d
    if best_d <= tol:
        return [lo, hi]
    return dp_recursive(curve, tol, lo, best)[:-1] + dp_recursive(curve, tol, best, hi)


def sampled_clearance(terrain, a, b, n=100_000):
    """Brute force: ``z - h`` at n evenly spaced points of the leg a -> b, and the points."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    p = a + s * (b - a)
    return p[:, 2] - terrain.height(p[:, 0], p[:, 1]), p


def random_terrain(rng, shape=(30, 40), spacing=(2.5, 1.5), origin=(-10.0, 5.0)):
    return Terrain.from_array(rng.normal(0, 8, shape), spacing=spacing, origin=origin)


# --------------------------------------------------------------------------------------------
# waypoints


def test_waypoints_l_shape_keeps_the_corner():
    s = np.linspace(0, 1, 101)[:, None]
    leg1 = np.array([0, 0, 10.0]) + s * [50, 0, 0]
    leg2 = np.array([50, 0, 10.0]) + s * [0, 30, 20]
    curve = np.vstack([leg1, leg2[1:]])
    np.testing.assert_array_equal(waypoints(curve, 0.5), [[0, 0, 10], [50, 0, 10], [50, 30, 30]])


def test_waypoints_small_wiggle_is_one_leg():
    x = np.linspace(0, 32 * np.pi, 201)  # both ends on the axis
    curve = np.stack([x, 0.3 * np.sin(x), np.full_like(x, 5.0)], axis=1)
    out = waypoints(curve, 0.31)
    np.testing.assert_array_equal(out, curve[[0, -1]])


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.05, 0.7, 4.0])
def test_waypoints_brute_force_deviation_and_reference(seed, tol):
    rng = np.random.default_rng(seed)
    curve = np.cumsum(rng.normal(0, 1, (400, 3)), axis=0)
    out = waypoints(curve, tol)
    np.testing.assert_array_equal(out[[0, -1]], curve[[0, -1]])
    # Rows of the curve, in order.
    rows = [int(np.flatnonzero((curve == v).all(axis=1))[0]) for v in out]
    assert rows == sorted(rows) and len(set(rows)) == len(rows)
    assert polyline_distance(curve, out).max() <= tol + 1e-12
    assert rows == dp_recursive(curve, tol)


def test_waypoints_closed_loop_and_hover():
    t = np.linspace(0, 2 * np.pi, 200)
    loop = np.stack([10 * np.cos(t), 10 * np.sin(t), np.zeros_like(t)], axis=1)
    loop[-1] = loop[0]  # start == end: the first chord has zero length
    out = waypoints(loop, 0.2)
    assert polyline_distance(loop, out).max() <= 0.2
    hover = np.zeros((5, 3))
    np.testing.assert_array_equal(waypoints(hover, 1.0), np.zeros((2, 3)))


@pytest.mark.parametrize(("curve", "tol", "match"), [
    (np.zeros((5, 2)), 1.0, "shape"),
    (np.zeros((1, 3)), 1.0, "N >= 2"),
    (np.array([[0, 0, 0], [1, np.nan, 0]]), 1.0, "finite.*row 1"),
    (np.zeros((3, 3)), 0.0, "max_deviation must be > 0"),
    (np.zeros((3, 3)), -1.0, "max_deviation must be > 0"),
    (np.zeros((3, 3)), float("nan"), "max_deviation must be > 0"),
])
def test_waypoints_errors(curve, tol, match):
    with pytest.raises(ValueError, match=match):
        waypoints(curve, tol)


# --------------------------------------------------------------------------------------------
# leg_clearance: hand-worked cases


def test_clearance_tilted_plane():
    y, x = np.mgrid[0:8, 0:8].astype(float)
    t = Terrain.from_array(2 * x + 3 * y)  # bilinear reproduces a plane exactly
    lo, hi, at = leg_clearance(t, np.array([[1, 1, 20.0], [5, 3, 30.0]]))
    # z - h: 20 - 5 = 15 at the start, 30 - 19 = 11 at the end, linear between.
    np.testing.assert_allclose([lo[0], hi[0], at[0]], [11, 15, math.sqrt(16 + 4 + 100)])


def test_clearance_single_peak_cell_ridge():
    h = np.zeros((3, 3))
    h[1, 1] = 10.0
    t = Terrain.from_array(h)
    lo, hi, at = leg_clearance(t, np.array([[0, 1, 12.0], [2, 1, 12.0]]))
    # Along y = 1 the terrain is the tent 10 (1 - |x - 1|): lowest clearance 2 over the peak.
    np.testing.assert_allclose([lo[0], hi[0], at[0]], [2, 12, 1])


def test_clearance_interior_vertex_of_the_quadratic():
    t = Terrain.from_array(np.array([[0.0, 0.0], [0.0, 4.0]]))  # h = 4 x y on the cell
    lo, hi, at = leg_clearance(t, np.array([[0, 1, 3.0], [1, 0, 4.0]]))
    # x = u, y = 1 - u, z = 3 + u: g = 3 + u - 4 u (1 - u) = 3 - 3u + 4u^2, least at u = 3/8.
    np.testing.assert_allclose([lo[0], hi[0], at[0]], [3 - 9 / 8 + 9 / 16, 4, 3 / 8 * math.sqrt(3)])


def test_clearance_outside_grid_is_clamped():
    y, x = np.mgrid[0:3, 0:3].astype(float)
    t = Terrain.from_array(x)  # h = x inside, 0 west of the grid and 2 east of it
    lo, hi, at = leg_clearance(t, np.array([[-5, 1, 10.0], [10, 1, 10.0]]))
    np.testing.assert_allclose([lo[0], hi[0]], [8, 10])
    assert 7 - 1e-12 <= at[0] <= 15  # anywhere east of x = 2 (7 m from the start)


# --------------------------------------------------------------------------------------------
# leg_clearance against brute-force sampling


def check_against_samples(terrain, vertices):
    lo, hi, at = leg_clearance(terrain, vertices)
    assert lo.shape == hi.shape == at.shape == (len(vertices) - 1,)
    for j in range(len(vertices) - 1):
        a, b = vertices[j], vertices[j + 1]
        g, _ = sampled_clearance(terrain, a, b)
        slack = np.abs(np.diff(g)).max() + 1e-9  # how far g can move between two samples
        assert lo[j] <= g.min() + 1e-9, (j, lo[j], g.min())  # never above a sample
        assert g.min() - lo[j] <= slack, (j, lo[j], g.min())
        assert hi[j] >= g.max() - 1e-9 and hi[j] - g.max() <= slack, (j, hi[j], g.max())
        # The reported place of the least clearance holds it.
        length = np.linalg.norm(b - a)
        p = a + (at[j] / length if length else 0.0) * (b - a)
        assert 0 <= at[j] <= length + 1e-9
        np.testing.assert_allclose(p[2] - terrain.height(p[0], p[1]), lo[j], atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_clearance_random_legs_brute_force(seed):
    rng = np.random.default_rng(seed)
    t = random_terrain(rng)
    x0, x1, y0, y1 = t.extent
    # Waypoints inside and outside the grid (clamped heights there).
    xy = rng.uniform([x0 - 20, y0 - 10], [x1 + 20, y1 + 10], (12, 2))
    v = np.column_stack([xy, rng.uniform(-10, 30, 12)])
    check_against_samples(t, v)


def test_clearance_special_legs_brute_force():
    rng = np.random.default_rng(7)
    t = random_terrain(rng, spacing=(1.0, 1.0), origin=(0.0, 0.0))
    v = np.array([
        [3.0, 2.5, 10.0], [3.0, 20.5, 15.0],  # along the grid line x = 3
        [3.0, 20.5, 15.0],                    # zero-length leg
        [3.0, 20.5, -2.0],                    # vertical leg
        [10.0, 10.0, 5.0],                    # through the grid point (10, 10) diagonally
        [15.0, 15.0, 5.0],
        [39.0, 29.0, 8.0],                    # to the far corner
    ])
    check_against_samples(t, v)


def test_clearance_long_leg_thousands_of_cells():
    rng = np.random.default_rng(3)
    t = Terrain.from_array(rng.normal(0, 5, (1200, 1500)), spacing=0.5)
    v = np.array([[0.3, 0.2, 20.0], [749.1, 598.7, 40.0], [10.0, 590.0, 10.0]])
    check_against_samples(t, v)


def test_clearance_errors():
    t = Terrain.from_array(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="vertices must have shape"):
        leg_clearance(t, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="vertices must be finite"):
        leg_clearance(t, np.array([[0, 0, 0], [np.inf, 0, 0]]))


# --------------------------------------------------------------------------------------------
# safe_waypoints


def legs_in_band(terrain, v, d_min, d_max):
    for a, b in zip(v[:-1], v[1:], strict=True):
        g, _ = sampled_clearance(terrain, a, b, 20_000)
        assert g.min() >= d_min - 1e-9 and g.max() <= d_max + 1e-9


def is_subsequence(out, curve):
    rows = [int(np.flatnonzero((curve == p).all(axis=1))[0]) for p in out]
    return rows[0] == 0 and rows[-1] == len(curve) - 1 and rows == sorted(rows)


def hill():
    y, x = np.mgrid[0:60, 0:60].astype(float)
    return Terrain.from_array(40 * np.exp(-((x - 30) ** 2 + (y - 30) ** 2) / 60))


def test_safe_waypoints_refines_over_a_hill():
    t = hill()
    x = np.linspace(2, 58, 800)
    y = 0.5 * x + 15
    curve = np.column_stack([x, y, t.height(x, y) + 20])  # 20 m over the ground
    loose = waypoints(curve, 1e3)
    g, _ = sampled_clearance(t, loose[0], loose[-1])
    assert g.min() < 10  # the single leg would cut through the band over the hill
    out = safe_waypoints(t, curve, d_min=10, d_max=30, max_deviation=1e3)
    assert len(out) > 2 and is_subsequence(out, curve)
    legs_in_band(t, out, 10, 30)


def test_safe_waypoints_keeps_the_deviation_bound():
    t = hill()
    x = np.linspace(2, 58, 500)
    curve = np.column_stack([x, 30 + 10 * np.sin(x / 5), t.height(x, 30 + 10 * np.sin(x / 5))
                             + 20])
    out = safe_waypoints(t, curve, d_min=12, d_max=28, max_deviation=2.0)
    assert polyline_distance(curve, out).max() <= 2.0 and is_subsequence(out, curve)
    legs_in_band(t, out, 12, 28)


def test_safe_waypoints_inserted_vertex_keeps_the_deviation_bound():
    t = Terrain.from_array(np.zeros((3, 3)), spacing=50.0)
    x = np.arange(101.0)
    z = np.full_like(x, 10.0)
    z[30], z[70] = 9.11, 10.9  # both within 1 m of the straight chord
    curve = np.column_stack([x, np.zeros_like(x), z])
    np.testing.assert_array_equal(waypoints(curve, 1.0), curve[[0, -1]])

    def short(v):  # reject legs over 80 m: forces the vertex at x = 70 in
        return np.linalg.norm(np.diff(v[:, :2], axis=0), axis=1) <= 80

    out = safe_waypoints(t, curve, d_min=0, d_max=50, max_deviation=1.0, leg_ok=short)
    # With x = 70 alone the sample at x = 30 lies 1.27 m from the leg 0 -> 70.
    assert polyline_distance(curve, out).max() <= 1.0
    np.testing.assert_array_equal(out[:, 0], [0, 30, 70, 100])


def test_safe_waypoints_leg_ok_avoids_a_no_fly_disc():
    t = Terrain.from_array(np.zeros((10, 10)), spacing=10.0)
    centre, radius = np.array([50.0, 40.0]), 20.0
    a = np.linspace(np.pi, 0, 300)  # half circle of radius 30 round the disc
    curve = np.column_stack([50 + 30 * np.cos(a), 40 + 30 * np.sin(a), np.full_like(a, 10.0)])

    def clear_of_disc(v):  # brute force: 200 points per leg outside the disc
        s = np.linspace(0, 1, 200)[None, :, None]
        p = v[:-1, None, :2] + s * (v[1:, None, :2] - v[:-1, None, :2])
        return (np.linalg.norm(p - centre, axis=-1) > radius).all(axis=1)

    assert not clear_of_disc(waypoints(curve, 100.0)).all()  # one leg straight through it
    out = safe_waypoints(t, curve, d_min=5, d_max=50, max_deviation=100.0,
                         leg_ok=clear_of_disc)
    assert clear_of_disc(out).all() and is_subsequence(out, curve)


def test_safe_waypoints_reports_where_the_curve_itself_fails():
    t = Terrain.from_array(np.zeros((12, 12)), spacing=10.0)
    x = np.linspace(0, 100, 101)
    z = np.full_like(x, 10.0)
    z[50] = 2.0  # the dense curve dips to 2 m at x = 50
    curve = np.column_stack([x, np.full_like(x, 5.0), z])
    # Along the curve: 49 m, then sqrt(1 + 64) m down to the dip.
    at = 49 + math.sqrt(65)
    with pytest.raises(ValueError, match=(
            rf"leg \d+ \(curve samples 49 to 50.*dips to 2 m at {at:.6g} m along the path, "
            r"3 m below d_min=5")):
        safe_waypoints(t, curve, d_min=5, d_max=50, max_deviation=1.0)
    with pytest.raises(ValueError, match=r"reaches 10 m, 2 m above d_max=8"):
        safe_waypoints(t, curve, d_min=0, d_max=8, max_deviation=1.0)
    with pytest.raises(ValueError,
                       match=r"leg \d+ \(curve samples \d+ to \d+.*leg_ok rejects it"):
        safe_waypoints(t, curve, d_min=0, d_max=50, max_deviation=1.0,
                       leg_ok=lambda v: np.zeros(len(v) - 1, bool))


def test_safe_waypoints_errors():
    t = Terrain.from_array(np.zeros((4, 4)))
    curve = np.column_stack([np.linspace(0, 3, 10), np.zeros(10), np.full(10, 5.0)])
    with pytest.raises(ValueError, match="d_min < d_max"):
        safe_waypoints(t, curve, d_min=5, d_max=5, max_deviation=1.0)
    with pytest.raises(ValueError, match=r"leg_ok must return a \(1,\) bool"):
        safe_waypoints(t, curve, d_min=0, d_max=9, max_deviation=1.0,
                       leg_ok=lambda v: np.ones(len(v)))
    with pytest.raises(ValueError, match="max_deviation"):
        safe_waypoints(t, curve, d_min=0, d_max=9, max_deviation=0)


# --------------------------------------------------------------------------------------------
# Writers

LLA = np.array([[8.54561234, 47.39771234, 488.1234],
                [8.54678901, 47.39834567, 510.5],
                [8.54890123, 47.39901234, 523.25],
                [-122.0840575, 37.4219999, -3.5]])


def load_wpl(path):
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    return [loader.wp(i) for i in range(n)]


@pytest.mark.parametrize("frame", [0, 10])
def test_wpl_loads_in_pymavlink(tmp_path, frame):
    path = write_wpl(tmp_path / "m.waypoints", LLA, frame=frame)
    assert path.read_text().splitlines()[0] == "QGC WPL 110"
    wps = load_wpl(path)
    assert len(wps) == len(LLA) + 1
    home = wps[0]
    assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
    np.testing.assert_allclose([home.x, home.y], LLA[0, [1, 0]], atol=5e-9)
    assert home.z == pytest.approx(LLA[0, 2], abs=5e-4)
    for i, w in enumerate(wps[1:]):
        assert (w.seq, w.current, w.frame, w.command, w.autocontinue) == (i + 1, 0, frame, 16, 1)
        np.testing.assert_allclose([w.x, w.y], LLA[i, [1, 0]], atol=5e-9)
        np.testing.assert_allclose(w.z, LLA[i, 2], atol=5e-4)


def test_wpl_home_altitude(tmp_path):
    wps = load_wpl(write_wpl(tmp_path / "m.waypoints", LLA, frame=10, home_alt=431.5))
    assert wps[0].z == 431.5 and wps[0].frame == 0 and wps[1].z == pytest.approx(488.123)


def test_plan_fields(tmp_path):
    ccw = [(8.545, 47.397), (8.547, 47.397), (8.547, 47.399), (8.545, 47.399), (8.545, 47.397)]
    path = write_plan(tmp_path / "m.plan", LLA, frame=10, cruise_speed=12.0,
                      fence_circles=[(8.546, 47.398, 35.5)], fence_polygons=[ccw])
    plan = json.loads(path.read_text())
    assert (plan["fileType"], plan["version"], plan["groundStation"]) == ("Plan", 1, "jaxpath")
    m = plan["mission"]
    assert m["version"] == 2 and m["cruiseSpeed"] == 12.0 and isinstance(m["firmwareType"], int)
    assert m["plannedHomePosition"] == [LLA[0, 1], LLA[0, 0], LLA[0, 2]]
    assert len(m["items"]) == len(LLA)
    for i, item in enumerate(m["items"]):
        assert item["type"] == "SimpleItem" and item["command"] == 16 and item["frame"] == 10
        assert item["autoContinue"] is True and item["doJumpId"] == i + 1
        assert item["params"] == [0, 0, 0, None, LLA[i, 1], LLA[i, 0], LLA[i, 2]]
    fence = plan["geoFence"]
    assert fence["version"] == 2
    assert fence["circles"] == [{"circle": {"center": [47.398, 8.546], "radius": 35.5},
                                 "inclusion": False, "version": 1}]
    (poly,) = fence["polygons"]
    assert poly["inclusion"] is False and poly["version"] == 1
    lat, lon = np.array(poly["polygon"]).T
    assert sorted(zip(lon, lat, strict=True)) == sorted(set(ccw))  # [lat, lon], no closing copy
    # Clockwise in (east, north): negative shoelace area.
    assert np.dot(lon, np.roll(lat, -1)) - np.dot(np.roll(lon, -1), lat) < 0
    assert plan["rallyPoints"] == {"version": 2, "points": []}


def test_plan_without_fences(tmp_path):
    plan = json.loads(write_plan(tmp_path / "m.plan", LLA[:1], frame=0).read_text())
    assert plan["geoFence"] == {"version": 2, "circles": [], "polygons": []}
    assert len(plan["mission"]["items"]) == 1


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"fence_circles": [(8.5, 47.4, 0.0)]}, "radius must be > 0"),
    ({"fence_circles": [(47.4, 100.0, 10.0)]}, r"fence_circles\[0\]"),
    ({"fence_polygons": [[(8.5, 47.4), (8.6, 47.4)]]}, "at least 3"),
    ({"frame": 3}, "frame must be 0"),
    ({"cruise_speed": -1}, "cruise_speed"),
])
def test_plan_errors(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        write_plan(tmp_path / "m.plan", LLA, **{"frame": 0, **kwargs})
    assert list(tmp_path.iterdir()) == []


def test_geojson(tmp_path):
    doc = json.loads(write_geojson(tmp_path / "m.geojson", LLA).read_text())
    assert doc["type"] == "FeatureCollection"
    (feature,) = doc["features"]
    assert feature["type"] == "Feature" and feature["geometry"]["type"] == "LineString"
    assert feature["geometry"]["coordinates"] == LLA.tolist()
    assert feature["properties"] == {"altitude": "metres above mean sea level"}
    doc = json.loads(write_geojson(tmp_path / "m.geojson", LLA,
                                   properties={"altitude": "metres above WGS 84", "run": 3})
                     .read_text())
    assert doc["features"][0]["properties"] == {"altitude": "metres above WGS 84", "run": 3}


def test_export_dispatch(tmp_path):
    wps = load_wpl(export(tmp_path / "a.WAYPOINTS", LLA, frame=10))
    assert wps[1].frame == 10
    plan = json.loads(export(tmp_path / "a.plan", LLA, fence_circles=[(8.5, 47.4, 9.0)])
                      .read_text())
    assert plan["fileType"] == "Plan" and len(plan["geoFence"]["circles"]) == 1
    geo = json.loads(export(tmp_path / "a.geojson", LLA, frame=10).read_text())
    assert geo["features"][0]["properties"]["altitude"] == "metres above terrain"


def test_export_errors(tmp_path):
    with pytest.raises(ValueError, match=r"'\.kml'.*\.waypoints, \.plan, \.geojson"):
        export(tmp_path / "a.kml", LLA)
    with pytest.raises(ValueError, match="cannot hold fences"):
        export(tmp_path / "a.waypoints", LLA, fence_polygons=[[(0, 0), (0, 1), (1, 1)]])
    with pytest.raises(ValueError, match="frame"):
        export(tmp_path / "a.geojson", LLA, frame=3)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("lla", "match"), [
    (LLA[:, :2], "shape"),
    (np.zeros((0, 3)), "N >= 1"),
    (LLA[:, [1, 0, 2]] * [1, 3, 1], "swapped"),
    (np.array([[8.5, 47.4, np.nan]]), "finite"),
])
def test_writers_refuse_bad_coordinates_and_keep_the_old_file(tmp_path, lla, match):
    path = write_wpl(tmp_path / "m.waypoints", LLA, frame=0)
    before = path.read_bytes()
    with pytest.raises(ValueError, match=match):
        write_wpl(path, lla, frame=0)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.waypoints"]  # no temporary left over


def test_writer_replaces_atomically(tmp_path):
    path = tmp_path / "sub" / "m.geojson"
    write_geojson(path, LLA)
    write_geojson(path, LLA[:2])
    assert len(json.loads(path.read_text())["features"][0]["geometry"]["coordinates"]) == 2
    assert [p.name for p in path.parent.iterdir()] == ["m.geojson"]
