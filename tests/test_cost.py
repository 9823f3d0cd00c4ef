"""Tests of the population cost (jaxpath.evaluate, jaxpath.costs) against the float64 per-path
oracle (tests/reference.py), hand-worked cases, invariances, properties (hypothesis) and
input validation.

Compiles are shared: every test uses one terrain shape and a handful of module-level
settings objects and population sizes, so the whole module compiles ``_evaluate`` only a few
times.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import reference as R
from compiles import count_compiles
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from paper_view import as_np, evaluate

import jaxpath
from jaxpath import CostSettings, Terrain
from jaxpath.costs import segments as C
from jaxpath.spline import segment_table

# ---------------------------------------------------------------------------------------------
# Shared terrain, settings and populations
# ---------------------------------------------------------------------------------------------
NY, NX = 9, 13  # non-square
SPACING = (2.5, 4.0)  # non-unit, unequal
ORIGIN = (-20.0, 7.5)  # non-zero
X0, X1 = ORIGIN[0], ORIGIN[0] + (NX - 1) * SPACING[0]
Y0, Y1 = ORIGIN[1], ORIGIN[1] + (NY - 1) * SPACING[1]
XS = X0 + SPACING[0] * np.arange(NX)
YS = Y0 + SPACING[1] * np.arange(NY)
N_MIN, N_MAX = 4, 10
S = 30  # S - 1 = 29 prime: no sample lies exactly on a Greville abscissa (n <= 12)
N_POP = 24
KW = dict(d_min=3.0, d_max=8.0, min_angle_deg=120.0, samples=S, weights=(0.4, 0.3, 0.2, 0.1))
SETTINGS = {
    (r, norm): CostSettings(**KW, neighbourhood=r, normalisation=norm, min_points=N_MIN,
                            max_points=N_MAX)
    for r in (1, 2)
    for norm in ("bounds", "population")
}
BASE = SETTINGS[(1, "bounds")]
TERMS = ("f1", "f21", "f22", "f2", "f3", "f4", "cost")


def rough_heights(seed: int = 0) -> np.ndarray:
    """Random low ground (0..2) plus a 12-high hill on the east side."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(XS, YS)
    hill = 12.0 * np.exp(-(((gx - (X1 - 8.0)) / 6.0) ** 2 + ((gy - (Y0 + Y1) / 2) / 8.0) ** 2))
    return rng.uniform(0.0, 2.0, (NY, NX)) + hill


HEIGHTS = rough_heights()
TERRAIN = Terrain.from_array(HEIGHTS, SPACING, ORIGIN)
FLAT = Terrain.from_array(np.zeros((NY, NX)), SPACING, ORIGIN)


def population(seed: int, n_pop: int = N_POP) -> tuple[np.ndarray, np.ndarray]:
    """A padded population cycling through four kinds of path: low paths crossing the terrain
    (collisions, near-ground), nearly straight paths inside the clearance band, high paths
    (above d_max) and zig-zags (sharp turns). Some control points lie a little outside the
    grid (clamped lookups). Padding rows hold finite junk."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(N_MIN, N_MAX + 1, n_pop)
    counts[0], counts[1] = N_MIN, N_MAX
    pts = rng.normal(size=(n_pop, N_MAX, 3)) * 50.0
    for i, k in enumerate(counts):
        kind = i % 4
        if kind == 0:  # low, crossing the terrain
            p = np.column_stack([rng.uniform(X0 - 2, X1 + 2, k), rng.uniform(Y0 - 2, Y1 + 2, k),
                                 rng.uniform(-2.0, 9.0, k)])
        elif kind == 1:  # in the band: nearly straight at z = 7 over the low west side
            a = np.array([X0 + 1, rng.uniform(Y0 + 2, Y1 - 2), 7.0])
            b = np.array([X0 + 12, rng.uniform(Y0 + 2, Y1 - 2), 7.0])
            u = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, k - 2)]))
            p = a + u[:, None] * (b - a)
            p[1:-1] += rng.normal(size=(k - 2, 3)) * 0.3
        elif kind == 2:  # high above d_max
            p = np.column_stack([rng.uniform(X0, X1, k), rng.uniform(Y0, Y1, k),
                                 rng.uniform(15.0, 40.0, k)])
        else:  # zig-zag: sharp turns
            t = np.linspace(0, 1, k)
            p = np.column_stack([X0 + 3 + t * (X1 - X0 - 6),
                                 np.where(np.arange(k) % 2, Y1 - 3, Y0 + 3),
                                 rng.uniform(8.0, 14.0, k)])
        pts[i, :k] = p
    return pts, counts


def oracle(points, counts, s: CostSettings, heights=HEIGHTS):
    paths = [points[i, :n] for i, n in enumerate(counts)]
    common = dict(d_min=s.d_min, d_max=s.d_max, min_angle_deg=s.min_angle_deg,
                  samples=s.samples, neighbourhood=s.neighbourhood, weights=s.weights,
                  n_max=s.max_points, margin=s.margin, stop_turns=s.stop_turns)
    pop = R.population_cost(heights, SPACING, ORIGIN, paths, normalisation=s.normalisation,
                            **common)
    per = [R.path_terms(heights, SPACING, ORIGIN, p, **common) for p in paths]
    return pop, per


def segment_costs(sample_cost, counts, s: CostSettings) -> np.ndarray:
    """Per-segment costs as the mutations sum them (segment table of each count)."""
    seg = segment_table(s.min_points, s.max_points, s.samples)[np.asarray(counts) - s.min_points]
    return C.segment_sums(sample_cost, seg, s.max_points - 1)


# ---------------------------------------------------------------------------------------------
# Against the oracle
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("norm", ["bounds", "population"])
@pytest.mark.parametrize("r", [1, 2])
def test_terms_match_oracle(r, norm):
    s = SETTINGS[(r, norm)]
    pts, counts = population(10 + r)
    e = evaluate(TERRAIN, pts, counts, s)
    ref, per = oracle(pts, counts, s)
    # The population exercises every term and both outcomes.
    assert (ref["f1"] > 0).any() and (ref["f1"] == 0).any()
    assert (ref["f21"] > 0).any() and (ref["f22"] > 0).any() and (ref["f3"] > 0).any()
    assert ref["feasible"].any() and not ref["feasible"].all()
    for k in TERMS:
        got = np.asarray(getattr(e, k))
        assert got.shape == (N_POP,), k
        assert np.all(np.isfinite(got)), k
    np.testing.assert_array_equal(np.asarray(e.f1), ref["f1"])
    for k in TERMS[1:]:
        np.testing.assert_allclose(np.asarray(getattr(e, k)), ref[k], rtol=1e-4, atol=1e-3,
                                   err_msg=k)
    hats = np.column_stack([ref[f"f{i}_hat"] for i in (1, 2, 3, 4)])
    np.testing.assert_allclose(np.asarray(e.normalised), hats, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(e.feasible), ref["feasible"])
    curve = np.stack([p["curve"] for p in per])
    np.testing.assert_allclose(np.asarray(e.curve), curve, rtol=0, atol=1e-4)


@pytest.mark.parametrize("norm", ["bounds", "population"])
@pytest.mark.parametrize("r", [1, 2])
def test_sample_segment_and_point_costs_match_oracle(r, norm):
    s = SETTINGS[(r, norm)]
    pts, counts = population(20 + r)
    e = evaluate(TERRAIN, pts, counts, s)
    _, per = oracle(pts, counts, s)
    # Per-sample costs are bounds-normalised in both modes (they drive the mutations).
    q = np.stack([p["q"] for p in per])
    sc = np.asarray(e.sample_cost)
    assert sc.shape == (N_POP, S)
    np.testing.assert_allclose(sc, q, rtol=1e-4, atol=1e-6)
    seg = np.asarray(segment_costs(e.sample_cost, np.asarray(counts), s))
    pc = np.asarray(C.point_costs(segment_costs(e.sample_cost, np.asarray(counts), s),
                                  np.asarray(counts)))
    assert seg.shape == (N_POP, N_MAX - 1) and pc.shape == (N_POP, N_MAX)
    for i, n in enumerate(counts):
        np.testing.assert_allclose(seg[i, : n - 1], per[i]["segment_cost"], rtol=1e-4,
                                   atol=1e-6, err_msg=f"path {i}")
        np.testing.assert_array_equal(seg[i, n - 1 :], 0.0)
        np.testing.assert_allclose(pc[i, 1 : n - 1], per[i]["point_cost"][1:-1], rtol=1e-4,
                                   atol=1e-6, err_msg=f"path {i}")
        assert pc[i, 0] == -np.inf and np.all(pc[i, n - 1 :] == -np.inf), i
    # The segments partition the samples.
    np.testing.assert_allclose(seg.sum(axis=1), sc.sum(axis=1), rtol=1e-5, atol=1e-7)


def test_coincident_control_points_match_oracle():
    # docs/model.md: a zero-length step gives theta = pi, never NaN. Coincident control points give
    # coincident samples; no angle penalty may arise from them.
    pts, counts = population(40)
    pts, counts = pts[:4].copy(), counts[:4].copy()
    counts[:] = 6
    pts[0, :6] = [-5.3, 20.7, 9.1]  # all equal: a hovering path, f3 = f4 = 0
    pts[1, :5] = pts[1, 0]  # all but the destination at the source
    pts[1, 5] = [5.0, 30.0, 9.5]
    pts[2, :6] = [[-15, 10, 9], [-8, 20, 9], [-8, 20, 9], [-8, 20, 9], [-8, 20, 9], [5, 35, 9]]
    pts[3, :6] = [[-15, 10, 9], [-10, 25, 9], [-10, 25, 9], [0, 20, 9], [5, 35, 9], [5, 35, 9]]
    e = evaluate(TERRAIN, pts, counts, BASE)
    ref, _ = oracle(pts, counts, BASE)
    assert np.all(np.isfinite(np.asarray(e.f3)))
    assert ref["f3"][0] == 0 and ref["f3"][1] == 0 and ref["f3"][2] == 0
    np.testing.assert_allclose(np.asarray(e.f3), ref["f3"], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(np.asarray(e.f4), ref["f4"], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(np.asarray(e.cost), ref["cost"], rtol=1e-4, atol=1e-3)


# ---------------------------------------------------------------------------------------------
# Hand-worked
# ---------------------------------------------------------------------------------------------
def test_straight_path_high_over_flat_ground():
    flat = Terrain.from_array(np.zeros((NY, NX)), SPACING, ORIGIN)
    p0, p1 = np.array([X0 + 1.0, Y0 + 2.0, 5.0]), np.array([X1 - 2.0, Y1 - 3.0, 6.5])
    n = 7
    u = np.array([0.0, 0.05, 0.3, 0.35, 0.6, 0.9, 1.0])  # collinear, unevenly spaced
    pts = np.zeros((1, N_MAX, 3))
    pts[0, :n] = p0 + u[:, None] * (p1 - p0)
    e = evaluate(flat, pts, np.array([n]), BASE)
    # z in [5, 6.5] over flat ground at 0: inside [d_min, d_max] = [3, 8] and farther than
    # d_min from every grid point.
    assert float(e.f1[0]) == 0 and float(e.f21[0]) == 0 and float(e.f22[0]) == 0
    assert float(e.f2[0]) == 0 and float(e.f3[0]) == 0
    assert float(e.f4[0]) == pytest.approx(np.linalg.norm(p1 - p0), rel=1e-4)
    assert bool(e.feasible[0])
    assert float(e.cost[0]) == pytest.approx(0.0, abs=1e-5)
    np.testing.assert_array_equal(np.asarray(e.sample_cost), 0.0)


def test_path_through_a_plateau_counts_samples_under_ground():
    # Ground 0, a box-shaped plateau of height 10 on grid points ix 4..8, iy 3..5. Along grid
    # row iy = 4 the bilinear height ramps 0 -> 10 on [x_3, x_4] and 10 -> 0 on [x_8, x_9],
    # so at z = 6 the path is under ground (d <= 0) exactly for x in
    # [x_3 + 0.6 dx, x_9 - 0.6 dx].
    h = np.zeros((NY, NX))
    h[3:6, 4:9] = 10.0
    plateau = Terrain.from_array(h, SPACING, ORIGIN)
    z, y = 6.0, YS[4]
    lo, hi = XS[3] + 0.6 * SPACING[0], XS[9] - 0.6 * SPACING[0]
    n = 7
    # Collinear, equally spaced control points: the curve is the straight segment but the
    # parameterisation is not uniform, so take the sample x positions from scipy's BSpline.
    ctrl = np.column_stack([np.linspace(X0 + 0.5, X1 - 0.5, n), np.full(n, y), np.full(n, z)])
    x = R.curve(ctrl, S)[:, 0]
    assert np.min(np.abs(x - lo)) > 1e-3 and np.min(np.abs(x - hi)) > 1e-3  # no ties
    expected = int(np.sum((x >= lo) & (x <= hi)))
    # The uniform-parameter guess would be wrong here: the test sees the parameterisation.
    u_x = X0 + 0.5 + R.sample_params(S) * (X1 - X0 - 1.0)
    assert expected != int(np.sum((u_x >= lo) & (u_x <= hi)))
    assert 0 < expected < S
    pts = np.zeros((1, N_MAX, 3))
    pts[0, :n] = ctrl
    e = evaluate(plateau, pts, np.array([n]), BASE)
    assert float(e.f1[0]) == expected
    assert not bool(e.feasible[0])
    np.testing.assert_allclose(np.asarray(e.curve)[0, :, 0], x, rtol=0, atol=1e-4)


# ---------------------------------------------------------------------------------------------
# Invariances and compilation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("norm", ["bounds", "population"])
def test_padding_never_changes_any_result(norm):
    s = SETTINGS[(2, norm)]
    pts, counts = population(50)
    pad = np.arange(N_MAX)[None, :] >= counts[:, None]
    results = []
    for fill in ("zero", "huge", "random"):
        p = pts.copy()
        if fill == "zero":
            p[pad] = 0.0
        elif fill == "huge":
            p[pad] = 1e6
        else:
            p[pad] = np.random.default_rng(7).uniform(-3e7, 3e7, size=(int(pad.sum()), 3))
        results.append(as_np(evaluate(TERRAIN, p, counts, s)))
    for other in results[1:]:
        for k in results[0]:
            np.testing.assert_array_equal(other[k], results[0][k], err_msg=k)


@pytest.mark.parametrize("norm", ["bounds", "population"])
def test_reordering_the_population_reorders_the_result(norm):
    s = SETTINGS[(1, norm)]
    pts, counts = population(60)
    perm = np.random.default_rng(8).permutation(N_POP)
    a = as_np(evaluate(TERRAIN, pts, counts, s))
    b = as_np(evaluate(TERRAIN, pts[perm], counts[perm], s))
    for k in a:
        np.testing.assert_array_equal(b[k], a[k][perm], err_msg=k)


def test_a_path_scores_the_same_alone_as_in_a_batch():
    s = BASE
    pts, counts = population(61)
    big_pts, big_counts = np.concatenate([pts] * 17)[:400], np.concatenate([counts] * 17)[:400]
    alone = as_np(evaluate(TERRAIN, pts[:1], counts[:1], s))
    batch = as_np(evaluate(TERRAIN, big_pts, big_counts, s))
    for k in ("f1", "f21", "f22", "f3", "f4", "sample_cost", "curve"):
        np.testing.assert_allclose(alone[k][0], batch[k][0], rtol=1e-6, atol=1e-6, err_msg=k)


@pytest.mark.parametrize("r", [0, 1, 2])
def test_clearance_along_the_grid_edges_matches_the_oracle(r):
    # Paths along each edge and through the corners, low enough for the clearance term: the
    # neighbours are clipped to the grid as the oracle does.
    s = CostSettings(**KW, neighbourhood=r, min_points=N_MIN, max_points=N_MAX)
    edges = [((X0, Y0), (X1, Y0)), ((X1, Y0), (X1, Y1)), ((X1, Y1), (X0, Y1)),
             ((X0, Y1), (X0, Y0)), ((X0 - 1, Y0 - 1), (X1 + 1, Y1 + 1))]
    pts = np.zeros((len(edges), N_MAX, 3))
    counts = np.full(len(edges), N_MIN)
    for i, (a, b) in enumerate(edges):
        u = np.linspace(0.0, 1.0, N_MIN)[:, None]
        pts[i, :N_MIN, :2] = np.asarray(a) + u * (np.asarray(b) - np.asarray(a))
        pts[i, :N_MIN, 2] = 2.5 + 0.5 * np.arange(N_MIN)
    _, per = oracle(pts, counts, s)
    want = np.array([p["f21"] for p in per])
    assert (want > 0).all()
    got = evaluate(TERRAIN, pts, counts, s)
    np.testing.assert_allclose(np.asarray(got.f21), want, rtol=1e-4, atol=1e-4)
    # Under the ground of a raised terrain, no grid point is within d_min: a neighbour
    # beyond the edge taken as anything but the edge (say 0) would be.
    raised = Terrain.from_array(HEIGHTS + 20.0, SPACING, ORIGIN)
    low = pts.copy()
    low[..., 2] = 1.0
    _, per = oracle(low, counts, s, heights=HEIGHTS + 20.0)
    assert all(p["f21"] == 0 for p in per)
    np.testing.assert_array_equal(np.asarray(evaluate(raised, low, counts, s).f21), 0.0)


def test_new_values_of_the_same_shapes_do_not_recompile():
    pts, counts = population(70)
    evaluate(TERRAIN, pts, counts, BASE).cost.block_until_ready()
    jaxpath.sample_curve(pts, counts, BASE)
    pts2, counts2 = population(71)
    other = Terrain.from_array(rough_heights(5), (1.5, 2.0), (3.0, -4.0))  # same grid shape
    # Other numbers everywhere: the band, the angle, the margin, the weights, the box.
    changed = BASE.replace(d_min=2.0, d_max=9.5, min_angle_deg=100.0, margin=0.5,
                           weights=(1.0, 2.0, 3.0, 4.0), z_ceiling=60.0)
    with count_compiles() as compiled:
        evaluate(other, pts2, counts2, BASE).cost.block_until_ready()
        evaluate(TERRAIN, pts2 * 1.01, counts2, changed).cost.block_until_ready()
        jaxpath.sample_curve(pts2, counts2, changed)
    assert compiled == []
    with count_compiles() as compiled:  # the counter counts: a new shape compiles
        evaluate(TERRAIN, pts2[:3], counts2[:3], BASE).cost.block_until_ready()
    assert compiled


# ---------------------------------------------------------------------------------------------
# Properties
# ---------------------------------------------------------------------------------------------
N_HYP = 6
Z_CEIL = float(HEIGHTS.max()) + 2 * KW["d_max"]
MODES = ("free", "interior_equal", "interior_at_source", "all_equal", "repeated_pairs")


@st.composite
def populations(draw):
    xy = hnp.arrays(np.float64, (N_HYP, N_MAX, 2),
                    elements=st.floats(-30.0, 45.0, allow_nan=False, allow_infinity=False))
    zs = hnp.arrays(np.float64, (N_HYP, N_MAX, 1),
                    elements=st.floats(float(HEIGHTS.min()), Z_CEIL, allow_nan=False))
    pts = np.concatenate([draw(xy), draw(zs)], axis=-1)
    counts = np.array(draw(st.lists(
        st.sampled_from([N_MIN, N_MAX]) | st.integers(N_MIN, N_MAX),
        min_size=N_HYP, max_size=N_HYP)))
    modes = draw(st.lists(st.sampled_from(MODES), min_size=N_HYP, max_size=N_HYP))
    for i, (n, mode) in enumerate(zip(counts, modes, strict=True)):
        if mode == "interior_equal":
            pts[i, 1 : n - 1] = pts[i, 1]
        elif mode == "interior_at_source":
            pts[i, 1 : n - 1] = pts[i, 0]
        elif mode == "all_equal":
            pts[i, :n] = pts[i, 0]
        elif mode == "repeated_pairs":
            pts[i, 1:n:2] = pts[i, 0:n - 1:2]
    return pts, counts


@pytest.mark.parametrize("norm", ["bounds", "population"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pop=populations())
def test_terms_finite_and_non_negative(norm, pop):
    pts, counts = pop
    s = SETTINGS[(1, norm)]
    e = as_np(evaluate(TERRAIN, pts, counts, s))
    for k in ("f1", "f21", "f22", "f2", "f3", "f4", "cost", "sample_cost", "normalised"):
        assert np.all(np.isfinite(e[k])), k
        assert np.all(e[k] >= 0), k
    np.testing.assert_allclose(e["f2"], e["f21"] + e["f22"], rtol=1e-6)
    assert np.all(e["f1"] <= S) and np.all(e["f1"] == np.round(e["f1"]))
    # Control points inside the flight box in z: every normalised term lies in [0, 1].
    assert np.all(e["normalised"] <= 1.0 + 1e-6)
    np.testing.assert_allclose(e["cost"], e["normalised"] @ np.asarray(s.weights), rtol=1e-5,
                               atol=1e-6)
    np.testing.assert_array_equal(e["feasible"], (e["f1"] == 0) & (e["f2"] == 0)
                                  & (e["f3"] == 0))


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        (dict(d_min=0.0), "d_min=0.0"),
        (dict(d_min=-1.0), "d_min=-1.0"),
        (dict(d_min=5.0, d_max=5.0), "d_max=5.0"),
        (dict(d_min=5.0, d_max=4.0), "d_max=4.0"),
        (dict(min_angle_deg=0.0), "min_angle_deg=0.0"),
        (dict(min_angle_deg=180.0), "min_angle_deg=180.0"),
        (dict(min_angle_deg=200.0), "min_angle_deg=200.0"),
        (dict(samples=2), "samples=2"),
        (dict(min_points=3), "min_points=3"),
        (dict(min_points=8, max_points=6), "max_points=6.*min_points=8"),
        (dict(normalisation="foo"), "normalisation='foo'"),
        (dict(weights=(1.0, 1.0, 1.0)), re.escape("weights=(1.0, 1.0, 1.0)")),
        (dict(weights=(1.0, 1.0, 1.0, 1.0, 1.0)), re.escape("weights=(1.0, 1.0, 1.0, 1.0, 1.0)")),
    ],
)
def test_bad_settings_raise(changes, pattern):
    with count_compiles() as compiled:
        with pytest.raises(ValueError, match=pattern):
            CostSettings(**changes)
        with pytest.raises(ValueError, match=pattern):
            BASE.replace(**changes)
    assert compiled == []


def _bad_populations():
    pts, counts = population(80, n_pop=5)
    low = counts.copy()
    low[2] = N_MIN - 1
    high = counts.copy()
    high[3] = N_MAX + 1
    nan = pts.copy()
    nan[1, 2, 1] = np.nan  # row 2 < counts[1] (>= 4): a live row
    inf = pts.copy()
    inf[4, 0, 2] = np.inf
    return [
        ("low count", pts, low, re.escape(f"counts[2]={N_MIN - 1}")),
        ("high count", pts, high, re.escape(f"counts[3]={N_MAX + 1}")),
        ("wrong n_max", pts[:, :-1], counts, re.escape(f"got (5, {N_MAX - 1}, 3)")),
        ("2-D points", pts[..., :2], counts, re.escape(f"got (5, {N_MAX}, 2)")),
        ("no batch axis", pts[0], counts, re.escape(f"got ({N_MAX}, 3)")),
        ("counts too short", pts, counts[:4], re.escape("got (4,)")),
        ("counts too long", pts, np.append(counts, 5), re.escape("got (6,)")),
        ("float counts", pts, counts.astype(np.float64), "dtype float64"),
        ("NaN in a live row", nan, counts, re.escape("points[1, 2]")),
        ("inf in a live row", inf, counts, re.escape("points[4, 0]")),
    ]


@pytest.mark.parametrize(("what", "pts", "counts", "pattern"), _bad_populations(),
                         ids=[b[0] for b in _bad_populations()])
def test_bad_population_raises_before_compiling(what, pts, counts, pattern):
    with count_compiles() as compiled:
        with pytest.raises(ValueError, match=pattern):
            evaluate(TERRAIN, pts, counts, BASE)
        with pytest.raises(ValueError, match=pattern):
            jaxpath.sample_curve(pts, counts, BASE)
    assert compiled == []


def test_nan_in_padding_is_not_a_live_row():
    pts, counts = population(81, n_pop=5)
    counts[0] = N_MIN
    pts[0, N_MIN] = np.nan  # first padding row of path 0: never read, so not rejected
    clean = pts.copy()
    clean[0, N_MIN] = 0.0
    a = as_np(evaluate(TERRAIN, pts, counts, BASE))
    b = as_np(evaluate(TERRAIN, clean, counts, BASE))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ---------------------------------------------------------------------------------------------
# Stops (coincident samples) and the safety margin
# ---------------------------------------------------------------------------------------------
def _v_with_stop(k: int) -> np.ndarray:
    """A V-shaped path whose corner is ``k`` coincident control points (a stop)."""
    a, corner, b = [X0 + 2, Y0 + 2, 20.0], [X0 + 12, Y1 - 2, 20.0], [X0 + 22, Y0 + 2, 20.0]
    return np.array([a, a, *([corner] * k), b, b], float)


@pytest.mark.parametrize("stop_turns", [True, False])
def test_a_turn_at_a_stop_matches_the_oracle(stop_turns):
    s = BASE.replace(stop_turns=stop_turns)
    ctrl = _v_with_stop(4)
    pts = np.zeros((1, N_MAX, 3))
    pts[0, : len(ctrl)] = ctrl
    counts = np.array([len(ctrl)])
    got = as_np(jaxpath.evaluate(FLAT, pts, counts, s))
    pop, _ = oracle(pts, counts, s, heights=np.zeros((NY, NX)))
    np.testing.assert_allclose(got["f3"], pop["f3"], rtol=1e-4, atol=1e-4)
    # The V turns by far more than 60 degrees: only the literal rule misses it entirely.
    assert (pop["f3"][0] > 0.5) == stop_turns


def test_margin_narrows_the_band_and_matches_the_oracle():
    pts, counts = population(5)
    for m in (0.5, 1.5):
        s = BASE.replace(margin=m)
        got = as_np(jaxpath.evaluate(TERRAIN, pts, counts, s))
        pop, _ = oracle(pts, counts, s)
        for k in ("f21", "f22", "cost"):
            np.testing.assert_allclose(got[k], pop[k], rtol=1e-4, atol=1e-3, err_msg=k)
    plain = as_np(jaxpath.evaluate(TERRAIN, pts, counts, BASE))
    assert (got["f2"] >= plain["f2"]).all() and (got["f2"] > plain["f2"]).any()


def test_margin_must_leave_a_band():
    with pytest.raises(ValueError, match="margin=3.0"):
        CostSettings(d_min=3.0, d_max=8.0, margin=3.0)
