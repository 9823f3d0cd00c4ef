"""Sweeping flights (jaxpath.sweep, jaxpath.costs.coverage) against independent references
written here: a winding-number point-in-polygon test of the cell centres, a plain NumPy
count of the cells each curve sample sees, point-to-segment distances for the lawn-mower's
continuous coverage, hand-worked lane geometry on flat ground, GeoJSON read plain and
through a pyproj georeference, and plans that sweep a square area."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import count_compiles
from polygons import winding
from scipy.interpolate import RegularGridInterpolator
from utm import UTM

import jaxpath
from jaxpath import planner, presets
from jaxpath.costs import coverage as coverage_term
from jaxpath.costs.coverage import Coverage, nearest_squared
from jaxpath.sweep import (
    AREA_BLOCK,
    Area,
    area_from_geojson,
    area_from_mask,
    area_from_polygons,
    coverage,
    densify,
    lawnmower,
    polyline_length,
    seen,
)

N = 48
FLAT = jaxpath.Terrain.from_array(np.zeros((N, N)))
SQUARE = np.zeros((N, N), bool)
SQUARE[4:44, 4:44] = True  # 40 x 40 cells, centres 4..43
CS = presets.SAFE_COST.replace(d_min=2.0, d_max=40.0, margin=0.5, samples=64, max_points=48)
L_SHAPE = [(5.3, 4.6), (40.2, 6.1), (39.4, 20.3), (21.7, 19.2), (22.6, 41.4), (6.1, 40.8)]


# ------------------------------------------------------------------------------ references


def _edge_distance(q: np.ndarray, ring) -> np.ndarray:
    """``(M,)`` distance from points ``q`` to the closed ring's boundary, edge by edge."""
    v = np.asarray(ring, np.float64)
    return _polyline_distance(q, np.vstack([v, v[:1]]))


def _polyline_distance(q: np.ndarray, line) -> np.ndarray:
    """``(M,)`` horizontal distance from points ``q`` ``(M, 2)`` to a polyline's segments."""
    p = np.asarray(line, np.float64)[:, :2]
    best = np.full(len(q), np.inf)
    for a, b in zip(p[:-1], p[1:], strict=True):
        ab = b - a
        t = np.clip((q - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(q - (a + t[:, None] * ab), axis=1))
    return best


def _grid_centres(terrain: jaxpath.Terrain) -> np.ndarray:
    """``(ny * nx, 2)`` every grid point, row by row."""
    ny, nx = terrain.shape
    (ox, oy), (dx, dy) = np.asarray(terrain.origin, np.float64), np.asarray(terrain.spacing,
                                                                            np.float64)
    gx, gy = np.meshgrid(ox + dx * np.arange(nx), oy + dy * np.arange(ny))
    return np.column_stack([gx.ravel(), gy.ravel()])


def _sorted(cells: np.ndarray) -> np.ndarray:
    return cells[np.lexsort((cells[:, 0], cells[:, 1]))]


def _unseen_counts(cells: np.ndarray, curve: np.ndarray, footprint: float,
                   counted=None, tol: float = 1e-4) -> tuple[int, int]:
    """``(surely, possibly)`` unseen cells: one cell at a time, its nearest counted sample
    farther than ``footprint + tol`` (surely) or ``footprint - tol`` (possibly; the float32
    term may round a cell within ``tol`` of the footprint either way)."""
    xy = curve[:, :2] if counted is None else curve[counted, :2]
    surely = possibly = 0
    for c in cells:
        d = np.sqrt(((xy - c) ** 2).sum(axis=1)).min() if len(xy) else np.inf
        surely += d > footprint + tol
        possibly += d > footprint - tol
    return int(surely), int(possibly)


def _ground(terrain: jaxpath.Terrain):
    """The bilinear terrain as scipy's interpolator (grid points at 0..N-1)."""
    h = np.asarray(terrain.heights, np.float64)
    f = RegularGridInterpolator((np.arange(h.shape[0]), np.arange(h.shape[1])), h)
    return lambda x, y: f(np.column_stack([y, x]))


def _padded(paths, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    pts = np.zeros((len(paths), n_max, 3), np.float32)
    for i, p in enumerate(paths):
        pts[i, :len(p)] = p
        pts[i, len(p):] = p[-1]
    return pts, np.array([len(p) for p in paths], np.int32)


def _random_paths(rng, n: int, n_max: int) -> list[np.ndarray]:
    return [rng.uniform([1, 1, 2], [46, 46, 45], (int(c), 3))
            for c in rng.integers(5, n_max + 1, n)]


# ------------------------------------------------------------------------------ the area


def test_area_from_a_mask_lists_its_cell_centres_padded():
    t = jaxpath.Terrain.from_array(np.zeros((5, 6)), spacing=(2.0, 3.0), origin=(100.0, 200.0))
    m = np.zeros((5, 6), bool)
    m[1, 2] = m[4, 0] = m[4, 5] = True
    a = area_from_mask(m, t)
    assert isinstance(a, Area) and a.count == 3 and a.capacity == AREA_BLOCK
    np.testing.assert_array_equal(a.cells(), [[104.0, 203.0], [100.0, 212.0], [110.0, 212.0]])
    assert a.live.tolist() == [True] * 3 + [False] * (AREA_BLOCK - 3)
    np.testing.assert_array_equal(a.centres[3:], np.tile([104.0, 203.0], (AREA_BLOCK - 3, 1)))
    assert area_from_mask(m, t, capacity=3).capacity == 3
    assert "Area(3/256 cells, sha1 " in repr(a)
    for bad, match in [(m[:4], "has shape"), (m.astype(int), "must be boolean"),
                       (np.zeros_like(m), "holds no cell")]:
        with pytest.raises(ValueError, match=match):
            area_from_mask(bad, t)
    with pytest.raises(ValueError, match="capacity=2 must be an integer >= 3"):
        area_from_mask(m, t, capacity=2)


def test_area_from_polygons_against_a_winding_number_test():
    t = jaxpath.Terrain.from_array(np.zeros((30, 40)), spacing=(1.5, 2.0), origin=(-3.0, 1.0))
    q = _grid_centres(t)
    outer = [(1.3, 3.7), (50.2, 5.1), (48.6, 40.3), (30.1, 20.9), (2.2, 50.6)]  # non-convex
    hole = [(10.1, 10.3), (20.7, 10.9), (15.2, 18.4)]
    other = [(40.3, 45.1), (55.7, 44.3), (54.9, 56.3), (41.2, 57.7)]
    for ring in (outer, hole, other):  # no centre on an edge: the rules agree elsewhere
        assert _edge_distance(q, ring).min() > 1e-3
    want = (winding(q, outer) & ~winding(q, hole)) | winding(q, other)
    a = area_from_polygons([[outer, hole], [other]], t)
    assert a.count == want.sum() > 300
    np.testing.assert_array_equal(_sorted(a.cells()), _sorted(q[want]))
    # A polygon that meets no cell centre adds none; a ring of two points is refused.
    assert area_from_polygons([[outer], [[(900, 900), (901, 900), (900, 901)]]], t).count == (
        winding(q, outer).sum())
    with pytest.raises(ValueError, match="polygon 0, ring 0: a ring needs at least 3"):
        area_from_polygons([[[(0, 0), (1, 1)]]], t)


def _feature(kind: str, coords) -> dict:
    return {"type": "Feature", "properties": {"name": "field"},
            "geometry": {"type": kind, "coordinates": coords}}


def _closed(ring) -> list[list[float]]:
    r = [list(map(float, p)) for p in ring]
    return [*r, r[0]]


def _write(tmp_path, doc, name: str = "area.geojson"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def test_geojson_in_the_local_frame(tmp_path):
    hole = [(12.2, 8.1), (18.3, 8.4), (15.1, 14.6)]
    square = [(30.5, 30.5), (44.5, 30.5), (44.5, 44.5), (30.5, 44.5)]
    doc = {"type": "FeatureCollection", "features": [
        _feature("Polygon", [_closed(L_SHAPE), _closed(hole)]),
        _feature("MultiPolygon", [[_closed(square)], [_closed([(1.5, 44.5), (3.5, 44.5),
                                                               (2.5, 46.5)])]])]}
    a = area_from_geojson(_write(tmp_path, doc), FLAT)
    q = _grid_centres(FLAT)
    want = ((winding(q, L_SHAPE) & ~winding(q, hole)) | winding(q, square)
            | winding(q, [(1.5, 44.5), (3.5, 44.5), (2.5, 46.5)]))
    np.testing.assert_array_equal(_sorted(a.cells()), _sorted(q[want]))
    one = area_from_geojson(_write(tmp_path, _feature("Polygon", [_closed(square)]), "one.json"),
                            FLAT)
    assert one.count == 14 * 14


def test_geojson_lonlat_through_a_georeference(tmp_path):
    pytest.importorskip("pyproj")
    geo = UTM(9.0, 45.0)
    t = jaxpath.Terrain.from_array(np.zeros((N, N)), spacing=10.0)
    local = np.array([[52.3, 41.7], [401.2, 60.4], [350.9, 300.1], [200.2, 180.3],
                      [90.7, 390.6]])
    q = _grid_centres(t)
    assert _edge_distance(q, local).min() > 1e-3
    lon, lat = geo.lonlat(local[:, 0], local[:, 1])
    path = _write(tmp_path, _feature("Polygon", [_closed(np.column_stack([lon, lat]))]))
    a = area_from_geojson(path, t, georef=geo)
    want = winding(q, local)
    assert a.count == want.sum() > 400
    np.testing.assert_array_equal(_sorted(a.cells()), _sorted(q[want]))
    # Read without the georeference, the same file is in degrees: a speck near (9, 45),
    # outside this grid.
    with pytest.raises(ValueError, match="holds no cell"):
        area_from_geojson(path, t)


@pytest.mark.parametrize("doc,match", [
    (_feature("Point", [1.0, 2.0]), "feature 0: geometry type 'Point' is not an area"),
    ({"type": "FeatureCollection", "features": [_feature("Polygon", [_closed(L_SHAPE)]),
                                                _feature("Polygon", [])]},
     "feature 1, polygon 0: needs a list of rings"),
    (_feature("Polygon", [[[0, 0], [1, 1], [0, 0]]]), "feature 0, polygon 0, ring 0: a ring"),
    (_feature("Polygon", [[[0, 0], ["a", 1], [2, 0]]]), "must be \\[x, y\\] positions"),
    (_feature("Polygon", [_closed([(100, 100), (120, 100), (110, 120)])]), "holds no cell"),
    ({"type": "Feature", "properties": {}, "geometry": None}, "needs a geometry object"),
    ("{not json", "not JSON"),
])
def test_bad_geojson_names_the_file_feature_and_problem(tmp_path, doc, match):
    path = _write(tmp_path, doc, "bad.geojson")
    with pytest.raises(ValueError, match=match) as e:
        area_from_geojson(path, FLAT)
    assert str(e.value).startswith(str(path))


# ------------------------------------------------------------------------------ lawn-mower


def test_lanes_two_footprints_apart_see_every_cell():
    """Footprint 4 over the 40 x 40 square (centres 4..43): lanes 8 apart, 5 of them to span
    the 39 m between the outer centres, centred at 23.5: y = 7.5, 15.5, 23.5, 31.5, 39.5.
    Every row lies within 3.5 of a lane, and each lane runs from x = 4 to 43, so every cell
    is seen; the length is 5 lanes of 39 plus 4 legs of 8."""
    area = area_from_mask(SQUARE, FLAT)
    way, length = lawnmower(area, FLAT, footprint=4.0, altitude=10.0, overlap=1.0)
    assert sorted(set(way[:, 1].tolist())) == [7.5, 15.5, 23.5, 31.5, 39.5]
    assert set(way[:, 0].tolist()) <= set(np.linspace(4.0, 43.0, 6).tolist())
    assert length == pytest.approx(5 * 39 + 4 * 8) == polyline_length(way)
    np.testing.assert_array_equal(way[:, 2], 10.0)
    assert way[0].tolist() == [4.0, 7.5, 10.0] and way[-1].tolist() == [43.0, 39.5, 10.0]
    cells = area.cells()
    nearest = _polyline_distance(cells, way)
    assert nearest.max() == pytest.approx(3.5)  # the hand-worked farthest row
    assert coverage(area, densify(way, 0.1), 4.0) == 1.0
    # Closer lanes see everything too; the default keeps a tenth in hand (6 lanes 7.2 apart).
    closer, _ = lawnmower(area, FLAT, footprint=4.0, altitude=10.0)
    assert len(set(closer[:, 1].tolist())) == 6
    assert coverage(area, densify(closer, 0.1), 4.0) == 1.0


def test_lanes_farther_apart_leave_the_rows_between_them():
    """Footprint 2.2 with lanes 6 apart over the same square: 7 lanes at y = 5.5 + 6k. Rows
    0.5 and 1.5 from a lane are seen (4 rows per lane: 28 of the 40), rows 2.5 from both
    neighbours are not (2 rows in each of the 6 gaps), except the 3 cells of each such row
    within 2.2 of the leg joining the two lanes at one end (x = 41..43 or 4..6): 6 gaps x
    2 rows x 3 cells. Seen: 28 * 40 + 36 = 1156 of 1600 cells."""
    area = area_from_mask(SQUARE, FLAT)
    way, length = lawnmower(area, FLAT, footprint=2.2, altitude=10.0, overlap=6.0 / 4.4)
    np.testing.assert_allclose(sorted(set(np.round(way[:, 1], 9))), 5.5 + 6.0 * np.arange(7))
    assert length == pytest.approx(7 * 39 + 6 * 6)
    share = coverage(area, densify(way, 0.1), 2.2)
    assert share == 1156 / 1600
    cells = area.cells()
    assert (_polyline_distance(cells, way) <= 2.2).sum() == 1156  # the continuous path too
    # The samples of the polyline at its waypoints alone (6.5 m apart on the lanes) see less.
    assert coverage(area, way, 2.2) < share


def test_the_lawnmower_follows_the_ground_along_the_longer_side():
    hill = jaxpath.terrain.hill(size=N, iterations=20, min_radius=4, max_radius=10, seed=5,
                                height_range=25.0)
    tall = np.zeros((N, N), bool)
    tall[2:46, 10:30] = True  # 20 wide in x, 44 tall in y: lanes run along y
    area = area_from_mask(tall, hill)
    way, length = lawnmower(area, hill, footprint=3.0, altitude=12.0, overlap=0.9, step=2.5)
    lanes = sorted(set(np.round(way[:, 0], 9).tolist()))
    np.testing.assert_allclose(np.diff(lanes), 2 * 3.0 * 0.9)
    assert lanes[0] - 10 <= 2.7 + 1e-9 and 29 - lanes[-1] <= 2.7 + 1e-9
    along = [way[np.isclose(way[:, 0], x), 1] for x in lanes]
    assert all(s.min() == 2.0 and s.max() == 45.0 for s in along)
    assert all(np.abs(np.diff(np.sort(s))).max() <= 2.5 + 1e-9 for s in along)
    ground = _ground(hill)(way[:, 0], way[:, 1])
    np.testing.assert_allclose(way[:, 2] - ground, 12.0, atol=1e-9)
    assert length == pytest.approx(polyline_length(way))
    # Each lane spans the cells of its strip: over a triangle the lanes shorten.
    tri = area_from_polygons([[[(3.3, 3.1), (44.6, 3.4), (3.9, 30.2)]]], FLAT)
    way, _ = lawnmower(tri, FLAT, footprint=2.0, altitude=5.0, overlap=1.0)
    for y in sorted(set(way[:, 1].tolist())):
        strip = tri.cells()[np.abs(tri.cells()[:, 1] - y) <= 2.0 + 1e-9]
        xs = way[way[:, 1] == y, 0]
        assert xs.min() == strip[:, 0].min() and xs.max() == strip[:, 0].max()
    # Optional ends, flown first and last.
    way2, _ = lawnmower(tri, FLAT, footprint=2.0, altitude=5.0, overlap=1.0,
                        source=(1, 1, 5), destination=(46, 46, 5))
    assert way2[0].tolist() == [1, 1, 5] and way2[-1].tolist() == [46, 46, 5]
    np.testing.assert_array_equal(way2[1:-1], way)
    with pytest.raises(ValueError, match="overlap=0 must be"):
        lawnmower(tri, FLAT, footprint=2.0, altitude=5.0, overlap=0)


# ------------------------------------------------------------------------------ the term


def _hill():
    return jaxpath.terrain.hill(size=N, iterations=30, min_radius=3, max_radius=9, seed=3,
                                height_range=20.0)


def test_the_term_counts_unseen_cells_like_numpy():
    hill = _hill()
    area = area_from_polygons([[L_SHAPE]], hill)
    way, _ = lawnmower(area, hill, footprint=3.0, altitude=10.0, step=8.0)
    assert len(way) <= CS.max_points
    paths = [way, *_random_paths(np.random.default_rng(1), 7, CS.max_points)]
    pts, counts = _padded(paths, CS.max_points)
    limit = 12.0
    both = (Coverage(area=area, footprint=3.0, weight=2.0),
            Coverage(area=area, footprint=3.0, max_height=limit))
    curve = None
    cells = area.cells()
    for term in both:
        cs = CS.replace(extra_terms=(term,))
        ev = jaxpath.evaluate(hill, pts, counts, cs)
        curve = np.asarray(jaxpath.sample_curve(pts, counts, cs), np.float64)
        got = np.asarray(ev.term("coverage"), np.float64) * area.count
        for i, c in enumerate(curve):
            counted = None
            if term.max_height is not None:
                clear = c[:, 2] - _ground(hill)(c[:, 0], c[:, 1])
                assert np.abs(clear - limit).min() > 1e-3  # no sample on the limit itself
                counted = clear <= limit
            lo, hi = _unseen_counts(cells, c, 3.0, counted)
            assert lo <= round(got[i]) <= hi and abs(got[i] - round(got[i])) < 1e-3
        assert "coverage" not in ev.constraints  # an objective, never infeasible
        k = ev.names.index("coverage")
        np.testing.assert_allclose(np.asarray(ev.scaled[:, k]), got / area.count, atol=1e-6)
        if term.max_height is None:
            assert got[0] / area.count < 0.1 and (got[1:] / area.count > 0.15).all()
            plain = got
    assert (got >= plain - 1e-3).all() and (got > plain + 1).any()  # high samples see nothing
    # Padding cells count for nothing, whatever their centres.
    wide = Area(np.concatenate([area.centres, np.zeros((256, 2), np.float32)]),
                np.concatenate([area.live, np.zeros(256, bool)]))
    ev = jaxpath.evaluate(hill, pts, counts, CS.replace(
        extra_terms=(Coverage(area=wide, footprint=3.0),)))
    np.testing.assert_allclose(np.asarray(ev.term("coverage")) * area.count, plain, atol=1e-3)


def test_blocks_of_samples_change_nothing(monkeypatch):
    area = area_from_mask(SQUARE, FLAT)
    rng = np.random.default_rng(4)
    x, y = (jnp.asarray(rng.uniform(0, 47, (3, 64)), jnp.float32) for _ in range(2))
    counted = jnp.asarray(rng.uniform(size=(3, 64)) < 0.8)
    one = np.asarray(jax.jit(lambda *a: nearest_squared(*a))(area, x, y, counted))
    monkeypatch.setattr(coverage_term, "BLOCK_FLOATS", 7 * 3 * area.capacity)  # 10 blocks
    many = np.asarray(jax.jit(lambda *a: nearest_squared(*a))(area, x, y, counted))
    np.testing.assert_array_equal(many, one)
    c = np.asarray(area.centres, np.float64)
    ref = ((np.asarray(x)[:, :, None] - c[:, 0]) ** 2 + (np.asarray(y)[:, :, None] - c[:, 1]) ** 2)
    ref = np.where(np.asarray(counted)[:, :, None], ref, np.inf).min(axis=1)
    np.testing.assert_allclose(one, ref, rtol=1e-5, atol=1e-4)


def test_new_footprint_target_weight_or_area_compile_nothing():
    hill = _hill()
    area = area_from_mask(SQUARE, hill)
    pts, counts = _padded(_random_paths(np.random.default_rng(2), 6, CS.max_points),
                          CS.max_points)
    first = Coverage(area, 3.0, max_height=12.0)
    jaxpath.evaluate(hill, pts, counts, CS.replace(extra_terms=(first,)))
    moved = np.zeros((N, N), bool)
    moved[10:30, 5:47] = True  # 840 cells: the same capacity of 1792
    other = area_from_mask(moved, hill, capacity=area.capacity)
    for term in (Coverage(area, 5.5, weight=3, target=0.5, max_height=30.0),
                 Coverage(other, 2, max_height=9)):
        with count_compiles() as compiled:
            ev = jaxpath.evaluate(hill, pts, counts, CS.replace(extra_terms=(term,)))
        assert compiled == []
        curve = np.asarray(jaxpath.sample_curve(pts, counts, CS), np.float64)
        ground = _ground(hill)
        for i, c in enumerate(curve):
            ok = c[:, 2] - ground(c[:, 0], c[:, 1]) <= float(term.max_height)
            lo, hi = _unseen_counts(term.area.cells(), c, float(term.footprint), ok)
            got = float(ev.term("coverage")[i]) * term.area.count
            assert lo - 1e-3 <= got <= hi + 1e-3


def test_done_and_shares_on_the_host():
    area = area_from_mask(SQUARE, FLAT)
    way, _ = lawnmower(area, FLAT, footprint=4.0, altitude=10.0)
    line = np.linspace(way[0], way[-1], 5)
    pts, counts = _padded([way, line], CS.max_points)
    term = Coverage(area=area, footprint=4.0)
    assert term.shares(pts, counts)[0] >= 0.995
    assert term.done(pts, counts).tolist() == [True, False]
    # The line flies x = 4 from y = 5.5 to 41.5 (the first lane's start, the sixth's end):
    # under a 3.5 m footprint columns 4..7 see every row (rows 4 and 43 lie 1.5 from its
    # ends), 4 of the 40 columns.
    narrow = Coverage(area=area, footprint=3.5, target=0.1)
    assert narrow.shares(pts, counts)[1] == 0.1 and narrow.done(pts, counts).tolist() == [
        True, True]
    ev = jaxpath.evaluate(FLAT, pts, counts, CS.replace(extra_terms=(term,)))
    at_samples = term.shares(pts, counts, samples=CS.samples)
    np.testing.assert_allclose(at_samples, 1 - np.asarray(ev.term("coverage")), atol=2.5e-3)
    # max_height: a path flown 10 m up sees nothing under a 5 m limit.
    low = Coverage(area=area, footprint=4.0, max_height=5.0)
    assert low.shares(pts, counts, terrain=FLAT).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="max_height needs the terrain"):
        low.shares(pts, counts)
    # seen() marks padding cells unseen.
    marks = seen(area, densify(way, 0.5), 4.0)
    assert marks.shape == (area.capacity,) and marks.sum() == area.count


@pytest.mark.parametrize("make,match", [
    (lambda a: Coverage(area="field", footprint=1.0), "Coverage.area must be"),
    (lambda a: Coverage(area=a, footprint=0), "Coverage.footprint=0.0 must be finite and > 0"),
    (lambda a: Coverage(area=a, footprint=math.inf), "Coverage.footprint=inf"),
    (lambda a: Coverage(area=a, footprint=2.0, target=1.5), "Coverage.target=1.5 must be in"),
    (lambda a: Coverage(area=a, footprint=2.0, max_height=-1.0), "Coverage.max_height=-1.0"),
    (lambda a: Coverage(area=a, footprint=2.0, weight=-1.0), "weight=-1.0"),
])
def test_bad_terms_are_refused_naming_the_value(make, match):
    area = area_from_mask(SQUARE, FLAT)
    with pytest.raises(ValueError, match=match):
        CS.replace(extra_terms=(make(area),))


def test_initial_paths_are_checked_and_padded():
    area = area_from_mask(SQUARE, FLAT)
    way, _ = lawnmower(area, FLAT, footprint=4.0, altitude=10.0)
    gs = presets.SAFE_GA.replace(population=16, generations=1)
    inputs = planner.check_inputs(FLAT, way[0], way[-1], CS, gs, [0], initial_paths=[way])
    pts, counts = inputs.initial
    assert pts.shape == (1, CS.max_points, 3) and pts.dtype == np.float32
    assert counts.tolist() == [len(way)]
    np.testing.assert_array_equal(pts[0, :len(way)], way.astype(np.float32))
    np.testing.assert_array_equal(pts[0, len(way):], np.tile(way[-1], (6, 1)))
    assert planner.check_inputs(FLAT, way[0], way[-1], CS, gs, [0]).initial is None
    off = way.copy()
    off[3, 0] = -5.0  # the GA keeps control points over the terrain; a seed must start there
    for paths, match in [([off], r"initial_paths\[0\]'s control point 3, \[-5\.0, .*\], lies "
                                 r"off the terrain \(x in \[0, "),
                         ([way[1:]], r"initial_paths\[0\] must start at the source"),
                         ([way, way[:-1]], r"initial_paths\[1\] must start at the source and "
                                           r"end at the destination: its destination end"),
                         ([np.vstack([way, way[-1:]] * 2)], r"initial_paths\[0\] has shape"),
                         ([way[:, :2]], r"has shape \(42, 2\)"),
                         ([way] * 17, r"give 1 to 16 paths \(population=16 in islands=2\), "
                                      r"got 17")]:
        with pytest.raises(ValueError, match=match):
            planner.check_inputs(FLAT, way[0], way[-1], CS, gs, [0], initial_paths=paths)


# ------------------------------------------------------------------------------ planning


def test_a_sweep_plan_covers_the_square():
    """The 40 x 40 square with a footprint of 4 (a tenth of its side). Seeded with the
    lawn-mower, the plan keeps coverage above the 0.95 target and its length within 1.1
    times the lawn-mower's; from random paths alone, coverage rises well above what a
    straight pass across the area sees (a swath 2 footprints wide: 0.2 of it)."""
    area = area_from_mask(SQUARE, FLAT)
    footprint, side = 4.0, 40.0
    way, length = lawnmower(area, FLAT, footprint=footprint, altitude=10.0)
    assert len(way) == 42 and length == pytest.approx(6 * 39 + 5 * 7.2)
    term = Coverage(area=area, footprint=footprint, weight=4.0)
    # 200 samples: about 1.3 m apart on the 250 m spline, and its clamped ends (steps 2.7
    # times the mean) still within the resolution limit of 4 cells.
    cs = CS.replace(samples=200, extra_terms=(term,))
    gs = presets.SAFE_GA.replace(population=64, generations=150, offspring_pairs=4)
    r = jaxpath.run(FLAT, way[0], way[-1], cs, gs, range(2), initial_paths=[way])
    k = r.term_names.index("coverage")
    history = 1.0 - r.history.best_terms[:, :, k]  # (runs, generations)
    assert (history[:, 0] >= 0.99).all()  # the seed is the best from the start
    assert (history[:, -1] >= history[:, 0]).all()
    final, dense = 1.0 - r.best_terms[:, k], 1.0 - r.dense[:, k]
    curve = np.asarray(jaxpath.sample_curve(r.best_points, r.best_counts,
                                            cs.replace(samples=4000)), np.float64)
    flown = np.array([polyline_length(c) for c in curve])
    print(f"seeded sweep: coverage {history[:, 0].round(4)} -> {final.round(4)} (dense "
          f"{dense.round(4)}), length {flown.round(1)} m against the lawn-mower's "
          f"{length:.1f} m (x{(flown / length).round(3)}), {r.best_counts} control points")
    assert (final >= 0.95).all() and (dense >= 0.95).all()
    assert term.done(r.best_points, r.best_counts).all()
    assert (flown <= 1.1 * length).all()
    assert r.safe.all() and r.dense_satisfied.all()

    free = jaxpath.run(FLAT, way[0], way[-1], cs, gs, range(2))
    history = 1.0 - free.history.best_terms[:, :, k]
    straight = 2 * footprint * side / area.count
    print(f"unseeded sweep: coverage {history[:, 0].round(3)} -> {history[:, -1].round(3)} "
          f"(a straight pass: {straight:.2f})")
    assert (history[:, -1] >= history[:, 0] + 0.2).all()
    assert (history[:, -1] >= 3 * straight).all()
