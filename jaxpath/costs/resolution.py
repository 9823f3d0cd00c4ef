"""Sample resolution: consecutive curve samples at most ``max_step_cells`` grid cells apart,
a hard constraint.

The GA's terms see the terrain only at its S samples, and a B-spline's samples bunch up
where its control points do: a path can then leap a ridge between two samples kilometres
apart and still score as feasible (seen on a real DEM: 300 samples, 2.5 km steps, 325 m under
a ridge on the dense check). Bounding every step by a few cells keeps what the terms see
close to what the certificate (:mod:`jaxpath.certify`) checks.

Per step ``k`` the penalty is ``max(0, |c_{k+1} - c_k| / (max_step_cells * cell) - 1)`` with
``cell`` the smaller grid spacing, given to the step's later sample; bound ``S`` times the
box diagonal in steps.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxpath.costs.base import Samples, term


@term(name="resolution", constraint=True)
class Resolution:
    """``max_step_cells``: the longest step between samples, in grid cells (> 0)."""

    max_step_cells: float = 4.0
    weight: float = 1.0

    def check(self) -> None:
        v = self.max_step_cells
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < float("inf"):
            raise ValueError(f"Resolution.max_step_cells={v!r} must be a finite number > 0")

    def _step(self, s: Samples):
        return self.max_step_cells * jnp.min(s.terrain.spacing)

    def penalty(self, s: Samples):
        d = jnp.diff(s.planes, axis=-1)
        step = jnp.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])  # (N, S - 1)
        over = jnp.maximum(0.0, step / self._step(s) - 1.0)
        return jnp.concatenate([jnp.zeros_like(over[:, :1]), over], axis=1)

    def bound(self, s: Samples):
        return s.samples * jnp.linalg.norm(s.upper - s.lower) / self._step(s)
