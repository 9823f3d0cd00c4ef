"""No-fly zones (jaxpath.zones, jaxpath.costs.zones) against independent references written
here: a winding-number point-in-polygon test, per-edge distance loops, brute-force dense
sampling (10^4 points per segment) for the exact segment distances, hand-worked cases,
GeoJSON files read plain and through a pyproj georeference, and one plan that steers around
a zone its straight line crosses."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import count_compiles
from polygons import edge_distance, winding
from utm import UTM

import jaxpath
from jaxpath import presets
from jaxpath.costs.zones import NoFly, no_fly
from jaxpath.costs.zones import depth as _depth
from jaxpath.zones import (
    Cylinder,
    Prism,
    ZoneArrays,
    clear_of_zones,
    pack,
    point_distances,
    read_geojson,
    segment_distances,
)

depth = jax.jit(_depth)  # one program per zone capacity, not one per operation
L_SHAPE = [(0, 0), (20, 0), (20, 10), (10, 10), (10, 20), (0, 20)]  # non-convex

# ------------------------------------------------------------------------------ references


def _span(z) -> tuple[float, float]:
    return (-np.inf if z.floor is None else z.floor, np.inf if z.ceiling is None else z.ceiling)


def _ref_distance(p: np.ndarray, z) -> np.ndarray:
    """``(M,)`` distance from points ``p`` ``(M, 3)`` to the zone solid (0 inside)."""
    lo, hi = _span(z)
    gap = np.maximum(0.0, np.maximum(lo - p[:, 2], p[:, 2] - hi))
    q = p[:, :2]
    if isinstance(z, Cylinder):
        plane = np.maximum(0.0, np.hypot(*(q - z.centre).T) - z.radius)
    else:
        plane = np.where(winding(q, z.vertices), 0.0, edge_distance(q, z.vertices))
    return np.hypot(plane, gap)


def _ref_depth(p: np.ndarray, zones) -> np.ndarray:
    """``(M,)`` depth of points in the zones, one point and one zone at a time."""
    out = np.zeros(len(p))
    for m, (x, y, zz) in enumerate(np.asarray(p, np.float64)):
        for z in zones:
            lo, hi = _span(z)
            if not lo <= zz <= hi:
                continue
            if isinstance(z, Cylinder):
                plane = z.radius - math.hypot(x - z.centre[0], y - z.centre[1])
            elif winding(np.array([[x, y]]), z.vertices)[0]:
                plane = edge_distance(np.array([[x, y]]), z.vertices)[0]
            else:
                continue
            out[m] = max(out[m], max(0.0, min(plane, zz - lo, hi - zz)))
    return out


def _brute_segment(a, b, z, n: int = 10_000) -> float:
    """Smallest distance to the zone over ``n`` evenly spaced points of the segment."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return float(_ref_distance(np.asarray(a) + t * (np.asarray(b) - np.asarray(a)), z).min())


# ------------------------------------------------------------------------------ zones


@pytest.mark.parametrize("make,match", [
    (lambda: Cylinder((0, 0), 0.0), "radius=0.0 must be > 0"),
    (lambda: Cylinder((0, 0), -2), "radius=-2 must be > 0"),
    (lambda: Cylinder((0, np.nan), 1.0), "centre=nan must be finite"),
    (lambda: Cylinder((0, 0, 0), 1.0), "centre=.* must be an \\(x, y\\) pair"),
    (lambda: Cylinder((0, 0), 1.0, floor=10, ceiling=10), "floor=10.0 must be below"),
    (lambda: Cylinder((0, 0), 1.0, ceiling=math.inf), "ceiling=inf must be finite"),
    (lambda: Prism([(0, 0), (1, 0)]), "2 distinct vertices, needs >= 3"),
    (lambda: Prism([(0, 0), (1, 0), (2, 0)]), "enclose no area"),
    (lambda: Prism([(0, 0), (2, 2), (2, 0), (0, 2)]), "self-intersect"),
    (lambda: Prism([(0, 0), (4, 0), (4, 4), (2, 0), (0, 4)]), "self-intersect"),
    (lambda: Prism([(0, 0), (1, 0), (1, 1)], floor="low"), "floor='low' must be a number"),
])
def test_bad_zones_are_refused_naming_the_value(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_zones_normalise_their_fields():
    c = Cylinder(np.array([1, 2]), 3, floor=np.float32(5))
    assert c.centre == (1.0, 2.0) and c.radius == 3.0 and c.floor == 5.0 and c.ceiling is None
    p = Prism([(0, 0), (0, 0), (4, 0), (4, 3), (0, 0)], ceiling=9)  # repeats dropped
    assert p.vertices == ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0))
    assert len(Prism(L_SHAPE).vertices) == 6  # non-convex but simple


def test_pack_pads_to_blocks_and_padding_changes_nothing():
    zs = [Cylinder((24, 24), 6.0, ceiling=30), Prism(L_SHAPE, floor=5, ceiling=25),
          Prism([(30, 0), (40, 0), (35, 9)])]
    z = pack(zs)
    assert isinstance(z, ZoneArrays) and z.capacity == (4, 4, 8)
    assert z.circle_live.tolist() == [True, False, False, False]
    assert z.polygon_live.tolist() == [True, True, False, False]
    np.testing.assert_array_equal(z.polygons[1, 3:], np.tile([30, 0], (5, 1)))  # 1st vertex
    assert z.circle_span[0].tolist() == [-np.inf, 30.0]
    big = pack(zs, cylinders=5, polygons=8, vertices=16)
    assert big.capacity == (5, 8, 16)
    assert pack([Prism([(0, 0), (1, 0), (0, 1)])] * 5).capacity == (0, 8, 8)
    assert pack([]).capacity == (0, 0, 0)
    rng = np.random.default_rng(0)
    p = rng.uniform([-2, -2, 0], [45, 45, 40], (2000, 3)).astype(np.float32)
    want = _ref_depth(p, zs)
    assert (want > 0).sum() > 100  # many points inside some zone
    for packed in (z, big):
        got = np.asarray(depth(packed, *p.T))
        np.testing.assert_allclose(got, want, atol=2e-4)
    assert np.asarray(depth(pack([]), *p.T)).max() == 0.0
    with pytest.raises(ValueError, match="cylinders=0 must be an integer >= 1"):
        pack(zs, cylinders=0)
    with pytest.raises(ValueError, match="is not a Cylinder or Prism"):
        pack(["zone"])


def test_depth_takes_the_nearest_way_out_vertically_too():
    zs = pack([Cylinder((0, 0), 10.0, floor=100, ceiling=120), Prism(L_SHAPE, ceiling=50)])
    x = np.array([0.0, 9.0, 0.0, 0.0, 0.0, 15.0, 2.0, 15.0, 15.0])
    y = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 15.0, 5.0, 5.0, 5.0])
    z = np.array([101.0, 110.0, 119.5, 130.0, 90.0, 10.0, 10.0, 10.0, 49.0])
    want = [1.0, 1.0, 0.5, 0.0, 0.0, 0.0, 2.0, 5.0, 1.0]  # (15, 15) is in the L's notch
    np.testing.assert_allclose(np.asarray(depth(zs, x, y, z)), want, atol=1e-5)


# ------------------------------------------------------------------------------ the term

TERRAIN = jaxpath.Terrain.from_array(np.zeros((48, 48)))
CS = presets.SAFE_COST.replace(d_min=2.0, d_max=40.0, margin=0.5, samples=64, max_points=10)
ZONES = [Cylinder((24, 24), 6.0, ceiling=30), Prism(L_SHAPE, floor=5, ceiling=25),
         Prism([(30, 2), (44, 2), (40, 14)])]


def _population(rng, n: int = 6):
    pts = np.zeros((n, CS.max_points, 3), np.float32)
    counts = rng.integers(5, CS.max_points + 1, n).astype(np.int32)
    for i, c in enumerate(counts):
        pts[i, :c] = rng.uniform([1, 1, 2], [46, 46, 40], (c, 3))
        pts[i, c:] = pts[i, c - 1]
    return pts, counts


def test_the_term_scores_sample_depths_against_a_numpy_loop():
    cs = CS.replace(extra_terms=(no_fly(ZONES, weight=3.0),))
    pts, counts = _population(np.random.default_rng(1))
    # Path 0 crosses the cylinder low through its axis; path 5 flies a far corner.
    pts[0, :5] = [[2, 24, 10], [14, 24, 10], [24, 24, 10], [34, 24, 10], [46, 24, 10]]
    counts[0] = 5
    pts[5, :5] = [[44, 44, 35], [45, 44, 35], [46, 45, 35], [46, 46, 35], [47, 46, 35]]
    counts[5] = 5
    ev = jaxpath.evaluate(TERRAIN, pts, counts, cs)
    curve = np.asarray(jaxpath.sample_curve(pts, counts, cs), np.float64)
    want = np.stack([_ref_depth(c, ZONES) for c in curve])  # (N, S)
    got = np.asarray(depth(cs.terms()[-1].zones, *np.moveaxis(curve, -1, 0)))
    np.testing.assert_allclose(got, want, atol=2e-4)
    np.testing.assert_allclose(np.asarray(ev.term("no_fly")), want.sum(axis=1), rtol=1e-4,
                               atol=1e-3)
    assert want[0].max() > 5.0 and want[5].max() == 0.0
    k = ev.constraints.index("no_fly")
    assert not bool(ev.satisfied[0, k]) and bool(ev.satisfied[5, k])
    # Bound: S times the largest horizontal depth a zone allows (half the L's 20 m side).
    scaled = np.asarray(ev.scaled[:, ev.names.index("no_fly")])
    np.testing.assert_allclose(scaled, np.clip(want.sum(axis=1) / (64 * 10.0), 0, 1), rtol=1e-4,
                               atol=1e-6)
    # Other zones of the same capacities are new numbers only: nothing compiles again.
    moved = [Cylinder((10, 30), 4.0), Prism([(0, 0), (9, 0), (0, 9), (-3, 4)], ceiling=12.0)]
    with count_compiles() as compiled:
        ev2 = jaxpath.evaluate(TERRAIN, pts, counts, CS.replace(extra_terms=(no_fly(moved),)))
    assert compiled == []
    want2 = np.stack([_ref_depth(c, moved) for c in curve]).sum(axis=1)
    np.testing.assert_allclose(np.asarray(ev2.term("no_fly")), want2, rtol=1e-4, atol=1e-3)


def test_no_fly_builds_and_checks_the_term():
    t = no_fly(ZONES, cylinders=8)
    assert isinstance(t, NoFly) and t.name == "no_fly" and t.constraint
    assert t.zones.capacity == (8, 4, 8) and t.weight == 1.0
    assert no_fly(t.zones, weight=0.5).zones is t.zones
    # Settings records (results, checkpoints) show the zones briefly, with a digest.
    record = json.dumps(CS.replace(extra_terms=(t,)).to_dict())
    assert "ZoneArrays(1/8 cylinders, 2/4 polygons, 8 vertices, sha1 " in record
    other = json.dumps(CS.replace(extra_terms=(no_fly(ZONES[:1] + [Cylinder((1, 1), 1.0)],
                                                      cylinders=8),)).to_dict())
    assert other != record and len(record) < 1000
    with pytest.raises(ValueError, match="capacities apply to a list"):
        no_fly(t.zones, cylinders=8)
    with pytest.raises(ValueError, match="NoFly.zones must be"):
        CS.replace(extra_terms=(NoFly(zones="nowhere"),))
    with pytest.raises(ValueError, match="weight=-1.0"):
        CS.replace(extra_terms=(no_fly(ZONES, weight=-1.0),))


# ------------------------------------------------------------------------------ certificate


def test_a_segment_passing_a_cylinder_at_a_known_distance():
    cyl = [Cylinder((0, 0), 5.0)]
    seg = [(-10, 8, 50), (10, 8, 50)]
    np.testing.assert_allclose(segment_distances(seg, cyl), [[3.0]], atol=1e-9)
    ok, worst, at = clear_of_zones(seg, cyl, deviation=2.9)
    assert ok and at == 0 and worst == pytest.approx(-0.1, abs=1e-9)
    ok, worst, _ = clear_of_zones(seg, cyl, deviation=3.1)
    assert not ok and worst == pytest.approx(0.1, abs=1e-9)
    # Straight through: distance 0, refused even for an exact (deviation 0) polyline.
    ok, worst, _ = clear_of_zones([(-10, 1, 50), (10, 1, 50)], cyl)
    assert not ok and worst == 0.0


def test_passing_over_a_ceiling_and_under_a_floor():
    low = [Cylinder((0, 0), 5.0, ceiling=100.0)]
    np.testing.assert_allclose(segment_distances([(-20, 0, 120), (20, 0, 120)], low), [[20.0]],
                               atol=1e-9)
    # Descending over it: z = 120 - x / 2; nearest to the rim at x = 12 (hand-worked):
    # |(7, 14)| = 7 sqrt(5).
    np.testing.assert_allclose(segment_distances([(-20, 0, 130), (20, 0, 110)], low),
                               [[7 * math.sqrt(5)]], atol=1e-9)
    high = [Cylinder((0, 0), 5.0, floor=50.0)]
    assert clear_of_zones([(-20, 0, 30), (20, 0, 30)], high, deviation=19.9)[0]
    assert not clear_of_zones([(-20, 0, 30), (20, 0, 80)], high)[0]  # climbs into it
    # The same legs without the ceiling would fly through the zone.
    assert not clear_of_zones([(-20, 0, 120), (20, 0, 120)], [Cylinder((0, 0), 5.0)])[0]


def test_through_and_past_a_prisms_corner():
    square = [Prism([(0, 0), (10, 0), (10, 10), (0, 10)])]
    np.testing.assert_allclose(segment_distances([(5, 16, 0), (16, 5, 0)], square),
                               [[1 / math.sqrt(2)]], atol=1e-9)  # x + y = 21
    ok, worst, _ = clear_of_zones([(5, 14, 0), (14, 5, 0)], square)  # x + y = 19: cuts it
    assert not ok and worst == 0.0
    # Over the top (ceiling 100) along y = 5, descending: the nearest point of the prism is
    # its top edge at x = 10, a distance in the x-z plane to the line.
    roofed = [Prism([(0, 0), (10, 0), (10, 10), (0, 10)], ceiling=100.0)]
    a, b = np.array([-5.0, 5, 150]), np.array([15.0, 5, 101])
    slope = (b[2] - a[2]) / (b[0] - a[0])
    want = abs(a[2] + slope * (10 - a[0]) - 100) / math.hypot(1, slope)
    np.testing.assert_allclose(segment_distances([a, b], roofed), [[want]], atol=1e-9)
    # Into the notch of an L: its convex hull would say inside; the L's wall y = 10 is 2 away
    # from the end (12, 12).
    np.testing.assert_allclose(segment_distances([(20, 20, 0), (12, 12, 0)], [Prism(L_SHAPE)]),
                               [[2.0]], atol=1e-9)


def test_worst_segment_and_per_segment_deviation():
    zs = [Cylinder((0, 0), 5.0), Prism(L_SHAPE, floor=0.0, ceiling=10.0)]
    legs = [(-20, -20, 5), (-20, 9, 5), (30, 9, 5), (30, 30, 15)]
    d = segment_distances(legs, zs)
    assert d.shape == (3, 2)
    np.testing.assert_allclose(d[:, 0], [15.0, 4.0, math.hypot(30, 9) - 5], atol=1e-9)
    assert d[1, 1] == 0.0  # the middle leg crosses the L inside its floor and ceiling
    ok, worst, at = clear_of_zones(legs[2:], zs, deviation=1.0)
    assert ok and at == 0
    assert worst == pytest.approx(1.0 - min(d[2]), abs=1e-9)
    ok, worst, at = clear_of_zones(legs[:2], zs, deviation=np.array([14.5]))
    assert ok and worst == pytest.approx(-0.5, abs=1e-9)
    # A dense wavy polyline along a wall 10 m off (most segments settle by cheap bounds).
    u = np.linspace(0.0, 1.0, 20_001)
    wavy = np.stack([1000 * u, 30 + 0 * u, 50 + 10 * np.sin(20 * u)], axis=1)
    wall = [Prism([(0, -100), (1000, -100), (1000, 20), (0, 20)], ceiling=200.0),
            Cylinder((500, 60), 25.0, floor=70.0)]
    ok, worst, at = clear_of_zones(wavy, wall, deviation=0.5)
    assert ok and worst == pytest.approx(-9.5, abs=1e-9)
    exact = segment_distances(wavy, wall)
    assert worst == pytest.approx(0.5 - exact.min(), abs=1e-9) and exact.min(axis=1)[at] == (
        pytest.approx(exact.min(), abs=1e-9))
    assert clear_of_zones(legs, []) == (True, -math.inf, -1)
    assert clear_of_zones([(0, 0, 0)], zs)[0] is False  # one point: inside the cylinder
    with pytest.raises(ValueError, match="deviation must be finite, >= 0"):
        clear_of_zones(legs, zs, deviation=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\)"):
        clear_of_zones([(0, 0)], zs)


@pytest.mark.parametrize("zone", [
    Cylinder((3.0, -2.0), 6.0, floor=10.0, ceiling=30.0),
    Prism(L_SHAPE, floor=10.0, ceiling=30.0),
    Prism([(-8, -6), (12, -3), (2, 14)]),
    Prism([(-10, -10), (10, -10), (10, 10), (4, 10), (4, -4), (-4, -4), (-4, 10), (-10, 10)],
          ceiling=25.0),  # a U
], ids=["cylinder", "L", "triangle", "U"])
def test_exact_segment_distances_against_dense_sampling(zone):
    rng = np.random.default_rng(7)
    a = rng.uniform([-12, -12, 5], [24, 24, 35], (40, 3))
    b = a + rng.normal(0, 10, (40, 3))
    got = np.array([segment_distances([p, q], [zone])[0, 0] for p, q in zip(a, b, strict=True)])
    brute = np.array([_brute_segment(p, q, zone) for p, q in zip(a, b, strict=True)])
    step = np.linalg.norm(b - a, axis=1) / (2 * (10_000 - 1))  # brute overshoots by <= this
    assert (got <= brute + 1e-9).all(), np.max(got - brute)
    assert (got >= brute - step - 1e-9).all(), np.min(got - brute + step)
    assert (got == 0).sum() >= 3 and (got > 1).sum() >= 10  # both kinds of case occur
    # A polyline through all the segments' ends: the worst segment and depth agree.
    legs = np.stack([a, b], axis=1).reshape(-1, 3)
    dev = 0.75
    ok, worst, at = clear_of_zones(legs, [zone], deviation=dev)
    every = np.array([_brute_segment(p, q, zone, 2000) for p, q in zip(legs[:-1], legs[1:],
                                                                      strict=True)])
    longest = np.linalg.norm(np.diff(legs, axis=0), axis=1).max()
    if ok:  # brute force never undercuts the exact distance
        assert every.min() > dev
    else:
        assert every.min() <= dev + longest / 2000
    assert worst == pytest.approx(dev - segment_distances(legs, [zone]).min(), abs=1e-9)
    np.testing.assert_allclose(point_distances(legs, [zone])[:, 0], _ref_distance(legs, zone),
                               atol=1e-9)
    assert every[at] <= every.min() + np.linalg.norm(legs[at + 1] - legs[at]) / 2000 + 1e-9


# ------------------------------------------------------------------------------ GeoJSON


def _features(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def _point(xy, **props) -> dict:
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Point", "coordinates": list(xy)}}


def _polygon(*rings, **props) -> dict:
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [list(map(list, r)) for r in rings]}}


def _write(tmp_path, doc, name="zones.geojson"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def test_geojson_in_the_local_frame(tmp_path):
    ring = [(0, 0), (20, 0), (20, 10), (0, 10), (0, 0)]
    multi = {"type": "Feature", "properties": {"ceiling": 80},
             "geometry": {"type": "MultiPolygon", "coordinates": [
                 [[[30, 0], [40, 0], [35, 8], [30, 0]]], [[[50, 0], [60, 0], [55, 8]]]]}}
    path = _write(tmp_path, _features(_point((100.0, 200.0, 12.0), radius=50, ceiling=400,
                                             name="tower"),
                                      _polygon(ring, floor=30.5, ceiling=120), multi))
    cyl, box, m1, m2 = read_geojson(path)
    assert cyl == Cylinder((100.0, 200.0), 50.0, ceiling=400.0, name="tower")
    assert box == Prism(ring[:-1], floor=30.5, ceiling=120.0)
    assert m1.vertices == ((30, 0), (40, 0), (35, 8)) and m2.ceiling == 80.0
    single = _write(tmp_path, _point((1, 2), radius=3), "one.geojson")
    assert read_geojson(single) == [Cylinder((1.0, 2.0), 3.0)]


def test_geojson_lonlat_through_a_georeference(tmp_path):
    pytest.importorskip("pyproj")
    geo = UTM(9.0, 45.0)
    local = np.array([[150.0, 80.0], [900.0, 120.0], [700.0, 640.0], [200.0, 500.0]])
    lon, lat = geo.lonlat(local[:, 0], local[:, 1])
    ring = np.stack([lon, lat], axis=1)
    c_lon, c_lat = geo.lonlat(400.0, -250.0)
    path = _write(tmp_path, _features(_point((float(c_lon), float(c_lat)), radius=75.0,
                                             floor=200.0, ceiling=350.0),
                                      _polygon([*ring, ring[0]], floor=100, ceiling=600)))
    cyl, prism = read_geojson(path, georef=geo)
    np.testing.assert_allclose(cyl.centre, (400.0, -250.0), atol=1e-6)
    assert (cyl.radius, cyl.floor, cyl.ceiling) == (75.0, 200.0, 350.0)
    np.testing.assert_allclose(prism.vertices, local, atol=1e-6)
    assert (prism.floor, prism.ceiling) == (100.0, 600.0)
    # Read without the georeference, the same file is in degrees: a tiny zone near (9, 45).
    assert abs(read_geojson(path)[0].centre[0] - 9.0) < 0.01


@pytest.mark.parametrize("doc,match", [
    (_features(_point((0, 0), radius=5), _polygon([(0, 0), (9, 0), (9, 9), (0, 9)],
                                                  [(2, 2), (3, 2), (3, 3)])),
     "feature 1: a Polygon with holes"),
    (_features(_point((0, 0))), "feature 0: a Point zone needs a 'radius' property"),
    (_features(_point((0, 0), radius=-5)), "feature 0: Cylinder.radius=-5 must be > 0"),
    (_features(_polygon([(0, 0), (9, 0), (9, 9)], floor=50, ceiling=20)),
     "feature 0: Prism.floor=50.0 must be below ceiling=20.0"),
    (_features(_point((0, 0), radius=1), _point((0, 0), radius=1),
               _polygon([(0, 0), (2, 2), (2, 0), (0, 2)])), "feature 2: Prism.vertices=.* self"),
    (_features({"type": "Feature", "properties": {},
                "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}}),
     "feature 0: geometry type 'LineString' is not a zone"),
    (_features(_point(("a", 0), radius=1)), "feature 0: coordinates must be"),
    (_features({"type": "Feature", "properties": {}, "geometry": None}),
     "feature 0: needs a geometry object"),
    ({"type": "Polygon", "coordinates": []}, "expected a GeoJSON FeatureCollection or Feature"),
    ({"type": "FeatureCollection"}, "needs a 'features' list"),
    ("{not json", "not JSON"),
])
def test_bad_geojson_names_the_file_feature_and_problem(tmp_path, doc, match):
    path = _write(tmp_path, doc, "bad.geojson")
    with pytest.raises(ValueError, match=match) as e:
        read_geojson(path)
    assert str(e.value).startswith(str(path))


# ------------------------------------------------------------------------------ planning


def test_a_plan_steers_around_a_zone_on_its_straight_line():
    src, dst = (3.0, 24.0, 10.0), (44.0, 24.0, 10.0)
    zone = Cylinder((24.0, 24.0), 6.0)  # from the ground up, across the straight line
    line = np.linspace(src, dst, 1000)
    assert _ref_depth(line, [zone]).max() > 5.0
    assert not clear_of_zones([src, dst], [zone])[0]
    gs = presets.SAFE_GA.replace(population=64, generations=150, offspring_pairs=8)
    cs = CS.replace(extra_terms=(no_fly([zone]),))
    r = jaxpath.run(TERRAIN, src, dst, cs, gs, range(2))
    k = r.constraint_names.index("no_fly")
    assert r.best_satisfied[:, k].all() and r.dense_satisfied[:, k].all()
    dense = np.asarray(jaxpath.sample_curve(r.best_points, r.best_counts,
                                            cs.replace(samples=r.dense_samples)), np.float64)
    for c in dense:  # every dense sample outside the zone (to float32 rounding)
        assert np.hypot(*(c[:, :2] - zone.centre).T).min() > zone.radius - 1e-4
    # The same program with the zone moved off the line (a new number, no compile): the
    # plan then flies straight through where the zone was.
    elsewhere = CS.replace(extra_terms=(no_fly([Cylinder((5.0, 5.0), 2.0)]),))
    with count_compiles() as compiled:
        free = jaxpath.run(TERRAIN, src, dst, elsewhere, gs, range(2))
    assert compiled == []
    dense = np.asarray(jaxpath.sample_curve(free.best_points, free.best_counts,
                                            cs.replace(samples=free.dense_samples)))
    assert all(_ref_depth(c[::10], [zone]).max() > 3.0 for c in dense)


# ----------------------------------------------------------------- buffer and certificate


def test_buffer_grows_each_zone_sideways_and_vertically():
    from jaxpath.costs.zones import depth
    from jaxpath.zones import Cylinder, Prism, pack

    cyl = pack([Cylinder((0.0, 0.0), 5.0, floor=10.0, ceiling=20.0)])
    x = jnp.array([6.0, 8.0, 0.0, 0.0])
    z = jnp.array([15.0, 15.0, 21.0, 23.0])
    got = np.asarray(depth(cyl, x, jnp.zeros(4), z, 2.0))
    # Outside by 1 sideways -> 2 - 1 = 1; by 3 -> 0; 1 above the ceiling -> 1; 3 above -> 0.
    np.testing.assert_allclose(got, [1.0, 0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(depth(cyl, x, jnp.zeros(4), z)), 0.0)
    square = pack([Prism([(0, 0), (10, 0), (10, 10), (0, 10)])])
    px = jnp.array([11.0, 5.0, 13.0])
    got = np.asarray(depth(square, px, jnp.array([5.0, 5.0, 5.0]), jnp.zeros(3), 2.0))
    np.testing.assert_allclose(got, [1.0, 7.0, 0.0], atol=1e-5)  # inside: 5 + 2 to the edge


def test_chords_bound_the_curve_against_scipy():
    from scipy.interpolate import BSpline

    from jaxpath import spline
    from jaxpath.certify import chords

    rng = np.random.default_rng(0)
    for n in (4, 7, 16):
        p = rng.uniform(0, 100, (n, 3))
        curve, dev = chords(p)
        ref = BSpline(spline.knots(n), p, 3)
        m = len(curve)
        np.testing.assert_allclose(curve, ref(np.linspace(0, 1, m)), atol=1e-9)
        u = np.linspace(0, 1, 200_001)
        fine = ref(u)
        k = np.minimum((u * (m - 1)).astype(int), m - 2)
        a, ab = curve[k], curve[k + 1] - curve[k]
        t = np.clip(np.sum((fine - a) * ab, 1) / np.sum(ab * ab, 1), 0, 1)
        off = np.linalg.norm(fine - (a + t[:, None] * ab), axis=1).max()
        assert off <= dev  # every point of the curve lies within dev of its chord
        accel = np.linalg.norm(ref.derivative(2)(u), axis=1).max()
        assert dev == pytest.approx(accel / (8 * (m - 1) ** 2), rel=1e-6)


def test_no_fly_certify_checks_the_whole_curve():
    from jaxpath.costs.zones import no_fly
    from jaxpath.zones import Cylinder

    term = no_fly([Cylinder((50.0, 0.0), 10.0)])
    pts = np.zeros((2, 6, 3))
    pts[0, :5] = [(0, 12, 50), (25, 12, 50), (50, 12, 50), (75, 12, 50), (100, 12, 50)]
    pts[1, :5] = [(0, 12, 50), (25, 12, 50), (50, 2, 50), (75, 12, 50), (100, 12, 50)]
    ok = term.certify(pts, np.array([5, 5]))
    assert ok.tolist() == [True, False]  # a straight pass 2 m outside; a dip into it
