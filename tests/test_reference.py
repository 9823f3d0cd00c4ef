"""Tests of the test oracle (tests/reference.py) on hand-worked cases, and of the NumPy
benchmark baseline (scripts/baseline.py) against the oracle."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import reference as R


def _load_baseline():
    path = Path(__file__).resolve().parents[1] / "scripts" / "baseline.py"
    spec = importlib.util.spec_from_file_location("jaxpath_scripts_baseline", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_BASELINE = _load_baseline()
bspline_basis, numpy_population_cost = _BASELINE.bspline_basis, _BASELINE.numpy_population_cost

COMMON = dict(neighbourhood=1, weights=(1.0, 1.0, 1.0, 1.0))


def flat(ny: int, nx: int, value: float = 0.0) -> np.ndarray:
    return np.full((ny, nx), value, dtype=np.float64)


def line_ctrl(p0, p1, n: int) -> np.ndarray:
    """Control points at the Greville abscissae of the segment p0 -> p1: the curve is then
    exactly c(u) = p0 + u (p1 - p0) (linear precision)."""
    xi = R.greville(n)[:, None]
    return np.asarray(p0, float) + xi * (np.asarray(p1, float) - np.asarray(p0, float))


def terms(heights, ctrl, *, spacing=(1.0, 1.0), origin=(0.0, 0.0), d_min=1.0, d_max=10.0,
          min_angle_deg=90.0, samples=21, n_max=10, **kw):
    args = {**COMMON, **kw}
    return R.path_terms(heights, spacing, origin, ctrl, d_min=d_min, d_max=d_max,
                        min_angle_deg=min_angle_deg, samples=samples, n_max=n_max, **args)


# ---------------------------------------------------------------------------------------------
# Curve, knots, segments, terrain lookup
# ---------------------------------------------------------------------------------------------
def test_knots_greville_segments_hand_worked():
    np.testing.assert_array_equal(R.knots(4), [0, 0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_allclose(R.knots(5), [0, 0, 0, 0, 0.5, 1, 1, 1, 1])
    np.testing.assert_allclose(R.knots(7), [0, 0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 1])
    np.testing.assert_allclose(R.greville(4), [0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(R.greville(5), [0, 1 / 6, 1 / 2, 5 / 6, 1])
    # n = 5, S = 7: u = 0, 1/6, 2/6, 3/6, 4/6, 5/6, 1 (ties go to the segment starting there).
    np.testing.assert_array_equal(R.sample_segments(5, 7), [0, 1, 1, 2, 2, 3, 3])
    for n in range(4, 12):
        seg = R.sample_segments(n, 50)
        assert seg[0] == 0 and seg[-1] == n - 2
        assert np.all(np.diff(seg) >= 0) and seg.max() <= n - 2


def test_curve_endpoints_linear_precision_and_basis():
    rng = np.random.default_rng(0)
    for n in range(4, 11):
        ctrl = rng.normal(size=(n, 3)) * 10
        c = R.curve(ctrl, 33)
        np.testing.assert_allclose(c[0], ctrl[0], atol=1e-12)
        np.testing.assert_allclose(c[-1], ctrl[-1], atol=1e-12)
        # The baseline's own Cox-de Boor basis agrees with scipy's BSpline.
        np.testing.assert_allclose(bspline_basis(n, 33) @ ctrl, c, atol=1e-10)
        np.testing.assert_allclose(bspline_basis(n, 33).sum(axis=1), 1.0, atol=1e-12)
        # Linear precision.
        p0, p1 = rng.normal(size=3), rng.normal(size=3)
        u = np.linspace(0, 1, 33)[:, None]
        np.testing.assert_allclose(R.curve(line_ctrl(p0, p1, n), 33), p0 + u * (p1 - p0),
                                   atol=1e-12)


def test_height_bilinear_and_clamping():
    h = np.array([[0.0, 1.0], [2.0, 3.0]])  # h[iy, ix]
    sp, org = (2.0, 4.0), (1.0, 1.0)  # grid x in {1, 3}, y in {1, 5}
    assert R.height(h, sp, org, 1.0, 1.0) == pytest.approx(0.0)
    assert R.height(h, sp, org, 3.0, 1.0) == pytest.approx(1.0)
    assert R.height(h, sp, org, 1.0, 5.0) == pytest.approx(2.0)
    assert R.height(h, sp, org, 2.0, 3.0) == pytest.approx(1.5)
    assert R.height(h, sp, org, 1.5, 1.0) == pytest.approx(0.25)
    assert R.height(h, sp, org, 3.0, 2.0) == pytest.approx(1.5)
    # Outside the extent: clamped to the nearest edge.
    assert R.height(h, sp, org, -100.0, -100.0) == pytest.approx(0.0)
    assert R.height(h, sp, org, 100.0, 100.0) == pytest.approx(3.0)
    assert R.height(h, sp, org, 2.0, -7.0) == pytest.approx(0.5)


def test_bounds_hand_worked():
    b = R.bounds(flat(5, 7), (2.0, 3.0), samples=20, d_max=3.0, n_max=8)
    assert b["z_floor"] == 0.0 and b["z_ceiling"] == 6.0
    assert b["B1"] == 20 and b["B3"] == 18
    assert b["B2"] == pytest.approx(20 * (1 + (6.0 - 0.0 - 3.0) / 3.0))
    assert b["L_max"] == pytest.approx(7 * math.sqrt(12.0**2 + 12.0**2 + 6.0**2))
    b = R.bounds(flat(5, 7, 2.0), (2.0, 3.0), samples=20, d_max=3.0, n_max=8, z_floor=-1.0,
                 z_ceiling=4.0)  # ceiling below h_min + d_max: B2 = S
    assert b["B2"] == pytest.approx(20.0)
    assert b["L_max"] == pytest.approx(7 * math.sqrt(12.0**2 + 12.0**2 + 5.0**2))


# ---------------------------------------------------------------------------------------------
# Cost terms on hand-worked paths
# ---------------------------------------------------------------------------------------------
def test_straight_line_high_over_flat_ground():
    p0, p1 = np.array([1.0, 1.0, 4.0]), np.array([8.0, 7.0, 6.0])
    ctrl = p0 + np.linspace(0, 1, 6)[:, None] * (p1 - p0)  # collinear, not at Greville
    t = terms(flat(10, 10), ctrl, min_angle_deg=150.0, samples=31)
    assert t["f1"] == 0 and t["f21"] == 0 and t["f22"] == 0 and t["f3"] == 0
    assert t["f4"] == pytest.approx(np.linalg.norm(p1 - p0), rel=1e-12)
    assert t["feasible"]
    assert t["f4_hat"] == pytest.approx(0.0, abs=1e-12)
    assert t["cost"] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(t["q"], 0.0)


def test_path_under_flat_ground_counts_every_sample():
    S = 25
    ctrl = line_ctrl([0.0, 2.0, -1.0], [9.0, 5.0, -1.0], 6)
    t = terms(flat(10, 10), ctrl, samples=S, d_min=0.5, weights=(1.0, 0.0, 0.0, 0.0))
    assert t["f1"] == S and t["f22"] == 0 and t["f21"] == 0  # 1 m below: farther than d_min
    assert not t["feasible"]
    assert t["f1_hat"] == 1.0 and t["cost"] == pytest.approx(1.0)
    # Per-sample and per-segment costs with w = (1, 0, 0, 0): q_s = 1 / S.
    np.testing.assert_allclose(t["q"], 1.0 / S)
    owners = R.sample_segments(6, S)
    np.testing.assert_allclose(t["segment_cost"], np.bincount(owners, minlength=5) / S)
    assert t["segment_cost"].sum() == pytest.approx(1.0)
    pc = t["point_cost"]
    assert pc[0] == 0 and pc[-1] == 0
    np.testing.assert_allclose(pc[1:-1], t["segment_cost"][:-1] + t["segment_cost"][1:])


def test_path_through_a_raised_block_hand_count():
    # Block of 10 on grid points ix, iy in 4..6; the path runs along y = 5 at z = 5, x = 10 u.
    h = flat(11, 11)
    h[4:7, 4:7] = 10.0
    # Along y = 5: h = 10 on [4, 6], ramps 0 -> 10 on [3, 4] and 10 -> 0 on [6, 7], so
    # h(x) >= 5 exactly on [3.5, 6.5]. Samples x_s = 10 s / 99: s = 35..64 -> 30 samples.
    ctrl = line_ctrl([0.0, 5.0, 5.0], [10.0, 5.0, 5.0], 6)
    t = terms(h, ctrl, samples=100, d_max=20.0)
    assert t["f1"] == 30
    x = t["curve"][:, 0]
    np.testing.assert_allclose(x, 10 * np.arange(100) / 99, atol=1e-12)
    under = t["d"] <= 0
    assert np.flatnonzero(under).tolist() == list(range(35, 65))


def test_v_shape_sharp_turn_hand_worked():
    # Cubic Bezier (n = 4) with P1 = P2 = apex; S = 5 samples at u = 0, 1/4, 1/2, 3/4, 1.
    ctrl = np.array([[0.0, 0.0, 5.0], [5.0, 20.0, 5.0], [5.0, 20.0, 5.0], [10.0, 0.0, 5.0]])
    t = terms(flat(21, 11), ctrl, samples=5, min_angle_deg=90.0, d_max=20.0)
    # Bernstein weights at u = 1/4: 27/64, 27/64, 9/64, 1/64.
    pts = [(0.0, 0.0), (190 / 64, 11.25), (5.0, 15.0), (10 - 190 / 64, 11.25), (10.0, 0.0)]
    np.testing.assert_allclose(t["curve"][:, :2], pts, atol=1e-12)

    def angle(p, q, r):  # with atan2, independent of the oracle's acos
        a1 = math.atan2(p[1] - q[1], p[0] - q[0])
        a2 = math.atan2(r[1] - q[1], r[0] - q[0])
        d = abs(a1 - a2) % (2 * math.pi)
        return min(d, 2 * math.pi - d)

    theta_apex = 2 * math.atan((5 - 190 / 64) / (15 - 11.25))
    assert angle(pts[1], pts[2], pts[3]) == pytest.approx(theta_apex)
    big = math.pi / 2
    expected = sum(max(0.0, (big - angle(pts[s - 1], pts[s], pts[s + 1])) / big)
                   for s in (1, 2, 3))
    assert expected == pytest.approx((big - theta_apex) / big)  # only the apex is penalised
    assert t["f3"] > 0.3
    assert t["f3"] == pytest.approx(expected, rel=1e-12)
    assert not t["feasible"]
    assert t["f3_hat"] == pytest.approx(expected / 3)


def test_coincident_control_points_give_pi_not_nan():
    assert R._angle(np.zeros(3), np.zeros(3), np.ones(3)) == math.pi
    assert R._angle(np.ones(3), np.zeros(3), np.zeros(3)) == math.pi
    # All control points equal: samples coincide up to rounding; theta = pi everywhere.
    for n in (4, 5, 7, 10):
        ctrl = np.tile([3.3, 2.7, 5.1], (n, 1))
        t = terms(flat(10, 10), ctrl, samples=40, min_angle_deg=170.0)
        assert t["f3"] == 0.0
        assert t["f4"] == pytest.approx(0.0, abs=1e-9)
        assert np.isfinite(t["cost"]) and t["feasible"]
    # Repeated interior control points: everything finite.
    ctrl = np.array([[0, 0, 5], [2, 3, 5], [2, 3, 5], [2, 3, 5], [6, 1, 6], [9, 9, 5.0]])
    t = terms(flat(10, 10), ctrl, samples=40)
    assert all(np.isfinite(t[k]) for k in ("f1", "f2", "f3", "f4", "cost"))
    assert np.all(np.isfinite(t["q"]))


def test_f22_at_twice_d_max_is_one_per_sample():
    S, d_max = 30, 3.0
    ctrl = line_ctrl([1.0, 1.0, 2 * d_max], [8.0, 6.0, 2 * d_max], 7)
    t = terms(flat(10, 10), ctrl, samples=S, d_min=1.0, d_max=d_max)
    assert t["f22"] == pytest.approx(S)
    assert t["f1"] == 0 and t["f21"] == 0 and t["f3"] == 0
    assert not t["feasible"]
    b = R.bounds(flat(10, 10), (1.0, 1.0), samples=S, d_max=d_max, n_max=10)
    assert t["f2_hat"] == pytest.approx(S / b["B2"]) and b["B2"] == pytest.approx(2 * S)


@pytest.mark.parametrize("r", [1, 2])
@pytest.mark.parametrize("iy", [0, 2, 5])
def test_f21_at_half_d_min_over_grid_points(r, iy):
    # 6 x 9 grid, spacing (2, 3), origin (5, -3); the path runs along grid row iy (0 and 5
    # are the edges) at height d_min / 2 with one sample above each grid point of the row.
    sp, org, d_min = (2.0, 3.0), (5.0, -3.0), 1.0
    y = org[1] + iy * sp[1]
    ctrl = line_ctrl([org[0], y, d_min / 2], [org[0] + 8 * sp[0], y, d_min / 2], 5)
    t = terms(flat(6, 9), ctrl, spacing=sp, origin=org, d_min=d_min, d_max=3.0, samples=9,
              neighbourhood=r)
    assert t["f21"] == pytest.approx(9 * 0.5, rel=1e-9)
    assert t["f1"] == 0 and t["f22"] == 0


@pytest.mark.parametrize("r", [1, 2])
def test_f21_outside_the_grid_uses_clipped_edge_points(r):
    sp, org, d_min = (2.0, 3.0), (5.0, -3.0), 1.0
    # Along y = oy - d_min / 2 (outside), at z = 0 over flat ground at 0.
    y = org[1] - d_min / 2
    ctrl = line_ctrl([org[0], y, 0.0], [org[0] + 8 * sp[0], y, 0.0], 5)
    t = terms(flat(6, 9), ctrl, spacing=sp, origin=org, d_min=d_min, d_max=3.0, samples=9,
              neighbourhood=r)
    assert t["f21"] == pytest.approx(9 * 0.5, rel=1e-9)
    assert t["f1"] == 9  # d = 0 counts as a collision (clamped height 0)
    # Along x = ox - d_min / 2 and beyond the top edge in y: both indices clipped.
    x = org[0] - d_min / 2
    ctrl = line_ctrl([x, org[1] + 5 * sp[1] + d_min / 2, 0.25],
                     [x, org[1] + 5 * sp[1] + d_min / 2 + 10.0, 0.25], 4)
    t = terms(flat(6, 9), ctrl, spacing=sp, origin=org, d_min=d_min, d_max=3.0, samples=9,
              neighbourhood=r)
    corner = math.sqrt(0.5**2 + 0.5**2 + 0.25**2)
    # The first sample sits diagonally off the corner; later ones drift farther in y.
    exp = sum(max(0.0, (d_min - math.sqrt(0.5**2 + (0.5 + 10 * s / 8) ** 2 + 0.25**2)) / d_min)
              for s in range(9))
    assert exp == pytest.approx((d_min - corner) / d_min)
    assert t["f21"] == pytest.approx(exp, rel=1e-9)


def test_f21_neighbourhood_radius_sees_a_spike_two_rows_away():
    # Spike of 4 at (iy=2, ix=5); path along row iy = 4 at z = 4, samples over x = 0..10.
    h = flat(9, 11)
    h[2, 5] = 4.0
    ctrl = line_ctrl([0.0, 4.0, 4.0], [10.0, 4.0, 4.0], 5)
    kw = dict(d_min=3.0, d_max=10.0, samples=11)
    assert terms(h, ctrl, neighbourhood=1, **kw)["f21"] == pytest.approx(0.0, abs=1e-12)
    t2 = terms(h, ctrl, neighbourhood=2, **kw)
    # Distances to the spike: 2 (x = 5), sqrt(5) (x = 4, 6), sqrt(8) (x = 3, 7).
    exp = 1 / 3 + 2 * (3 - math.sqrt(5)) / 3 + 2 * (3 - math.sqrt(8)) / 3
    assert t2["f21"] == pytest.approx(exp, rel=1e-9)
    assert t2["f1"] == 0 and t2["f22"] == 0


def test_q_sums_to_weighted_normalised_hard_terms():
    rng = np.random.default_rng(3)
    h = rng.uniform(0, 5, size=(8, 9))
    ctrl = np.column_stack([rng.uniform(0, 8, 7), rng.uniform(0, 7, 7), rng.uniform(-1, 12, 7)])
    w = (0.3, 0.5, 0.7, 0.9)
    t = terms(h, ctrl, samples=41, d_min=1.5, d_max=3.0, min_angle_deg=120.0, weights=w)
    expect = w[0] * t["f1_hat"] + w[1] * t["f2_hat"] + w[2] * t["f3_hat"]
    assert t["q"].sum() == pytest.approx(expect, rel=1e-12)
    assert t["segment_cost"].sum() == pytest.approx(expect, rel=1e-12)
    assert t["cost"] == pytest.approx(expect + w[3] * t["f4_hat"], rel=1e-12)


def test_population_normalisation_min_max():
    rng = np.random.default_rng(4)
    h = rng.uniform(0, 5, size=(8, 9))
    paths = [np.column_stack([rng.uniform(0, 8, n), rng.uniform(0, 7, n), rng.uniform(-1, 12, n)])
             for n in (4, 5, 6, 7)]
    kw = dict(d_min=1.5, d_max=3.0, min_angle_deg=120.0, samples=21, n_max=8, **COMMON)
    out = R.population_cost(h, (1.0, 1.0), (0.0, 0.0), paths, normalisation="population", **kw)
    for i in (1, 2, 3, 4):
        f = out[f"f{i}"]
        exp = np.zeros(4) if f.max() == f.min() else (f - f.min()) / (f.max() - f.min())
        np.testing.assert_allclose(out[f"f{i}_hat"], exp)
    np.testing.assert_allclose(out["cost"], sum(out[f"f{i}_hat"] for i in (1, 2, 3, 4)))
    # Identical paths: every hat is 0 (max == min), never NaN.
    same = R.population_cost(h, (1.0, 1.0), (0.0, 0.0), [paths[1]] * 3,
                             normalisation="population", **kw)
    np.testing.assert_array_equal(same["cost"], 0.0)


# ---------------------------------------------------------------------------------------------
# The NumPy benchmark baseline against the oracle
# ---------------------------------------------------------------------------------------------
SP, ORG, NY, NX, NMAX = (2.0, 3.0), (5.0, -3.0), 12, 15, 10
KW = dict(d_min=2.5, d_max=6.0, min_angle_deg=100.0, samples=40, n_max=NMAX,
          weights=(0.25, 0.25, 0.25, 0.25))


def random_population(seed: int, n_pop: int = 20):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, 10.0, size=(NY, NX))
    counts = rng.integers(5, NMAX + 1, size=n_pop)
    points = rng.normal(size=(n_pop, NMAX, 3)) * 50.0  # padding: junk, finite
    xmax, ymax = ORG[0] + (NX - 1) * SP[0], ORG[1] + (NY - 1) * SP[1]
    for i, n in enumerate(counts):
        x = rng.uniform(ORG[0] - 1.0, xmax + 1.0, n)  # a little outside: clamping
        y = rng.uniform(ORG[1] - 1.0, ymax + 1.0, n)
        z = rng.uniform(-1.0, 20.0 if i % 2 else 9.0, n)  # odd rows higher, even cross ground
        points[i, :n] = np.column_stack([x, y, z])
    return h, points, counts


@pytest.mark.parametrize("r", [1, 2])
@pytest.mark.parametrize("normalisation", ["bounds", "population"])
def test_baseline_matches_reference(normalisation, r):
    h, points, counts = random_population(10 + r)
    ref = R.population_cost(h, SP, ORG, [points[i, :n] for i, n in enumerate(counts)],
                            neighbourhood=r, normalisation=normalisation, **KW)
    got = numpy_population_cost(h, SP, ORG, points, counts, neighbourhood=r,
                                normalisation=normalisation, **KW)
    # The population exercises every term.
    assert (ref["f1"] > 0).any() and (ref["f21"] > 0).any() and (ref["f22"] > 0).any()
    assert (ref["f3"] > 0).any() and (ref["f1"] == 0).any()
    for k in ("f1", "f21", "f22", "f2", "f3", "f4", "f1_hat", "f2_hat", "f3_hat", "f4_hat",
              "cost"):
        assert got[k].shape == (20,) and got[k].dtype == np.float32, k
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-4, atol=1e-3, err_msg=k)
    np.testing.assert_array_equal(got["feasible"], ref["feasible"])


def test_baseline_feasible_paths_and_z_overrides():
    # High straight paths over a random terrain are feasible in both implementations.
    rng = np.random.default_rng(5)
    h = rng.uniform(0.0, 2.0, size=(NY, NX))
    pts = np.zeros((3, NMAX, 3))
    counts = np.array([5, 7, 10])
    for i, n in enumerate(counts):
        p0 = np.array([ORG[0] + 2, ORG[1] + 2 + 5 * i, 5.0])
        p1 = np.array([ORG[0] + 25, ORG[1] + 20, 6.0])
        pts[i, :n] = p0 + np.linspace(0, 1, n)[:, None] * (p1 - p0)
    kw = {**KW, "z_floor": -3.0, "z_ceiling": 30.0}
    ref = R.population_cost(h, SP, ORG, [pts[i, :n] for i, n in enumerate(counts)],
                            neighbourhood=1, **kw)
    got = numpy_population_cost(h, SP, ORG, pts, counts, neighbourhood=1, **kw)
    assert ref["feasible"].all() and got["feasible"].all()
    np.testing.assert_allclose(got["cost"], ref["cost"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(got["f4"], ref["f4"], rtol=1e-5)


def test_baseline_coincident_points_finite():
    h = flat(NY, NX)
    pts = np.zeros((2, NMAX, 3))
    pts[0, :6] = [12.3, 7.7, 3.1]  # all equal
    pts[1, :6] = [[6, 0, 3], [9, 4, 3], [9, 4, 3], [9, 4, 3], [9, 4, 3], [20, 20, 4]]
    got = numpy_population_cost(h, SP, ORG, pts, np.array([6, 6]), neighbourhood=1, **KW)
    for k in ("f3", "f4", "cost"):
        assert np.all(np.isfinite(got[k])), k
    assert got["f3"][0] == 0 and got["f4"][0] == 0
    ref = R.population_cost(h, SP, ORG, [pts[0, :6], pts[1, :6]], neighbourhood=1, **KW)
    np.testing.assert_allclose(got["f3"], ref["f3"], rtol=1e-4, atol=1e-3)


@pytest.mark.parametrize("normalisation", ["bounds", "population"])
def test_baseline_ignores_padding(normalisation):
    h, points, counts = random_population(21)
    a = numpy_population_cost(h, SP, ORG, points, counts, neighbourhood=2,
                              normalisation=normalisation, **KW)
    other = points.copy()
    pad = np.arange(NMAX)[None, :] >= counts[:, None]
    other[pad] = np.random.default_rng(99).uniform(-1e6, 1e6, size=(pad.sum(), 3))
    b = numpy_population_cost(h, SP, ORG, other, counts, neighbourhood=2,
                              normalisation=normalisation, **KW)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # A wider capacity with padding rows appended changes nothing either.
    wide = np.concatenate([points, np.full((len(counts), 3, 3), 7.0)], axis=1)
    c = numpy_population_cost(h, SP, ORG, wide, counts, neighbourhood=2,
                              normalisation=normalisation, **{**KW, "n_max": NMAX})
    for k in a:
        np.testing.assert_allclose(c[k], a[k], rtol=1e-6, atol=1e-6, err_msg=k)
