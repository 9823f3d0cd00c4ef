"""Flight limits (jaxpath.costs.limits) and the spline derivatives under them
(jaxpath.spline.derivative_matrix, derivative_table_t, derivatives_xyz), against scipy's
BSpline derivatives, hand-worked curves and a plan that must fly a gentler climb."""

from __future__ import annotations

import functools
import math
import re

import jax
import numpy as np
import pytest
import reference as R
from compiles import count_compiles
from scipy.interpolate import BSpline

import jaxpath
from jaxpath import CostSettings, presets, spline
from jaxpath.costs.limits import STOP_TOL, Climb, TurnRadius, curvature, flight_path_angle

N_MIN, N_MAX, S = 4, 12, 29
COUNTS = np.arange(N_MIN, N_MAX + 1)  # one path per count
SETTINGS = CostSettings(samples=S, min_points=N_MIN, max_points=N_MAX, d_min=2.0, d_max=40.0)
FLAT = jaxpath.Terrain.from_array(np.zeros((64, 64)))


# ---------------------------------------------------------------------------------------------
# The float64 reference: scipy's BSpline derivatives with the oracle's knots
# ---------------------------------------------------------------------------------------------
def ref_derivative(ctrl: np.ndarray, samples: int, order: int) -> np.ndarray:
    """``(samples, 3)`` the ``order``-th derivative in u of the clamped cubic of ``ctrl``."""
    ctrl = np.asarray(ctrl, np.float64)
    return BSpline(R.knots(len(ctrl)), ctrl, 3).derivative(order)(np.linspace(0.0, 1.0, samples))


def ref_limits(points, counts, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """``(N, samples)`` curvature and flight-path angle (radians), one path at a time."""
    kappa, gamma = [], []
    for p, n in zip(points, counts, strict=True):
        d1, d2 = ref_derivative(p[:n], samples, 1), ref_derivative(p[:n], samples, 2)
        speed = np.linalg.norm(d1, axis=1)
        kappa.append(np.linalg.norm(np.cross(d1, d2), axis=1) / speed**3)
        gamma.append(np.arctan2(d1[:, 2], np.hypot(d1[:, 0], d1[:, 1])))
    return np.array(kappa), np.array(gamma)


def random_paths(seed: int) -> np.ndarray:
    """``(len(COUNTS), N_MAX, 3)`` random control points (metres-like scale), junk padding."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 60.0, size=(len(COUNTS), N_MAX, 3))
    pts[np.arange(N_MAX)[None, :] >= COUNTS[:, None]] = 1e6  # padding is never read
    return pts


@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _limits(points, counts, min_points, max_points, samples):
    return (curvature(points, counts, min_points, max_points, samples),
            flight_path_angle(points, counts, min_points, max_points, samples))


def limits(points, counts, samples: int = S, n_min: int = N_MIN, n_max: int = N_MAX):
    """``(N, samples)`` float64 curvature and angle from jaxpath."""
    k, g = _limits(np.asarray(points, np.float32), np.asarray(counts, np.int32), n_min, n_max,
                   samples)
    return np.asarray(k, np.float64), np.asarray(g, np.float64)


def line(n: int, start, direction, steps) -> np.ndarray:
    """``(1, n, 3)`` control points ``start + cumsum(steps) * direction``."""
    along = np.concatenate([[0.0], np.cumsum(steps)])[:n]
    return (np.asarray(start) + along[:, None] * np.asarray(direction))[None]


# ---------------------------------------------------------------------------------------------
# Spline derivatives
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("n", [4, 5, 7, 10, 16])
def test_derivative_matrix_matches_scipy_including_the_ends(n, order):
    ctrl = np.random.default_rng(n).normal(0.0, 50.0, size=(n, 3))
    for samples in (2, 3, S, 101):
        d = spline.derivative_matrix(n, samples, order)
        assert d.shape == (samples, n) and d.dtype == np.float64
        ref = ref_derivative(ctrl, samples, order)  # u = 0 and u = 1 are rows 0 and -1
        np.testing.assert_allclose(d @ ctrl, ref, rtol=0, atol=1e-9, err_msg=f"S={samples}")
        np.testing.assert_allclose(d.sum(axis=1), 0.0, rtol=0, atol=1e-10)
    # The clamped ends by hand: c'(0) = 3 (P1 - P0) / t_4, c'(1) = 3 (P_{n-1} - P_{n-2}) / t_4.
    d1 = spline.derivative_matrix(n, 3, 1)
    np.testing.assert_allclose(d1[0, :2], [-3 * (n - 3), 3 * (n - 3)], atol=1e-12)
    np.testing.assert_allclose(d1[-1, -2:], [-3 * (n - 3), 3 * (n - 3)], atol=1e-12)


def test_derivative_matrix_refuses_other_orders():
    with pytest.raises(ValueError, match="order=3"):
        spline.derivative_matrix(5, 10, 3)


@pytest.mark.parametrize("order", [1, 2])
def test_derivative_table_t_is_padded_and_cached(order):
    table = spline.derivative_table_t(N_MIN, N_MAX, S, order)
    assert table.shape == (N_MAX - N_MIN + 1, N_MAX, S) and table.dtype == np.float32
    assert not table.flags.writeable and spline.derivative_table_t(N_MIN, N_MAX, S, order) is table
    for n in range(N_MIN, N_MAX + 1):
        np.testing.assert_allclose(table[n - N_MIN, :n], spline.derivative_matrix(n, S, order).T,
                                   rtol=1e-6, atol=1e-5)
        assert np.all(table[n - N_MIN, n:] == 0)


@pytest.mark.parametrize("order", [1, 2])
def test_derivatives_xyz_matches_scipy_for_every_count_in_one_population(order):
    pts = random_paths(order)
    got = np.asarray(jax.jit(spline.derivatives_xyz, static_argnums=(2, 3, 4, 5))(
        pts.astype(np.float32), COUNTS.astype(np.int32), N_MIN, N_MAX, S, order))
    assert got.shape == (3, len(COUNTS), S)
    for i, n in enumerate(COUNTS):
        ref = ref_derivative(pts[i, :n], S, order)
        scale = np.abs(ref).max()
        np.testing.assert_allclose(got[:, i].T, ref, rtol=0, atol=2e-6 * scale, err_msg=f"n={n}")


# ---------------------------------------------------------------------------------------------
# Curvature and flight-path angle
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_curvature_and_angle_match_the_scipy_reference_on_random_paths(seed):
    pts = random_paths(seed)
    kappa, gamma = limits(pts, COUNTS)
    ref_k, ref_g = ref_limits(pts, COUNTS, S)
    np.testing.assert_allclose(kappa, ref_k, rtol=2e-4, atol=1e-7)
    np.testing.assert_allclose(gamma, ref_g, rtol=0, atol=2e-6)


def test_limits_do_not_depend_on_the_sample_count():
    # u = s / 28 is sample 2 s of 57: the same curve points, the same values.
    pts = random_paths(5)
    k29, g29 = limits(pts, COUNTS, samples=29)
    k57, g57 = limits(pts, COUNTS, samples=57)
    np.testing.assert_allclose(k57[:, ::2], k29, rtol=2e-4, atol=1e-7)
    np.testing.assert_allclose(g57[:, ::2], g29, rtol=0, atol=2e-6)


def test_a_straight_climb_has_zero_curvature_and_its_slope_everywhere():
    # Unevenly spaced points on a line rising at 10 degrees heading north-east: the curve
    # runs along the line at a varying speed, at the same angle.
    slope = math.radians(10.0)
    heading = np.array([math.cos(slope) / math.sqrt(2), math.cos(slope) / math.sqrt(2),
                        math.sin(slope)])
    pts = line(8, (5.0, 7.0, 3.0), heading, [4.0, 9.0, 2.0, 6.0, 7.0, 3.0, 5.0])
    kappa, gamma = limits(pts, [8], n_min=8, n_max=8)
    assert np.all(kappa < 1e-4)  # float32 rounding of a curvature that is 0
    np.testing.assert_allclose(np.degrees(gamma), 10.0, rtol=0, atol=1e-4)
    _, down = limits(pts[:, ::-1], [8], n_min=8, n_max=8)  # the same line flown down
    np.testing.assert_allclose(np.degrees(down), -10.0, rtol=0, atol=1e-4)


def test_bezier_end_curvature_by_hand():
    # n = 4 is a cubic Bezier: kappa(0) = (2/3) |(P1 - P0) x (P2 - P1)| / |P1 - P0|^3, and
    # symmetrically at u = 1. Here 2/3 * 20 * 20 / 20^3 = 1/30 at both ends.
    pts = np.array([[[0.0, 0, 10], [20, 0, 10], [20, 20, 10], [40, 20, 10]]])
    kappa, gamma = limits(pts, [4], n_min=4, n_max=4)
    np.testing.assert_allclose(kappa[0, [0, -1]], 1.0 / 30.0, rtol=1e-5)
    assert kappa[0, S // 2] == pytest.approx(0.0, abs=1e-6)  # the inflection in the middle
    assert np.all(gamma == 0.0)  # level flight


def arc(radius: float, n: int = 16, degrees: float = 120.0) -> np.ndarray:
    """``(1, n, 3)`` control points on a level circle of ``radius`` around (32, 32)."""
    a = np.radians(np.linspace(0.0, degrees, n))
    return np.stack([32 + radius * np.cos(a), 32 + radius * np.sin(a), np.full(n, 20.0)], -1)[None]


def test_control_points_on_a_circle_turn_at_about_its_radius():
    kappa, gamma = limits(arc(25.0), [16], n_min=16, n_max=16)
    radius = 1.0 / kappa[0]
    # The middle runs on the circle; the clamped ends start straighter (radius 75 at u = 0)
    # and bend a little tighter next to it.
    np.testing.assert_allclose(radius[5:-5], 25.0, rtol=0.01)
    assert 22.0 < radius.min() < 24.0 and radius[0] > 70.0
    np.testing.assert_allclose(radius, radius[::-1], rtol=1e-3)  # symmetric
    np.testing.assert_allclose(gamma, 0.0, atol=1e-6)


def test_stops_count_as_the_tightest_turn_and_level_flight():
    # A triple control point P3 = P4 = P5 (n = 7) stops the curve at the knot u = 3/4, where
    # it arrives from P2 and leaves for P6 (a corner); a doubled source stops it at u = 0.
    # S = 9 samples u = 0 and 3/4 exactly.
    pts = np.array([[[0.0, 0, 0], [0, 0, 0], [10, 5, 4], [20, 0, 8], [20, 0, 8], [20, 0, 8],
                     [30, 10, 2]]])
    kappa, gamma = limits(pts, [7], samples=9, n_min=7, n_max=7)
    stops = np.isinf(kappa[0])
    assert stops[[0, 6]].all() and stops.sum() == 2, kappa
    assert np.isfinite(gamma).all() and gamma[0, 0] == 0 and gamma[0, 6] == 0
    cs = CostSettings(samples=9, min_points=7, max_points=7, d_min=2.0, d_max=40.0,
                      extra_terms=(TurnRadius(min_radius=1.0, cap=3.0), Climb(max_climb_deg=80)))
    ev = jaxpath.evaluate(FLAT, pts, np.array([7]), cs)
    want = np.minimum(3.0, np.maximum(0.0, kappa[0, ~stops] - 1.0)).sum() + 2 * 3.0
    assert float(ev.term("turn_radius")[0]) == pytest.approx(want, rel=1e-4)
    assert np.isfinite(np.asarray(ev.cost)).all()
    assert STOP_TOL < 1e-3  # a stop is a speed far below any real flight's


# ---------------------------------------------------------------------------------------------
# The terms: penalties either side of a limit, validation, no recompilation
# ---------------------------------------------------------------------------------------------
def evaluate(points, counts, *terms, samples: int = S, n_min: int = N_MIN, n_max: int = N_MAX):
    cs = CostSettings(samples=samples, min_points=n_min, max_points=n_max, d_min=2.0,
                      d_max=40.0, extra_terms=terms)
    return jaxpath.evaluate(FLAT, np.asarray(points), np.asarray(counts), cs)


def test_climb_penalty_either_side_of_the_limits():
    up = line(6, (10.0, 10.0, 5.0), [math.cos(math.radians(10)), 0, math.sin(math.radians(10))],
              [5, 8, 4, 9, 6])
    down = up[:, ::-1].copy()
    one_deg = S * math.radians(1.0)  # 1 degree too steep at every sample
    cases = [  # (path, term, raw value)
        (up, Climb(max_climb_deg=11.0), 0.0),
        (up, Climb(max_climb_deg=9.0), one_deg),
        (up, Climb(max_climb_deg=9.0, max_descent_deg=5.0), one_deg),
        (down, Climb(max_climb_deg=11.0), 0.0),
        (down, Climb(max_climb_deg=9.0), one_deg),  # descent limit = climb limit by default
        (down, Climb(max_climb_deg=5.0, max_descent_deg=11.0), 0.0),
        (down, Climb(max_climb_deg=45.0, max_descent_deg=9.0), one_deg),
    ]
    for path, t, want in cases:
        ev = evaluate(path, [6], t, n_min=6, n_max=6)
        got = float(ev.term("climb")[0])
        assert got == pytest.approx(want, abs=2e-4), (t, got, want)
        assert bool(ev.satisfied[0, ev.constraints.index("climb")]) == (want == 0)


def test_turn_radius_penalty_matches_the_reference_and_either_side_of_the_radius():
    pts = random_paths(3)
    ref_k, _ = ref_limits(pts, COUNTS, S)
    for radius in (0.5, 5.0, 40.0):
        ev = evaluate(pts, COUNTS, TurnRadius(min_radius=radius))
        want = np.minimum(10.0, np.maximum(0.0, ref_k * radius - 1.0)).sum(axis=1)
        np.testing.assert_allclose(np.asarray(ev.term("turn_radius")), want, rtol=1e-3,
                                   atol=1e-3)
    # A turn of radius about 25: a 20 m limit is met, a 30 m one is not.
    for radius, met in ((20.0, True), (30.0, False)):
        ev = evaluate(arc(25.0), [16], TurnRadius(min_radius=radius), n_min=16, n_max=16)
        assert (float(ev.term("turn_radius")[0]) == 0) == met, radius
        assert bool(ev.satisfied[0, ev.constraints.index("turn_radius")]) == met
    # The bound: S samples at the cap.
    ev = evaluate(arc(25.0), [16], TurnRadius(min_radius=1e6, cap=2.0), n_min=16, n_max=16)
    assert float(ev.term("turn_radius")[0]) == pytest.approx(2.0 * S)
    assert float(ev.scaled[0, ev.names.index("turn_radius")]) == pytest.approx(1.0)


@pytest.mark.parametrize("bad,match", [
    (TurnRadius(min_radius=0.0), "min_radius=0.0 must be > 0"),
    (TurnRadius(min_radius=-5.0), "min_radius=-5.0"),
    (TurnRadius(min_radius=math.nan), "min_radius=nan must be a finite number"),
    (TurnRadius(min_radius=math.inf), "min_radius=inf"),
    (TurnRadius(min_radius="far"), "min_radius='far'"),
    (TurnRadius(min_radius=10.0, cap=0.0), "cap=0.0"),
    (Climb(max_climb_deg=0.0), "max_climb_deg=0.0 must lie in \\(0, 90\\)"),
    (Climb(max_climb_deg=90.0), "max_climb_deg=90.0"),
    (Climb(max_climb_deg=-3.0), "max_climb_deg=-3.0"),
    (Climb(max_climb_deg=math.nan), "max_climb_deg=nan"),
    (Climb(max_climb_deg=10.0, max_descent_deg=95.0), "max_descent_deg=95.0"),
    (Climb(max_climb_deg=10.0, max_descent_deg=True), "max_descent_deg=True"),
])
def test_bad_limits_are_refused_naming_the_value(bad, match):
    with pytest.raises(ValueError, match=match):
        SETTINGS.replace(extra_terms=(bad,))


def test_a_new_limit_compiles_nothing():
    pts = random_paths(4)
    evaluate(pts, COUNTS, TurnRadius(min_radius=5.0), Climb(max_climb_deg=20.0))
    with count_compiles() as compiled:
        for r, c, d in ((50.0, 10.0, None), (7, 30, None), (0.5, 45.5, None)):
            ev = evaluate(pts, COUNTS, TurnRadius(min_radius=r, weight=2.0, cap=5.0),
                          Climb(max_climb_deg=c, max_descent_deg=d, weight=0.5))
    assert compiled == []
    _, ref_g = ref_limits(pts, COUNTS, S)
    up = np.maximum(0.0, ref_g - math.radians(45.5)) + np.maximum(0.0, -ref_g - math.radians(45.5))
    np.testing.assert_allclose(np.asarray(ev.term("climb")), up.sum(axis=1), atol=1e-4)
    # A separate descent limit is new structure (None -> a number): once, then reused.
    evaluate(pts, COUNTS, TurnRadius(min_radius=5.0), Climb(max_climb_deg=20.0,
                                                             max_descent_deg=10.0))
    with count_compiles() as compiled:
        evaluate(pts, COUNTS, TurnRadius(min_radius=5.0), Climb(max_climb_deg=20.0,
                                                                 max_descent_deg=30))
    assert compiled == []


# ---------------------------------------------------------------------------------------------
# Planning with a climb limit
# ---------------------------------------------------------------------------------------------
# Flat ground; the destination 28 above the source 40 away: the straight line climbs at 35
# degrees. At 25 degrees the path needs 60 of horizontal flight, an arc that bulges about 15
# to the side, well inside the 64 x 64 box.
SRC, DST = (12.0, 32.0, 5.0), (52.0, 32.0, 33.0)
PLAN_COST = presets.SAFE_COST.replace(d_min=2.0, d_max=40.0, margin=0.5, samples=64,
                                      max_points=10)
PLAN_GA = presets.SAFE_GA.replace(population=64, generations=200, offspring_pairs=8)
SEEDS = range(2)
MAX_CLIMB = 25.0


def dense_angles(points, counts, samples: int = 2000) -> np.ndarray:
    """``(B, samples)`` the reference flight-path angle of each path, degrees."""
    return np.degrees(ref_limits(points, counts, samples)[1])


def test_a_climb_limit_makes_the_plan_climb_gently():
    default = jaxpath.run(FLAT, SRC, DST, PLAN_COST, PLAN_GA, SEEDS)
    assert (dense_angles(default.best_points, default.best_counts).max(axis=1) > 30.0).all()
    cs = PLAN_COST.replace(extra_terms=(Climb(max_climb_deg=MAX_CLIMB),))
    r = jaxpath.run(FLAT, SRC, DST, cs, PLAN_GA, SEEDS)
    assert r.constraint_names[-1] == "climb"
    assert r.dense_feasible.all(), r.dense_satisfied
    gamma = dense_angles(r.best_points, r.best_counts)
    assert gamma.max() <= MAX_CLIMB + 0.01, gamma.max(axis=1)
    # The climb is the same 28 up: the path flies further instead.
    np.testing.assert_allclose(r.best_points[np.arange(2), r.best_counts - 1], [DST] * 2)
    # Another limit is only a new number: nothing compiles again.
    with count_compiles() as compiled:
        jaxpath.run(FLAT, SRC, DST, PLAN_COST.replace(extra_terms=(Climb(max_climb_deg=30.0),)),
                    PLAN_GA, SEEDS)
    assert compiled == []


def test_the_failure_report_names_each_limit_with_its_measured_figure():
    # After 5 generations no path is straight enough for a 10,000 km turn radius, and none
    # climbs the 28 up at 1 degree: the report names both, with scipy's figures.
    from jaxpath.cli import failure_report

    cs = PLAN_COST.replace(extra_terms=(TurnRadius(min_radius=1e7), Climb(max_climb_deg=1.0)))
    r = jaxpath.run(FLAT, SRC, DST, cs, PLAN_GA.replace(generations=5, polish_steps=0),
                    SEEDS[:1])
    assert not r.dense_satisfied[0, -2:].any()
    line = failure_report(cs, r, 0, "m")
    assert line.startswith("no safe path found: best run (seed 0) ")
    kappa, gamma = ref_limits(r.best_points[:1], r.best_counts[:1], r.dense_samples)
    radius = float(re.search(r"turns at a radius of ([\d.e+]+) m", line).group(1))
    assert radius == pytest.approx(1.0 / kappa.max(), rel=2e-3)
    climb = float(re.search(r"climbs at up to ([\d.]+)", line).group(1))
    assert climb == pytest.approx(np.degrees(gamma.max()), rel=2e-3)
    assert "(--min-turn-radius 1e+07 m)" in line and "--max-climb 1, descent 1" in line
    assert "a smaller --min-turn-radius" in line and "a larger --max-climb" in line
