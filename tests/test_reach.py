"""The turn-radius refusal (jaxpath.reach): its bounds against independent computations
(scipy's convex hull, a sampled circular arc, scipy B-spline curves) and hand-worked
missions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.spatial import ConvexHull

import jaxpath
from jaxpath.costs.limits import Climb, TurnRadius
from jaxpath.reach import around_disc, longest_path, turn_radius_refusal
from jaxpath.zones import Cylinder


def _hull_way_round(a, b, centre, radius) -> float:
    """The shorter of the two chains from a to b along the convex hull of a, b and the disc
    (a 20000-gon just outside it): the shortest way round a convex obstacle."""
    t = np.linspace(0.0, 2.0 * np.pi, 20000, endpoint=False)
    disc = np.c_[np.cos(t), np.sin(t)] * radius / np.cos(np.pi / 20000) + centre
    pts = np.vstack([a, b, disc])
    ring = ConvexHull(pts).vertices  # counter-clockwise
    ring = np.roll(ring, -int(np.flatnonzero(ring == 0)[0]))
    j = int(np.flatnonzero(ring == 1)[0])
    one = np.r_[ring[:j + 1]]
    other = np.r_[ring[j:], 0]
    return min(float(np.linalg.norm(np.diff(pts[c], axis=0), axis=1).sum())
               for c in (one, other))


@pytest.mark.parametrize("seed", range(6))
def test_the_way_round_a_disc_matches_the_convex_hull(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-10, 0, 2), rng.uniform(10, 20, 2)
    centre = a + rng.uniform(0.35, 0.65) * (b - a) + rng.normal(0, 0.3, 2)
    radius = rng.uniform(1.0, 2.5)
    assert around_disc(a, b, centre, radius) == pytest.approx(
        _hull_way_round(a, b, centre, radius), rel=1e-6)


def test_a_disc_off_the_line_costs_nothing():
    assert around_disc((0, 0), (10, 0), (5, 3), 2.0) == pytest.approx(10.0)


def test_the_longest_path_is_the_arc_of_the_radius_through_both_ends():
    r, d = 60.0, 80.0
    half = math.asin(d / (2 * r))  # the arc's half angle at its centre
    t = np.linspace(-half, half, 200001)
    arc = np.c_[r * np.sin(t), r * np.cos(t)]
    assert np.linalg.norm(arc[-1] - arc[0]) == pytest.approx(d)
    length = float(np.linalg.norm(np.diff(arc, axis=0), axis=1).sum())
    assert longest_path(diameter=100.0, chord=d, min_radius=r) == pytest.approx(length)
    assert longest_path(diameter=120.0, chord=d, min_radius=r) == math.inf  # it can wind


def test_no_curve_of_bounded_curvature_is_longer_than_the_bound():
    """Random cubic B-spline space curves (scipy): where the curve lies in a region less
    than twice its smallest turn radius across, its length keeps within the bound."""
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        n = int(rng.integers(4, 9))
        ctrl = np.c_[np.linspace(0, 100, n), rng.normal(0, rng.uniform(1, 25), (n, 2))]
        knots = np.r_[[0.0] * 3, np.linspace(0, 1, n - 2), [1.0] * 3]
        c = BSpline(knots, ctrl, 3)
        u = np.linspace(0, 1, 20001)
        p, v, acc = c(u), c.derivative(1)(u), c.derivative(2)(u)
        kappa = np.linalg.norm(np.cross(v, acc), axis=1) / np.linalg.norm(v, axis=1) ** 3
        radius = 1.0 / kappa.max()
        diameter = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))  # its box's
        bound = longest_path(diameter, float(np.linalg.norm(p[-1] - p[0])), radius)
        if math.isfinite(bound):
            checked += 1
            assert np.linalg.norm(np.diff(p, axis=0), axis=1).sum() <= bound * (1 + 1e-6)
    assert checked >= 50


# A flat 1000 m square, the band 20..100 m, endpoints 800 m apart with a 100 m tower midway:
# the region is sqrt(1000^2 + 1000^2 + 80^2) = 1416 m across; round the tower takes
# 2 sqrt(400^2 - 100^2) + 100 (pi - 2 acos(1/4)) = 825.1 m; a 1000 m radius allows at most
# 2000 asin(0.4) = 823.0 m, an 800 m one 1600 asin(0.5) = 837.8 m.
FLAT = jaxpath.Terrain.from_array(np.zeros((101, 101), np.float32), spacing=10.0)
SRC, DST = (100.0, 500.0, 50.0), (900.0, 500.0, 50.0)
TOWER = Cylinder(centre=(500.0, 500.0), radius=100.0)


def _cs(*limits):
    return jaxpath.CostSettings(d_min=20.0, d_max=100.0, extra_terms=limits)


def test_a_radius_that_cannot_go_round_the_tower_is_refused():
    why = turn_radius_refusal(FLAT, SRC, DST, _cs(TurnRadius(min_radius=1000.0)), [TOWER],
                              unit=" m")
    assert why is not None
    assert "turn radius of 1000 m" in why and "at most 823 m long" in why, why
    assert ("going round the no-fly cylinder of radius 100 m at (500, 500) takes at least "
            "825.1 m") in why, why


@pytest.mark.parametrize(("cs", "zones"), [
    (_cs(TurnRadius(min_radius=800.0)), [TOWER]),  # 837.8 m allowed
    (_cs(TurnRadius(min_radius=1000.0)), [Cylinder(centre=(500.0, 500.0), radius=100.0,
                                                   ceiling=60.0)]),  # over it
    (_cs(TurnRadius(min_radius=1000.0)), [Cylinder(centre=(500.0, 700.0), radius=100.0)]),
    (_cs(Climb(max_climb_deg=4.0)), [TOWER]),  # no turn radius
])
def test_missions_the_bounds_cannot_rule_out_pass(cs, zones):
    assert turn_radius_refusal(FLAT, SRC, DST, cs, zones) is None


def test_a_climb_too_steep_for_the_radius_is_refused():
    # 60 m up at 4 degrees takes 60 / sin(4 deg) = 860 m, more than the 2000 asin(802.2 /
    # 2000) = 825.5 m allowed; at 5 degrees 688 m.
    low, high = (100.0, 500.0, 30.0), (900.0, 500.0, 90.0)
    why = turn_radius_refusal(FLAT, low, high, _cs(TurnRadius(min_radius=1000.0),
                                                   Climb(max_climb_deg=4.0)))
    assert why is not None and "climbing 60 at 4 degrees or less takes at least 860" in why
    assert "at most 825.5 long" in why, why
    assert turn_radius_refusal(FLAT, low, high, _cs(TurnRadius(min_radius=1000.0),
                                                    Climb(max_climb_deg=5.0))) is None


def test_the_library_warns_before_any_compiled_work():
    from jaxpath.costs.zones import no_fly
    from jaxpath.planner import check_inputs

    cs = _cs(TurnRadius(min_radius=1000.0), no_fly([TOWER]))
    with pytest.warns(UserWarning, match="no path can keep a turn radius of 1000 or more"):
        check_inputs(FLAT, SRC, DST, cs, jaxpath.GASettings(), seeds=[0])


def test_a_zone_over_an_endpoint_is_left_to_its_own_check():
    with pytest.raises(ValueError, match="an end lies in the disc"):
        around_disc(SRC, DST, (100.0, 500.0), 50.0)
    over = Cylinder(centre=(100.0, 500.0), radius=50.0)
    assert turn_radius_refusal(FLAT, SRC, DST, _cs(TurnRadius(min_radius=1000.0)),
                               [over]) is None
