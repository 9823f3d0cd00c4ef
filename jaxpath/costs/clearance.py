"""The paper's f2 = f21 + f22: the clearance band above the ground (eqs. 9-11), a hard
constraint.

With ``d_s = z_s - h(x_s, y_s)`` and the band ``[d_min, d_max]`` narrowed by the mission's
margin on each side:

- ``f21 = sum_s max_k max(0, (d_min - |c_s - t_k|) / d_min)`` over the grid points ``t_k``
  within ``neighbourhood`` cells (Chebyshev, clipped to the grid) of the grid point nearest
  below ``c_s`` (the paper's neighbour points; r = 1 is 3 x 3);
- ``f22 = sum_s max(0, (d_s - d_max) / d_max)``.

Bound: ``S * (1 + max(0, (z_ceiling - h_min - d_max) / d_max))`` (each sample's f21 penalty
is at most 1, its f22 penalty at most that of a point at the ceiling over the lowest ground).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxpath.costs.base import Samples, term
from jaxpath.terrain import grid_coords


@term(name="clearance", constraint=True, static=("neighbourhood",))
class Clearance:
    """The band term; ``neighbourhood`` (static) is the f21 radius r in cells."""

    weight: float = 1.0
    neighbourhood: int = 1

    def check(self) -> None:
        r = self.neighbourhood
        if isinstance(r, bool) or not isinstance(r, int) or r < 0:
            raise ValueError(f"Clearance.neighbourhood={r!r} must be an integer >= 0")

    def penalty(self, s: Samples):
        d_min, d_max = s.mission.band
        t, x, y, z = s.terrain, s.x, s.y, s.z
        ny, nx = t.heights.shape
        fx, fy = grid_coords(t, x, y)
        cx = jnp.round(fx).astype(jnp.int32)
        cy = jnp.round(fy).astype(jnp.int32)
        flat = t.heights.reshape(-1)
        r = self.neighbourhood
        best = None
        for a in range(-r, r + 1):  # (2r + 1)^2 neighbours, unrolled: r is static
            jy = jnp.clip(cy + a, 0, ny - 1)
            dy2 = (y - (t.origin[1] + jy * t.spacing[1])) ** 2
            for b in range(-r, r + 1):
                jx = jnp.clip(cx + b, 0, nx - 1)
                dx2 = (x - (t.origin[0] + jx * t.spacing[0])) ** 2
                d2 = dx2 + dy2 + (z - jnp.take(flat, jy * nx + jx, mode="clip")) ** 2
                best = d2 if best is None else jnp.minimum(best, d2)
        f21 = jnp.maximum(0.0, (d_min - jnp.sqrt(best)) / d_min)
        f22 = jnp.maximum(0.0, (s.clearance - d_max) / d_max)
        return {"f21": f21, "f22": f22}

    def bound(self, s: Samples):
        _, d_max = s.mission.band
        h_min = jnp.min(s.terrain.heights)
        return s.samples * (1.0 + jnp.maximum(0.0, (s.upper[2] - h_min - d_max) / d_max))
