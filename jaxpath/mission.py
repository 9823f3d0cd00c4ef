"""Traced mission data: what changes between plans of the same shapes.

A :class:`Mission` is a pytree of arrays, so two plans that differ only in its values (the
endpoints, the clearance band, the margin, the flight box's floor and ceiling) run the same
compiled program. Later mission data (no-fly zones, ground stations, areas) joins it here.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath.terrain import Terrain

__all__ = ["Mission", "box"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Mission:
    """Endpoints and band of one plan (every leaf a float32 array; a batch stacks them).

    Attributes:
      source, destination: ``(3,)`` world points (terrain units).
      d_min, d_max: the clearance band above the ground, scalars.
      margin: how far the GA narrows the band on each side, scalar (0 = the paper).
      z_floor, z_ceiling: the flight box in z, scalars; NaN means the lowest terrain height
        and the highest terrain height + 2 * d_max.

    Example:
      >>> m = Mission.create((0, 0, 10), (5, 5, 10), d_min=5.0, d_max=30.0)
      >>> float(m.d_max)
      30.0
    """

    source: jax.Array
    destination: jax.Array
    d_min: jax.Array
    d_max: jax.Array
    margin: jax.Array
    z_floor: jax.Array
    z_ceiling: jax.Array

    @classmethod
    def create(cls, source, destination, *, d_min: float, d_max: float, margin: float = 0.0,
               z_floor: float | None = None, z_ceiling: float | None = None) -> Mission:
        """A mission from plain numbers (``None`` floor or ceiling: the terrain's default)."""
        def f32(v):
            return np.asarray(np.nan if v is None else v, np.float32)

        return cls(source=np.asarray(source, np.float32),
                   destination=np.asarray(destination, np.float32),
                   d_min=f32(d_min), d_max=f32(d_max), margin=f32(margin),
                   z_floor=f32(z_floor), z_ceiling=f32(z_ceiling))

    @property
    def band(self) -> tuple[jax.Array, jax.Array]:
        """``(low, high)``: the band the GA flies in, narrowed by the margin on each side."""
        return self.d_min + self.margin, self.d_max - self.margin


def box(terrain: Terrain, mission: Mission) -> tuple[jax.Array, jax.Array]:
    """``(lower, upper)`` corners ``(3,)`` of the flight box (traceable)."""
    ny, nx = terrain.heights.shape
    h_lo, h_hi = terrain.height_range[0], terrain.height_range[1]
    z_lo = jnp.where(jnp.isnan(mission.z_floor), h_lo, mission.z_floor)
    z_hi = jnp.where(jnp.isnan(mission.z_ceiling), h_hi + 2.0 * mission.d_max,
                     mission.z_ceiling)
    lo = jnp.stack([terrain.origin[0], terrain.origin[1], z_lo])
    hi = jnp.stack([terrain.origin[0] + (nx - 1) * terrain.spacing[0],
                    terrain.origin[1] + (ny - 1) * terrain.spacing[1], z_hi])
    return lo.astype(jnp.float32), hi.astype(jnp.float32)
