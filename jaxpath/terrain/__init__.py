"""Terrains: the grid pytree, the paper's generators and loaders for real heightmaps."""

from jaxpath.terrain.generators import hill, midpoint
from jaxpath.terrain.grid import Terrain, bilinear, grid_coords, height_at
from jaxpath.terrain.loaders import load

__all__ = ["Terrain", "bilinear", "grid_coords", "height_at", "hill", "load", "midpoint"]
