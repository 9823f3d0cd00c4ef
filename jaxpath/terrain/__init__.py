"""Terrains: the grid pytree, the paper's generators and loaders for real heightmaps."""

from jaxpath.terrain.generators import hill, midpoint
from jaxpath.terrain.geo import Georef
from jaxpath.terrain.grid import Terrain, bilinear, grid_coords, height_at
from jaxpath.terrain.loaders import Dem, load, read

__all__ = ["Dem", "Georef", "Terrain", "bilinear", "grid_coords", "height_at", "hill", "load",
           "midpoint", "read"]
