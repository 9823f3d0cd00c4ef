"""jaxpath: JAX-vectorised genetic-algorithm planning of 3-D UAV paths over terrain.

The data's path: a :class:`Terrain` (:mod:`jaxpath.terrain`), a mission and
:class:`CostSettings` / :class:`GASettings` (:mod:`jaxpath.presets`) → padded B-spline
chromosomes (:mod:`jaxpath.spline`) → the cost terms (:mod:`jaxpath.costs`) → GA operators
and generations (:mod:`jaxpath.operators`, :mod:`jaxpath.ga`) → batched runs and the dense
re-check (:mod:`jaxpath.planner`) → a :class:`Result` → files and figures
(:mod:`jaxpath.io`, :mod:`jaxpath.plotting`).
"""

from jaxpath import costs, presets, terrain
from jaxpath.costs import CostSettings, Evaluation, evaluate, sample_curve
from jaxpath.ga import STRATEGIES, GASettings
from jaxpath.io import load_result, save_result
from jaxpath.mission import Mission
from jaxpath.planner import dense_check, run
from jaxpath.result import Result
from jaxpath.terrain import Terrain

__all__ = [
    "STRATEGIES",
    "CostSettings",
    "Evaluation",
    "GASettings",
    "Mission",
    "Result",
    "Terrain",
    "costs",
    "dense_check",
    "evaluate",
    "load_result",
    "presets",
    "run",
    "sample_curve",
    "save_result",
    "terrain",
]
__version__ = "0.2.0"
