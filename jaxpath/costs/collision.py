"""The paper's f1: curve samples at or below the ground (eq. 8), a hard constraint."""

from __future__ import annotations

import jax.numpy as jnp

from jaxpath.costs.base import Samples, term


@term(name="collision", constraint=True)
class Collision:
    """``f1 = #{s : z_s - h(x_s, y_s) <= 0}``; bound ``S`` (every sample underground)."""

    weight: float = 1.0

    def penalty(self, s: Samples):
        return (s.clearance <= 0).astype(jnp.float32)

    def bound(self, s: Samples):
        return jnp.float32(s.samples)
