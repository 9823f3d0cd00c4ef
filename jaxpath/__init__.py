"""jaxpath: JAX-vectorised genetic-algorithm planning of 3-D UAV paths over terrain.

The data's path: a :class:`Terrain` and :class:`CostSettings` → padded B-spline chromosomes
(:mod:`jaxpath.spline`) → the population's cost (:mod:`jaxpath.cost`).
"""

from jaxpath import terrain
from jaxpath.cost import CostSettings, Evaluation, evaluate, sample_curve
from jaxpath.terrain import Terrain

__all__ = ["CostSettings", "Evaluation", "Terrain", "evaluate", "sample_curve", "terrain"]
__version__ = "0.1.0"
