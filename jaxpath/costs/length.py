"""The paper's f4: the curve's length (eq. 13), an objective.

Normalised as ``(f4 - L0) / (L_max - L0)``, clipped to [0, 1], with ``L0`` the
source-destination distance and ``L_max = (max_points - 1) * box diagonal`` (a clamped
B-spline is never longer than its control polygon, whose points lie in the box).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxpath.costs.base import Samples, term


@term(name="length", constraint=False)
class Length:
    """``f4 = sum_s |c_{s+1} - c_s|`` (terrain units), per path."""

    weight: float = 1.0

    def penalty(self, s: Samples):
        d = jnp.diff(s.planes, axis=-1)
        return jnp.sum(jnp.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), axis=-1)

    def lower(self, s: Samples):
        dst = jnp.take_along_axis(s.points, (s.counts - 1)[:, None, None], axis=1)[:, 0]
        return jnp.linalg.norm(dst - s.points[:, 0], axis=-1)

    def bound(self, s: Samples):
        return (s.config.max_points - 1) * jnp.linalg.norm(s.upper - s.lower)
