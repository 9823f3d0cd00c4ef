"""A real mission end to end on the command line: a georeferenced DEM, endpoints in
latitude and longitude, a no-fly zone from GeoJSON and the autopilot files, read back with
pymavlink and pyproj (independent of the planner)."""

from __future__ import annotations

import contextlib
import io
import json
import re

import numpy as np
import pytest

from jaxpath import cli

UTM = "EPSG:32617"  # UTM zone 17N (Tennessee)
E0, N0, CELL, SIZE = 740_000.0, 4_040_000.0, 30.0, 33  # north-west corner, 30 m cells


def _main(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def _lonlat(east, north):
    from pyproj import Transformer

    return Transformer.from_crs(UTM, "EPSG:4326", always_xy=True).transform(east, north)


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """A gentle slope in UTM, a cylinder zone on the straight line, lat/lon endpoints."""
    import rasterio
    from rasterio.transform import from_origin

    d = tmp_path_factory.mktemp("mission")
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    heights = (300.0 + 2.0 * cols + 1.0 * rows).astype(np.float32)  # row 0 is the north
    dem = d / "dem.tif"
    with rasterio.open(dem, "w", driver="GTiff", height=SIZE, width=SIZE, count=1,
                       dtype="float32", crs=UTM, transform=from_origin(E0, N0, CELL, CELL)) as f:
        f.write(heights, 1)
    # Cell centres: column c at E0 + (c + 0.5) * 30, row r at N0 - (r + 0.5) * 30.
    src = _lonlat(E0 + 3.5 * CELL, N0 - 16.5 * CELL)  # west, middle row
    dst = _lonlat(E0 + 29.5 * CELL, N0 - 16.5 * CELL)  # east
    centre_en = (E0 + 16.5 * CELL, N0 - 16.5 * CELL)
    centre = _lonlat(*centre_en)
    zones = d / "zones.geojson"
    zones.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {"radius": 90.0, "name": "tower"},
        "geometry": {"type": "Point", "coordinates": list(centre)}}]}))
    out = d / "out"
    exports = [d / "m.waypoints", d / "m.plan", d / "m.geojson"]
    argv = ["plan", "--terrain", dem, "--from", src[1], src[0], "--to", dst[1], dst[0],
            "--d-min", 10, "--d-max", 150, "--altitude", 60, "--zones", zones,
            "--population", 48, "--generations", 150, "--seeds", 2, "--no-progress",
            "--out", out]
    for e in exports:
        argv += ["--export", e]
    rc, stdout, stderr = _main(argv)
    return dict(rc=rc, stdout=stdout, stderr=stderr, out=out, exports=exports, dem=dem,
                heights=heights, centre_en=centre_en, zones=zones)


def _utm(lon, lat):
    from pyproj import Transformer

    return Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(lon, lat)


def _ground(east, north, heights):
    """Bilinear DEM height at UTM points (a NumPy reference over the cell centres)."""
    c = (np.asarray(east) - E0) / CELL - 0.5
    r = (N0 - np.asarray(north)) / CELL - 0.5
    c0 = np.clip(np.floor(c), 0, SIZE - 2).astype(int)
    r0 = np.clip(np.floor(r), 0, SIZE - 2).astype(int)
    tc, tr = np.clip(c - c0, 0, 1), np.clip(r - r0, 0, 1)
    h = heights.astype(np.float64)
    return ((h[r0, c0] * (1 - tc) + h[r0, c0 + 1] * tc) * (1 - tr)
            + (h[r0 + 1, c0] * (1 - tc) + h[r0 + 1, c0 + 1] * tc) * tr)


def test_the_mission_is_safe_and_its_summary_names_the_frame(mission):
    assert mission["rc"] == 0, mission["stdout"] + mission["stderr"]
    out = mission["stdout"]
    assert out.startswith("verdict: SAFE")
    assert "frame: WGS 84 / UTM zone 17N (EPSG:32617)" in out
    assert "grid 33 x 33 cells of 30 x 30 m" in out
    # The exports are named where they are (not in --out's listing, where they are not).
    assert "exported " in out and str(mission["exports"][0]) in out
    listing = out.split(f"files to {mission['out']}/:", 1)[1].split("exported ", 1)[0]
    assert "m.waypoints" not in listing and "curve.csv" in listing
    meta = json.loads((mission["out"] / "result.json").read_text())
    assert meta["georef"]["crs_name"] == "WGS 84 / UTM zone 17N (EPSG:32617)"
    assert "no_fly" in meta["constraint_names"]
    best = [r for r in meta["runs"] if r["safe"]]
    assert best and all(r["clearance"]["other_constraints_certified"] for r in best)


def test_the_exported_waypoints_fly_clear_of_the_zone_and_in_the_band(mission):
    from pymavlink import mavwp

    assert mission["rc"] == 0
    wp = mavwp.MAVWPLoader()
    n = wp.load(str(mission["exports"][0]))
    items = [wp.wp(i) for i in range(n)]
    assert all(it.frame == 0 and it.command == 16 for it in items)
    lon = np.array([it.y for it in items[1:]])
    lat = np.array([it.x for it in items[1:]])
    alt = np.array([it.z for it in items[1:]])
    east, north = _utm(lon, lat)
    # Every straight leg, densely sampled: above the band's floor and outside the zone.
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    e = east[:-1] + t * np.diff(east)
    nn = north[:-1] + t * np.diff(north)
    z = alt[:-1] + t * np.diff(alt)
    clearance = z - _ground(e, nn, mission["heights"])
    assert clearance.min() >= 10.0 - 1e-3 and clearance.max() <= 150.0 + 1e-3
    ce, cn = mission["centre_en"]
    assert np.hypot(e - ce, nn - cn).min() > 90.0  # the straight line would cross it
    # The endpoints are the ones asked for, at --altitude above the ground.
    src = _lonlat(E0 + 3.5 * CELL, N0 - 16.5 * CELL)
    np.testing.assert_allclose((lon[0], lat[0]), src, atol=1e-7)
    assert abs(clearance[0, 0] - 60.0) < 0.05


def test_the_plan_file_carries_the_zone_as_its_geofence(mission):
    assert mission["rc"] == 0
    plan = json.loads(mission["exports"][1].read_text())
    circles = plan["geoFence"]["circles"]
    assert len(circles) == 1 and circles[0]["inclusion"] is False
    assert circles[0]["circle"]["radius"] == 90.0
    lat, lon = circles[0]["circle"]["center"]
    np.testing.assert_allclose(_utm(lon, lat), mission["centre_en"], atol=1e-3)
    gj = json.loads(mission["exports"][2].read_text())
    line = gj["features"][0]["geometry"]
    assert line["type"] == "LineString" and len(line["coordinates"][0]) == 3


def test_csvs_say_their_units_and_have_lat_lon(mission):
    head = (mission["out"] / "curve.csv").read_text().splitlines()[0].split(",")
    assert head == ["u", "x [m]", "y [m]", "z [m above mean sea level]",
                    "ground [m above mean sea level]", "clearance [m]", "distance [m]",
                    "lat [deg]", "lon [deg]"]
    rows = np.loadtxt(mission["out"] / "path.csv", delimiter=",", skiprows=1)
    east, north = _utm(rows[:, -1], rows[:, -2])  # lon, lat of the control points
    np.testing.assert_allclose(east - (E0 + 0.5 * CELL), rows[:, 1], atol=1e-3)


@pytest.mark.parametrize(("extra", "needle"), [
    (["--from", 36.5, -84.4], "--from needs a georeferenced terrain"),
    (["--export", "a.plan"], "--export needs a georeferenced terrain"),
    (["--export", "a.kml"], "the extension must be one of .waypoints, .plan, .geojson"),
    (["--zones", "missing.geojson"], "--zones: file not found: missing.geojson"),
    (["--max-climb", 95], "Climb.max_climb_deg=95.0 must lie in (0, 90)"),
    (["--min-turn-radius", -3], "TurnRadius.min_radius=-3.0"),
    (["--altitude", 200], "the source flies 200 above the ground, outside the clearance band "
                          "[5, 30] (--d-min, --d-max)"),
    (["--altitude", 20, "--d-min", 25, "--d-max", 40],
     "the source flies 20 above the ground, outside the clearance band [25, 40]"),
    (["--altitude", 2, "--d-min", 1, "--d-max", 3],
     "the band [1, 3] is too narrow for the safe mode's margin 2.5, kept inside it on both "
     "sides: give --margin below 1"),
])
def test_bad_mission_arguments_are_one_line_errors(tmp_path, capsys, extra, needle):
    out = tmp_path / "o"
    rc = cli.main(["plan", "--size", "33", "--out", str(out), *[str(a) for a in extra]])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxpath: error: ") and needle in err and err.count("\n") == 1, err
    assert not out.exists()  # refused before any compiled work


def test_latitude_out_of_range_and_endpoint_in_a_zone(mission, tmp_path, capsys):
    assert cli.main(["plan", "--terrain", str(mission["dem"]), "--from", "95", "10",
                     "--out", str(tmp_path / "a")]) == 2
    assert "latitude 95 must lie in [-90, 90]" in capsys.readouterr().err
    ce, cn = mission["centre_en"]
    lon, lat = _lonlat(ce + 10.0, cn)
    assert cli.main(["plan", "--terrain", str(mission["dem"]), "--from", str(lat), str(lon),
                     "--zones", str(mission["zones"]), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"the source lies inside no-fly zone \d+ of \S+zones\S*: 'tower', a "
                     r"cylinder of radius [\d.]+ m centred at lat ", err), err
    tower_lon, tower_lat = _lonlat(ce, cn)  # named where the user finds it: lat/lon
    assert f"lat {tower_lat:.6f}, lon {tower_lon:.6f}" in err, err


def test_a_station_keeps_the_plan_in_sight(tmp_path, monkeypatch):
    """A 15 m hill hides most of the straight line from a station on its far side."""
    from jaxpath import plotting

    drawn = []  # the stations each 3-D view was given
    real_3d = plotting.plot_path_3d
    monkeypatch.setattr(plotting, "plot_path_3d",
                        lambda *a, **kw: drawn.append(kw.get("stations")) or real_3d(*a, **kw))
    yy, xx = np.mgrid[0:48, 0:48].astype(np.float64)
    hill = 15.0 * np.exp(-((xx - 24.0) ** 2 + (yy - 16.0) ** 2) / 32.0)
    dem = tmp_path / "hill.npy"
    np.save(dem, hill)
    out = tmp_path / "out"
    rc, stdout, stderr = _main([
        "plan", "--terrain", dem, "--spacing", 1, "--source", 4, 30, 3,
        "--destination", 44, 30, 3, "--d-min", 2, "--d-max", 40, "--margin", 0.5,
        "--samples", 64, "--max-points", 10, "--station", 24, 2, 2,
        "--population", 64, "--generations", 150, "--offspring-pairs", 8, "--seeds", 2,
        "--no-progress", "--out", out])
    assert rc == 0, stdout + stderr
    meta = json.loads((out / "result.json").read_text())
    assert "sight" in meta["constraint_names"]
    assert all(r["dense_satisfied"]["sight"] for r in meta["runs"] if r["safe"])
    # Every dense sample of the written curve in sight: a NumPy march of each ray.
    curve = np.loadtxt(out / "curve.csv", delimiter=",", skiprows=1)[:, 1:4]
    antenna = np.array([24.0, 2.0, 2.0])  # the ground there is ~0 (the hill is far)
    t = np.linspace(0.0, 1.0, 400)[:, None, None]
    ray = antenna + t * (curve[::10] - antenna)  # (400, M, 3)
    ix, iy = ray[..., 0], ray[..., 1]
    i0, j0 = np.clip(np.floor(ix).astype(int), 0, 46), np.clip(np.floor(iy).astype(int), 0, 46)
    tx, ty = ix - i0, iy - j0
    ground = ((hill[j0, i0] * (1 - tx) + hill[j0, i0 + 1] * tx) * (1 - ty)
              + (hill[j0 + 1, i0] * (1 - tx) + hill[j0 + 1, i0 + 1] * tx) * ty)
    assert (ray[..., 2] >= ground - 1e-6).all()
    # path3d.png shows the station too, at the antenna the plan used.
    assert len(drawn) == 1 and len(drawn[0]) == 1
    np.testing.assert_allclose(drawn[0][0].position[:2], antenna[:2])


def test_a_sweep_covers_its_area_on_the_command_line(tmp_path):
    """A 20 x 20 square on flat ground, footprint 2.5: the lawn-mower seed and the GA cover
    it; the summary and the plan view say how much (a NumPy cell count checks it)."""
    dem = tmp_path / "flat.npy"
    np.save(dem, np.zeros((40, 40)))
    area = tmp_path / "area.geojson"
    ring = [[10, 10], [30, 10], [30, 30], [10, 30], [10, 10]]
    area.write_text(json.dumps({"type": "Feature", "properties": {},
                                "geometry": {"type": "Polygon", "coordinates": [ring]}}))
    out = tmp_path / "out"
    rc, stdout, stderr = _main([
        "plan", "--terrain", dem, "--spacing", 1, "--source", 5, 5, 15,
        "--destination", 35, 35, 15, "--sweep", area, "--footprint", 2.5,
        "--population", 40, "--generations", 60, "--seeds", 2, "--no-progress",
        "--out", out])
    assert rc == 0, stdout + stderr
    line = next(x for x in stdout.splitlines() if "coverage of the sweep area" in x)
    assert "(done: target 95%)" in line
    curve = np.loadtxt(out / "curve.csv", delimiter=",", skiprows=1)[:, 1:3]
    cy, cx = np.mgrid[10:31, 10:31]  # the cells whose centres lie in the square
    cells = np.column_stack([cx.ravel(), cy.ravel()]).astype(float)
    d2 = ((cells[:, None, :] - curve[None, ::2, :]) ** 2).sum(-1).min(axis=1)
    assert (d2 <= 2.5**2).mean() >= 0.95


def test_sweep_arguments_are_checked(tmp_path, capsys):
    dem = tmp_path / "flat.npy"
    np.save(dem, np.zeros((20, 20)))
    base = ["plan", "--terrain", str(dem), "--spacing", "1", "--out", str(tmp_path / "o")]
    assert cli.main([*base, "--footprint", "3"]) == 2
    assert "--footprint applies to a sweep" in capsys.readouterr().err
    assert cli.main([*base, "--sweep", str(tmp_path / "none.geojson"), "--footprint", "3"]) == 2
    assert "--sweep: file not found" in capsys.readouterr().err
    assert cli.main([*base, "--sweep", str(dem), "--footprint", "0"]) == 2
    assert "needs --footprint M > 0" in capsys.readouterr().err


def test_the_plan_fence_leaves_out_zones_with_a_floor_or_ceiling(mission, tmp_path):
    # A QGroundControl fence has no height: a zone the path may fly over stays out of it.
    from jaxpath.presets import SAFE_COST
    from jaxpath.terrain import read
    from jaxpath.zones import Cylinder, Prism

    dem = read(mission["dem"])
    t, g = dem.terrain, dem.georef
    x = np.linspace(3.0 * CELL, 29.0 * CELL, 400)
    y = np.full_like(x, 16.0 * CELL)
    curve = np.column_stack([x, y, np.asarray(t.height(x, y), np.float64) + 60.0])
    plain = Cylinder(centre=(16.0 * CELL, 28.0 * CELL), radius=40.0)
    capped = Prism(vertices=[(5 * CELL, 25 * CELL), (9 * CELL, 25 * CELL),
                             (9 * CELL, 29 * CELL)], ceiling=500.0)
    cs = SAFE_COST.replace(d_min=10.0, d_max=150.0)
    _, note = cli._export([str(tmp_path / "m.plan")], t, g, curve, cs, 20.0, "msl",
                          [plain, capped])
    fence = json.loads((tmp_path / "m.plan").read_text())["geoFence"]
    assert fence["polygons"] == [] and len(fence["circles"]) == 1
    lon, lat = g.to_lonlat(*plain.centre)
    assert fence["circles"][0]["circle"]["center"] == pytest.approx([lat, lon], abs=1e-9)
    assert "zone 2 (with a floor or ceiling) not in the .plan's geofence" in note


@pytest.mark.parametrize(("extra", "needle"), [
    (["--max-climb", 15], "--export-altitude terrain cannot keep --max-climb"),
    (["--zones", "capped"], "cannot keep no-fly zone 1's floor or ceiling"),
])
def test_terrain_relative_export_refuses_what_it_cannot_keep(mission, tmp_path, capsys, extra,
                                                             needle):
    capped = tmp_path / "capped.geojson"
    lon, lat = _lonlat(*mission["centre_en"])
    capped.write_text(json.dumps({"type": "Feature", "properties": {"radius": 60.0,
                                                                    "ceiling": 700.0},
                                  "geometry": {"type": "Point", "coordinates": [lon, lat]}}))
    extra = [str(capped) if a == "capped" else str(a) for a in extra]
    out = tmp_path / "o"
    rc = cli.main(["plan", "--terrain", str(mission["dem"]), "--export", str(tmp_path / "a.plan"),
                   "--export-altitude", "terrain", *extra, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert not out.exists()


def test_plan_toml_round_trips_the_repeatable_mission_flags(mission, tmp_path, capsys):
    # The settings file a plan writes (here --dry-run's) reads back with --config as given.
    lon, lat = _lonlat(*mission["centre_en"])
    argv = ["plan", "--terrain", str(mission["dem"]), "--station", "300", "400", "10",
            "--station", "500", "600", "2.5", "--export", str(tmp_path / "a.plan"),
            "--export", str(tmp_path / "a.waypoints"), "--dry-run"]
    assert cli.main(argv) == 0
    first = capsys.readouterr().out
    assert "station = [[300.0, 400.0, 10.0], [500.0, 600.0, 2.5]]" in first
    (tmp_path / "plan.toml").write_text(first)
    assert cli.main(["plan", "--config", str(tmp_path / "plan.toml"), "--dry-run"]) == 0
    assert capsys.readouterr().out == first
    (tmp_path / "bad.toml").write_text('[plan]\nexport = ["a.plan", "b.kml"]\n')
    assert cli.main(["plan", "--config", str(tmp_path / "bad.toml"), "--dry-run"]) == 2
    assert "'b.kml': the extension must be one of" in capsys.readouterr().err


def test_an_endpoint_out_of_every_stations_sight_is_refused(tmp_path, capsys):
    # A 60 high wall between the station (east) and the source (west): no path from the
    # source can start in sight, so the hard sight constraint is refused before any run.
    h = np.zeros((33, 33), np.float32)
    h[:, 14:17] = 60.0
    np.save(tmp_path / "wall.npy", h)
    out = tmp_path / "o"
    argv = ["plan", "--terrain", str(tmp_path / "wall.npy"), "--spacing", "1",
            "--source", "2", "16", "15", "--destination", "30", "20", "15",
            "--station", "30", "16", "2", "--out", str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "the source (2.00, 16.00, 15.00) is out of sight of every station" in err, err
    assert err.count("\n") == 1 and not out.exists()
    # As an objective (--sight soft) it is the user's choice: no refusal.
    assert cli.main([*argv, "--sight", "soft", "--dry-run"]) == 0


def test_a_zone_off_the_terrain_is_refused(mission, tmp_path, capsys):
    far = tmp_path / "far.geojson"
    lon, lat = _lonlat(E0 + 40_000.0, N0)  # 40 km east of a 1 km DEM
    far.write_text(json.dumps({"type": "Feature", "properties": {"radius": 500.0},
                               "geometry": {"type": "Point", "coordinates": [lon, lat]}}))
    out = tmp_path / "o"
    assert cli.main(["plan", "--terrain", str(mission["dem"]), "--zones", str(far),
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"no-fly zone 1 of {far} lies outside the terrain: a cylinder of radius 500 m" in err
    assert not out.exists()


def test_a_narrow_band_on_a_terrain_file_gets_its_fitted_margin(mission, capsys):
    # On a file the margin is a tenth of the band (fit_to_mission), however narrow.
    assert cli.main(["plan", "--terrain", str(mission["dem"]), "--d-min", "1", "--d-max", "3",
                     "--altitude", "2", "--dry-run"]) == 0
    assert "\nmargin = 0.2\n" in capsys.readouterr().out


@pytest.mark.parametrize("radius", [2000, 5000])
def test_a_turn_radius_no_path_could_meet_is_refused(mission, tmp_path, radius):
    # The terrain is 960 m a side and the band's heights span 310..546 m, so a path turning
    # no tighter than 2000 m cannot wind: it is at most 787 m long between the endpoints
    # 782 m apart (2 R asin(d / 2 R)), less than going round the 90 m tower (803 m). At
    # 1000 m it could be 803.0 m long, and the mission is not refused.
    out = tmp_path / "o"
    rc, _, err = _main(["plan", "--terrain", mission["dem"], "--from", *_ends(mission),
                        "--d-min", 10, "--d-max", 150, "--altitude", 60,
                        "--zones", mission["zones"], "--min-turn-radius", radius,
                        "--out", out])
    assert rc == 2, err
    assert (f"no path can keep a turn radius of {radius} m or more here" in err
            and "going round the no-fly cylinder of radius 90 m at (" in err
            and "give a smaller --min-turn-radius" in err and err.count("\n") == 1), err
    assert not out.exists()


def test_a_turn_radius_that_might_fit_is_not_refused(mission):
    # At 1000 m a path may be 803.1 m long, and going round the tower takes 802.6 m.
    rc, _, err = _main(["plan", "--terrain", mission["dem"], "--from", *_ends(mission),
                        "--d-min", 10, "--d-max", 150, "--altitude", 60,
                        "--zones", mission["zones"], "--min-turn-radius", 1000, "--dry-run"])
    assert rc == 0, err


def _ends(mission) -> list[float]:
    """``--from LAT LON --to LAT LON`` of the fixture's mission, as its command line."""
    src = _lonlat(E0 + 3.5 * CELL, N0 - 16.5 * CELL)
    dst = _lonlat(E0 + 29.5 * CELL, N0 - 16.5 * CELL)
    return [src[1], src[0], "--to", dst[1], dst[0]]


def test_endpoints_without_an_altitude_fly_mid_band_on_a_dem(mission, tmp_path):
    import tomllib

    rc, out, err = _main(["plan", "--terrain", mission["dem"], "--from", *_ends(mission),
                          "--d-min", 30, "--d-max", 150, "--dry-run"])
    assert rc == 0, err
    plan = tomllib.loads(out)["plan"]
    src, dst = plan["source"], plan["destination"]
    assert plan["altitude"] == 90.0
    for p in (src, dst):  # 90 m over the fixture's slope, in the DEM's UTM metres
        east, north = E0 + 0.5 * CELL + p[0], N0 - 0.5 * CELL - (SIZE - 1) * CELL + p[1]
        assert p[2] == pytest.approx(float(_ground(east, north, mission["heights"])) + 90.0,
                                     abs=1e-3)
    rc, _, err = _main(["plan", "--terrain", mission["dem"], "--from", *_ends(mission),
                        "--d-min", 30, "--d-max", 150, "--altitude", 15,
                        "--out", tmp_path / "o"])
    assert rc == 2 and "the source flies 15 m above the ground" in err, err
    rc, _, err = _main(["plan", "--terrain", mission["dem"], "--from", *_ends(mission),
                        "--d-min", -40, "--d-max", 20, "--out", tmp_path / "o"])
    assert rc == 2 and "d_min" in err, err  # the bad band is named, not the altitude


def test_the_summary_says_which_runs_the_polish_moved(mission):
    runs = json.loads((mission["out"] / "result.json").read_text())["runs"]
    n = sum(r["polished"] for r in runs)
    assert n > 0  # the safe mode polishes; a polished path may leave the GA's narrowed band
    lines = mission["stdout"].splitlines()
    assert f", {n}/{len(runs)} polished" in next(s for s in lines if "  runs: " in s)
    best = next(s for s in lines if s.startswith("  feasible: "))
    assert ("polished, so nearer the band's edges" in best) == any(
        r["polished"] for r in runs if r["seed"] == int(re.search(
            r"best of \d+ run\(s\): seed (\d+)", mission["stdout"]).group(1)))
