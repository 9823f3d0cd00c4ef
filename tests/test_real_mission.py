"""A mission on a real DEM with no-fly zones and flight limits, checked independently
(scipy's B-spline derivatives and grid interpolation, plain NumPy distances), and the frame
of one DEM in two coordinate systems."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline, RegularGridInterpolator

import jaxpath
from jaxpath import presets, spline
from jaxpath.certify import certify
from jaxpath.costs.limits import Climb, TurnRadius
from jaxpath.costs.zones import no_fly
from jaxpath.planner import dense_check
from jaxpath.terrain import read
from jaxpath.zones import Cylinder

RADIUS, CLIMB, D_MIN, D_MAX = 200.0, 20.0, 30.0, 250.0


@pytest.fixture(scope="module")
def jacksboro():
    from matplotlib.cbook import get_sample_data

    return read(get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))


def test_two_zones_and_flight_limits_on_a_real_dem(jacksboro):
    terrain, georef = jacksboro
    x0, y0 = georef.from_lonlat(-84.38, 36.48)
    x1, y1 = georef.from_lonlat(-84.32, 36.52)  # 7 km north-east, across ridges
    src = (float(x0), float(y0), float(terrain.height(x0, y0)) + 80.0)
    dst = (float(x1), float(y1), float(terrain.height(x1, y1)) + 80.0)
    a, b = np.array(src[:2]), np.array(dst[:2])
    zones = [Cylinder(tuple(a + f * (b - a)), 500.0) for f in (0.35, 0.65)]  # on the line
    cs = presets.fit_to_mission(presets.SAFE_COST.replace(d_min=D_MIN, d_max=D_MAX),
                                terrain, src, dst)
    cs = cs.replace(extra_terms=(no_fly(zones, buffer=cs.margin),
                                 TurnRadius(min_radius=RADIUS), Climb(max_climb_deg=CLIMB)))
    r = jaxpath.run(terrain, src, dst, cs,
                    presets.SAFE_GA.replace(generations=300, population=100), seeds=range(2))
    assert r.safe.any(), (r.safe, r.dense_feasible)

    h = np.asarray(terrain.heights, np.float64)
    ny, nx = h.shape
    (ox, oy), (dx, dy) = np.asarray(terrain.origin, np.float64), np.asarray(terrain.spacing,
                                                                            np.float64)
    ground = RegularGridInterpolator((oy + dy * np.arange(ny), ox + dx * np.arange(nx)), h)
    u = np.linspace(0.0, 1.0, 20_001)
    for i in np.flatnonzero(r.safe):
        n = int(r.best_counts[i])
        curve = BSpline(spline.knots(n), np.asarray(r.best_points[i, :n], np.float64), 3)
        c, d1, d2 = curve(u), curve.derivative(1)(u), curve.derivative(2)(u)
        # In the band over the whole curve.
        clearance = c[:, 2] - ground(np.column_stack([c[:, 1], c[:, 0]]))
        assert clearance.min() >= D_MIN - 0.5 and clearance.max() <= D_MAX + 0.5
        # Clear of both zones (they reach from the ground to the sky).
        for z in zones:
            assert np.hypot(c[:, 0] - z.centre[0], c[:, 1] - z.centre[1]).min() > z.radius
        # Turn radius and climb angle from scipy's derivatives.
        kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
        assert 1.0 / kappa.max() >= RADIUS * (1 - 1e-3)
        gamma = np.degrees(np.arctan2(d1[:, 2], np.hypot(d1[:, 0], d1[:, 1])))
        assert np.abs(gamma).max() <= CLIMB + 1e-3
        straight = math.dist(src, dst)
        length = np.linalg.norm(np.diff(c, axis=0), axis=1).sum()
        print(f"run {i}: {length:.0f} m against {straight:.0f} m straight, clearance "
              f"{clearance.min():.1f}..{clearance.max():.1f} m, tightest turn "
              f"{1 / kappa.max():.0f} m, steepest {np.abs(gamma).max():.1f} deg")


def test_a_utm_dem_and_the_same_dem_in_lon_lat_give_the_same_mission(tmp_path):
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    # A smooth 30 m UTM DEM, and the same warped to WGS 84 longitude/latitude.
    ny = nx = 120
    rr, cc = np.mgrid[0:ny, 0:nx].astype(np.float64)
    heights = (400 + 120 * np.sin(cc / 17.0) * np.cos(rr / 23.0)).astype(np.float32)
    utm = tmp_path / "utm.tif"
    with rasterio.open(utm, "w", driver="GTiff", height=ny, width=nx, count=1,
                       dtype="float32", crs="EPSG:32617",
                       transform=from_origin(740_000.0, 4_040_000.0, 30.0, 30.0)) as f:
        f.write(heights, 1)
    geo = tmp_path / "geo.tif"
    with rasterio.open(utm) as src:
        tf, w, hh = calculate_default_transform(src.crs, "EPSG:4326", nx, ny, *src.bounds)
        out = np.zeros((hh, w), np.float32)
        reproject(heights, out, src_transform=src.transform, src_crs=src.crs,
                  dst_transform=tf, dst_crs="EPSG:4326", resampling=Resampling.bilinear,
                  dst_nodata=np.nan)
        with rasterio.open(geo, "w", driver="GTiff", height=hh, width=w, count=1,
                           dtype="float32", crs="EPSG:4326", transform=tf,
                           nodata=np.nan) as f:
            f.write(out, 1)
    a, b = read(utm), read(geo)
    assert b.georef.name == "WGS 84 (EPSG:4326)"
    # Two endpoints well inside both grids, in lon/lat.
    lon, lat = a.georef.to_lonlat(np.array([600.0, 3000.0]), np.array([700.0, 2800.0]))
    pa = np.column_stack(a.georef.from_lonlat(lon, lat))
    pb = np.column_stack(b.georef.from_lonlat(lon, lat))
    # Round trips in each frame: lon/lat -> local -> lon/lat within 1e-9 degrees.
    for dem, p in ((a, pa), (b, pb)):
        np.testing.assert_allclose(dem.georef.to_lonlat(p[:, 0], p[:, 1]), (lon, lat),
                                   atol=1e-9)
    # The same mission within a cell: its length, and the ground under each endpoint.
    cell = 30.0
    assert abs(math.dist(*pa) - math.dist(*pb)) < cell
    slope = float(np.abs(np.gradient(heights.astype(np.float64), cell)).max())
    ga = a.terrain.height(pa[:, 0], pa[:, 1])
    gb = b.terrain.height(pb[:, 0], pb[:, 1])
    np.testing.assert_allclose(ga, gb, atol=slope * cell)


def _scipy_curve(points: np.ndarray, samples: int) -> np.ndarray:
    """``(samples, 3)`` the clamped uniform cubic B-spline of ``points`` (scipy)."""
    n = len(points)
    t = np.concatenate([np.zeros(4), np.arange(1, n - 3) / (n - 3), np.ones(4)])
    return BSpline(t, points, 3)(np.linspace(0.0, 1.0, samples))


def test_terrain_following_seed_flies_in_the_band_and_around_the_zones(jacksboro):
    terrain, georef = jacksboro
    x0, y0 = georef.from_lonlat(-84.38, 36.48)
    x1, y1 = georef.from_lonlat(-84.28, 36.56)
    src = (float(x0), float(y0), float(terrain.height(x0, y0)) + 90.0)
    dst = (float(x1), float(y1), float(terrain.height(x1, y1)) + 90.0)
    cs = presets.SAFE_COST.replace(d_min=30.0, d_max=150.0, max_points=40, margin=12.0)
    a, b = np.array(src[:2]), np.array(dst[:2])
    h = np.asarray(terrain.heights, np.float64)
    ny, nx = h.shape
    ox, oy = np.asarray(terrain.origin, np.float64)
    dx, dy = np.asarray(terrain.spacing, np.float64)
    ground = RegularGridInterpolator((oy + dy * np.arange(ny), ox + dx * np.arange(nx)), h)
    left = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    zones = [Cylinder(tuple(a + f * (b - a)), 600.0) for f in (0.35, 0.65)]  # on the line
    for zs, side in (([], 1.0), (zones, 1.0), (zones, -1.0), (zones, 0.0)):
        p = presets.terrain_following(terrain, src, dst, cs, zones=zs, side=side)
        assert cs.min_points <= len(p) <= cs.max_points
        np.testing.assert_allclose(p[[0, -1]], [src, dst])
        c = _scipy_curve(p, 20001)  # about 0.7 m apart
        g = c[:, 2] - ground(c[:, [1, 0]])
        # The band narrowed by the margin, on scipy's curve and bilinear ground, within 3 m
        # (the fit's own samples are 40 a control point, about 10 m apart).
        assert g.min() >= 42.0 - 3.0 and g.max() <= 138.0 + 3.0, (g.min(), g.max())
        for z in zs:  # out of each zone by the buffer (the margin) and half a cell
            gap = np.hypot(c[:, 0] - z.centre[0], c[:, 1] - z.centre[1]).min() - z.radius
            assert gap >= 12.0 + 0.5 * dx - 1.0, gap
        if zs and side:  # around the zones on the side asked
            lateral = (c[:, :2] - a) @ left
            near = np.hypot(*(c[:, :2] - np.array(zones[0].centre)).T) < 800.0
            assert (np.sign(lateral[near]) == side).all()
        # The seed alone is safe: certified and dense-feasible with every term.
        seeded = cs.replace(extra_terms=(no_fly(zs, buffer=cs.margin),) if zs else ())
        pts = np.repeat(p[-1:], cs.max_points, axis=0)[None].astype(np.float32)  # padded
        pts[0, :len(p)] = p
        cnt = np.array([len(p)])
        cert = certify(terrain, pts, cnt, d_min=30.0, d_max=150.0,
                               terms=seeded.terms())
        assert cert.certified.all(), (cert.clearance_min, cert.clearance_max, cert.bound)
        _, sat, _ = dense_check(terrain, pts, cnt, seeded)
        assert sat.all()


def test_detour_route_follows_the_circle_on_the_side_asked():
    # A line through the centre of a radius-2 disc: the stretch inside becomes the half
    # circle, left (y > 0) or right; off-centre, side 0 passes on the line's side.
    for side in (1.0, -1.0):
        r = presets.detour_route((0.0, 0.0), (10.0, 0.0), np.array([[5.0, 0.0, 2.0]]),
                                 side=side, samples=1001)
        d = np.hypot(r[:, 0] - 5.0, r[:, 1])
        assert d.min() >= 2.0 - 1e-9
        moved = np.abs(r[:, 0] - 5.0) < 2.0 - 1e-6
        np.testing.assert_allclose(d[moved], 2.0)
        assert (np.sign(r[moved, 1]) == side).all()
        np.testing.assert_allclose(r[~moved & (np.abs(r[:, 0] - 5) > 2.01), 1], 0.0)
    r = presets.detour_route((0.0, 0.0), (10.0, 0.0), np.array([[5.0, 0.5, 2.0]]), side=0.0,
                             samples=1001)
    assert r[:, 1].max() <= 1e-9  # below the centre only
    np.testing.assert_allclose(r[500], [5.0, -1.5])


def test_detour_route_round_staggered_discs_is_a_continuous_path_outside_them():
    # Six radius-390 discs 300 m either side of a 11.2 km line, in turn (the peer scenario
    # of scripts/missions.py): each side's route passes the near discs on the near side and
    # the far ones round their far side, one continuous path (no jump across a disc).
    a, b = np.array([3005.0, 3727.0]), np.array([11059.0, 11495.0])
    along = (b - a) / np.linalg.norm(b - a)
    left = np.array([-along[1], along[0]])
    centres = [a + f * (b - a) + left * (300.0 if k % 2 else -300.0)
               for k, f in enumerate(np.linspace(0.2, 0.8, 6))]
    discs = np.array([(*c, 390.0) for c in centres])
    for side in (1.0, -1.0, 0.0):
        r = presets.detour_route(a, b, discs, side=side)
        step = np.linalg.norm(np.diff(r, axis=0), axis=1)
        # Each step at most the arc of the longest run (the line inside a disc, about 500 m
        # of 5.5 m steps, over at most a whole circle): a loose bound, far below a jump.
        assert step.max() <= 2 * np.pi * 390.0 / 80, step.max()
        sagitta = step.max() ** 2 / (8 * 390.0)  # how far a chord of the circle cuts in
        for c in centres:  # every segment outside every disc (plain NumPy distances)
            w, e = r[:-1] - c, np.diff(r, axis=0)
            t = np.clip(-(w * e).sum(1) / np.maximum((e * e).sum(1), 1e-12), 0.0, 1.0)
            assert np.hypot(*(w + t[:, None] * e).T).min() >= 390.0 - sagitta - 1e-6
        for c in centres:  # round the pole on the side asked (0: where the line passes)
            own = -np.sign((c - a) @ left) if side == 0 else side
            assert np.hypot(*(r - (c + own * 390.0 * left)).T).min() <= 25.0
            assert np.hypot(*(r - (c - own * 390.0 * left)).T).min() >= 150.0


def test_seed_paths_keep_the_detours_that_are_not_much_longer():
    # The line passes 4 north of a radius-6 disc's centre: round its north side is a short
    # bend, round its south side a long way; the south detour is dropped, the north kept.
    from jaxpath.zones import Cylinder

    t = jaxpath.Terrain.from_array(np.zeros((60, 60)))
    src, dst = (2.0, 30.0, 15.0), (57.0, 30.0, 15.0)
    zone = Cylinder(centre=(29.5, 26.0), radius=6.0)
    kept = presets.seed_paths(t, src, dst, presets.SAFE_COST, zones=[zone])
    every = [presets.terrain_following(t, src, dst, presets.SAFE_COST, zones=[zone], side=s)
             for s in (1.0, -1.0, 0.0)]
    length = [float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) for p in every]
    assert length[1] > 1.1 * min(length)  # the south (right) way is the long one
    np.testing.assert_array_equal(kept[0], every[0])
    np.testing.assert_array_equal(kept[1], every[2])
    assert all(p[:, 1].max() > 26.0 + 6.0 for p in kept[:2])  # both pass north of the disc
    # Then the ground's ways (round the disc) that are no longer than the shorter detour.
    ground = [presets.terrain_following(t, src, dst, presets.SAFE_COST, zones=[zone], ground=i)
              for i in range(2)]
    short = [p for p in ground
             if np.linalg.norm(np.diff(p, axis=0), axis=1).sum() <= min(length)]
    assert 1 <= len(short) and len(kept) == 2 + len(short)
    for p, q in zip(kept[2:], short, strict=True):
        np.testing.assert_array_equal(p, q)
        curve = spline.basis_matrix(len(p), 400) @ p
        assert np.hypot(*(curve[:, :2] - zone.centre).T).min() >= 6.0  # outside the zone


def test_band_heights_on_wide_cells_keep_only_the_grid_points_within_reach():
    """Cells of 1 km and d_min 50 m: a 900 m peak one cell beside the line is 1 km away in
    plan, so it does not lift the path (a floor at its height would leave no band); the
    heights fit the band over flat ground, checked on the dense curve with a NumPy loop
    over every grid point (3-D distance) and scipy's bilinear ground."""
    h = np.zeros((9, 9))
    h[5, 4] = 900.0  # one grid point, next to the line y = 4 km
    t = jaxpath.Terrain.from_array(h, spacing=1000.0)
    xy = np.column_stack([np.linspace(500.0, 7500.0, 12), np.full(12, 4000.0)])
    z, worst = presets.band_heights(t, xy, 150.0, 150.0, 50.0, 250.0)
    assert worst == 0.0
    c = spline.basis_matrix(12, 480) @ np.column_stack([xy, z])
    axis = np.arange(9) * 1000.0
    ground = RegularGridInterpolator((axis, axis), h)(c[:, [1, 0]])
    assert ((c[:, 2] - ground >= 50.0 - 1e-6) & (c[:, 2] - ground <= 250.0 + 1e-6)).all()
    gy, gx = np.mgrid[0:9, 0:9] * 1000.0
    grid = np.column_stack([gx.ravel(), gy.ravel(), h.ravel()])
    near = np.array([np.linalg.norm(grid - p, axis=1).min() for p in c])
    assert (near >= 50.0 - 1e-6).all()


def test_the_capacity_grows_where_the_ground_needs_more_points():
    """topobathy.npz, Tofino to Nanaimo across Vancouver Island (143 km, cells of 2.4 km,
    band 50..300 m): a point per five cells (12, raised to the preset's 16) cannot follow
    the mountains; the fitted capacity can, and the GA's samples follow it (5 a point)."""
    from matplotlib.cbook import get_sample_data

    with pytest.warns(UserWarning):  # its scale error and its sea floor
        t, g = read(get_sample_data("topobathy.npz", asfileobj=False))
    a, b = ((*map(float, g.from_lonlat(lon, lat)), 0.0) for lat, lon in
            ((49.15, -125.9), (49.17, -123.94)))
    a, b = ((p[0], p[1], float(t.height(p[0], p[1])) + 175.0) for p in (a, b))
    base = presets.SAFE_COST.replace(d_min=50.0, d_max=300.0)
    cs = presets.fit_to_mission(base, t, a, b)
    assert 16 < cs.max_points <= presets.FIT_MAX_POINTS and cs.samples >= 5 * cs.max_points

    def worst(n):
        xy = np.array(a[:2]) + np.linspace(0, 1, n)[:, None] * np.subtract(b[:2], a[:2])
        return presets.band_heights(t, xy, a[2], b[2], 50.0 + cs.margin, 300.0 - cs.margin)[1]

    assert worst(16) > 0 and worst(cs.max_points) == 0
    flat = jaxpath.Terrain.from_array(np.zeros((60, 60)), spacing=2400.0)
    assert presets.fit_to_mission(base, flat, (5e3, 5e3, 175.0), (1.4e5, 5e3, 175.0)
                                  ).max_points == 16  # flat ground keeps the preset's 16
