"""The Terrain pytree: a regular height grid with bilinear lookup.

World frame: x east, y north, z up. ``heights[iy, ix]`` is the height of the grid point at
``(origin[0] + ix * spacing[0], origin[1] + iy * spacing[1])`` (the origin is the centre of
cell (0, 0)). Every field is an array, so terrains of one grid shape share a compiled program
and can be stacked and vmapped.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Terrain", "bilinear", "grid_coords", "height_at"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Terrain:
    """A height grid.

    Attributes:
      heights: ``(ny, nx)`` float32, metres (or any length unit, used consistently).
      spacing: ``(2,)`` float32 grid spacing ``(dx, dy)``, > 0.
      origin: ``(2,)`` float32 world ``(x, y)`` of grid point ``(0, 0)``.
      height_range: ``(2,)`` float32 the lowest and highest height, computed once here so
        that the flight box's defaults do not reduce the whole grid at every evaluation
        (20% of a generation on a 4000 x 4000 DEM).

    Example:
      >>> t = Terrain.from_array(np.zeros((8, 8)), spacing=2.0)
      >>> t.extent
      (0.0, 14.0, 0.0, 14.0)
    """

    heights: jax.Array
    spacing: jax.Array
    origin: jax.Array
    height_range: jax.Array

    @classmethod
    def from_array(
        cls,
        heights: np.ndarray,
        spacing: float | tuple[float, float] = 1.0,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> Terrain:
        """Validate and wrap a 2-D height array (host-side checks, before any compiled work)."""
        h = np.asarray(heights)
        if h.ndim != 2:
            raise ValueError(f"heights must be 2-D (ny, nx), got shape {h.shape}")
        if h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"heights must be at least 2 x 2, got shape {h.shape}")
        if not np.issubdtype(h.dtype, np.number) or np.issubdtype(h.dtype, np.complexfloating):
            raise ValueError(f"heights must be real numbers, got dtype {h.dtype}")
        bad = ~np.isfinite(h)
        if bad.any():
            iy, ix = np.argwhere(bad)[0]
            raise ValueError(
                f"heights must be finite: {int(bad.sum())} NaN/inf values, first at "
                f"[iy={iy}, ix={ix}] = {h[iy, ix]}"
            )
        if np.abs(h).max() > np.finfo(np.float32).max:
            raise ValueError(
                f"heights must fit float32: max |height| {np.abs(h).max()} > "
                f"{np.finfo(np.float32).max}"
            )
        try:
            sp = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,))
        except (TypeError, ValueError):
            raise ValueError(
                f"spacing must be a number or a pair (dx, dy) of numbers > 0, got {spacing!r}"
            ) from None
        if not np.all(np.isfinite(sp)) or np.any(sp <= 0):
            raise ValueError(f"spacing must be finite and > 0, got {spacing!r}")
        try:
            org = np.asarray(origin, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"origin must be two finite numbers (x, y), got {origin!r}") from None
        if org.shape != (2,) or not np.all(np.isfinite(org)):
            raise ValueError(f"origin must be two finite numbers (x, y), got {origin!r}")
        return cls(
            heights=jnp.asarray(h, dtype=jnp.float32),
            spacing=jnp.asarray(sp, dtype=jnp.float32),
            origin=jnp.asarray(org, dtype=jnp.float32),
            height_range=jnp.asarray([h.min(), h.max()], dtype=jnp.float32),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return tuple(self.heights.shape[-2:])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid points, host floats."""
        ny, nx = self.shape
        ox, oy = (float(v) for v in np.asarray(self.origin))
        dx, dy = (float(v) for v in np.asarray(self.spacing))
        return (ox, ox + (nx - 1) * dx, oy, oy + (ny - 1) * dy)

    def contains(self, x: float, y: float) -> bool:
        """Whether world ``(x, y)`` lies inside the grid's extent (host-side)."""
        x0, x1, y0, y1 = self.extent
        return bool(x0 <= x <= x1 and y0 <= y <= y1)

    def crop(self, x_min: float, x_max: float, y_min: float, y_max: float) -> Terrain:
        """The smallest sub-grid whose grid points cover ``[x_min, x_max] x [y_min,
        y_max]`` (clipped to this grid, at least 2 x 2), in the same frame (host-side).

        Heights inside the box are unchanged, so a mission far from the DEM's edges plans
        on its corridor alone (less to copy, to reduce and to certify).

        Example:
          >>> t = Terrain.from_array(np.arange(100.0).reshape(10, 10), spacing=2.0)
          >>> c = t.crop(3.0, 7.0, 0.0, 4.0)
          >>> c.shape, c.extent
          ((3, 4), (2.0, 8.0, 0.0, 4.0))
        """
        bounds = (x_min, x_max, y_min, y_max)
        if not all(np.isfinite(bounds)) or x_max < x_min or y_max < y_min:
            raise ValueError(f"crop box {bounds} must be finite with min <= max")
        h = np.asarray(self.heights)
        ny, nx = h.shape
        (ox, oy), (dx, dy) = np.asarray(self.origin, np.float64), np.asarray(self.spacing,
                                                                             np.float64)

        def span(lo: float, hi: float, o: float, d: float, n: int) -> tuple[int, int]:
            i0 = int(np.clip(np.floor((lo - o) / d), 0, n - 2))
            i1 = int(np.clip(np.ceil((hi - o) / d), i0 + 1, n - 1))
            return i0, i1

        ix0, ix1 = span(x_min, x_max, ox, dx, nx)
        iy0, iy1 = span(y_min, y_max, oy, dy, ny)
        return Terrain.from_array(h[iy0:iy1 + 1, ix0:ix1 + 1], spacing=(dx, dy),
                                  origin=(ox + ix0 * dx, oy + iy0 * dy))

    def height(self, x, y) -> np.ndarray:
        """Bilinear height at world ``(x, y)`` on the host (NumPy float64, any matching
        shapes; clamped like :func:`height_at`, the traceable form). Host checks and plots
        use this one, so they compile nothing."""
        h = np.asarray(self.heights, np.float64)
        if h.ndim != 2:
            raise ValueError(f"height needs one terrain; got heights of shape {h.shape}")
        ny, nx = h.shape
        (ox, oy), (dx, dy) = np.asarray(self.origin, np.float64), np.asarray(self.spacing,
                                                                             np.float64)
        fx = np.clip((np.asarray(x, np.float64) - ox) / dx, 0.0, nx - 1.0)
        fy = np.clip((np.asarray(y, np.float64) - oy) / dy, 0.0, ny - 1.0)
        ix = np.clip(np.floor(fx), 0, nx - 2).astype(np.int64)
        iy = np.clip(np.floor(fy), 0, ny - 2).astype(np.int64)
        tx, ty = fx - ix, fy - iy
        return ((h[iy, ix] * (1 - tx) + h[iy, ix + 1] * tx) * (1 - ty)
                + (h[iy + 1, ix] * (1 - tx) + h[iy + 1, ix + 1] * tx) * ty)


def grid_coords(terrain: Terrain, x: jax.Array, y: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Fractional grid coordinates ``(fx, fy)`` of world ``(x, y)``, clamped to the grid."""
    ny, nx = terrain.heights.shape
    # Times the reciprocal, spelled out: XLA rewrites a division by a broadcast scalar into
    # this product only where it sees the broadcast, so the quotient's last bit would
    # depend on how the program around it compiled (one device or several, batch sizes).
    inv = 1.0 / terrain.spacing
    fx = jnp.clip((x - terrain.origin[0]) * inv[0], 0.0, nx - 1.0)
    fy = jnp.clip((y - terrain.origin[1]) * inv[1], 0.0, ny - 1.0)
    return fx, fy


def height_at(terrain: Terrain, x: jax.Array, y: jax.Array) -> jax.Array:
    """Bilinear terrain height at world ``(x, y)`` (any matching shapes).

    Points outside the grid take the height at the nearest edge (clamped coordinates).
    """
    return bilinear(terrain, *grid_coords(terrain, x, y))


def bilinear(terrain: Terrain, fx: jax.Array, fy: jax.Array) -> jax.Array:
    """Bilinear terrain height at fractional grid coordinates (from :func:`grid_coords`)."""
    h = terrain.heights
    ny, nx = h.shape
    ix = jnp.clip(jnp.floor(fx), 0, nx - 2).astype(jnp.int32)
    iy = jnp.clip(jnp.floor(fy), 0, ny - 2).astype(jnp.int32)
    tx = fx - ix
    ty = fy - iy
    # Flat takes: they trace in half the time of 2-D fancy indexing (same gathered values).
    flat = h.reshape(-1)
    base = iy * nx + ix
    h00, h01, h10, h11 = (jnp.take(flat, base + d, mode="clip") for d in (0, 1, nx, nx + 1))
    return (h00 * (1 - tx) + h01 * tx) * (1 - ty) + (h10 * (1 - tx) + h11 * tx) * ty
