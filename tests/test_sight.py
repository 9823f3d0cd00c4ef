"""Line of sight to ground stations (jaxpath.stations, jaxpath.costs.sight) against
independent references written here: a plain NumPy ray march over scipy's bilinear
interpolation (one point and one station at a time), a dense march (4000 points a ray) for
the exact checks, hand-worked walls and ranges, GeoJSON files read plain and through a
pyproj georeference, and one plan whose straight line hides behind a hill, against the
shortest path in the band and in sight (tests/shortest.py with stations, itself checked on
hand-worked shadows and ranges)."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sight_reference
from compiles import count_compiles
from scipy.interpolate import RegularGridInterpolator
from shortest import Stations, in_sight, polyline_in_band, shortest
from utm import UTM

import jaxpath
from jaxpath import presets
from jaxpath.costs.sight import Sight, SightObjective, TerrainRef, default_steps, sight
from jaxpath.costs.sight import ray_depth as _ray_depth
from jaxpath.stations import (
    Station,
    StationArrays,
    covered,
    pack,
    ray_clearance,
    read_geojson,
)

ray_depth = jax.jit(_ray_depth, static_argnames="steps")
N = 48
FLAT = jaxpath.Terrain.from_array(np.zeros((N, N)))
CS = presets.SAFE_COST.replace(d_min=2.0, d_max=40.0, margin=0.5, samples=64, max_points=10)


def _terrain(h: np.ndarray) -> jaxpath.Terrain:
    return jaxpath.Terrain.from_array(h)


def _wall() -> jaxpath.Terrain:
    """A 20 m wall over x in [20, 21] (ramps to 0 at x = 19 and 22), the whole y range."""
    h = np.zeros((N, N))
    h[:, 20:22] = 20.0
    return _terrain(h)


def _hill(**kw) -> jaxpath.Terrain:
    """The mission's Gaussian hill (tests/sight_reference.py), 15 m high at (24, 16)."""
    return _terrain(sight_reference.gaussian_hill(n=N, **kw))


# ------------------------------------------------------------------------------ references


def _ground(terrain: jaxpath.Terrain):
    """The bilinear terrain as scipy's interpolator, clamped to the grid like the package."""
    h = np.asarray(terrain.heights, np.float64)
    ny, nx = h.shape
    interp = RegularGridInterpolator((np.arange(ny), np.arange(nx)), h)
    (ox, oy), (dx, dy) = np.asarray(terrain.origin, np.float64), np.asarray(terrain.spacing,
                                                                            np.float64)

    def at(x, y):
        fx = np.clip((np.asarray(x, np.float64) - ox) / dx, 0, nx - 1)
        fy = np.clip((np.asarray(y, np.float64) - oy) / dy, 0, ny - 1)
        return interp(np.stack([fy, fx], axis=-1))

    return at


def _antenna(terrain, st: Station) -> np.ndarray:
    return np.array([*st.position, _ground(terrain)(*st.position).item() + st.height])


def _ref_penalty(terrain, stations, points, steps: int, buffer: float = 0.0) -> np.ndarray:
    """``(M,)``: per point, the smallest over the stations of the ray's depth (marched at
    ``t = j / steps``, the end lowered by ``buffer``) plus the range excess; one point and
    one station at a time."""
    ground = _ground(terrain)
    t = np.arange(1, steps + 1) / steps
    out = np.full(len(points), np.inf)
    for m, p in enumerate(np.asarray(points, np.float64)):
        for st in stations:
            a = _antenna(terrain, st)
            end = p - [0.0, 0.0, buffer]
            ray = a + t[:, None] * (end - a)
            deepest = max(0.0, float(np.max(ground(ray[:, 0], ray[:, 1]) - ray[:, 2])))
            reach = math.inf if st.max_range is None else st.max_range
            excess = max(0.0, float(np.linalg.norm(p - a)) - reach)
            out[m] = min(out[m], deepest + excess)
    return out


def _ref_clearance(terrain, stations, points, n: int = 4000) -> np.ndarray:
    """``(M,)``: per point, the largest over the stations in range of the lowest height of
    the ray above the ground, marched at ``n`` points (-inf: no station in range)."""
    ground = _ground(terrain)
    t = np.linspace(0.0, 1.0, n)[:, None]
    out = np.full(len(points), -np.inf)
    for m, p in enumerate(np.asarray(points, np.float64)):
        for st in stations:
            a = _antenna(terrain, st)
            reach = math.inf if st.max_range is None else st.max_range
            ray = a + t * (p - a)
            if np.linalg.norm(p - a) <= reach:
                out[m] = max(out[m], float((ray[:, 2] - ground(ray[:, 0], ray[:, 1])).min()))
    return out


def _ref_visible(terrain, stations, points, n: int = 4000) -> np.ndarray:
    """``(M,)`` bool: some station's ray, marched at ``n`` points, stays above the ground
    (to 1e-9 m) and the point is in its range."""
    return _ref_clearance(terrain, stations, points, n) >= -1e-9


def _population(rng, n: int = 6):
    pts = np.zeros((n, CS.max_points, 3), np.float32)
    counts = rng.integers(5, CS.max_points + 1, n).astype(np.int32)
    for i, c in enumerate(counts):
        pts[i, :c] = rng.uniform([1, 1, 2], [46, 46, 30], (c, 3))
        pts[i, c:] = pts[i, c - 1]
    return pts, counts


def _depths(stations, terrain, points, steps: int, buffer: float = 0.0) -> np.ndarray:
    p = jnp.asarray(points, jnp.float32)
    return np.asarray(ray_depth(stations, terrain, p[:, 0], p[:, 1], p[:, 2], steps=steps,
                                buffer=buffer))


# ------------------------------------------------------------------------------ stations


@pytest.mark.parametrize("make,match", [
    (lambda: Station((0, 0, 0)), "position=.* must be an \\(x, y\\) pair"),
    (lambda: Station(5.0), "position=5.0 must be an \\(x, y\\) pair"),
    (lambda: Station((0, np.nan)), "position=nan must be finite"),
    (lambda: Station((0, "a")), "position='a' must be a number"),
    (lambda: Station((0, 0), height=-1.0), "height=-1.0 must be >= 0"),
    (lambda: Station((0, 0), height=math.inf), "height=inf must be finite"),
    (lambda: Station((0, 0), height=True), "height=True must be a number"),
    (lambda: Station((0, 0), max_range=0), "max_range=0 must be > 0"),
    (lambda: Station((0, 0), max_range="far"), "max_range='far' must be a number"),
    (lambda: Station((0, 0), name=3), "name=3 must be a string"),
])
def test_bad_stations_are_refused_naming_the_value(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_pack_pads_and_puts_each_antenna_above_the_ground():
    hill = _hill()
    sts = [Station((24.0, 16.0), height=3.0), Station((10.5, 7.25), max_range=30.0),
           Station((0.0, 47.0), height=0.0, name="corner")]
    a = pack(sts, hill)
    assert isinstance(a, StationArrays) and a.capacity == 4
    assert a.live.tolist() == [True, True, True, False]
    want = [_antenna(hill, s) for s in sts]
    np.testing.assert_allclose(a.antenna[:3], want, atol=1e-4)
    assert a.antenna[0, 2] == pytest.approx(18.0, abs=1e-4)  # the hill's top + 3 m
    assert a.max_range.tolist() == [math.inf, 30.0, math.inf, math.inf]
    assert a.antenna[3].tolist() == [0.0, 0.0, 0.0] and a.antenna.dtype == np.float32
    assert pack(sts, hill, capacity=3).capacity == 3
    assert pack(sts * 2, hill).capacity == 8
    assert "StationArrays(3/4 stations, sha1 " in repr(a)
    with pytest.raises(ValueError, match="capacity=2 must be an integer >= 3"):
        pack(sts, hill, capacity=2)
    with pytest.raises(ValueError, match="needs at least one station"):
        pack([], hill)
    with pytest.raises(ValueError, match="stations\\[1\\]=.* is not a Station"):
        pack([sts[0], (1.0, 2.0)], hill)
    with pytest.raises(ValueError, match="stations\\[0\\].position=\\(50.0, 3.0\\) lies outside"):
        pack([Station((50.0, 3.0))], hill)
    with pytest.raises(AttributeError, match="immutable"):
        a.live = None


# ------------------------------------------------------------------------------ the rays


def test_a_wall_hides_what_lies_low_behind_it():
    wall = _wall()
    st = [Station((5.0, 24.0), height=2.0)]  # antenna z = 2
    arrays = pack(st, wall)
    # In front of the wall, behind it low, behind it high; the exact threshold behind it at
    # x = 30 is z = 32 (the ray must pass the wall's face x = 20, t = 0.6, at z >= 20).
    pts = np.array([[15, 24, 3], [18, 30, 2.5], [30, 24, 10], [40, 10, 25], [30, 24, 31.9],
                    [30, 24, 32.1], [30, 24, 38], [35, 40, 50]], np.float64)
    seen = [True, True, False, False, False, True, True, True]
    assert _ref_visible(wall, st, pts).tolist() == seen
    assert covered(arrays, wall, pts).tolist() == seen
    lo = ray_clearance(wall, arrays.antenna[0], pts)
    assert lo[5] == pytest.approx(0.6 * 30.1 + 2 - 20, abs=1e-4)  # exact, at the face
    for steps in (16, 72):
        got = _depths(arrays, wall, pts, steps)
        np.testing.assert_allclose(got, _ref_penalty(wall, st, pts, steps), atol=1e-4)
        assert (got[[0, 1, 6, 7]] == 0).all() and (got[[2, 3]] > 5).all()
    # Behind the wall at z = 10: the deepest marched point is on the wall's top, 20 m, where
    # the ray is at 2 + t 8 for t in [0.6, 0.64]: about 13 m deep.
    assert _depths(arrays, wall, pts[2:3], 200)[0] == pytest.approx(20 - (2 + 0.6 * 8), abs=0.1)


def test_flat_ground_sees_everything_above_it():
    st = [Station((3.0, 44.0), height=1.5)]
    arrays = pack(st, FLAT)
    pts = np.random.default_rng(0).uniform([0, 0, 0.01], [47, 47, 60], (200, 3))
    assert _ref_visible(FLAT, st, pts).all() and covered(arrays, FLAT, pts).all()
    assert (_depths(arrays, FLAT, pts, 72) == 0).all()
    # The buffer lowers each ray's end: a point 1 m up with a 2 m buffer ends underground.
    np.testing.assert_allclose(_depths(arrays, FLAT, [[30, 30, 1.0]], 64, buffer=2.0), [1.0],
                               atol=1e-5)
    assert not covered(arrays, FLAT, [[30, 30, 1.0]], lower=2.0)[0]
    term = sight(st, FLAT)
    pts3 = np.zeros((2, 6, 3))
    pts3[:, :5] = [(0, 0, 5), (10, 10, 9), (20, 30, 30), (30, 40, 5), (46, 46, 2)]
    pts3[1, 2, 2] = -20.0  # dips below the ground
    assert term.certify(pts3, np.array([5, 5])).tolist() == [True, False]


def test_range_limits_cover_only_what_is_near_enough():
    sts = [Station((0.0, 24.0), height=2.0, max_range=20.0),
           Station((47.0, 24.0), height=2.0, max_range=10.0)]
    arrays = pack(sts, FLAT)
    x = np.linspace(0.0, 47.0, 95)
    pts = np.stack([x, np.full_like(x, 24.0), np.full_like(x, 2.0)], axis=1)
    d1, d2 = x, 47.0 - x  # 3-D distances: the antennas are at z = 2 too
    want = np.minimum(np.maximum(0, d1 - 20), np.maximum(0, d2 - 10))
    np.testing.assert_allclose(_depths(arrays, FLAT, pts, 32), want, atol=1e-4)
    np.testing.assert_allclose(_ref_penalty(FLAT, sts, pts, 32), want, atol=1e-9)
    inside = (d1 <= 20) | (d2 <= 10)
    assert covered(arrays, FLAT, pts).tolist() == inside.tolist()
    assert _ref_visible(FLAT, sts, pts).tolist() == inside.tolist()
    # slack keeps range in reserve
    assert covered(arrays, FLAT, [[19.0, 24.0, 2.0]], slack=0.5)[0]
    assert not covered(arrays, FLAT, [[19.0, 24.0, 2.0]], slack=1.5)[0]


def test_the_term_scores_samples_against_a_numpy_loop():
    terrain = jaxpath.terrain.hill(size=N, iterations=30, min_radius=3, max_radius=9, seed=3,
                                   height_range=40.0)
    sts = [Station((5.0, 5.0), height=1.0), Station((40.0, 12.0), height=2.0, max_range=25.0),
           Station((20.0, 42.0), height=1.0, max_range=30.0)]
    term = sight(sts, terrain, weight=2.0, buffer=0.5, steps=24)
    cs = CS.replace(extra_terms=(term,))
    pts, counts = _population(np.random.default_rng(1))
    ev = jaxpath.evaluate(terrain, pts, counts, cs)
    curve = np.asarray(jaxpath.sample_curve(pts, counts, cs), np.float64)  # (N, S, 3)
    want = np.stack([_ref_penalty(terrain, sts, c, 24, buffer=0.5) for c in curve])
    got = np.stack([_depths(term.stations, terrain, c, 24, buffer=0.5) for c in curve])
    np.testing.assert_allclose(got, want, atol=2e-4)
    np.testing.assert_allclose(np.asarray(ev.term("sight")), want.sum(axis=1), rtol=1e-4,
                               atol=1e-3)
    assert (want > 0).any(axis=1).sum() >= 2 and (want == 0).mean() > 0.2  # both kinds occur
    k = ev.constraints.index("sight")
    np.testing.assert_array_equal(np.asarray(ev.satisfied[:, k]), want.sum(axis=1) == 0)
    # Bound: S times the least, over the stations, of the deepest a ray can be (the highest
    # ground minus the lower of the antenna and the box floor lowered by the buffer) plus
    # the range excess at the box's farthest corner.
    h = np.asarray(terrain.heights, np.float64)
    lo, hi = np.array([0, 0, h.min()]), np.array([47, 47, h.max() + 2 * CS.d_max])
    corners = np.array([[(lo, hi)[b][i] for i, b in enumerate(bits)]
                        for bits in np.ndindex(2, 2, 2)])
    per = []
    for st in sts:
        a = _antenna(terrain, st)
        reach = math.inf if st.max_range is None else st.max_range
        far = np.linalg.norm(corners - a, axis=1).max()
        per.append(max(0, h.max() - min(a[2], lo[2] - 0.5)) + max(0, far - reach))
    scaled = np.asarray(ev.scaled[:, ev.names.index("sight")])
    np.testing.assert_allclose(scaled, np.clip(want.sum(axis=1) / (64 * min(per)), 0, 1),
                               rtol=1e-4, atol=1e-6)


def test_padding_stations_contribute_nothing():
    wall = _wall()
    st = [Station((5.0, 24.0), height=2.0)]
    pts = np.array([[30, 24, 10], [15, 24, 3], [30, 5, 4]], np.float64)
    base = _depths(pack(st, wall), wall, pts, 32)
    np.testing.assert_array_equal(_depths(pack(st, wall, capacity=8), wall, pts, 32), base)
    # A padding row that would see everything (an antenna high above the wall) is ignored.
    a = pack(st, wall)
    antenna = a.antenna.copy()
    antenna[1:] = [40.0, 24.0, 500.0]
    ghost = StationArrays(antenna=antenna, max_range=a.max_range, live=a.live)
    np.testing.assert_array_equal(_depths(ghost, wall, pts, 32), base)
    assert base[0] > 5 and covered(ghost, wall, pts).tolist() == [False, True, False]
    live = StationArrays(antenna=antenna, max_range=a.max_range, live=np.ones(4, bool))
    assert (_depths(live, wall, pts, 32) == 0).all()


def test_moving_stations_compiles_nothing():
    hill = _hill()
    pts, counts = _population(np.random.default_rng(2))
    cs = CS.replace(extra_terms=(sight([Station((5.0, 5.0)), Station((40.0, 40.0))], hill),))
    jaxpath.evaluate(hill, pts, counts, cs)
    moved = [Station((24.0, 2.0), height=9.0, max_range=30.0), Station((2.0, 44.0))]
    other = CS.replace(extra_terms=(sight(moved, hill, buffer=1.5, weight=0.5),))
    with count_compiles() as compiled:
        ev = jaxpath.evaluate(hill, pts, counts, other)
    assert compiled == []
    curve = np.asarray(jaxpath.sample_curve(pts, counts, other), np.float64)
    want = [_ref_penalty(hill, moved, c, default_steps(hill), 1.5).sum() for c in curve]
    np.testing.assert_allclose(np.asarray(ev.term("sight")), want, rtol=1e-4, atol=1e-3)


def test_the_soft_objective_scores_alike_and_never_decides_feasibility():
    hill = _hill()
    sts = [Station((24.0, 2.0))]
    hard, soft = sight(sts, hill), sight(sts, hill, constraint=False)
    assert isinstance(hard, Sight) and hard.constraint and hard.name == "sight"
    assert isinstance(soft, SightObjective) and not soft.constraint and soft.name == "sight"
    pts, counts = _population(np.random.default_rng(3))
    ev_h = jaxpath.evaluate(hill, pts, counts, CS.replace(extra_terms=(hard,)))
    ev_s = jaxpath.evaluate(hill, pts, counts, CS.replace(extra_terms=(soft,)))
    np.testing.assert_allclose(np.asarray(ev_s.term("sight")), np.asarray(ev_h.term("sight")))
    assert float(np.max(ev_s.term("sight"))) > 0 and "sight" not in ev_s.constraints
    base = jaxpath.evaluate(hill, pts, counts, CS)
    np.testing.assert_array_equal(np.asarray(ev_s.feasible), np.asarray(base.feasible))
    assert (np.asarray(ev_s.cost) >= np.asarray(base.cost) - 1e-6).all()


def test_sight_builds_and_checks_the_term():
    hill = _hill()
    t = sight([Station((1.0, 1.0))], hill, capacity=8)
    assert t.stations.capacity == 8 and t.steps == default_steps(hill) == 72
    assert sight(t.stations, hill, weight=0.5).stations is t.stations
    assert default_steps(_terrain(np.zeros((4, 4)))) == 8
    assert default_steps(jaxpath.Terrain.from_array(np.zeros((400, 400)))) == 256
    cs = CS.replace(extra_terms=(t,))
    record = json.dumps(cs.to_dict())  # settings records show the arrays briefly
    assert "StationArrays(1/8 stations, sha1 " in record and "Terrain(48 x 48, sha1 " in record
    assert len(record) < 1000 and hash(cs) == hash(CS.replace(extra_terms=(t,)))
    assert isinstance(t.terrain, TerrainRef) and t.terrain.top == pytest.approx(15.0, abs=0.1)
    with pytest.raises(ValueError, match="capacity applies to a list"):
        sight(t.stations, hill, capacity=8)
    with pytest.raises(ValueError, match="Sight.stations must be"):
        CS.replace(extra_terms=(Sight(stations="here", terrain=hill),))
    with pytest.raises(ValueError, match="no live station"):
        sight(StationArrays(t.stations.antenna, t.stations.max_range, np.zeros(8, bool)), hill)
    with pytest.raises(ValueError, match="buffer=-1.0 must be finite and >= 0"):
        sight([Station((1.0, 1.0))], hill, buffer=-1.0)
    with pytest.raises(ValueError, match="steps=0 must be an integer >= 1"):
        sight([Station((1.0, 1.0))], hill, steps=0)
    with pytest.raises(ValueError, match="weight=-1.0"):
        CS.replace(extra_terms=(sight([Station((1.0, 1.0))], hill, weight=-1.0),))
    batch = jax.tree.map(lambda *x: jnp.stack(x), hill, hill)
    with pytest.raises(ValueError, match="terrain must be one jaxpath.Terrain"):
        sight([Station((1.0, 1.0))], batch)


# ------------------------------------------------------------------------------ certificate


def _padded(paths) -> tuple[np.ndarray, np.ndarray]:
    pts = np.zeros((len(paths), 8, 3), np.float32)
    for i, p in enumerate(paths):
        pts[i, :len(p)] = p
        pts[i, len(p):] = p[-1]
    return pts, np.array([len(p) for p in paths], np.int32)


def test_certify_checks_the_whole_curve_against_a_dense_march():
    from jaxpath.certify import chords

    wall = _wall()
    st = [Station((5.0, 24.0), height=2.0)]
    term = sight(st, wall)

    def along_x30(z):  # straight behind the wall, where the shadow's edge is z = 32
        return [(30.0, y, z) for y in (10, 17, 24, 31, 38)]

    paths = [
        [(2, 4, 5), (10, 14, 8), (15, 30, 6), (8, 44, 5), (2, 46, 4)],  # in front of the wall
        [(2, 4, 5), (15, 20, 8), (30, 24, 10), (16, 30, 6), (2, 46, 4)],  # ducks behind it
        [(2, 4, 5), (20, 20, 45), (35, 24, 60), (25, 30, 50), (2, 46, 4)],  # over it, high
        along_x30(32.5),  # 0.5 m above the shadow: a clearance of 0.3 m at the wall
        along_x30(31.5),  # in the shadow
        # 0.05 m above it: in sight, but the certificate asks the ray for t * c at its
        # fraction t, c = delta sqrt(1 + L_h^2) with the wall's slope L_h = 20 and delta
        # ~ 0.014 m (half a chord): 0.17 m at the wall, more than the 0.03 m there.
        along_x30(32.05),
    ]
    pts, counts = _padded(paths)
    ok = term.certify(pts, counts)
    assert ok.tolist() == [True, False, True, True, False, False]
    for i, verdict in enumerate(ok):
        curve, _ = chords(np.asarray(pts[i, :counts[i]], np.float64))
        seen = _ref_visible(wall, st, curve[::7], n=2000)
        assert seen.all() == (i != 1 and i != 4), i
        if verdict:  # certified: every point of the curve is in sight
            assert seen.all(), i
    # A station with a range: the far end of the high path is out of it.
    near = sight([Station((5.0, 24.0), height=2.0, max_range=50.0)], wall)
    assert near.certify(pts[2:3], counts[2:3]).tolist() == [False]
    # Random paths behind the wall: whatever is certified is in sight at 2000 points a ray.
    rng = np.random.default_rng(0)
    rand = [rng.uniform([22, 10, 25], [40, 38, 45], (5, 3)) for _ in range(24)]
    pts, counts = _padded(rand)
    ok = term.certify(pts, counts)
    assert 0 < ok.sum() < len(ok)
    for p in np.asarray(pts)[ok]:
        curve, _ = chords(np.asarray(p[:5], np.float64))
        assert _ref_visible(wall, st, curve[::5], n=2000).all()


# ------------------------------------------------------------------------------ GeoJSON


def _features(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def _point(xy, **props) -> dict:
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Point", "coordinates": list(xy)}}


def _write(tmp_path, doc, name="stations.geojson"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def test_geojson_in_the_local_frame(tmp_path):
    path = _write(tmp_path, _features(_point((100.0, 200.0, 12.0), height=10, range=800,
                                             name="mast"),
                                      _point((5, 6)), _point((7, 8), range=None, height=0),
                                      _point((9, 9), height=None)))
    assert read_geojson(path) == [
        Station((100.0, 200.0), height=10.0, max_range=800.0, name="mast"),
        Station((5.0, 6.0)), Station((7.0, 8.0), height=0.0), Station((9.0, 9.0))]
    single = _write(tmp_path, _point((1, 2), height=3.5), "one.geojson")
    assert read_geojson(single) == [Station((1.0, 2.0), height=3.5)]


def test_geojson_lonlat_through_a_georeference(tmp_path):
    pytest.importorskip("pyproj")
    geo = UTM(9.0, 45.0)
    local = [(150.0, 80.0), (-900.0, 1200.0)]
    lonlat = [tuple(float(v) for v in geo.lonlat(x, y)) for x, y in local]
    path = _write(tmp_path, _features(_point(lonlat[0], height=4.0, range=1500.0),
                                      _point((*lonlat[1], 321.0), name="hilltop")))
    a, b = read_geojson(path, georef=geo)
    np.testing.assert_allclose(a.position, local[0], atol=1e-6)
    np.testing.assert_allclose(b.position, local[1], atol=1e-6)
    assert (a.height, a.max_range, b.height, b.name) == (4.0, 1500.0, 2.0, "hilltop")
    # Read without the georeference, the same file is in degrees, near (9, 45).
    assert abs(read_geojson(path)[0].position[0] - 9.0) < 0.01


@pytest.mark.parametrize("doc,match", [
    (_features(_point((0, 0)), _point((0, 0), height=-2)),
     "feature 1: Station.height=-2 must be >= 0"),
    (_features(_point((0, 0), range=0)), "feature 0: Station.max_range=0 must be > 0"),
    (_features(_point((0, 0), height="tall")), "feature 0: Station.height='tall' must be a"),
    (_features({"type": "Feature", "properties": {},
                "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1]]]}}),
     "feature 0: geometry type 'Polygon' is not a station"),
    (_features(_point(("a", 0))), "feature 0: coordinates must be"),
    (_features({"type": "Feature", "properties": {},
                "geometry": {"type": "Point", "coordinates": [1.0]}}),
     "feature 0: coordinates must be"),
    (_features(_point((0, math.inf))), "feature 0: coordinates must be finite"),
    (_features({"type": "Feature", "properties": {}, "geometry": None}),
     "feature 0: needs a geometry object"),
    (_features(["nope"]), "feature 0: not a GeoJSON Feature"),
    ({"type": "Point", "coordinates": [0, 0]}, "expected a GeoJSON FeatureCollection or Feature"),
    ({"type": "FeatureCollection"}, "needs a 'features' list"),
    ("{not json", "not JSON"),
])
def test_bad_geojson_names_the_file_feature_and_problem(tmp_path, doc, match):
    path = _write(tmp_path, doc, "bad.geojson")
    with pytest.raises(ValueError, match=match) as e:
        read_geojson(path)
    assert str(e.value).startswith(str(path))


# ------------------------------------------------------------------------------ the reference
# tests/shortest.py with stations: the shortest path in the band and in sight, NumPy and
# scipy only, checked here on cases worked by hand.


def _grid_reference(terrain, src, dst, d_min, d_max, stations, **kw):
    """:func:`shortest.shortest` on ``terrain`` with ``stations`` (Station list; antennas by
    this file's scipy ground), stride 1, 3 levels."""
    antennas = [_antenna(terrain, st) for st in stations]
    ranges = [math.inf if st.max_range is None else st.max_range for st in stations]
    kw = {"stride": 1, "levels": 3, **kw}
    return shortest(np.asarray(terrain.heights, np.float64), 1.0, (0.0, 0.0), src, dst,
                    d_min=d_min, d_max=d_max, stations=Stations(antennas, ranges), **kw)


def test_the_reference_march_agrees_with_the_dense_march():
    wall = _wall()
    st = Stations([_antenna(wall, Station((5.0, 24.0), height=2.0))])
    # Behind the wall at x = 30 the shadow's edge is z = 32 (worked out above); at z = 31
    # the ray lies below the wall's top over x in (19.97, 20.52), more than its march step.
    got = in_sight(np.asarray(wall.heights), 1.0, (0.0, 0.0), st,
                   [(30, 24, 31.0), (30, 24, 32.1), (15, 24, 3)])
    assert got.tolist() == [False, True, True]
    hill = _hill()
    sts = [Station((24.0, 2.0), height=2.0), Station((2.0, 44.0), height=1.0, max_range=30.0)]
    pts = np.random.default_rng(5).uniform([10, 16, 0], [38, 47, 15], (300, 3))  # shadowed
    fine = _ref_clearance(hill, sts, pts)
    clear = np.abs(fine) > 0.05  # away from a shadow's edge, within the coarser march's reach
    assert clear.mean() > 0.8 and 0.2 < (fine > 0).mean() < 0.8
    seen = in_sight(np.asarray(hill.heights), 1.0, (0.0, 0.0),
                    Stations([_antenna(hill, st) for st in sts], [math.inf, 30.0]), pts)
    np.testing.assert_array_equal(seen[clear], fine[clear] > 0)


def test_the_reference_is_the_straight_line_on_flat_ground():
    src, dst = (3.0, 5.0, 4.0), (44.0, 40.0, 9.0)
    ref = _grid_reference(FLAT, src, dst, 1.0, 20.0,
                          [Station((30.0, 3.0), height=1.0), Station((5.0, 45.0))])
    assert ref.polyline.tolist() == [list(src), list(dst)]
    assert ref.length == pytest.approx(math.dist(src, dst))
    with pytest.raises(ValueError, match="endpoint is out of the stations' sight"):
        _grid_reference(FLAT, src, dst, 1.0, 20.0, [Station((3.0, 5.0), max_range=30.0)])


def test_the_reference_goes_round_a_shadow_as_worked_by_hand():
    # A 1e5 m fin over x in (19, 21), y in (19, 29) (grid column 20, rows 20..28) and a
    # station at (5, 24), antenna z = 2. Flying 1..3 m above flat ground, the ray clears
    # the fin only outside the wedge of the rays through its front corners (19, 19) and
    # (19, 29): behind it, from (30, 14) to (30, 34), the way round the shadow runs
    # through both corners, along the front face x = 19: 2 sqrt(11^2 + 5^2) + 10.
    h = np.zeros((N, N))
    h[20:29, 20] = 1e5
    fin, st = _terrain(h), [Station((5.0, 24.0), height=2.0)]
    src, dst = (30.0, 14.0, 2.0), (30.0, 34.0, 2.0)
    assert _ref_visible(fin, st, [src, dst]).all()
    assert not _ref_visible(fin, st, [(30.0, 24.0, 3.0)])[0]
    ref = _grid_reference(fin, src, dst, 1.0, 3.0, st)
    want = 2 * math.hypot(11.0, 5.0) + 10.0
    assert ref.length == pytest.approx(want, rel=1e-4)
    corners = [np.linalg.norm(ref.polyline[:, :2] - c, axis=1).min() for c in ((19, 19),
                                                                              (19, 29))]
    assert max(corners) < 0.05
    assert polyline_in_band(h, 1.0, (0.0, 0.0), ref.polyline, d_min=1.0, d_max=3.0)
    # In sight on the dense march, vertices and 40 points a cell between them.
    dense = np.concatenate([np.linspace(p, q, 400) for p, q in
                            zip(ref.polyline[:-1], ref.polyline[1:], strict=True)])
    assert _ref_clearance(fin, st, dense[::3]).min() > -1e-3
    # Without the station the straight line is the way.
    assert shortest(h, 1.0, (0.0, 0.0), src, dst, d_min=1.0, d_max=3.0).length == 20.0


def test_the_reference_passes_between_two_ranges_as_worked_by_hand():
    # Two stations on flat ground, antennas at (10, 24, 2) and (38, 24, 2), each covering
    # 15 m. From (10, 38, 2) to (38, 38, 2), 14 m from each, the straight line leaves both
    # spheres; the way passes the circle where they meet, x = 24, (y - 24)^2 + (z - 2)^2 =
    # 29, at its point nearest the line, (24, 24 + sqrt 29, 2): 2 sqrt(14^2 + (14 - sqrt
    # 29)^2).
    sts = [Station((10.0, 24.0), height=2.0, max_range=15.0),
           Station((38.0, 24.0), height=2.0, max_range=15.0)]
    src, dst = (10.0, 38.0, 2.0), (38.0, 38.0, 2.0)
    ref = _grid_reference(FLAT, src, dst, 1.0, 10.0, sts)
    want = 2 * math.hypot(14.0, 14.0 - math.sqrt(29.0))
    assert want * (1 - 1e-3) <= ref.length <= want * 1.005
    a = np.array([_antenna(FLAT, st) for st in sts])
    dense = np.concatenate([np.linspace(p, q, 200) for p, q in
                            zip(ref.polyline[:-1], ref.polyline[1:], strict=True)])
    reach = np.linalg.norm(dense[:, None] - a, axis=2).min(axis=1)
    assert reach.max() <= 15.0 + 1e-3


# ------------------------------------------------------------------------------ planning


def _length(c: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())


SOURCE, DESTINATION = sight_reference.SOURCE, sight_reference.DESTINATION
GS = presets.SAFE_GA.replace(population=64, generations=150, offspring_pairs=8)


@pytest.fixture(scope="module")
def hill_plan():
    """The hill mission (tests/sight_reference.py) planned in the station's sight, 2 seeds
    of 150 generations: ``(hill, term, cost settings, result)``."""
    hill = _hill()  # 15 m high at (24, 16), between the station and the straight line
    st = [Station(sight_reference.STATION, height=sight_reference.MAST)]
    term = sight(st, hill, buffer=1.0, capacity=1)
    cs = CS.replace(extra_terms=(term,))
    return hill, term, cs, jaxpath.run(hill, SOURCE, DESTINATION, cs, GS, range(2))


def _dense(r, cs) -> np.ndarray:
    return np.asarray(jaxpath.sample_curve(r.best_points, r.best_counts,
                                           cs.replace(samples=r.dense_samples)), np.float64)


def test_a_plan_leaves_the_hills_shadow(hill_plan):
    hill, term, cs, r = hill_plan
    st = [Station(sight_reference.STATION, height=sight_reference.MAST)]
    line = np.linspace(SOURCE, DESTINATION, 400)
    seen = _ref_visible(hill, st, line)
    assert seen[[0, -1]].all() and seen.mean() < 0.3  # both ends in sight, most of it not
    plain = _dense(jaxpath.run(hill, SOURCE, DESTINATION, CS, GS, range(2)), CS)
    for c in plain:
        assert not _ref_visible(hill, st, c[::20]).all()
    k = r.constraint_names.index("sight")
    assert r.best_satisfied[:, k].all() and r.dense_satisfied[:, k].all() and r.safe.all()
    assert term.certify(r.best_points, r.best_counts).all() and r.certificate.checks.all()
    straight = math.dist(SOURCE, DESTINATION)
    for c in _dense(r, cs):  # every dense sample in sight (the NumPy march)
        assert _ref_visible(hill, st, c[::4], n=2000).all()
        detour = _length(c) / straight
        print(f"sight detour: {_length(c):.1f} m against {straight:.1f} m straight "
              f"(x{detour:.2f}), highest {c[:, 2].max():.1f} m, nearest the station at "
              f"y = {c[:, 1].min():.1f} m")
        assert 1.05 < detour < 2.5


def test_planned_paths_are_no_shorter_than_the_shortest_path_in_sight(hill_plan):
    """The plans against the independent reference. The issue's figure (the planner's
    answer within 5% of it) needs more generations and seeds than a test affords:
    scripts/sight_reference.py measures it."""
    hill, term, cs, r = hill_plan
    st = [Station(sight_reference.STATION, height=sight_reference.MAST)]
    ref = sight_reference.reference()
    h = np.asarray(hill.heights, np.float64)
    # The reference: in the band; in sight on this file's march, up to the few centimetres
    # it cuts into the shadow's edge between its own checks (which only make it shorter);
    # and the sight is what makes it long: in the band alone the straight line is the way.
    assert polyline_in_band(h, 1.0, (0.0, 0.0), ref.polyline, d_min=CS.d_min, d_max=CS.d_max)
    dense = np.concatenate([np.linspace(p, q, 200) for p, q in
                            zip(ref.polyline[:-1], ref.polyline[1:], strict=True)])
    assert _ref_clearance(hill, st, dense[::2]).min() > -0.05
    assert shortest(h, 1.0, (0.0, 0.0), SOURCE, DESTINATION, d_min=CS.d_min,
                    d_max=CS.d_max).length == pytest.approx(ref.straight)
    assert ref.length > 1.3 * ref.straight
    # Measured (jaxlib 0.10, CPU): reference 55.02 m (x1.376 the straight line, over the
    # hill's shoulder); both runs round the hill's station side, 60.1 and 62.1 m (x1.09,
    # x1.13 the reference), a longer way the GA does not leave in 150 generations.
    assert r.safe.all() and term.certify(r.best_points, r.best_counts).all()
    ratio = np.array([_length(c) for c in _dense(r, cs)]) / ref.length
    print(f"\nreference {ref.length:.2f} m (straight {ref.straight:.2f} m); planned / "
          f"reference {np.round(ratio, 3)}")
    assert (ratio > 1 - 1e-3).all() and (ratio < 1.2).all()
