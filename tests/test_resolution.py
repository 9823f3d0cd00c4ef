"""The resolution constraint (consecutive samples at most k cells apart) against NumPy."""

from __future__ import annotations

import numpy as np
import pytest

import jaxpath
from jaxpath import presets
from jaxpath.costs.resolution import Resolution


def test_resolution_penalty_against_numpy_steps():
    t = jaxpath.Terrain.from_array(np.zeros((20, 30)), spacing=(3.0, 2.0))
    cs = presets.PAPER_COST.replace(samples=40, max_points=8, max_step_cells=1.5)
    rng = np.random.default_rng(3)
    pts = np.zeros((3, 8, 3), np.float32)
    counts = np.array([5, 8, 6], np.int32)
    for i, n in enumerate(counts):
        pts[i, :n] = rng.uniform([0, 0, 5], [87, 38, 20], (n, 3))
    pts[2, 1:4] = pts[2, 1]  # a triple point: the samples bunch up and then leap
    ev = jaxpath.evaluate(t, pts, counts, cs)
    curve = np.asarray(jaxpath.sample_curve(pts, counts, cs), np.float64)
    step = np.linalg.norm(np.diff(curve, axis=1), axis=-1)
    want = np.maximum(0.0, step / (1.5 * 2.0) - 1.0).sum(axis=1)  # the smaller spacing, 2
    np.testing.assert_allclose(np.asarray(ev.term("resolution")), want, rtol=1e-4, atol=1e-5)
    assert want.min() > 0  # random paths over 87 units in 39 steps leap more than 3 units
    ev = jaxpath.evaluate(t, pts, counts, cs.replace(max_step_cells=1e3))
    assert np.all(np.asarray(ev.term("resolution")) == 0)
    assert np.asarray(ev.satisfied)[:, ev.constraints.index("resolution")].all()


def test_max_step_cells_setting_adds_the_constraint_and_validates():
    cs = presets.PAPER_COST.replace(max_step_cells=4)
    assert [t.name for t in cs.terms()][-1] == "resolution"
    assert "resolution" not in [t.name for t in presets.PAPER_COST.terms()]
    assert presets.SAFE_COST.max_step_cells == 4.0
    with pytest.raises(ValueError, match=r"max_step_cells=0: must be None or a finite"):
        presets.PAPER_COST.replace(max_step_cells=0)
    with pytest.raises(ValueError, match=r"Resolution.max_step_cells=-1"):
        Resolution(max_step_cells=-1).check()
    with pytest.raises(ValueError, match=r"'resolution' is a built-in one"):
        presets.PAPER_COST.replace(extra_terms=(Resolution(),))
