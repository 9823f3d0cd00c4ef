"""``Result``: a batch of runs' best paths, records and settings, with terms by name."""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxpath.certify import Certificate
from jaxpath.costs import CostSettings
from jaxpath.ga import GASettings, GAState, Records

__all__ = ["Result"]


@dataclasses.dataclass(frozen=True)
class Result:
    """A batch of B runs, on the host (NumPy arrays lead with B); T cost terms, C of them
    hard constraints.

    Attributes:
      term_names: the T term names; constraint_names: the C hard constraints' names.
      best_points: ``(B, n_max, 3)``; best_counts: ``(B,)``.
      best_terms: ``(B, T)`` raw terms of each run's best path (at the GA's samples).
      best_normalised: ``(B, T)`` its normalised terms; best_cost: ``(B,)`` its cost.
      best_satisfied: ``(B, C)`` bool, each constraint at the GA's samples.
      history: :class:`~jaxpath.ga.Records` with ``(B, G, ...)`` leaves.
      final: the final :class:`~jaxpath.ga.GAState` (``(B, ...)`` leaves).
      dense: ``(B, T)`` raw terms of the best paths on the dense re-check (true band, no
        margin); dense_satisfied: ``(B, C)``; dense_samples: its sample count.
      certificate: the best paths' clearance over their whole curves
        (:class:`~jaxpath.certify.Certificate`: sampled range, bound, verdict).
      seeds: ``(B,)``; strategies: ``(B,)`` strategy indices.
      polished: ``(B,)`` bool, the best path is the GA's polished (``GASettings.
        polish_steps``), kept because it is safe and no longer.
      cost_settings, ga_settings: the settings.
      wall_s: wall time of the run (compile included).
    """

    term_names: tuple[str, ...]
    constraint_names: tuple[str, ...]
    best_points: np.ndarray
    best_counts: np.ndarray
    best_terms: np.ndarray
    best_normalised: np.ndarray
    best_cost: np.ndarray
    best_satisfied: np.ndarray
    history: Records
    final: GAState
    dense: np.ndarray
    dense_satisfied: np.ndarray
    dense_samples: int
    certificate: Certificate
    seeds: np.ndarray
    strategies: np.ndarray
    cost_settings: CostSettings
    ga_settings: GASettings
    wall_s: float = 0.0
    polished: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.polished is None:  # a result built without the polish: nothing polished
            object.__setattr__(self, "polished", np.zeros(np.shape(self.seeds), bool))

    @property
    def feasible(self) -> np.ndarray:
        """``(B,)`` bool: the best path satisfies every constraint at the GA's samples."""
        return self.best_satisfied.all(axis=1)

    @property
    def dense_feasible(self) -> np.ndarray:
        """``(B,)`` bool: the best path satisfies every constraint on the dense curve."""
        return self.dense_satisfied.all(axis=1)

    @property
    def safe(self) -> np.ndarray:
        """``(B,)`` bool: the best path passes the dense re-check and its clearance is
        certified inside the band over the whole curve."""
        return self.dense_feasible & self.certificate.certified

    def terms(self, i: int = 0, *, dense: bool = False) -> dict[str, float]:
        """Run ``i``'s raw terms by name (at the GA's samples, or on the dense check)."""
        row = (self.dense if dense else self.best_terms)[i]
        return {n: float(v) for n, v in zip(self.term_names, row, strict=True)}

    def path(self, i: int = 0) -> np.ndarray:
        """Control points ``(n, 3)`` of run ``i``'s best path."""
        return self.best_points[i, : self.best_counts[i]]
