"""jaxpath: JAX-vectorised genetic-algorithm planning of 3-D UAV paths over terrain.

The data's path: a :class:`Terrain` (:mod:`jaxpath.terrain`) and :class:`CostSettings` →
padded B-spline chromosomes (:mod:`jaxpath.spline`) → the population's cost
(:mod:`jaxpath.cost`) → GA operators and generations (:mod:`jaxpath.operators`,
:mod:`jaxpath.ga`) → batched runs (:func:`run`) → saved results (:mod:`jaxpath.io`).
"""

from jaxpath import terrain
from jaxpath.cost import CostSettings, Evaluation, evaluate, sample_curve
from jaxpath.ga import STRATEGIES, GASettings
from jaxpath.io import load_result, save_result
from jaxpath.planner import Result, dense_check, run
from jaxpath.terrain import Terrain

__all__ = [
    "STRATEGIES",
    "CostSettings",
    "Evaluation",
    "GASettings",
    "Result",
    "Terrain",
    "dense_check",
    "evaluate",
    "load_result",
    "run",
    "sample_curve",
    "save_result",
    "terrain",
]
__version__ = "0.1.0"
