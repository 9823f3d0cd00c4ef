"""Ground clearance: every sample at least the band's floor above the ground, a hard
constraint (the safe mode's; the paper has none).

The paper's f21 (:mod:`jaxpath.costs.clearance`) keeps ``d_min`` from the grid points near
each sample, in 3-D. On cells much wider than ``d_min`` a sample half-way between grid
points then meets it while flying a few metres over the ground (seen on matplotlib's
``topobathy.npz``, cells of 2.4 km: the GA's best paths 3 m over a ridge between two grid
points, feasible at every one of 5000 samples). The certificate (:mod:`jaxpath.certify`)
checks the height over the bilinear ground, ``z - h(x, y) >= d_min``; this term asks the
GA for the same at its samples.

Per sample ``max(0, (lo - d_s) / lo)`` with ``d_s = z_s - h(x_s, y_s)`` and ``lo`` the
band's floor narrowed by the margin; bound ``S * (1 + max(0, (h_max - z_floor) / lo))``
(a sample at the flight box's floor under the highest ground).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxpath.costs.base import Samples, term


@term(name="ground", constraint=True)
class GroundClearance:
    """The band's floor over the bilinear ground at every sample (no settings)."""

    weight: float = 1.0

    def penalty(self, s: Samples):
        lo, _ = s.mission.band
        return jnp.maximum(0.0, (lo - s.clearance) / lo)

    def bound(self, s: Samples):
        lo, _ = s.mission.band
        h_max = jnp.max(s.terrain.heights)
        return s.samples * (1.0 + jnp.maximum(0.0, (h_max - s.lower[2]) / lo))
