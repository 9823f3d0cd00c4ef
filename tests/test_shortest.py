"""The independent reference's own checks (tests/shortest.py): its exact segment check
against a plain dense sampling, and its exact references on a hand-made terrain."""

from __future__ import annotations

import numpy as np
from shortest import _Band, polyline_in_band, shortest


def test_the_exact_segment_check_agrees_with_a_dense_sampling():
    rng = np.random.default_rng(0)
    h = rng.random((12, 14)) * 10.0
    args = (h, (1.0, 1.5), (0.0, 0.0), 2.0, 12.0)
    e = 1500
    a = np.column_stack([rng.uniform(0, 13, e), rng.uniform(0, 16.5, e), rng.uniform(8, 20, e)])
    b = np.column_stack([rng.uniform(0, 13, e), rng.uniform(0, 16.5, e), rng.uniform(8, 20, e)])
    b[:300] = a[:300] + rng.normal(0.0, 0.3, (300, 3))  # short ones, inside a cell or two
    t = np.linspace(0.0, 1.0, 10001)[None, :, None]
    p = a[:, None] + t * (b - a)[:, None]
    for r in (None, 1):
        exact = _Band(*args, neighbourhood=r, exact=True).segments_exact(a, b)
        sampled = _Band(*args, neighbourhood=r).points_ok(p).all(axis=1)
        assert not (exact & ~sampled).any()  # never passes what a sample fails
        assert (sampled & ~exact).sum() <= 2  # what fails lies between 10001 samples
        assert 50 < exact.sum() < e - 50


def test_an_exact_reference_is_feasible_over_its_whole_length():
    # A ridge across the straight line, a band of 2..8: over it, or round its low end.
    y, x = np.mgrid[0:24, 0:24].astype(float)
    h = 12.0 * np.exp(-((x - 12.0) ** 2) / 8.0) * (y / 23.0)
    src, dst = (2.0, 12.0, h[12, 2] + 5.0), (21.0, 12.0, h[12, 21] + 5.0)
    kw = dict(d_min=2.0, d_max=8.0, neighbourhood=1)
    for reach in (1, 2):
        ref = shortest(h, 1.0, (0.0, 0.0), src, dst, reach=reach, exact=True, **kw)
        assert polyline_in_band(h, 1.0, (0.0, 0.0), ref.polyline, exact=True, **kw)
        assert ref.straight < ref.length < 1.3 * ref.straight
