"""Cost terms defined outside the package: they compose with the paper's terms, travel in
results by name, steer the plan, and their numbers are traced (no recompilation)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from compiles import count_compiles

import jaxpath
from jaxpath import costs, presets


@costs.term(name="ceiling", constraint=True)
class Ceiling:
    """Stay below the plane ``z = z_max``: per sample, how far above it."""

    z_max: float
    weight: float = 1.0

    def penalty(self, s: costs.Samples):
        return jnp.maximum(0.0, s.z - self.z_max)

    def bound(self, s: costs.Samples):
        return s.samples * jnp.maximum(s.upper[2] - self.z_max, 1e-6)


@costs.term(name="altitude", constraint=False)
class MeanAltitude:
    """Prefer low flight: the mean height above the ground, per path (an objective)."""

    weight: float = 1.0

    def penalty(self, s: costs.Samples):
        return jnp.mean(s.clearance, axis=-1)

    def bound(self, s: costs.Samples):
        return s.upper[2] - jnp.min(s.terrain.heights)


def _ridge_terrain() -> jaxpath.Terrain:
    """Flat ground crossed by a 30-high north-south ridge with a low pass at its south end:
    the straight line climbs over the ridge; below z = 25 the path must take the pass."""
    y, x = np.mgrid[0:48, 0:48]
    ridge = 30.0 * np.exp(-(((x - 24.0) / 3.0) ** 2))
    gap = 1.0 - 0.9 * np.exp(-(((y - 5.0) / 4.0) ** 2))
    return jaxpath.Terrain.from_array(ridge * gap)


TERRAIN = _ridge_terrain()
SRC, DST = (3.0, 30.0, 8.0), (44.0, 30.0, 8.0)
CS = presets.SAFE_COST.replace(d_min=2.0, d_max=40.0, margin=0.5, samples=64, max_points=10)
GS = presets.SAFE_GA.replace(population=64, generations=300, offspring_pairs=8)
SEEDS = range(4)


def test_extra_terms_evaluate_by_name_against_numpy():
    cs = CS.replace(extra_terms=(Ceiling(z_max=20.0, weight=2.0), MeanAltitude(weight=0.5)))
    pts = np.zeros((2, cs.max_points, 3), np.float32)
    pts[:, :5] = [[3, 30, 8], [15, 10, 30], [24, 30, 50], [33, 38, 30], [44, 30, 8]]
    pts[1, :5, 2] = 10.0  # all below the ceiling
    ev = jaxpath.evaluate(TERRAIN, pts, np.array([5, 5]), cs)
    assert ev.names == ("collision", "clearance", "turning", "length", "ground", "resolution",
                        "ceiling", "altitude")
    assert ev.constraints == ("collision", "clearance", "turning", "ground", "resolution",
                              "ceiling")
    curve = np.asarray(jaxpath.sample_curve(pts, np.array([5, 5]), cs), np.float64)
    want = np.maximum(0.0, curve[..., 2] - 20.0).sum(axis=1)
    np.testing.assert_allclose(np.asarray(ev.term("ceiling")), want, rtol=1e-5, atol=1e-4)
    ground = TERRAIN.height(curve[..., 0], curve[..., 1])
    np.testing.assert_allclose(np.asarray(ev.term("altitude")),
                               (curve[..., 2] - ground).mean(axis=1), rtol=1e-4)
    assert float(ev.term("ceiling")[0]) > 0 and float(ev.term("ceiling")[1]) == 0
    # The ceiling is a constraint: it decides feasibility, and weighs in the cost.
    k = ev.constraints.index("ceiling")
    assert not bool(ev.satisfied[0, k]) and bool(ev.satisfied[1, k])
    np.testing.assert_allclose(np.asarray(ev.cost),
                               np.asarray(ev.normalised) @ [1, 1, 1, 1, 1, 1, 2.0, 0.5],
                               rtol=1e-5)


def test_a_ceiling_term_keeps_the_plan_below_a_plane_the_default_plan_crosses():
    default = jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS)
    top = [jaxpath.sample_curve(default.best_points, default.best_counts, CS)]
    z_default = np.asarray(top[0])[..., 2].max(axis=1)
    ceiling = 25.0
    assert (z_default > ceiling).any()  # the default plan climbs over the hill
    cs = CS.replace(extra_terms=(Ceiling(z_max=ceiling),))
    r = jaxpath.run(TERRAIN, SRC, DST, cs, GS, SEEDS)
    assert r.term_names[-1] == "ceiling" and r.constraint_names[-1] == "ceiling"
    # Every run that found a feasible path flies it below the plane, through the pass inside
    # the band (run 3 of these 4 finds none in 300 generations: it ends over the ridge).
    ok = r.dense_feasible
    assert ok.sum() >= 3, r.dense_satisfied
    below = r.dense_satisfied[:, r.constraint_names.index("ceiling")]
    assert below[ok].all(), r.dense_satisfied
    dense = np.asarray(jaxpath.sample_curve(r.best_points, r.best_counts,
                                            cs.replace(samples=r.dense_samples)))
    assert (dense[ok][..., 2] <= ceiling + 1e-4).all()  # every dense sample below it
    # Another ceiling is only a new number: nothing compiles again.
    with count_compiles() as compiled:
        jaxpath.run(TERRAIN, SRC, DST, CS.replace(extra_terms=(Ceiling(z_max=30.0),)),
                    GS.replace(generations=300), SEEDS)
    assert compiled == []


@pytest.mark.parametrize("bad,match", [
    ((Ceiling(z_max=1.0), Ceiling(z_max=2.0)), "repeated: \\['ceiling'\\]"),
    ((Ceiling(z_max=1.0, weight=-1.0),), "weight=-1.0"),
    (("ceiling",), "is not a cost term"),
])
def test_bad_extra_terms_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        CS.replace(extra_terms=bad)


def test_all_weights_zero_is_refused():
    with pytest.raises(ValueError, match="every cost term's weight is 0"):
        CS.replace(weights=(0.0, 0.0, 0.0, 0.0), max_step_cells=None, ground_clearance=False)


def test_a_term_needs_a_weight_and_its_methods():
    with pytest.raises(TypeError, match="needs a weight field"):
        @costs.term(name="nothing")
        class NoWeight:
            def penalty(self, s):
                return s.z

            def bound(self, s):
                return 1.0
