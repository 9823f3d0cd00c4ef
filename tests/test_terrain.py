"""Tests for jaxpath.terrain: the Terrain pytree, the generators and the file loaders."""

from __future__ import annotations

import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from jaxpath.terrain import Terrain, generators, height_at, hill, load, midpoint

# ------------------------------------------------------------------------------ helpers


def _random_terrain(seed: int, ny: int = 7, nx: int = 9) -> tuple[Terrain, np.ndarray]:
    rng = np.random.default_rng(seed)
    heights = rng.uniform(-20.0, 30.0, (ny, nx)).astype(np.float32)
    spacing = (float(rng.uniform(0.3, 2.0)), float(rng.uniform(2.5, 6.0)))  # unequal
    origin = (float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)))
    return Terrain.from_array(heights, spacing=spacing, origin=origin), heights


def _scipy_interp(t: Terrain, heights: np.ndarray) -> RegularGridInterpolator:
    ny, nx = heights.shape
    (ox, oy), (dx, dy) = np.asarray(t.origin, np.float64), np.asarray(t.spacing, np.float64)
    xs = ox + dx * np.arange(nx)
    ys = oy + dy * np.arange(ny)
    return RegularGridInterpolator((ys, xs), heights.astype(np.float64), method="linear")


def _h(t: Terrain) -> np.ndarray:
    return np.asarray(t.heights)


# ------------------------------------------------------------------------------ height_at


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_height_at_matches_scipy_inside(seed: int) -> None:
    t, heights = _random_terrain(seed)
    x0, x1, y0, y1 = t.extent
    rng = np.random.default_rng(100 + seed)
    x = rng.uniform(x0, x1, 2000)
    y = rng.uniform(y0, y1, 2000)
    want = _scipy_interp(t, heights)(np.stack([y, x], axis=-1))
    got = np.asarray(height_at(t, jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32)))
    scale = float(np.abs(heights).max())
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * scale)


def test_height_at_on_grid_nodes_and_edges() -> None:
    t, heights = _random_terrain(3)
    ny, nx = heights.shape
    (ox, oy), (dx, dy) = np.asarray(t.origin, np.float64), np.asarray(t.spacing, np.float64)
    # Every grid node gives its own height.
    gx, gy = np.meshgrid(ox + dx * np.arange(nx), oy + dy * np.arange(ny))
    got = np.asarray(height_at(t, jnp.asarray(gx, jnp.float32), jnp.asarray(gy, jnp.float32)))
    scale = float(np.abs(heights).max())
    np.testing.assert_allclose(got, heights, rtol=0, atol=1e-4 * scale)
    # Points on the four edges of the extent.
    x0, x1, y0, y1 = t.extent
    s = np.linspace(0.0, 1.0, 37)
    xe = np.concatenate([x0 + s * (x1 - x0), x0 + s * (x1 - x0), np.full(37, x0), np.full(37, x1)])
    ye = np.concatenate([np.full(37, y0), np.full(37, y1), y0 + s * (y1 - y0), y0 + s * (y1 - y0)])
    xe, ye = np.clip(xe, x0, x1), np.clip(ye, y0, y1)
    want = _scipy_interp(t, heights)(np.stack([ye, xe], axis=-1))
    got = np.asarray(height_at(t, jnp.asarray(xe, jnp.float32), jnp.asarray(ye, jnp.float32)))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * scale)


def test_height_at_clamps_outside_to_the_edge_value() -> None:
    t, heights = _random_terrain(4)
    x0, x1, y0, y1 = t.extent
    rng = np.random.default_rng(7)
    x = rng.uniform(x0 - 3 * (x1 - x0), x1 + 3 * (x1 - x0), 1000)
    y = rng.uniform(y0 - 3 * (y1 - y0), y1 + 3 * (y1 - y0), 1000)
    want = _scipy_interp(t, heights)(np.stack([np.clip(y, y0, y1), np.clip(x, x0, x1)], -1))
    got = np.asarray(height_at(t, jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32)))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * float(np.abs(heights).max()))
    # Far beyond each corner: exactly that corner's height.
    corners = [
        (x0 - 1e3, y0 - 1e3, heights[0, 0]),
        (x1 + 1e3, y0 - 1e3, heights[0, -1]),
        (x0 - 1e3, y1 + 1e3, heights[-1, 0]),
        (x1 + 1e3, y1 + 1e3, heights[-1, -1]),
    ]
    for cx, cy, h in corners:
        assert float(height_at(t, jnp.float32(cx), jnp.float32(cy))) == pytest.approx(h)


def test_terrain_is_a_pytree_jit() -> None:
    t, _ = _random_terrain(5)
    assert len(jax.tree_util.tree_leaves(t)) == 4
    h = np.asarray(t.heights)
    assert np.asarray(t.height_range).tolist() == [h.min(), h.max()]
    x = jnp.linspace(-100.0, 100.0, 11)
    y = jnp.linspace(-80.0, 90.0, 11)
    np.testing.assert_allclose(jax.jit(height_at)(t, x, y), height_at(t, x, y), rtol=1e-6)


def test_terrain_batch_vmap() -> None:
    t1, _ = _random_terrain(6)
    t2, _ = _random_terrain(7)  # same shape, different heights, spacing and origin
    batch = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), t1, t2)
    assert isinstance(batch, Terrain) and batch.heights.shape == (2, 7, 9)
    rng = np.random.default_rng(8)
    x = jnp.asarray(rng.uniform(-60, 60, 50), jnp.float32)
    y = jnp.asarray(rng.uniform(-60, 90, 50), jnp.float32)
    out = jax.jit(jax.vmap(height_at, in_axes=(0, None, None)))(batch, x, y)
    assert out.shape == (2, 50)
    np.testing.assert_allclose(out[0], height_at(t1, x, y), rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(out[1], height_at(t2, x, y), rtol=1e-6, atol=1e-5)


# ------------------------------------------------------------------------------ bad heights


def test_heights_1d_rejected() -> None:
    with pytest.raises(ValueError, match=re.escape("(5,)")):
        Terrain.from_array(np.zeros(5))


def test_heights_3d_rejected() -> None:
    with pytest.raises(ValueError, match=re.escape("(2, 3, 4)")):
        Terrain.from_array(np.zeros((2, 3, 4)))


def test_heights_1x5_rejected() -> None:
    with pytest.raises(ValueError, match=re.escape("(1, 5)")):
        Terrain.from_array(np.zeros((1, 5)))


def test_heights_nan_rejected() -> None:
    h = np.zeros((4, 4))
    h[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"iy=2, ix=1\] = nan"):
        Terrain.from_array(h)


def test_heights_inf_rejected() -> None:
    h = np.zeros((4, 4))
    h[0, 3] = -np.inf
    with pytest.raises(ValueError, match=r"iy=0, ix=3\] = -inf"):
        Terrain.from_array(h)


def test_spacing_zero_rejected() -> None:
    with pytest.raises(ValueError, match=r"spacing .* got 0"):
        Terrain.from_array(np.zeros((3, 3)), spacing=0.0)


def test_spacing_negative_rejected() -> None:
    with pytest.raises(ValueError, match=re.escape("got (1.0, -2.5)")):
        Terrain.from_array(np.zeros((3, 3)), spacing=(1.0, -2.5))


# ------------------------------------------------------------------------------ generators


@pytest.mark.parametrize(
    "make",
    [
        lambda seed: hill(size=40, iterations=30, seed=seed),
        lambda seed: midpoint(64, seed=seed),
        lambda seed: midpoint(65, seed=seed),
    ],
    ids=["hill", "midpoint-wrap", "midpoint-clamped"],
)
def test_generators_reproducible(make) -> None:
    a, b, c = _h(make(11)), _h(make(11)), _h(make(12))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("height_range", [255.0, 1.0, 1234.5])
def test_generator_shapes_and_exact_range(height_range: float) -> None:
    hr = np.float32(height_range)
    for t, n in [
        (hill(size=128, height_range=height_range), 128),
        (midpoint(128, height_range=height_range), 128),
        (midpoint(129, height_range=height_range), 129),
    ]:
        h = _h(t)
        assert h.shape == (n, n) and h.dtype == np.float32
        assert h.min() == 0.0 and h.max() == hr
        assert np.asarray(t.origin).tolist() == [0.0, 0.0]


def test_generator_spacing() -> None:
    t = midpoint(33, spacing=2.5)
    assert t.extent == (0.0, 80.0, 0.0, 80.0)
    t = hill(size=16, iterations=5, spacing=(1.0, 3.0))
    assert t.extent == (0.0, 15.0, 0.0, 45.0)


def test_hill_single_hill_is_a_normalised_paraboloid_cap() -> None:
    size, r = 40, 7.0
    # A seed whose only hill lies well inside the grid (the centre is drawn internally).
    for seed in range(200):
        h = _h(hill(size=size, iterations=1, min_radius=r, max_radius=r, seed=seed))
        iy, ix = np.unravel_index(np.argmax(h), h.shape)
        if r + 1 <= ix <= size - r - 2 and r + 1 <= iy <= size - r - 2:
            break
    else:
        pytest.fail("no seed in range(200) put the hill inside the grid")
    assert h.min() == 0.0 and h.max() == 255.0
    # On the cap, h = k * (r^2 - (x - cx)^2 - (y - cy)^2): fit k, cx, cy by least squares.
    yy, xx = np.nonzero(h > 0)
    a = np.stack([-(xx**2 + yy**2), xx, yy, np.ones_like(xx)], axis=1).astype(np.float64)
    coef, *_ = np.linalg.lstsq(a, h[yy, xx].astype(np.float64), rcond=None)
    k, cx, cy = coef[0], coef[1] / (2 * coef[0]), coef[2] / (2 * coef[0])
    r2 = coef[3] / k + cx**2 + cy**2
    assert r2 == pytest.approx(r * r, rel=1e-4)
    cap = k * (r * r - (np.arange(size)[None, :] - cx) ** 2 - (np.arange(size)[:, None] - cy) ** 2)
    np.testing.assert_allclose(h, np.maximum(cap, 0.0), atol=1e-3)
    # The maximum is the grid point nearest the centre, and equals 255 there.
    assert (ix, iy) == (round(cx), round(cy))
    assert k * (r * r - (ix - cx) ** 2 - (iy - cy) ** 2) == pytest.approx(255.0, rel=1e-5)


def test_hill_flattening_is_a_power_of_the_normalised_map() -> None:
    base = _h(hill(size=48, iterations=40, seed=3)).astype(np.float64) / 255.0
    flat = _h(hill(size=48, iterations=40, seed=3, flattening=3.0)).astype(np.float64)
    np.testing.assert_allclose(flat, 255.0 * base**3, atol=2e-3)


def _ref_midpoint_wrap(size: int, persistence: float, seed: int) -> np.ndarray:
    """jME2's MidPointHeightMap loops (indices modulo size), with our random-draw order."""
    rng = np.random.default_rng(seed)
    h = np.zeros((size, size))
    r = size / 4.0
    h[0, 0] = rng.uniform(-r, r)
    s = size
    while s >= 2:
        hs, m = s // 2, size // s
        sq = rng.uniform(-r, r, (m, m))
        ey = rng.uniform(-r, r, (m, m))
        ex = rng.uniform(-r, r, (m, m))
        for a in range(m):
            for b in range(m):
                i, j, ni, nj = a * s, b * s, (a * s + s) % size, (b * s + s) % size
                h[i + hs, j + hs] = (h[i, j] + h[ni, j] + h[i, nj] + h[ni, nj]) / 4 + sq[a, b]
        for a in range(m):
            for b in range(m):
                i, j, ni, nj = a * s, b * s, (a * s + s) % size, (b * s + s) % size
                pi, pj = (i - hs) % size, (j - hs) % size
                centre = h[i + hs, j + hs]
                h[i + hs, j] = (h[i, j] + h[ni, j] + h[i + hs, pj] + centre) / 4 + ey[a, b]
                h[i, j + hs] = (h[i, j] + h[i, nj] + h[pi, j + hs] + centre) / 4 + ex[a, b]
        s, r = hs, r * persistence
    return h


def _ref_midpoint_clamped(size: int, persistence: float, seed: int) -> np.ndarray:
    """jME3's MidpointDisplacementHeightMap (no wrap), with our random-draw order."""
    rng = np.random.default_rng(seed)
    h = np.zeros((size, size))
    c = rng.random((2, 2))
    h[0, 0], h[0, -1], h[-1, 0], h[-1, -1] = c[0, 0], c[0, 1], c[1, 0], c[1, 1]
    r, s = 1.0, size - 1
    while s >= 2:
        hs, m = s // 2, (size - 1) // s
        sq = rng.uniform(-r, r, (m, m))
        ey = rng.uniform(-r, r, (m, m + 1))
        ex = rng.uniform(-r, r, (m + 1, m))
        for a in range(m):
            for b in range(m):
                i, j = a * s, b * s
                h[i + hs, j + hs] = (h[i, j] + h[i + s, j] + h[i, j + s] + h[i + s, j + s]) / 4
                h[i + hs, j + hs] += sq[a, b]

        def diamond(i: int, j: int, hs: int) -> float:
            nb = [(i - hs, j), (i + hs, j), (i, j - hs), (i, j + hs)]
            vals = [h[p, q] for p, q in nb if 0 <= p < size and 0 <= q < size]
            return sum(vals) / len(vals)

        for a in range(m):
            for b in range(m + 1):
                h[a * s + hs, b * s] = diamond(a * s + hs, b * s, hs) + ey[a, b]
        for a in range(m + 1):
            for b in range(m):
                h[a * s, b * s + hs] = diamond(a * s, b * s + hs, hs) + ex[a, b]
        s, r = hs, r * persistence
    return h


def _norm255(h: np.ndarray) -> np.ndarray:
    return 255.0 * (h - h.min()) / (h.max() - h.min())


@pytest.mark.parametrize("roughness", [1.0, 0.6])
def test_midpoint_wrap_matches_loop_reference(roughness: float) -> None:
    got = _h(midpoint(32, roughness=roughness, seed=5))
    want = _norm255(_ref_midpoint_wrap(32, 2.0**-roughness, 5))
    np.testing.assert_allclose(got, want, atol=1e-3)


@pytest.mark.parametrize("roughness", [1.0, 0.6])
def test_midpoint_clamped_matches_loop_reference(roughness: float) -> None:
    got = _h(midpoint(33, roughness=roughness, seed=5))
    want = _norm255(_ref_midpoint_clamped(33, 2.0**-roughness, 5))
    np.testing.assert_allclose(got, want, atol=1e-3)


def test_midpoint_wrap_is_seamless() -> None:
    # Power-of-two sizes wrap: the last column/row neighbours the first, so the map tiles
    # without a seam: the step across the seam is like any other neighbour step.
    for seed in range(3):
        h = _h(midpoint(128, seed=seed)).astype(np.float64)
        for axis in (0, 1):
            interior = np.abs(np.diff(h, axis=axis)).mean()
            seam = np.abs(np.take(h, 0, axis=axis) - np.take(h, -1, axis=axis)).mean()
            assert seam < 1.5 * interior
    # The non-wrapping 2^N + 1 form has no such property (its opposite edges are unrelated).
    h = _h(midpoint(129, seed=0)).astype(np.float64)
    assert np.abs(h[:, 0] - h[:, -1]).mean() > 5 * np.abs(np.diff(h, axis=1)).mean()


def test_midpoint_roughness_smooths() -> None:
    def bumpiness(t: Terrain) -> float:
        return float(np.abs(np.diff(_h(t), axis=1)).mean())

    assert bumpiness(midpoint(128, roughness=2.0, seed=1)) < bumpiness(midpoint(128, seed=1))


@pytest.mark.parametrize("size", [100, 130, 1, 0])
def test_midpoint_bad_size(size: int) -> None:
    with pytest.raises(ValueError, match=rf"size.*\b{size}\b"):
        midpoint(size)


@pytest.mark.parametrize(
    ("func", "kwargs", "match"),
    [
        (hill, {"size": 1}, r"size must be >= 2, got 1"),
        (hill, {"size": 12.5}, r"size must be an integer, got 12.5"),
        (hill, {"iterations": 0}, r"iterations must be >= 1, got 0"),
        (hill, {"min_radius": 0.0}, r"min_radius .* got 0.0"),
        (hill, {"min_radius": -2.0}, r"min_radius .* got -2.0"),
        (hill, {"min_radius": 9.0, "max_radius": 4.0}, r"min_radius=9.0 > max_radius=4.0"),
        (hill, {"seed": -1}, r"seed .* got -1"),
        (hill, {"height_range": 0.0}, r"height_range .* got 0.0"),
        (hill, {"flattening": -1.0}, r"flattening .* got -1.0"),
        (hill, {"spacing": 0.0}, r"spacing .* got 0.0"),
        (hill, {"spacing": (1.0, -3.0)}, r"spacing dy .* got -3.0"),
        (midpoint, {"roughness": 0.0}, r"roughness .* got 0.0"),
        (midpoint, {"roughness": -1.0}, r"roughness .* got -1.0"),
        (midpoint, {"height_range": -5.0}, r"height_range .* got -5.0"),
        (midpoint, {"spacing": -1.0}, r"spacing .* got -1.0"),
        (midpoint, {"seed": 1.5}, r"seed .* got 1.5"),
    ],
)
def test_generator_bad_arguments(func, kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        func(**kwargs)


def test_generator_validates_before_computing(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*_a, **_k):
        raise AssertionError("computed before validating")

    monkeypatch.setattr(generators, "_diamond_square_wrap", boom)
    with pytest.raises(ValueError, match="roughness"):
        midpoint(128, roughness=0.0)


# ------------------------------------------------------------------------------ loaders


def test_load_npy(tmp_path: Path) -> None:
    h = np.random.default_rng(0).uniform(0, 100, (5, 8))
    np.save(tmp_path / "t.npy", h)
    t = load(tmp_path / "t.npy")
    np.testing.assert_allclose(_h(t), h, rtol=1e-6)  # row order kept
    assert np.asarray(t.spacing).tolist() == [1.0, 1.0]
    assert np.asarray(t.origin).tolist() == [0.0, 0.0]
    t = load(str(tmp_path / "t.npy"), spacing=(2.0, 3.0), height_scale=0.5)
    np.testing.assert_allclose(_h(t), 0.5 * h, rtol=1e-6)
    assert np.asarray(t.spacing).tolist() == [2.0, 3.0]


def test_load_npz_known_name_and_metadata(tmp_path: Path) -> None:
    h = np.arange(20.0).reshape(4, 5)
    f = tmp_path / "t.npz"
    np.savez(f, other=np.ones((3, 3)), heights=h, dx=10.0, dy=20.0, xmin=100.0, ymin=-50.0)
    t = load(f)
    np.testing.assert_array_equal(_h(t), h)  # no flip without bounds pairs
    assert np.asarray(t.spacing).tolist() == [10.0, 20.0]
    assert np.asarray(t.origin).tolist() == [100.0, -50.0]
    t = load(f, key="other", spacing=2.0)
    assert t.shape == (3, 3) and np.asarray(t.spacing).tolist() == [2.0, 2.0]


def test_load_npz_bounds_north_first_is_flipped(tmp_path: Path) -> None:
    # Cell edges as bounds, ymin > ymax: row 0 is the northern row (jacksboro's layout).
    h = np.arange(12.0).reshape(3, 4)
    f = tmp_path / "t.npz"
    np.savez(f, elevation=h, dx=10.0, dy=5.0, xmin=1000.0, xmax=1040.0, ymin=2015.0, ymax=2000.0)
    t = load(f)
    np.testing.assert_array_equal(_h(t), h[::-1])
    assert np.asarray(t.spacing).tolist() == [10.0, 5.0]
    assert np.asarray(t.origin).tolist() == [1005.0, 2002.5]  # centre of the SW cell


def test_load_npz_coordinate_vectors(tmp_path: Path) -> None:
    h = np.arange(12.0).reshape(3, 4)
    f = tmp_path / "t.npz"
    np.savez(f, z=h, x=np.array([0.0, 2.0, 4.0, 6.0]), y=np.array([30.0, 20.0, 10.0]))
    t = load(f)
    np.testing.assert_array_equal(_h(t), h[::-1])  # decreasing y: flipped
    assert np.asarray(t.spacing).tolist() == [2.0, 10.0]
    assert np.asarray(t.origin).tolist() == [0.0, 10.0]


def test_load_png_grey_via_imsave(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    img = np.random.default_rng(1).integers(0, 256, (6, 9)).astype(np.uint8)
    f = tmp_path / "t.png"
    plt.imsave(f, img, cmap="gray", vmin=0, vmax=255)  # RGBA with equal R, G, B
    t = load(f)
    assert t.shape == (6, 9)
    # Row 0 of the image is the top (north): it becomes the last row (largest y).
    np.testing.assert_allclose(_h(t), img[::-1].astype(np.float64), atol=1.0)


def test_load_png_exact_levels_and_rgb_luminance(tmp_path: Path) -> None:
    from PIL import Image

    img = np.random.default_rng(2).integers(0, 256, (5, 7)).astype(np.uint8)
    Image.fromarray(img, mode="L").save(tmp_path / "g.png")
    t = load(tmp_path / "g.png", height_scale=0.5, spacing=30.0)
    np.testing.assert_array_equal(_h(t), 0.5 * img[::-1].astype(np.float32))
    assert np.asarray(t.spacing).tolist() == [30.0, 30.0]
    rgb = np.random.default_rng(3).integers(0, 256, (5, 7, 3)).astype(np.uint8)
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.bmp")
    lum = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    np.testing.assert_allclose(_h(load(tmp_path / "c.bmp")), lum[::-1], atol=1e-3)


def _write_raster(path: Path, data: np.ndarray, transform=None, crs=None, nodata=None,
                  driver: str = "GTiff") -> None:
    import rasterio

    with rasterio.open(path, "w", driver=driver, height=data.shape[0], width=data.shape[1],
                       count=1, dtype=data.dtype, transform=transform, crs=crs,
                       nodata=nodata) as ds:
        ds.write(data, 1)


def test_load_utm_geotiff_local_frame_and_lonlat(tmp_path: Path) -> None:
    from pyproj import Transformer
    from rasterio.transform import from_origin

    from jaxpath.terrain import read

    ny, nx, sx, sy, e0, n0 = 5, 7, 30.0, 20.0, 620_000.0, 4_069_980.0
    data = np.random.default_rng(4).uniform(100, 200, (ny, nx)).astype(np.float32)
    f = tmp_path / "dem.tif"
    _write_raster(f, data, from_origin(e0, n0, sx, sy), "EPSG:32614")  # north-west corner
    dem = read(f)
    t, g = dem.terrain, dem.georef
    assert np.asarray(t.spacing).tolist() == [sx, sy]
    assert np.asarray(t.origin).tolist() == [0.0, 0.0]  # a small local origin, not 4e6 m
    np.testing.assert_array_equal(_h(t), data[::-1])  # north-up raster -> y-up rows
    assert g.name == "WGS 84 / UTM zone 14N (EPSG:32614)"
    # Frame (0, 0) is the south-west cell's centre; pyproj gives its lon/lat independently.
    utm = Transformer.from_crs("EPSG:32614", "EPSG:4326", always_xy=True)
    r, c = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    east, north = e0 + (c + 0.5) * sx, n0 - (r + 0.5) * sy
    lon, lat = utm.transform(east, north)
    x, y = g.from_lonlat(lon, lat)
    np.testing.assert_allclose(x, c * sx, atol=1e-6)
    np.testing.assert_allclose(y, (ny - 1 - r) * sy, atol=1e-6)
    back = g.to_lonlat(x, y)
    np.testing.assert_allclose(back, (lon, lat), atol=1e-9)
    got = height_at(t, jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32))
    np.testing.assert_allclose(np.asarray(got), data, rtol=1e-5)


def test_load_geographic_geotiff_metric_cells(tmp_path: Path) -> None:
    from pyproj import Geod
    from rasterio.transform import from_origin

    from jaxpath.terrain import read

    data = np.arange(12, dtype=np.float32).reshape(3, 4)
    f = tmp_path / "geo.tif"
    _write_raster(f, data, from_origin(10.0, 45.0015, 0.001, 0.001), "EPSG:4326")
    dem = read(f)
    lat_c = 45.0015 - 0.0015  # centre of the three rows' centres
    geod = Geod(ellps="WGS84")  # cell sizes at the centre: geodesic lengths of one cell
    dx = geod.inv(10.0, lat_c, 10.001, lat_c)[2]
    dy = geod.inv(10.0, lat_c - 0.0005, 10.0, lat_c + 0.0005)[2]
    np.testing.assert_allclose(np.asarray(dem.terrain.spacing), [dx, dy], rtol=1e-6)
    assert np.asarray(dem.terrain.origin).tolist() == [0.0, 0.0]
    np.testing.assert_allclose(dem.georef.to_lonlat(0.0, 0.0), (10.0005, 44.999), atol=1e-12)
    np.testing.assert_allclose(dem.georef.to_lonlat(3 * dx, 2 * dy), (10.0035, 45.001),
                               atol=1e-9)
    plain = read(f, geographic=False)
    assert plain.georef is None
    np.testing.assert_allclose(np.asarray(plain.terrain.spacing), [0.001, 0.001], rtol=1e-6)


def test_load_feet_crs_is_planned_in_metres(tmp_path: Path) -> None:
    from rasterio.transform import from_origin

    from jaxpath.terrain import read

    data = np.ones((4, 4), np.float32)
    f = tmp_path / "ft.tif"
    # NAD83 / Tennessee (ftUS): 100 US survey feet cells.
    _write_raster(f, data, from_origin(2_000_000.0, 600_000.0, 100.0, 100.0), "EPSG:2274")
    dem = read(f)
    np.testing.assert_allclose(np.asarray(dem.terrain.spacing), 100 * 1200 / 3937, rtol=1e-6)
    np.testing.assert_allclose(dem.georef.to_crs(100 * 1200 / 3937, 0.0),
                               (2_000_150.0, 600_000.0 - 350.0), rtol=1e-12)


def test_load_srtm_hgt_tile(tmp_path: Path) -> None:
    from jaxpath.terrain import read

    # An SRTM3 tile: 1201 x 1201 big-endian int16, north row first; the outer cells' centres
    # lie on the tile's integer-degree edges (the SRTM convention); -32768 is a void.
    rng = np.random.default_rng(0)
    data = rng.integers(200, 900, (1201, 1201)).astype(">i2")
    data[600, 600] = -32768
    f = tmp_path / "N36W084.hgt"
    data.tofile(f)
    with pytest.warns(UserWarning, match="1 nodata/NaN cells treated as obstacles"):
        dem = read(f)
    t, g = dem.terrain, dem.georef
    assert t.shape == (1201, 1201)
    np.testing.assert_allclose(g.to_lonlat(0.0, 0.0), (-84.0, 36.0), atol=1e-9)
    x1, y1 = (float(v) * 1200 for v in np.asarray(t.spacing, np.float64))
    np.testing.assert_allclose(g.to_lonlat(x1, y1), (-83.0, 37.0), atol=1e-5)  # float32 cells
    h = _h(t)
    expect = data.astype(np.float64)[::-1]
    void = expect == -32768
    assert h[void].tolist() == [expect[~void].max()]
    np.testing.assert_array_equal(h[~void], expect[~void])


def test_load_raster_nodata_are_obstacles(tmp_path: Path) -> None:
    from rasterio.transform import from_origin

    data = np.array([[5.0, -9999.0, 7.0], [3.0, 4.0, np.nan]], dtype=np.float32)
    f = tmp_path / "nd.tif"
    _write_raster(f, data, from_origin(0.0, 2.0, 1.0, 1.0), nodata=-9999)
    with pytest.warns(UserWarning, match="2 nodata/NaN cells treated as obstacles.* 7.0"):
        t = load(f)
    np.testing.assert_array_equal(_h(t), [[3.0, 4.0, 7.0], [5.0, 7.0, 7.0]])


def test_georeferenced_spacing_cannot_be_overridden(tmp_path: Path) -> None:
    from rasterio.transform import from_origin

    f = tmp_path / "utm.tif"
    _write_raster(f, np.ones((3, 3), np.float32), from_origin(5e5, 4e6, 30, 30), "EPSG:32614")
    with pytest.raises(ValueError, match=r"spacing=10.0 cannot override.*UTM zone 14N"):
        load(f, spacing=10.0)


def test_heights_below_zero_are_sea_floored_at_zero_by_default(tmp_path: Path) -> None:
    h = np.array([[-40.0, -5.0, 0.0], [10.0, 25.0, -1.0]])
    np.save(tmp_path / "bathy.npy", h)
    with pytest.warns(UserWarning, match=r"3 cells below 0 \(down to -40\): taken as sea"):
        t = load(tmp_path / "bathy.npy")
    np.testing.assert_array_equal(_h(t), np.maximum(h, 0.0))
    kept = load(tmp_path / "bathy.npy", sea_floor=False)
    np.testing.assert_array_equal(_h(kept), h)
    import warnings as _w

    with _w.catch_warnings():
        _w.simplefilter("error")  # explicit: no warning
        np.testing.assert_array_equal(_h(load(tmp_path / "bathy.npy", sea_floor=True,
                                              spacing=1.0)),
                                      np.maximum(h, 0.0))
        np.save(tmp_path / "land.npy", np.abs(h))  # no height below 0: untouched, no warning
        np.testing.assert_array_equal(_h(load(tmp_path / "land.npy", spacing=1.0)), np.abs(h))
    with pytest.raises(ValueError, match="sea_floor must be None, True or False"):
        load(tmp_path / "bathy.npy", sea_floor="yes")


def test_topobathy_plans_above_the_sea_surface():
    from matplotlib.cbook import get_sample_data

    with pytest.warns(UserWarning, match="taken as sea"):
        t = load(get_sample_data("topobathy.npz", asfileobj=False))
    assert float(np.asarray(t.heights).min()) == 0.0


def test_load_tiff_without_geotags_warns_of_its_spacing(tmp_path: Path) -> None:
    data = np.arange(6, dtype=np.uint16).reshape(2, 3)
    _write_raster(tmp_path / "plain.tif", data)
    with pytest.warns(UserWarning, match="no georeference and no spacing given: cell spacing 1"):
        t = load(tmp_path / "plain.tif")
    np.testing.assert_array_equal(_h(t), data[::-1])
    assert np.asarray(t.spacing).tolist() == [1.0, 1.0]
    assert np.asarray(t.origin).tolist() == [0.0, 0.0]
    import warnings as _w

    with _w.catch_warnings():
        _w.simplefilter("error")  # spacing given: no warning
        t = load(tmp_path / "plain.tif", spacing=25.0)
    assert np.asarray(t.spacing).tolist() == [25.0, 25.0]


def test_load_matplotlib_jacksboro_dem() -> None:
    from matplotlib.cbook import get_sample_data

    f = get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)
    from pyproj import Geod

    from jaxpath.terrain import read

    dem = read(f)
    t = dem.terrain
    h = _h(t)
    assert t.shape == (344, 403) and np.all(np.isfinite(h))
    # dx = dy = 1/1200 deg (3 arc-seconds); metres at the centre latitude (geodesics).
    lat_c = 36.446666 + 343 / 2400
    geod = Geod(ellps="WGS84")
    dx = geod.inv(-84.0, lat_c, -84.0 + 1 / 1200, lat_c)[2]
    dy = geod.inv(-84.0, lat_c - 1 / 2400, -84.0, lat_c + 1 / 2400)[2]
    np.testing.assert_allclose(np.asarray(t.spacing), [dx, dy], rtol=1e-5)
    # The gallery example's bounds: the south-west cell centre.
    np.testing.assert_allclose(dem.georef.to_lonlat(0, 0), (-84.413333, 36.446667), atol=1e-6)
    with np.load(f) as dem:
        np.testing.assert_array_equal(h, dem["elevation"][::-1])  # northern row first -> flip


def test_load_matplotlib_topobathy() -> None:
    from matplotlib.cbook import get_sample_data

    f = get_sample_data("topobathy.npz", asfileobj=False)
    t = load(f, sea_floor=False)  # the sea bed as stored
    h = _h(t)
    assert t.shape == (91, 120) and np.all(np.isfinite(h))
    # 1/30 deg of longitude and ~0.0219 deg of latitude at 49 N: ~2.43 km square cells,
    # the geodesic lengths at the centre latitude.
    from pyproj import Geod

    with np.load(f) as dem:
        lat = np.asarray(dem["latitude"], np.float64)
    lat_c, dlat = 0.5 * (lat[0] + lat[-1]), (lat[-1] - lat[0]) / (lat.size - 1)
    geod = Geod(ellps="WGS84")
    dx = geod.inv(0.0, lat_c, 1 / 30, lat_c)[2]
    dy = geod.inv(0.0, lat_c - dlat / 2, 0.0, lat_c + dlat / 2)[2]
    np.testing.assert_allclose(np.asarray(t.spacing), [dx, dy], rtol=1e-5)
    with np.load(f) as dem:
        np.testing.assert_array_equal(h, dem["topo"])  # latitudes increase: no flip


# ------------------------------------------------------------------------------ bad files


def test_load_missing_file(tmp_path: Path) -> None:
    f = tmp_path / "nope.npy"
    with pytest.raises(FileNotFoundError, match=re.escape(str(f))):
        load(f)


def test_load_text_renamed_npy(tmp_path: Path) -> None:
    f = tmp_path / "fake.npy"
    f.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(ValueError, match=re.escape(str(f)) + ".*not a readable .npy"):
        load(f)


def test_load_npy_not_2d(tmp_path: Path) -> None:
    f = tmp_path / "v.npy"
    np.save(f, np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match=re.escape(str(f)) + r".*2-D.*\(2, 3, 4\)"):
        load(f)


def test_load_npz_without_2d_array(tmp_path: Path) -> None:
    f = tmp_path / "flat.npz"
    np.savez(f, a=np.zeros(5), b=np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match=re.escape(str(f)) + ".*no 2-D real array"):
        load(f)


def test_load_npz_ambiguous_or_missing_key(tmp_path: Path) -> None:
    f = tmp_path / "two.npz"
    np.savez(f, a=np.zeros((2, 2)), b=np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"several 2-D arrays \(a, b\).*key="):
        load(f)
    with pytest.raises(ValueError, match="no array named 'c'"):
        load(f, key="c")


def test_load_unknown_extension(tmp_path: Path) -> None:
    f = tmp_path / "terrain.xyz"
    f.write_text("0 0 0\n")
    with pytest.raises(ValueError, match=re.escape(str(f)) + r".*unknown .*'\.xyz'"):
        load(f)


def test_load_corrupt_image_and_tiff(tmp_path: Path) -> None:
    for name in ("bad.png", "bad.tif"):
        f = tmp_path / name
        f.write_bytes(b"definitely not an image")
        with pytest.raises(ValueError, match=re.escape(str(f)) + ".*not a readable"):
            load(f)


def test_load_npz_nan_names_path(tmp_path: Path) -> None:
    f = tmp_path / "nan.npz"
    h = np.zeros((3, 3))
    h[1, 1] = np.nan
    np.savez(f, dem=h)
    with pytest.raises(ValueError, match=re.escape(str(f)) + r".*finite.*= nan"):
        load(f)


def test_load_bad_spacing_and_height_scale(tmp_path: Path) -> None:
    f = tmp_path / "t.npy"
    np.save(f, np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"spacing .* got -1\.0"):
        load(f, spacing=-1.0)
    with pytest.raises(ValueError, match=r"height_scale .* got 0"):
        load(f, height_scale=0)
    with pytest.raises(ValueError, match="key='x' only applies to .npz"):
        load(f, key="x")


def test_crop_keeps_the_heights_and_the_frame() -> None:
    t, _ = _random_terrain(7)
    x0, x1, y0, y1 = t.extent
    box = (x0 + 0.3 * (x1 - x0), x0 + 0.6 * (x1 - x0), y0 + 0.2 * (y1 - y0), y0 + 0.5 * (y1 - y0))
    c = t.crop(*box)
    cx0, cx1, cy0, cy1 = c.extent
    assert cx0 <= box[0] and cx1 >= box[1] and cy0 <= box[2] and cy1 >= box[3]
    assert c.shape[0] < t.shape[0] and c.shape[1] < t.shape[1]
    rng = np.random.default_rng(1)
    x, y = rng.uniform(box[0], box[1], 500), rng.uniform(box[2], box[3], 500)
    np.testing.assert_allclose(c.height(x, y), t.height(x, y), rtol=1e-5, atol=1e-4)
    h = np.asarray(c.heights)
    assert np.asarray(c.height_range).tolist() == [h.min(), h.max()]
    with pytest.raises(ValueError, match="crop box"):
        t.crop(5.0, 1.0, 0.0, 1.0)
