"""Per-segment and per-control-point costs, which steer the knowledge-based mutations.

Segment ``j`` lies between control points ``j`` and ``j + 1`` and owns the samples between
their Greville abscissae (:func:`jaxpath.spline.sample_segments`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["point_costs", "segment_sums"]


def segment_sums(sample_cost: jax.Array, segments: jax.Array, n_segments: int) -> jax.Array:
    """Sum ``sample_cost`` ``(..., S)`` per segment index ``segments`` ``(..., S)``:
    ``(..., n_segments)``."""
    owned = segments[..., None] == jnp.arange(n_segments)
    return jnp.sum(jnp.where(owned, sample_cost[..., None], 0.0), axis=-2)


def point_costs(segment_cost: jax.Array, counts: jax.Array) -> jax.Array:
    """Cost of each control point, the sum of its two segments: ``(N, max_points)``.

    Only interior points ``1 .. counts - 2`` get a cost; the ends and padding get ``-inf`` so
    an ``argmax`` picks an interior point.
    """
    n_max = segment_cost.shape[1] + 1
    pad = jnp.zeros_like(segment_cost[:, :1])
    left = jnp.concatenate([pad, segment_cost], axis=1)  # segment i - 1
    right = jnp.concatenate([segment_cost, pad], axis=1)  # segment i
    k = jnp.arange(n_max)
    interior = (k[None, :] >= 1) & (k[None, :] <= counts[:, None] - 2)
    return jnp.where(interior, left + right, -jnp.inf)
