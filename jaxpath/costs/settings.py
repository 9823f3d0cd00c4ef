"""``CostSettings``: the user's way to say what a path costs (frozen, validated on the host).

The settings split into a static :class:`~jaxpath.costs.base.CostConfig` (shapes, the
normalisation mode), the traced cost terms (:meth:`CostSettings.terms`: weights, angle,
extra terms) and the traced :class:`~jaxpath.mission.Mission` numbers (band, margin, box),
so plans that differ only in numbers share one compiled program.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from jaxpath import spline
from jaxpath.costs import clearance, collision, ground, length, resolution, turning
from jaxpath.costs.base import NORMALISATIONS, CostConfig, Normalisation, check_terms
from jaxpath.mission import Mission

__all__ = ["PAPER_TERMS", "CostSettings"]

PAPER_TERMS: tuple[tuple[str, Callable[[CostSettings, float], Any]], ...] = (
    ("collision", lambda cs, w: collision.Collision(weight=w)),
    ("clearance", lambda cs, w: clearance.Clearance(weight=w, neighbourhood=cs.neighbourhood)),
    ("turning", lambda cs, w: turning.Turning(weight=w, min_angle_deg=cs.min_angle_deg,
                                              stop_turns=cs.stop_turns)),
    ("length", lambda cs, w: length.Length(weight=w)),
)
"""The paper's four terms f1..f4, each made from the settings and its weight: a new built-in
term is one module and one entry here."""


@dataclasses.dataclass(frozen=True)
class CostSettings:
    """Frozen, hashable cost settings.

    Attributes:
      d_min: safety distance to the ground, terrain units (default 5).
      d_max: maximum height above ground (default 30), ``> d_min``.
      min_angle_deg: smallest allowed angle Θ between consecutive curve steps, degrees in
        (0, 180) (default 120).
      samples: curve samples S (default 100; static: a new value compiles once).
      neighbourhood: radius r, in cells, of the f21 neighbour grid points (default 1; static).
      weights: one weight per paper term, ``(w1, w2, w3, w4)`` for collision, clearance,
        turning, length (default equal, as in the paper).
      normalisation: ``"bounds"`` (default) or ``"population"`` (eq. 14 over the population).
      min_points, max_points: control-point count range, ``4 <= min_points <= max_points``
        (default 5..16; static). Chromosome capacity is ``max_points``.
      z_floor, z_ceiling: the flight box in z; ``None`` means the lowest terrain height and
        the highest terrain height + 2 * d_max.
      margin: how far the GA narrows the band on each side, to ``[d_min + margin, d_max -
        margin]``, terrain units (default 0 = the paper); the dense re-check
        (:func:`jaxpath.dense_check`) always uses the true band.
      stop_turns: a turn made at a stop (coincident samples) is measured between the
        arriving and the leaving direction (default True; see :mod:`jaxpath.costs.turning`).
      max_step_cells: when set, a hard constraint that consecutive curve samples lie at most
        this many grid cells apart (:mod:`jaxpath.costs.resolution`: the terms cannot miss
        a ridge between samples), after the paper's terms; ``None`` (default, the paper):
        none.
      ground_clearance: when True, a hard constraint that every sample flies at least the
        band's floor (narrowed by the margin) over the bilinear ground
        (:mod:`jaxpath.costs.ground`: the paper's f21 only keeps ``d_min`` from the grid
        points, which cells wider than ``d_min`` leave far apart), after the paper's terms;
        default False (the paper).
      extra_terms: further cost terms (see :func:`jaxpath.costs.term`), after the paper's.

    Only ``samples``, ``min_points``, ``max_points``, ``normalisation``, ``neighbourhood``,
    ``stop_turns``, ``ground_clearance``, whether ``max_step_cells`` is set and which extra
    terms exist shape the compiled program; every other
    number is traced.

    Example:
      >>> s = CostSettings(d_min=5.0, d_max=30.0, samples=64)
      >>> [t.name for t in s.terms()]
      ['collision', 'clearance', 'turning', 'length']
    """

    d_min: float = 5.0
    d_max: float = 30.0
    min_angle_deg: float = 120.0
    samples: int = 100
    neighbourhood: int = 1
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    normalisation: Normalisation = "bounds"
    min_points: int = 5
    max_points: int = 16
    z_floor: float | None = None
    z_ceiling: float | None = None
    margin: float = 0.0
    stop_turns: bool = True
    max_step_cells: float | None = None
    ground_clearance: bool = False
    extra_terms: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"CostSettings.{name}={getattr(self, name)!r}: {why}")

        for name in ("d_min", "d_max", "min_angle_deg", "margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad(name, "must be a finite number")
        if self.d_min <= 0:
            raise bad("d_min", "must be > 0")
        if self.d_max <= self.d_min:
            raise bad("d_max", f"must be > d_min={self.d_min!r}")
        if self.margin < 0 or self.d_min + self.margin >= self.d_max - self.margin:
            raise bad("margin", f"must be >= 0 and leave a band: d_min + margin < d_max - margin "
                                f"(d_min={self.d_min}, d_max={self.d_max})")
        if not 0 < self.min_angle_deg < 180:
            raise bad("min_angle_deg", "must lie in (0, 180) degrees")
        for name in ("samples", "neighbourhood", "min_points", "max_points"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise bad(name, "must be an integer")
        if self.samples < 3:
            raise bad("samples", "must be >= 3 (the angle term needs three samples)")
        if self.neighbourhood < 0:
            raise bad("neighbourhood", "must be >= 0")
        if self.min_points < spline.DEGREE + 1:
            raise bad("min_points", "must be >= 4 (degree + 1 of a cubic B-spline)")
        if self.max_points < self.min_points:
            raise bad("max_points", f"must be >= min_points={self.min_points!r}")
        k = len(PAPER_TERMS)
        try:
            w = tuple(float(x) for x in self.weights)
        except TypeError as e:
            raise bad("weights", f"must be {k} numbers") from e
        if len(w) != k or not all(math.isfinite(x) and x >= 0 for x in w):
            raise bad("weights", f"must be {k} finite numbers >= 0 "
                                 f"({', '.join(n for n, _ in PAPER_TERMS)})")
        object.__setattr__(self, "weights", w)
        if not isinstance(self.stop_turns, bool):
            raise bad("stop_turns", "must be True or False")
        if not isinstance(self.ground_clearance, (bool, np.bool_)):
            raise bad("ground_clearance", "must be True or False")
        object.__setattr__(self, "ground_clearance", bool(self.ground_clearance))
        if self.normalisation not in NORMALISATIONS:
            raise bad("normalisation", f"must be one of {NORMALISATIONS}")
        for name in ("z_floor", "z_ceiling"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise bad(name, "must be None or a finite number")
        if (self.z_floor is not None and self.z_ceiling is not None
                and self.z_ceiling <= self.z_floor):
            raise bad("z_ceiling", f"must be > z_floor={self.z_floor!r}")
        v = self.max_step_cells
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not 0 < v < math.inf):
            raise bad("max_step_cells", "must be None or a finite number > 0")
        if v is not None:
            object.__setattr__(self, "max_step_cells", float(v))
        object.__setattr__(self, "extra_terms", tuple(self.extra_terms))
        for name in ("samples", "neighbourhood", "min_points", "max_points"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("d_min", "d_max", "min_angle_deg", "margin"):
            object.__setattr__(self, name, float(getattr(self, name)))
        names = [n for n, _ in PAPER_TERMS] + ["ground", "resolution"]
        for t in self.extra_terms:
            if getattr(t, "name", None) in names:
                raise bad("extra_terms", f"a term named {t.name!r} is a built-in one")
        check_terms(self.terms())

    def replace(self, **changes) -> CostSettings:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def terms(self) -> tuple[Any, ...]:
        """The cost's terms: the paper's four (with ``weights``), the ground clearance when
        ``ground_clearance`` is set, the resolution constraint when ``max_step_cells`` is,
        then ``extra_terms``."""
        paper = tuple(make(self, w) for (_, make), w in zip(PAPER_TERMS, self.weights,
                                                             strict=True))
        floor = (ground.GroundClearance(),) if self.ground_clearance else ()
        step = (() if self.max_step_cells is None
                else (resolution.Resolution(max_step_cells=self.max_step_cells),))
        return paper + floor + step + self.extra_terms

    def config(self) -> CostConfig:
        """The static part (hashable): samples, control-point range, normalisation."""
        return CostConfig(samples=self.samples, min_points=self.min_points,
                          max_points=self.max_points, normalisation=self.normalisation)

    def mission(self, source=(0.0, 0.0, 0.0), destination=(0.0, 0.0, 0.0)) -> Mission:
        """The traced mission numbers of these settings, with the endpoints."""
        return Mission.create(source, destination, d_min=self.d_min, d_max=self.d_max,
                              margin=self.margin, z_floor=self.z_floor,
                              z_ceiling=self.z_ceiling)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields (extra terms by name and fields, which cannot be loaded back)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["weights"] = list(self.weights)
        d["extra_terms"] = [{"name": t.name, **{k: (v if isinstance(v, (int, float, str, bool))
                                                    else repr(v))
                                               for k, v in dataclasses.asdict(t).items()}}
                            for t in self.extra_terms]
        return d
