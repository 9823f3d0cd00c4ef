"""Tests of the padded B-spline chromosomes (jaxpath.spline, jaxpath.sample_curve) against
the float64 oracle in tests/reference.py (scipy's BSpline with the same knots)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import reference as R
from scipy.interpolate import BSpline

import jaxpath
from jaxpath import CostSettings, spline

# One settings object (hence one compiled curve) for the whole module: every count from the
# smallest legal one to 12 in a single padded population. S - 1 = 29 is prime, so no sample
# parameter s / 29 lands exactly on a Greville abscissa of any n <= 12 (those have
# denominators 3 (n - 3) <= 27).
N_MIN, N_MAX, S = 4, 12, 30
SETTINGS = CostSettings(samples=S, min_points=N_MIN, max_points=N_MAX)
COUNTS = np.arange(N_MIN, N_MAX + 1)  # 9 paths, one per count
SCALE = 1000.0  # coordinate scale of the random control points


def population(seed: int, pad: str = "junk") -> tuple[np.ndarray, np.ndarray]:
    """Padded population ``(len(COUNTS), N_MAX, 3)``: live rows random within +-SCALE (with an
    offset, so absolute coordinates are large), padding rows filled as ``pad`` says."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-SCALE, SCALE, size=(len(COUNTS), N_MAX, 3)) + np.array([300.0, -200, 50])
    pad_mask = np.arange(N_MAX)[None, :] >= COUNTS[:, None]
    if pad == "huge":
        pts[pad_mask] = 1e6
    elif pad == "random":
        pts[pad_mask] = rng.uniform(-3e7, 3e7, size=(int(pad_mask.sum()), 3))
    elif pad == "zero":
        pts[pad_mask] = 0.0
    return pts, COUNTS.copy()


# ---------------------------------------------------------------------------------------------
# Knots, Greville abscissae, basis
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", range(4, 17))
def test_knots_and_greville_match_oracle(n):
    t = spline.knots(n)
    assert t.shape == (n + 4,)
    np.testing.assert_allclose(t, R.knots(n), rtol=0, atol=1e-15)
    np.testing.assert_allclose(spline.greville(n), R.greville(n), rtol=0, atol=1e-15)


def test_knots_rejects_fewer_than_four_points():
    with pytest.raises(ValueError, match="n=3"):
        spline.knots(3)


@pytest.mark.parametrize("n", [4, 7, 16])
def test_basis_at_matches_scipy_at_any_parameters(n):
    rng = np.random.default_rng(n)
    u = np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 200), R.knots(n)[4:-4]])
    ref = BSpline.design_matrix(u, R.knots(n), 3).toarray()
    np.testing.assert_allclose(spline.basis_at(n, u), ref, rtol=0, atol=1e-12)


def test_basis_table_matches_scipy_design_matrix():
    table = spline.basis_table(N_MIN, N_MAX, S)
    assert table.shape == (N_MAX - N_MIN + 1, S, N_MAX) and table.dtype == np.float32
    u = R.sample_params(S)
    for n in range(N_MIN, N_MAX + 1):
        b = table[n - N_MIN]
        # scipy's design matrix with the oracle's knots (u = 1 on the last non-empty span).
        ref = BSpline.design_matrix(u, R.knots(n), 3).toarray()
        np.testing.assert_allclose(b[:, :n], ref, rtol=0, atol=1e-6, err_msg=f"n={n}")
        # Padding columns are exactly zero, rows sum to one.
        assert np.all(b[:, n:] == 0), n
        np.testing.assert_allclose(b.sum(axis=1), 1.0, rtol=0, atol=3e-7, err_msg=f"n={n}")
        assert np.all(b >= 0)
        # Clamped: the first row is e_0 and the last e_{n-1}, exactly.
        np.testing.assert_array_equal(b[0, :n], np.eye(n)[0])
        np.testing.assert_array_equal(b[-1, :n], np.eye(n)[n - 1])


@pytest.mark.parametrize("samples", [3, 7, 30, 100])
def test_basis_rows_sum_to_one_float64(samples):
    for n in (4, 5, 9, 16):
        b = spline.basis_matrix(n, samples)
        assert b.shape == (samples, n)
        np.testing.assert_allclose(b.sum(axis=1), 1.0, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Curve samples
# ---------------------------------------------------------------------------------------------
def test_sample_curve_matches_scipy_for_every_count_in_one_population():
    pts, counts = population(0)
    c = np.asarray(jaxpath.sample_curve(pts, counts, SETTINGS))
    assert c.shape == (len(counts), S, 3) and c.dtype == np.float32
    for i, n in enumerate(counts):
        ref = R.curve(pts[i, :n], S)  # scipy BSpline, float64
        scale = np.abs(pts[i, :n]).max()
        np.testing.assert_allclose(c[i], ref, rtol=0, atol=1e-5 * scale, err_msg=f"n={n}")


def test_end_samples_are_source_and_destination():
    pts, counts = population(1)
    c = np.asarray(jaxpath.sample_curve(pts, counts, SETTINGS))
    p32 = pts.astype(np.float32)
    np.testing.assert_array_equal(c[:, 0], p32[:, 0])
    np.testing.assert_array_equal(c[:, -1], p32[np.arange(len(counts)), counts - 1])


@pytest.mark.parametrize("pad", ["huge", "random"])
def test_padding_never_changes_the_curve(pad):
    a, counts = population(2, pad="zero")
    b, _ = population(2, pad=pad)
    np.testing.assert_array_equal(a[:, :4], b[:, :4])
    ca = np.asarray(jaxpath.sample_curve(a, counts, SETTINGS))
    cb = np.asarray(jaxpath.sample_curve(b, counts, SETTINGS))
    np.testing.assert_array_equal(ca, cb)
    # Also through the traceable spline.curve used inside the cost.
    # (Eager, op-by-op rounding may differ from the fused jit by an ulp: compare eager to eager.)
    cc = np.asarray(spline.curve(b.astype(np.float32), counts, N_MIN, N_MAX, S))
    cd = np.asarray(spline.curve(a.astype(np.float32), counts, N_MIN, N_MAX, S))
    np.testing.assert_array_equal(cc, cd)


def test_linear_precision_at_greville_abscissae():
    # Control points at the Greville abscissae of a segment: the curve is that segment,
    # uniformly parameterised, c(u) = p0 + u (p1 - p0).
    p0, p1 = np.array([-120.0, 40.0, 3.0]), np.array([380.0, -60.0, 90.0])
    pts = np.zeros((len(COUNTS), N_MAX, 3))
    for i, n in enumerate(COUNTS):
        pts[i, :n] = p0 + R.greville(n)[:, None] * (p1 - p0)
    c = np.asarray(jaxpath.sample_curve(pts, COUNTS, SETTINGS))
    u = R.sample_params(S)[:, None]
    np.testing.assert_allclose(c, np.broadcast_to(p0 + u * (p1 - p0), c.shape), rtol=0,
                               atol=1e-5 * 380)


# ---------------------------------------------------------------------------------------------
# Sample-to-segment table
# ---------------------------------------------------------------------------------------------
def _exact_ties(n: int, samples: int) -> set[int]:
    """Samples whose parameter equals an interior Greville abscissa exactly."""
    xi = set(R._greville_exact(n)[1:-1])
    return {s for s in range(samples) if Fraction(s, samples - 1) in xi}


def test_segment_table_matches_oracle_without_ties():
    table = spline.segment_table(N_MIN, N_MAX, S)
    assert table.shape == (N_MAX - N_MIN + 1, S)
    for n in range(N_MIN, N_MAX + 1):
        assert not _exact_ties(n, S)  # S chosen tie-free
        np.testing.assert_array_equal(table[n - N_MIN], R.sample_segments(n, S),
                                      err_msg=f"n={n}")


@pytest.mark.parametrize("samples", [7, 13, 21, 42, 60, 100])
def test_segment_table_matches_oracle_except_at_exact_ties(samples):
    # At an exact tie u_s = xi_j the float comparison may round either way: the sample then
    # belongs to segment j (the oracle's rule) or j - 1; everywhere else they agree.
    n_max = 16
    table = spline.segment_table(4, n_max, samples)
    for n in range(4, n_max + 1):
        got, ref = table[n - 4], R.sample_segments(n, samples)
        ties = _exact_ties(n, samples)
        for s in range(samples):
            if s in ties:
                assert got[s] in (ref[s], ref[s] - 1), (n, s)
            else:
                assert got[s] == ref[s], (n, s)
        assert got[0] == 0 and got[-1] == n - 2
        assert np.all(np.diff(got) >= 0)


@pytest.mark.parametrize(("n", "capacity", "m"), [(4, 4, 4), (4, 16, 16), (5, 16, 15),
                                                  (8, 16, 13), (9, 16, 15), (10, 16, 10),
                                                  (16, 16, 16)])
def test_refined_count_is_three_plus_a_whole_multiple_of_the_spans(n, capacity, m):
    assert spline.refined_count(n, capacity) == m


@pytest.mark.parametrize("n", [4, 5, 7, 8])
def test_refine_keeps_the_curve_on_more_control_points(n):
    # scipy's BSpline of the coarse and the refined control points, at parameters that are
    # neither knot of the two.
    p = np.random.default_rng(n).uniform(-SCALE, SCALE, size=(n, 3))
    m = spline.refined_count(n, 16)
    q = spline.refine(p, m)
    assert q.shape == (m, 3) and m > n
    np.testing.assert_array_equal(q[[0, -1]], p[[0, -1]])
    u = np.sort(np.random.default_rng(0).uniform(0.0, 1.0, 997))
    np.testing.assert_allclose(BSpline(R.knots(m), q, 3)(u), BSpline(R.knots(n), p, 3)(u),
                               atol=1e-9 * SCALE)


def test_refine_refuses_counts_whose_knots_do_not_hold_the_coarse_ones():
    with pytest.raises(ValueError, match="m=10 must be n=6 plus a multiple of n - 3 = 3"):
        spline.refine(np.zeros((6, 3)), 10)
