"""The ground-clearance constraint (every sample the band's floor over the bilinear ground)
against scipy's bilinear interpolation, and where it catches what the paper's f21 misses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import jaxpath
from jaxpath import presets

RNG = np.random.default_rng(5)
HEIGHTS = RNG.uniform(0.0, 60.0, (12, 14))
SPACING = (100.0, 80.0)  # cells much wider than d_min
TERRAIN = jaxpath.Terrain.from_array(HEIGHTS, spacing=SPACING)


def _ground(x, y):
    axes = (np.arange(12) * SPACING[1], np.arange(14) * SPACING[0])
    return RegularGridInterpolator(axes, HEIGHTS)(np.column_stack([y, x]))


def test_ground_penalty_against_scipy_bilinear():
    cs = presets.PAPER_COST.replace(d_min=20.0, d_max=200.0, margin=5.0, samples=50,
                                    max_points=8, ground_clearance=True)
    pts = np.zeros((4, 8, 3), np.float32)
    counts = np.array([5, 8, 6, 7], np.int32)
    for i, n in enumerate(counts):  # the first two high enough to clear (convex hull)
        z = (90, 160) if i < 2 else (20, 110)
        pts[i, :n] = RNG.uniform([50, 50, z[0]], [1250, 850, z[1]], (n, 3))
    ev = jaxpath.evaluate(TERRAIN, pts, counts, cs)
    curve = np.asarray(jaxpath.sample_curve(pts, counts, cs), np.float64)  # (B, S, 3)
    lo = 20.0 + 5.0  # the band's floor narrowed by the margin
    want = np.stack([np.maximum(0.0, (lo - (c[:, 2] - _ground(c[:, 0], c[:, 1]))) / lo).sum()
                     for c in curve])
    np.testing.assert_allclose(np.asarray(ev.term("ground")), want, rtol=1e-4, atol=1e-5)
    assert (want > 0).any() and (want == 0).any()  # the random paths dip and clear
    ok = np.asarray(ev.satisfied)[:, ev.constraints.index("ground")]
    np.testing.assert_array_equal(ok, want == 0)


def test_a_path_low_between_grid_points_meets_f21_but_not_the_ground_term():
    # Flat at 0, 100 x 80 m cells, d_min 20: a level path at 10 m along y = 40 m (half-way
    # between grid rows) is sqrt(40^2 + 10^2) = 41 m from every grid point, so f21 passes,
    # but it flies 10 m over the ground.
    t = jaxpath.Terrain.from_array(np.zeros((12, 14)), spacing=SPACING)
    cs = presets.PAPER_COST.replace(d_min=20.0, d_max=200.0, samples=40, max_points=6)
    line = np.column_stack([np.linspace(100, 1200, 5), np.full(5, 40.0), np.full(5, 10.0)])
    pts = np.concatenate([line, line[-1:]])[None].astype(np.float32)  # capacity 6
    counts = np.array([5], np.int32)
    paper = jaxpath.evaluate(t, pts, counts, cs)
    assert float(paper.term("clearance")[0]) == 0.0
    safe = jaxpath.evaluate(t, pts, counts, cs.replace(ground_clearance=True))
    assert float(safe.term("ground")[0]) == pytest.approx(40 * 0.5)  # (20 - 10) / 20 each


def test_the_setting_adds_the_term_and_validates():
    assert "ground" in [t.name for t in presets.SAFE_COST.terms()]
    assert "ground" not in [t.name for t in presets.PAPER_COST.terms()]
    with pytest.raises(ValueError, match="ground_clearance"):
        presets.PAPER_COST.replace(ground_clearance="yes")
