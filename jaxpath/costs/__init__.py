"""Cost terms that compose: one term per module, combined with weights.

:mod:`~jaxpath.costs.base` holds the term protocol (:func:`term`), the population's
:class:`Samples` and the weighted combination; the paper's terms are
:mod:`~jaxpath.costs.collision` (f1), :mod:`~jaxpath.costs.clearance` (f2 = f21 + f22),
:mod:`~jaxpath.costs.turning` (f3) and :mod:`~jaxpath.costs.length` (f4), listed in
:data:`~jaxpath.costs.settings.PAPER_TERMS`.
"""

from jaxpath.costs.base import (
    CostConfig,
    Evaluation,
    Samples,
    evaluate_population,
    is_term,
    normalise,
    term,
    weights,
)
from jaxpath.costs.clearance import Clearance
from jaxpath.costs.collision import Collision
from jaxpath.costs.length import Length
from jaxpath.costs.score import check_population, evaluate, sample_curve
from jaxpath.costs.settings import PAPER_TERMS, CostSettings
from jaxpath.costs.turning import Turning

__all__ = ["PAPER_TERMS", "Clearance", "Collision", "CostConfig", "CostSettings", "Evaluation",
           "Length", "Samples", "Turning", "check_population", "evaluate",
           "evaluate_population", "is_term", "normalise", "sample_curve", "term", "weights"]
