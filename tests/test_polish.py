"""Polish (jaxpath.polish): planned paths shortened inside the band, checked against answers
known in closed form (flat ground: the straight line) and against an independent lattice
reference (tests/shortest.py) on a bump the path must go around or over.

Every polish call here has the same shapes (4 paths of capacity 10, 512 samples, 200 steps)
on 48 x 48 terrains, so the module compiles polish's program once (twice with the batch of
terrains)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import count_compiles
from scipy.interpolate import BSpline
from shortest import bilinear, shortest

import jaxpath
from jaxpath import presets
from jaxpath.certify import certify
from jaxpath.polish import curve_length, polish, refined

SIZE, CAP, SAMPLES = 48, 10, 512
D_MIN, D_MAX = 5.0, 30.0
SRC, DST = (4.0, 24.0, 15.0), (44.0, 24.0, 15.0)
FLAT = jaxpath.Terrain.from_array(np.zeros((SIZE, SIZE)))


def _bump() -> np.ndarray:
    """Flat ground with a 40-high Gaussian bump (sigma 6) just south of the straight line:
    flying straight at 15 hits it; the path climbs its northern flank or goes round."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    return 40.0 * np.exp(-((x - 24.0) ** 2 + (y - 22.0) ** 2) / (2 * 6.0**2))


BUMP_HEIGHTS = _bump()
BUMP = jaxpath.Terrain.from_array(BUMP_HEIGHTS)
CS = presets.SAFE_COST.replace(d_min=D_MIN, d_max=D_MAX, samples=64, max_points=CAP)
GS = presets.SAFE_GA.replace(population=64, generations=100, offspring_pairs=8,
                             polish_steps=0)  # the GA's own paths; the planner's polish below


def stack(terrains: list[jaxpath.Terrain]) -> jaxpath.Terrain:
    """A batch of same-shaped terrains (every leaf stacked on a leading axis)."""
    return jax.tree.map(lambda *x: jnp.stack(x), *terrains)


def wiggly(paths: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Feasible zigzags from SRC to DST over flat ground: ``(paths, CAP, 3)``, counts 6..9,
    every control point's z in [8, 22] (so the curve's, by the convex hull), padding rows
    copies of the destination."""
    counts = 6 + np.arange(paths) % 4
    pts = np.tile(np.asarray(DST, np.float32), (paths, CAP, 1))
    for i, n in enumerate(counts):
        k = np.arange(n)
        pts[i, :n, 0] = np.linspace(SRC[0], DST[0], n)
        pts[i, :n, 1] = SRC[1] + 12.0 * np.sin(1.7 * k + i)
        pts[i, :n, 2] = 15.0 + 7.0 * np.cos(2.3 * k + i)
        pts[i, 0], pts[i, n - 1] = SRC, DST
    return pts, counts.astype(np.int32)


def dense_clearance(heights: np.ndarray, points: np.ndarray, counts: np.ndarray,
                    samples: int = 20_001) -> np.ndarray:
    """``(B, samples)`` height above the ground of each curve: scipy's B-spline on the
    clamped uniform knots and NumPy's bilinear heights (no jaxpath code)."""
    out = []
    for p, n in zip(points, counts, strict=True):
        t = np.r_[np.zeros(4), np.arange(1, n - 3) / (n - 3), np.ones(4)]
        c = BSpline(t, p[:n].astype(np.float64), 3)(np.linspace(0.0, 1.0, samples))
        out.append(c[:, 2] - bilinear(heights, 1.0, (0.0, 0.0), c[:, 0], c[:, 1]))
    return np.asarray(out)


@pytest.fixture(scope="module")
def planned():
    """A small safe-mode plan around the bump (4 seeds) and the lattice reference, with the
    clearance term's f21 neighbours as the dense re-check applies them."""
    r = jaxpath.run(BUMP, SRC, DST, CS, GS, range(4))
    ref = shortest(BUMP_HEIGHTS, 1.0, (0.0, 0.0), SRC, DST, d_min=D_MIN, d_max=D_MAX,
                   neighbourhood=CS.neighbourhood)
    return r, ref


def test_flat_ground_polishes_to_the_straight_line_inside_the_band():
    pts, counts = wiggly()
    straight = float(np.linalg.norm(np.subtract(DST, SRC)))
    before = curve_length(pts, counts)
    assert (before > 1.3 * straight).all()  # truly wiggly
    q, m = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES)
    np.testing.assert_array_equal(m, counts)
    after = curve_length(q, m)
    assert (after <= straight * 1.005).all(), after / straight
    assert (after >= straight * (1 - 1e-6)).all()
    rows = np.arange(len(m))
    np.testing.assert_array_equal(q[:, 0], pts[:, 0])  # the endpoints hold still
    np.testing.assert_array_equal(q[rows, m - 1], pts[rows, m - 1])
    pad = np.arange(CAP)[None, :] >= m[:, None]
    np.testing.assert_array_equal(q[pad], pts[pad])  # padding untouched
    g = dense_clearance(np.zeros((SIZE, SIZE)), q, m)
    assert (g >= D_MIN).all() and (g <= D_MAX).all()
    assert certify(FLAT, q, m, d_min=D_MIN, d_max=D_MAX).certified.all()


def test_refined_paths_keep_their_curves_on_more_points():
    # Counts 4..10 in a capacity of 10: 4 -> 10, 5 -> 9, 6 -> 9 (3 + 2 x 3), 7..10 stay.
    rng = np.random.default_rng(3)
    counts = np.arange(4, CAP + 1)
    pts = np.zeros((counts.size, CAP, 3), np.float32)
    for i, n in enumerate(counts):
        pts[i, :n] = rng.uniform(0.0, 40.0, size=(n, 3))
        pts[i, n:] = 7.0  # padding as the caller had it
    q, m = refined(pts, counts)
    np.testing.assert_array_equal(m, [10, 9, 9, 7, 8, 9, 10])
    assert q.dtype == np.float32 and m.dtype == np.int32
    u = np.linspace(0.0, 1.0, 301)
    for i, n in enumerate(counts):
        def knots(k):
            return np.r_[np.zeros(4), np.arange(1, k - 3) / (k - 3), np.ones(4)]
        before = BSpline(knots(n), pts[i, :n].astype(np.float64), 3)(u)
        after = BSpline(knots(m[i]), q[i, :m[i]].astype(np.float64), 3)(u)
        np.testing.assert_allclose(after, before, atol=1e-4)
        np.testing.assert_array_equal(q[i, [0, m[i] - 1]], pts[i, [0, n - 1]])
        if m[i] > n:  # the rows gained are padded with the last point
            np.testing.assert_array_equal(q[i, m[i]:], np.broadcast_to(pts[i, n - 1],
                                                                        q[i, m[i]:].shape))
        else:  # unchanged, padding included
            np.testing.assert_array_equal(q[i], pts[i])


def test_a_batch_of_terrains_polishes_each_path_on_its_own():
    pts, counts = wiggly()
    one, _ = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES)
    each, _ = polish(stack([FLAT] * 4), pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES)
    np.testing.assert_allclose(each, one, atol=1e-3)


def test_polished_plans_are_certified_and_near_the_shortest_feasible_path(planned):
    # Measured (jaxlib 0.10, CPU): reference 44.53 (straight 40); GA 45.16..45.69
    # (+1.4..2.6%); polished with the default margin (a tenth of the band) 45.16..45.30.
    r, ref = planned
    assert r.safe.all()
    q, m = polish(BUMP, r.best_points, r.best_counts, d_min=D_MIN, d_max=D_MAX,
                  samples=SAMPLES, neighbourhood=CS.neighbourhood)
    cert = certify(BUMP, q, m, d_min=D_MIN, d_max=D_MAX, terms=CS.terms())
    assert cert.certified.all(), (cert.clearance_min, cert.bound)
    g = dense_clearance(BUMP_HEIGHTS, q, m)
    assert (g >= D_MIN).all() and (g <= D_MAX).all()
    ga, polished = curve_length(r.best_points, r.best_counts), curve_length(q, m)
    print(f"\nreference {ref.length:.3f} (lattice {ref.lattice_length:.3f}, straight "
          f"{ref.straight:.3f}); GA {np.round(ga, 3)}; polished {np.round(polished, 3)} "
          f"(+{np.round(100 * (polished / ref.length - 1), 2)}%)")
    assert (polished <= ga).all()
    assert (polished <= 1.03 * ref.length).all()
    assert (polished >= ref.straight).all()


def test_the_planner_keeps_a_polished_path_only_where_it_is_safe_and_no_longer(planned):
    r, ref = planned
    p = jaxpath.run(BUMP, SRC, DST, CS, GS.replace(polish_steps=200), range(4))
    # The GA is the same (the polish comes after it): the same runs, then polished.
    np.testing.assert_array_equal(p.final.points, r.final.points)
    assert p.polished.all() and p.safe.all()
    ga, polished = curve_length(r.best_points, r.best_counts), curve_length(p.best_points,
                                                                          p.best_counts)
    # The later passes, at smaller margins, bring them within half a per cent of the
    # reference (with two passes: 44.60..44.61, +0.16..0.19%, from the GA's curves on 9
    # control points instead of 5 or 6; from the GA's own points +0.23..0.29%; after the
    # first pass alone +1.4..1.7%).
    assert (polished <= ga).all() and (polished <= 1.005 * ref.length).all(), polished
    # The reported paths (on more control points than the GA's) are the ones certified.
    again = certify(BUMP, p.best_points, p.best_counts, d_min=D_MIN, d_max=D_MAX,
                    samples=p.certificate.samples, terms=CS.terms())
    np.testing.assert_array_equal(again.certified, p.certificate.certified)
    np.testing.assert_allclose(again.clearance_min, p.certificate.clearance_min, atol=1e-4)
    assert (p.best_counts > r.best_counts).any()
    # Never less safe than its input: on the wall no polish is safe, so none is kept.
    wall = np.zeros((SIZE, SIZE), np.float32)
    wall[:, 22:26] = 80.0
    t = jaxpath.Terrain.from_array(wall)
    w0 = jaxpath.run(t, SRC, DST, CS, GS, range(2))
    w1 = jaxpath.run(t, SRC, DST, CS, GS.replace(polish_steps=50), range(2))
    assert not w0.safe.any() and not w1.safe.any() and not w1.polished.any()
    np.testing.assert_array_equal(w1.best_points, w0.best_points)


def test_new_numbers_compile_nothing(planned):
    r, _ = planned
    pts, counts = wiggly()
    polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES)  # compiled (once)
    with count_compiles() as compiled:
        q, m = polish(FLAT, pts, counts, d_min=4.0, d_max=40.0, learning_rate=0.1, margin=3.0,
                      weight=50.0, samples=SAMPLES, z_limits=(14.0, 16.0))
        polish(BUMP, r.best_points, r.best_counts, d_min=6.0, d_max=28.0, learning_rate=0.4,
               samples=SAMPLES)
    assert compiled == []
    inner = (np.arange(CAP)[None, :] > 0) & (np.arange(CAP)[None, :] < m[:, None] - 1)
    assert (q[inner, 2] >= 14.0).all() and (q[inner, 2] <= 16.0).all()  # the box holds them
    np.testing.assert_array_equal(q[~inner], pts[~inner])  # ends and padding untouched


@pytest.mark.parametrize("change,match", [
    ({"d_min": 0.0}, "d_min=0.0"),
    ({"d_max": 4.0}, "d_max=4.0 must be > d_min=5.0"),
    ({"d_min": float("nan")}, "d_min=nan"),
    ({"steps": 0}, "steps=0"),
    ({"steps": 2.5}, "steps=2.5"),
    ({"learning_rate": -0.1}, "learning_rate=-0.1"),
    ({"margin": 13.0}, "margin=13.0"),
    ({"margin": -1.0}, "margin=-1.0"),
    ({"weight": 0.0}, "weight=0.0"),
    ({"samples": 3}, "samples=3"),
    ({"samples": 32}, "samples=32 are too few for these paths: at least"),
    ({"neighbourhood": -1}, "neighbourhood=-1"),
    ({"limits": [0.5]}, "limits\\[0\\]=0.5 must be a TurnRadius or a Climb"),
    ({"limit_samples": 4}, "limit_samples=4"),
    ({"z_limits": (40.0, 10.0)}, "z_limits=\\(40.0, 10.0\\) must be \\(z_floor, z_ceiling\\)"),
    ({"z_limits": (0.0, "high")}, "z_limits\\[1\\]='high'"),
    ({"counts": np.array([6, 11, 6, 6])}, "counts\\[1\\]=11"),
    ({"counts": np.array([6, 6])}, "counts must be 4 integers"),
    ({"points": np.zeros((4, CAP, 2))}, "points must have shape"),
    ({"points": np.full((4, CAP, 3), np.nan)}, "points must be finite"),
    ({"terrain": np.zeros((SIZE, SIZE))}, "terrain must be a jaxpath.Terrain"),
])
def test_bad_input_is_refused_before_any_compiled_work(change, match):
    pts, counts = wiggly()
    args = {"terrain": FLAT, "points": pts, "counts": counts, "d_min": D_MIN, "d_max": D_MAX,
            **change}
    with count_compiles() as compiled, pytest.raises(ValueError, match=match):
        polish(args.pop("terrain"), args.pop("points"), args.pop("counts"), **args)
    assert compiled == []


def test_a_batch_of_terrains_needs_one_per_path():
    pts, counts = wiggly()
    two = stack([FLAT, BUMP])
    with pytest.raises(ValueError, match="a batch of 2 terrains needs as many paths, got 4"):
        polish(two, pts, counts, d_min=D_MIN, d_max=D_MAX)


# ------------------------------------------------------------------ zones and flight limits


def arcs(spec: tuple[tuple[int, float], ...], z: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    """Level arcs from SRC to DST bulging to ``y`` (``(count, y)`` each), padded to CAP."""
    pts = np.tile(np.asarray(DST, np.float32), (len(spec), CAP, 1))
    for i, (n, y) in enumerate(spec):
        k = np.linspace(0.0, 1.0, n)
        pts[i, :n] = np.column_stack([SRC[0] + k * (DST[0] - SRC[0]),
                                      SRC[1] + (y - SRC[1]) * np.sin(np.pi * k), np.full(n, z)])
        pts[i, 0], pts[i, n - 1] = SRC, DST
    return pts, np.array([n for n, _ in spec], np.int32)


def dense_curves(points: np.ndarray, counts: np.ndarray, samples: int = 20_001):
    """Per path ``(curve (samples, 3), c' , c'')`` of scipy's B-spline on the clamped uniform
    knots (no jaxpath code)."""
    out = []
    for p, n in zip(points, counts, strict=True):
        t = np.r_[np.zeros(4), np.arange(1, n - 3) / (n - 3), np.ones(4)]
        f, u = BSpline(t, p[:n].astype(np.float64), 3), np.linspace(0.0, 1.0, samples)
        out.append((f(u), f.derivative(1)(u), f.derivative(2)(u)))
    return out


def chord_length(curve: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())


def around_disc(a, b, centre, r: float) -> float:
    """The shortest plan path from ``a`` to ``b`` (``b`` the mirror image of ``a`` through
    the disc's centre, both outside it) that keeps out of the disc: two tangents and an arc."""
    d = float(np.hypot(*np.subtract(a, centre)))
    return 2.0 * np.sqrt(d * d - r * r) + r * (np.pi - 2.0 * np.arccos(r / d))


ZONE_R, ZONE_BUFFER = 6.0, 1.0
ZONE_PATHS = ((8, 36.0), (9, 12.0), (7, 38.0), (10, 10.0))  # round the north and the south


def test_a_polished_path_keeps_out_of_the_zones_and_gets_shorter():
    from jaxpath.zones import Cylinder, pack

    pts, counts = arcs(ZONE_PATHS)
    zones = [(pack([Cylinder((24.0, 24.0), ZONE_R)]), ZONE_BUFFER)]  # on the straight line
    q, m = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES, zones=zones)
    margin = 0.1 * (D_MAX - D_MIN)  # the polish's default margin
    for before, after in zip(dense_curves(pts, counts), dense_curves(q, m), strict=True):
        c = after[0]
        gap = np.hypot(c[:, 0] - 24.0, c[:, 1] - 24.0).min() - ZONE_R
        assert gap >= ZONE_BUFFER, gap  # the GA's buffer kept over the whole curve
        length = chord_length(c)
        assert length < chord_length(before[0])
        # No shorter than round the disc grown by the buffer; near that round the disc
        # grown by the buffer and the margin, where the penalty starts (44.61).
        low = around_disc(SRC[:2], DST[:2], (24.0, 24.0), ZONE_R + ZONE_BUFFER)
        high = around_disc(SRC[:2], DST[:2], (24.0, 24.0), ZONE_R + ZONE_BUFFER + margin)
        assert low <= length <= 1.01 * high, (low, length, high)
        g = c[:, 2]  # flat ground: the height is the clearance
        assert g.min() >= D_MIN and g.max() <= D_MAX
    # Other zones of the same count: positions, radii and buffers compile nothing.
    with count_compiles() as compiled:
        q2, m2 = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES,
                        zones=[(pack([Cylinder((20.0, 26.0), 4.0)]), 0.5)])
    assert compiled == []
    for c, _, _ in dense_curves(q2, m2):
        assert np.hypot(c[:, 0] - 20.0, c[:, 1] - 26.0).min() >= 4.5


def test_a_polish_with_a_climb_limit_keeps_the_climb_angle_within_it():
    from jaxpath.costs.limits import Climb

    # Level arcs north of the bump: within any limit, 8-18% longer than the polish's.
    pts, counts = arcs(((8, 40.0), (9, 42.0), (7, 38.0), (10, 41.0)))

    def steepest(points, cnt):  # degrees, from scipy's derivatives
        return np.array([np.degrees(np.arctan2(np.abs(d1[:, 2]), np.hypot(d1[:, 0], d1[:, 1]))
                                    ).max() for _, d1, _ in dense_curves(points, cnt)])

    free, fm = polish(BUMP, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES)
    limit = 5.0
    assert (steepest(free, fm) > limit + 2).all()  # unlimited, it climbs the bump's flank
    q, m = polish(BUMP, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES,
                  limits=[Climb(max_climb_deg=limit)])
    assert (steepest(q, m) <= limit).all(), steepest(q, m)
    assert (curve_length(q, m) < 0.95 * curve_length(pts, counts)).all()
    assert (curve_length(q, m) >= 0.999 * curve_length(free, fm)).all()  # the limit costs
    g = dense_clearance(BUMP_HEIGHTS, q, m)
    assert (g >= D_MIN).all() and (g <= D_MAX).all()
    with count_compiles() as compiled:  # another angle compiles nothing
        q2, m2 = polish(BUMP, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES,
                        limits=[Climb(max_climb_deg=3.0, max_descent_deg=4.0)])
    assert compiled == []
    for _, d1, _ in dense_curves(q2, m2):
        gamma = np.degrees(np.arctan2(d1[:, 2], np.hypot(d1[:, 0], d1[:, 1])))
        assert gamma.max() <= 3.0 and gamma.min() >= -4.0


def test_a_polish_with_a_turn_radius_keeps_the_curvature_within_it():
    from jaxpath.costs.limits import TurnRadius
    from jaxpath.zones import Cylinder, pack

    pts, counts = arcs(((8, 40.0), (9, 8.0), (10, 41.0), (10, 7.0)))
    zones = [(pack([Cylinder((24.0, 24.0), ZONE_R)]), ZONE_BUFFER)]

    def tightest(points, cnt):  # the smallest radius 1 / kappa, from scipy's derivatives
        return np.array([(np.linalg.norm(d1, axis=1) ** 3
                          / np.linalg.norm(np.cross(d1, d2), axis=1)).min()
                         for _, d1, d2 in dense_curves(points, cnt)])

    radius = 9.0  # the inputs' radii are 9.8..10.6 at their apex
    assert (tightest(pts, counts) >= radius).all()  # the inputs keep it
    free, fm = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES,
                      zones=zones)
    assert (tightest(free, fm) < radius).all()  # unlimited, it hugs the zone
    q, m = polish(FLAT, pts, counts, d_min=D_MIN, d_max=D_MAX, samples=SAMPLES, zones=zones,
                  limits=[TurnRadius(min_radius=radius)])
    assert (tightest(q, m) >= radius).all(), tightest(q, m)
    assert (curve_length(q, m) < curve_length(pts, counts)).all()
    for c, _, _ in dense_curves(q, m):
        assert np.hypot(c[:, 0] - 24.0, c[:, 1] - 24.0).min() >= ZONE_R + ZONE_BUFFER
