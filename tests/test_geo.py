"""Tests for jaxpath.terrain.geo: longitude conventions, the antimeridian, lon/lat bounds and
the scale-error warning of wide geographic DEMs (pyproj as the independent reference)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod, Transformer

from jaxpath.terrain import read
from jaxpath.terrain.geo import Georef

GEOD = Geod(ellps="WGS84")


def _sample(name: str) -> str:
    from matplotlib.cbook import get_sample_data

    return get_sample_data(name, asfileobj=False)


def _per_degree_east(lat: float) -> float:
    """Metres per degree of longitude along the parallel at ``lat`` (a short geodesic)."""
    return GEOD.inv(0.0, lat, 1e-3, lat)[2] / 1e-3


def _topobathy():
    with pytest.warns(UserWarning, match="geographic DEM"):
        return read(_sample("topobathy.npz"), sea_floor=False)


# ------------------------------------------------------------------ longitude conventions


def test_topobathy_0_360_longitudes_either_convention() -> None:
    dem = _topobathy()
    t, g = dem.terrain, dem.georef
    with np.load(_sample("topobathy.npz")) as f:
        lon = np.asarray(f["longitude"], np.float64)
        lat = np.asarray(f["latitude"], np.float64)
    assert lon.min() > 180  # stored in 0..360 degrees east
    a = np.array(g.from_lonlat(-123.0, 49.5))
    np.testing.assert_array_equal(a, g.from_lonlat(237.0, 49.5))
    np.testing.assert_array_equal(a, g.from_lonlat(-123.0 - 360.0, 49.5))
    assert t.contains(*a)
    # Grid points -> lon/lat in [-180, 180): the file's longitudes less 360.
    x = np.asarray(t.origin[0]) + np.arange(lon.size) * float(t.spacing[0])
    got, _ = g.to_lonlat(x, np.zeros_like(x))
    assert np.all((got >= -180) & (got < 180))
    np.testing.assert_allclose(got, np.linspace(lon[0], lon[-1], lon.size) - 360, atol=1e-9)
    np.testing.assert_allclose(g.lonlat_bounds(t.extent),
                               (lon[0] - 360, lon[-1] - 360, lat[0], lat[-1]), atol=1e-9)
    # East-west distances at the centre latitude are the ellipsoid's (pyproj).
    lat_c = 0.5 * (lat[0] + lat[-1])
    b = np.array(g.from_lonlat(-122.99, lat_c)) - np.array(g.from_lonlat(-123.0, lat_c))
    np.testing.assert_allclose(b, (GEOD.inv(-123.0, lat_c, -122.99, lat_c)[2], 0.0),
                               rtol=1e-7, atol=1e-7)


def test_projected_from_lonlat_takes_either_convention() -> None:
    g = Georef.projected("EPSG:32610", (500_000.0, 5_400_000.0))
    np.testing.assert_array_equal(g.from_lonlat(237.0, 48.7), g.from_lonlat(-123.0, 48.7))
    lon, _ = g.to_lonlat(*g.from_lonlat(237.0, 48.7))
    np.testing.assert_allclose(lon, -123.0, atol=1e-9)


# ------------------------------------------------------------------------ the antimeridian


@pytest.mark.parametrize("lon0", [179.0, -181.0])  # 0..360 form and -180..180 form
def test_dem_across_the_antimeridian_round_trips(tmp_path: Path, lon0: float) -> None:
    lon = lon0 + 0.1 * np.arange(21)  # 179..181 or -181..-179: 2 degrees across 180
    lat = 10.0 + 0.1 * np.arange(11)
    f = tmp_path / "am.npz"
    np.savez(f, elevation=np.ones((lat.size, lon.size)), lon=lon, lat=lat)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0.16% scale error at 10.5 N: no warning
        dem = read(f)
    t, g = dem.terrain, dem.georef
    x0, x1, y0, y1 = t.extent
    rng = np.random.default_rng(0)
    x, y = rng.uniform(x0, x1, 200), rng.uniform(y0, y1, 200)
    lo, la = g.to_lonlat(x, y)
    assert np.all((lo >= -180) & (lo < 180)) and np.any(lo > 0) and np.any(lo < 0)
    for shift in (0.0, 360.0, -360.0):
        np.testing.assert_allclose(g.from_lonlat(lo + shift, la), (x, y), rtol=0, atol=1e-6)
    # The planning frame is continuous across 180: 0.1 degrees apart, as pyproj measures.
    a = np.array(g.from_lonlat(179.95, 10.5))
    b = np.array(g.from_lonlat(-179.95, 10.5))
    np.testing.assert_allclose(b - a, (GEOD.inv(179.95, 10.5, -179.95, 10.5)[2], 0.0),
                               rtol=1e-7, atol=1e-7)
    west, east, south, north = g.lonlat_bounds(t.extent)
    np.testing.assert_allclose((west, east, south, north), (179.0, -179.0, 10.0, 11.0),
                               atol=1e-9)  # west > east: crosses the antimeridian


def test_projected_dem_across_the_antimeridian_matches_pyproj() -> None:
    crs = "EPSG:3832"  # WGS 84 / PDC Mercator, centred on 150 E: continuous across 180
    fwd = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    inv = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    e0, n0 = fwd.transform(179.0, -20.0)
    e1, n1 = fwd.transform(-179.0, -18.0)
    assert e1 > e0
    g = Georef.projected(crs, (e0, n0))
    extent = (0.0, e1 - e0, 0.0, n1 - n0)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, extent[1], 100), rng.uniform(0, extent[3], 100)
    lo, la = g.to_lonlat(x, y)
    ref_lo, ref_la = inv.transform(e0 + x, n0 + y)
    np.testing.assert_allclose(lo, (np.asarray(ref_lo) + 180) % 360 - 180, atol=1e-9)
    np.testing.assert_allclose(la, ref_la, atol=1e-9)
    np.testing.assert_allclose(g.from_lonlat(lo % 360, la), (x, y), atol=1e-6)
    ref = inv.transform_bounds(e0, n0, e1, n1, densify_pts=63)  # (west, south, east, north)
    west, east, south, north = g.lonlat_bounds(extent)
    np.testing.assert_allclose((west, south, east, north), ref, atol=1e-6)
    assert west > east


def test_lonlat_bounds_of_a_utm_dem_match_pyproj() -> None:
    g = Georef.projected("EPSG:32614", (620_000.0, 4_000_000.0))
    extent = (0.0, 90_000.0, 0.0, 60_000.0)
    ref = Transformer.from_crs("EPSG:32614", "EPSG:4326", always_xy=True).transform_bounds(
        620_000.0, 4_000_000.0, 710_000.0, 4_060_000.0, densify_pts=63)
    west, east, south, north = g.lonlat_bounds(extent)
    np.testing.assert_allclose((west, south, east, north), ref, atol=1e-7)


def test_georef_dict_keeps_the_centre() -> None:
    g = Georef.geographic("EPSG:4326", lon0=179.0, lat0=10.0, lat_centre=10.5,
                          lon_centre=180.0)
    assert Georef.from_dict(g.to_dict()) == g
    old = {k: v for k, v in g.to_dict().items() if k != "centre"}  # files written before
    assert Georef.from_dict(old).centre is None
    np.testing.assert_allclose(Georef.from_dict(old).from_lonlat(-179.5, 10.0),
                               g.from_lonlat(-179.5, 10.0), atol=1e-6)


# ---------------------------------------------------------------------- scale-error warning


def test_topobathy_warns_of_its_east_west_scale_error() -> None:
    with np.load(_sample("topobathy.npz")) as f:
        lon = np.asarray(f["longitude"], np.float64)
        lat = np.asarray(f["latitude"], np.float64)
    lat_c = 0.5 * (lat[0] + lat[-1])
    errs = [_per_degree_east(v) / _per_degree_east(lat_c) - 1 for v in (lat[0], lat[-1])]
    expect = max(errs, key=abs)
    assert 0.019 < abs(expect) < 0.021  # ~2% at the edges of 4 x 2 degrees at 49 N
    with pytest.warns(UserWarning) as rec:
        dem = read(_sample("topobathy.npz"), sea_floor=False)
    msgs = [str(w.message) for w in rec if "geographic DEM" in str(w.message)]
    assert len(msgs) == 1
    m = msgs[0]
    assert f"{lon[-1] - lon[0]:.3g} x {lat[-1] - lat[0]:.3g} degrees" in m
    assert f"lon {lon[0] - 360:.4f} to {lon[-1] - 360:.4f}" in m
    assert f"off by up to {abs(expect):.1%}" in m
    assert "EPSG:32610" in m and "gdalwarp" in m  # UTM zone 10N
    assert dem.georef.scale_error(dem.terrain.extent) == pytest.approx(expect, abs=1e-7)


def test_jacksboro_does_not_warn() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dem = read(_sample("jacksboro_fault_dem.npz"))
    err = dem.georef.scale_error(dem.terrain.extent)
    lat_s, lat_n = dem.georef.lonlat_bounds(dem.terrain.extent)[2:]
    lat_c = 0.5 * (lat_s + lat_n)
    ref = [_per_degree_east(v) / _per_degree_east(lat_c) - 1 for v in (lat_s, lat_n)]
    assert err == pytest.approx(max(ref, key=abs), abs=1e-7)
    assert 0.001 < abs(err) < 0.003  # 0.2%


def test_scale_error_of_a_dem_across_the_equator() -> None:
    g = Georef.geographic("EPSG:4326", lon0=0.0, lat0=-8.0, lat_centre=-3.0)
    dy = 1.0 / g.scale[1]  # metres per degree of latitude
    err = g.scale_error((0.0, 1.0, 0.0, 6.0 * dy))  # -8 .. -2: largest at the south edge
    assert err == pytest.approx(_per_degree_east(-8.0) / _per_degree_east(-3.0) - 1, abs=1e-7)
    # Scales of 3 S over -2 .. 2: largest on the equator, inside the DEM, not at an edge.
    g = Georef.geographic("EPSG:4326", lon0=0.0, lat0=-2.0, lat_centre=-3.0)
    err = g.scale_error((0.0, 1.0, 0.0, 4.0 * dy))
    assert err == pytest.approx(_per_degree_east(0.0) / _per_degree_east(-3.0) - 1, abs=1e-7)
    assert Georef.projected("EPSG:32614", (0.0, 0.0)).scale_error((0, 1e6, 0, 1e6)) == 0.0
