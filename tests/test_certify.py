"""The clearance certificate (jaxpath.certify) against independent references: scipy's
BSpline derivative and RegularGridInterpolator on fine samples, and hand-made terrains (a
spike narrower than the GA's sample spacing, a step) where a fixed 100-sample check is
fooled."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline, RegularGridInterpolator

import jaxpath
from jaxpath import spline
from jaxpath.certify import TOLERANCE_BAND, certify, slope_bound, speed_bounds

N_MAX = 8


def _padded(paths: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    pts = np.zeros((len(paths), N_MAX, 3), np.float32)
    for i, p in enumerate(paths):
        pts[i, : len(p)] = p
        pts[i, len(p):] = p[-1]
    return pts, np.array([len(p) for p in paths], np.int32)


def _reference_clearance(heights, spacing, path, samples=200_001):
    """Height above the bilinear ground along the scipy B-spline, on a very fine grid."""
    n = len(path)
    c = BSpline(spline.knots(n), np.asarray(path, np.float64), spline.DEGREE)(
        np.linspace(0.0, 1.0, samples))
    ny, nx = heights.shape
    ground = RegularGridInterpolator((np.arange(ny) * spacing[1], np.arange(nx) * spacing[0]),
                                     heights, method="linear")
    xy = np.clip(c[:, [1, 0]], 0.0, [(ny - 1) * spacing[1], (nx - 1) * spacing[0]])
    return c[:, 2] - ground(xy)


def _random_case(seed: int):
    rng = np.random.default_rng(seed)
    heights = rng.uniform(0.0, 20.0, (12, 15))
    spacing = (3.0, 2.0)
    paths = []
    for _ in range(6):
        n = int(rng.integers(4, N_MAX + 1))
        p = np.column_stack([rng.uniform(0, 14 * spacing[0], n), rng.uniform(0, 11 * spacing[1], n),
                             rng.uniform(15.0, 40.0, n)])
        paths.append(p)
    return heights, spacing, paths


def test_slope_bound_bounds_the_bilinear_gradient():
    heights, spacing, _ = _random_case(0)
    ny, nx = heights.shape
    f = RegularGridInterpolator((np.arange(ny) * spacing[1], np.arange(nx) * spacing[0]),
                                heights, method="linear")
    y, x = np.meshgrid(np.linspace(0, (ny - 1) * spacing[1], 400),
                       np.linspace(0, (nx - 1) * spacing[0], 400), indexing="ij")
    e = 1e-4
    gx = (f(np.stack([y, x + e], -1)[:, :-1]) - f(np.stack([y, x], -1)[:, :-1])) / e
    gy = (f(np.stack([y + e, x], -1)[:-1]) - f(np.stack([y, x], -1)[:-1])) / e
    observed = max(np.abs(gx).max(), np.abs(gy).max())
    bound = slope_bound(heights, spacing)
    assert bound >= observed - 1e-6
    assert bound <= np.sqrt(2.0) * np.hypot(np.abs(gx).max(), np.abs(gy).max()) + 1e-6


def test_speed_bounds_bound_the_scipy_derivative():
    _, _, paths = _random_case(1)
    pts, counts = _padded(paths)
    bounds = speed_bounds(pts, counts)
    u = np.linspace(0.0, 1.0, 20_001)
    for p, (bxy, bz) in zip(paths, bounds, strict=True):
        d = BSpline(spline.knots(len(p)), p, spline.DEGREE).derivative()(u)
        assert np.hypot(d[:, 0], d[:, 1]).max() <= bxy * (1 + 1e-5)
        assert np.abs(d[:, 2]).max() <= bz * (1 + 1e-5)
        # The derivative at the source is the first derivative control point: tight there.
        assert np.hypot(*d[0, :2]) == pytest.approx(np.hypot(*(
            3 * (p[1, :2] - p[0, :2]) * (len(p) - 3))), rel=1e-6)


@pytest.mark.parametrize("seed", [2, 3])
def test_the_certificate_bounds_the_clearance_between_samples(seed):
    heights, spacing, paths = _random_case(seed)
    t = jaxpath.Terrain.from_array(heights, spacing)
    pts, counts = _padded(paths)
    cert = certify(t, pts, counts, d_min=2.0, d_max=30.0,
                   samples=400)
    for i in range(len(paths)):
        ref = _reference_clearance(heights, spacing, pts[i, : counts[i]].astype(np.float64))
        # The sampled range lies inside the true one, and the bound reaches past the truth.
        assert cert.clearance_min[i] >= ref.min() - 1e-3
        assert cert.clearance_max[i] <= ref.max() + 1e-3
        assert ref.min() >= cert.clearance_min[i] - cert.bound[i] - 1e-3
        assert ref.max() <= cert.clearance_max[i] + cert.bound[i] + 1e-3
    # More samples, a smaller bound (it falls as 1 / (samples - 1)).
    fine = certify(t, pts, counts, d_min=2.0, d_max=30.0,
                   samples=4000)
    np.testing.assert_allclose(fine.bound, cert.bound * 399 / 3999, rtol=1e-9)


def _low_path(x_end: float, y: float, z: float) -> np.ndarray:
    return np.array([[0.0, y, z], [x_end / 3, y, z], [2 * x_end / 3, y, z], [x_end, y, z]])


def test_a_spike_between_the_samples_is_caught():
    # Flat ground, a straight path 3 above it (band 1..10), and a one-cell spike 2.6 high
    # between two of the cost's 100 samples: the fixed check passes, the certificate does not.
    h = np.zeros((41, 121), np.float32)
    path = _low_path(120.0, 20.0, 3.0)
    cs = jaxpath.CostSettings(d_min=1.0, d_max=10.0, samples=100, min_points=4, max_points=4)
    sx = np.asarray(jaxpath.sample_curve(path[None], np.array([4]), cs))[0, :, 0]
    # The grid column farthest from every sample (at least 0.4 cells from the nearest).
    cols = np.arange(1, 120)
    gaps = np.abs(cols[:, None] - sx[None, :]).min(axis=1)
    spike = int(cols[np.argmax(gaps)])
    assert gaps.max() >= 0.4
    h[20, spike] = 2.6
    t = jaxpath.Terrain.from_array(h)
    fixed = jaxpath.evaluate(t, path[None], np.array([4]), cs.replace(neighbourhood=0))
    assert float(np.asarray(fixed.term("collision"))[0]) == 0
    z_at_samples = 3.0 - np.asarray(t.height(sx, np.full_like(sx, 20.0)))
    assert (z_at_samples >= 1.0).all()  # every cost sample is in the band
    cert = certify(t, path[None], np.array([4]), d_min=1.0, d_max=10.0)
    assert not cert.certified[0]
    assert cert.clearance_min[0] - cert.bound[0] < 1.0
    assert 0.4 <= cert.clearance_min[0] <= 0.6  # it sampled the spike's top
    assert cert.at_min[0] == pytest.approx(spike, abs=0.5)


def test_a_step_is_caught_and_a_clear_path_is_certified():
    # A cliff 8 high half-way: a path at 12 clears it by 4 (band 1..30): certified; at 9 it
    # clears by 1 - not in the band [2, 30] over the cliff.
    h = np.zeros((21, 61), np.float32)
    h[:, 31:] = 8.0
    t = jaxpath.Terrain.from_array(h)
    paths = [_low_path(60.0, 10.0, 12.0), _low_path(60.0, 10.0, 9.0)]
    pts, counts = _padded(paths)
    cert = certify(t, pts, counts, d_min=2.0, d_max=30.0)
    assert cert.certified.tolist() == [True, False]
    np.testing.assert_allclose(cert.clearance_min, [4.0, 1.0], atol=1e-4)
    assert TOLERANCE_BAND == 0.01  # the default: a hundredth of the band
    assert (cert.bound <= 0.01 * (30.0 - 2.0) + 1e-9).all()


def test_the_planner_reports_safe_only_for_certified_paths():
    t = jaxpath.terrain.hill(size=24, iterations=10, min_radius=3, max_radius=8,
                             height_range=20.0, seed=4)
    src = (1.0, 1.0, float(t.height(1.0, 1.0)) + 8.0)
    dst = (22.0, 22.0, float(t.height(22.0, 22.0)) + 8.0)
    cs = jaxpath.presets.SAFE_COST.replace(d_min=3.0, d_max=15.0, margin=1.0, samples=40,
                                           max_points=10)
    gs = jaxpath.presets.SAFE_GA.replace(population=40, generations=60, offspring_pairs=4)
    r = jaxpath.run(t, src, dst, cs, gs, seeds=range(3))
    c = r.certificate
    np.testing.assert_array_equal(r.safe, r.dense_feasible & c.certified)
    for i in range(3):
        ref = _reference_clearance(np.asarray(t.heights), (1.0, 1.0), r.path(i).astype(float))
        assert ref.min() >= c.clearance_min[i] - c.bound[i] - 1e-3
        assert ref.max() <= c.clearance_max[i] + c.bound[i] + 1e-3
        if c.certified[i]:
            assert ref.min() >= cs.d_min - 1e-3 and ref.max() <= cs.d_max + 1e-3


def test_any_sample_count_runs_the_same_program():
    from compiles import count_compiles

    heights, spacing, paths = _random_case(5)
    t = jaxpath.Terrain.from_array(heights, spacing)
    pts, counts = _padded(paths)
    kw = dict(d_min=2.0, d_max=30.0)
    first = certify(t, pts, counts, samples=1000, **kw)
    with count_compiles() as compiled:
        # 999 k + 1 samples hold the 1000 of the first call among them.
        other = [certify(t, pts, counts, samples=999 * k + 1, **kw) for k in (2, 5, 20)]
        certify(t, pts, counts, d_min=1.0, d_max=50.0)
    assert compiled == []
    # Refined sampling only ever finds a lower minimum and a higher maximum.
    for c in other:
        assert (c.clearance_min <= first.clearance_min + 1e-4).all()
        assert (c.clearance_max >= first.clearance_max - 1e-4).all()
