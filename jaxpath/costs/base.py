"""Cost terms and their weighted combination, for a whole padded population in one call.

A *term* is a small frozen dataclass (made with :func:`term`) with a ``name``, a
``constraint`` flag (a hard constraint counts for feasibility: satisfied when its raw value
is 0), a ``weight`` and the methods

- ``penalty(s) -> (N, S)`` per-sample penalties (the raw term is their sum over samples;
  the mutations' per-segment costs are summed from them), or ``(N,)`` per path, or a dict
  of named ``(N, S)`` parts (recorded apart, summed into the raw term);
- ``bound(s)``: the largest raw value, scalar or ``(N,)``, for the ``bounds`` normalisation;
- optionally ``lower(s)``: the smallest raw value (default 0).

``s`` is the population's :class:`Samples`. Every dataclass field of a term is a traced
leaf, except those named in ``static=`` (shapes and structure), so changing a weight or a
threshold between two plans compiles nothing. The cost is the tuple of terms, combined as
``cost = sum_i w_i * normalised_i`` (:func:`evaluate_population`), in the spirit of
``optax.chain`` and OMPL's ``MultiOptimizationObjective``.

Example:
  >>> import jax.numpy as jnp
  >>> @term(name="ceiling", constraint=True)
  ... class Ceiling:
  ...     z_max: float
  ...     weight: float = 1.0
  ...     def penalty(self, s):
  ...         return jnp.maximum(0.0, s.z - self.z_max)
  ...     def bound(self, s):
  ...         return s.samples * jnp.maximum(s.upper[2] - self.z_max, 1e-6)
  >>> Ceiling(z_max=100.0).name
  'ceiling'
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Literal

import chex
import jax
import jax.numpy as jnp

from jaxpath import spline
from jaxpath.mission import Mission, box
from jaxpath.terrain import Terrain, height_at

__all__ = ["CostConfig", "Evaluation", "Samples", "check_terms", "evaluate_population",
           "is_term", "normalise", "term"]

Normalisation = Literal["bounds", "population"]
NORMALISATIONS = ("bounds", "population")


def term(name: str, *, constraint: bool = False, static: Sequence[str] = ()) -> Callable:
    """Class decorator: make ``cls`` a cost term, a frozen dataclass and a JAX pytree.

    Args:
      name: the term's name in results, files and plots (unique within a cost).
      constraint: a hard constraint (feasible when its raw value is 0) or an objective.
      static: fields that are structure, not numbers (compiled in; hashable).

    The class needs a ``weight`` field and ``penalty`` and ``bound`` methods (see the
    module docstring); a ``check()`` method, if it has one, validates the fields on the
    host before any compiled work.
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"term name {name!r} must be an identifier (letters, digits, _)")

    def wrap(cls: type) -> type:
        cls.name = name
        cls.constraint = bool(constraint)
        cls = dataclasses.dataclass(frozen=True)(cls)
        fields = [f.name for f in dataclasses.fields(cls)]
        if "weight" not in fields:
            raise TypeError(f"cost term {name!r} needs a weight field")
        for attr in ("penalty", "bound"):
            if not callable(getattr(cls, attr, None)):
                raise TypeError(f"cost term {name!r} needs a {attr}(samples) method")
        unknown = set(static) - set(fields)
        if unknown:
            raise TypeError(f"cost term {name!r}: static fields {sorted(unknown)} not fields")
        return jax.tree_util.register_dataclass(
            cls, data_fields=[f for f in fields if f not in static], meta_fields=list(static))

    return wrap


def is_term(obj: Any) -> bool:
    """Whether ``obj`` is an instance of a :func:`term` class."""
    return (dataclasses.is_dataclass(obj) and not isinstance(obj, type)
            and isinstance(getattr(obj, "name", None), str)
            and callable(getattr(obj, "penalty", None)))


def check_terms(terms: Sequence[Any]) -> tuple[Any, ...]:
    """Host-side checks of a cost's terms: each a term, names unique, weights finite >= 0."""
    terms = tuple(terms)
    names = []
    for i, t in enumerate(terms):
        if not is_term(t):
            raise ValueError(f"terms[{i}]={t!r} is not a cost term (see jaxpath.costs.term)")
        w = t.weight
        try:
            w = float(w)
        except TypeError as e:
            raise ValueError(f"term {t.name!r}: weight={t.weight!r} must be a number") from e
        if not (w >= 0 and w < float("inf")):
            raise ValueError(f"term {t.name!r}: weight={t.weight!r} must be finite and >= 0")
        if callable(getattr(t, "check", None)):
            t.check()
        names.append(t.name)
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"cost term names must be unique; repeated: {sorted(dup)}")
    if not terms:
        raise ValueError("a cost needs at least one term")
    if all(float(t.weight) == 0 for t in terms):
        raise ValueError("every cost term's weight is 0: the GA would have nothing to minimise")
    return terms


@dataclasses.dataclass(frozen=True)
class CostConfig:
    """The static part of a cost: shapes and the normalisation mode (hashable).

    Attributes:
      samples: curve samples S; min_points, max_points: the control-point count range
        (chromosome capacity ``max_points``); normalisation: ``"bounds"`` or
        ``"population"``.
    """

    samples: int
    min_points: int
    max_points: int
    normalisation: Normalisation = "bounds"


@dataclasses.dataclass(frozen=True)
class Samples:
    """A population's curve samples and what terms need of them (inside traced code).

    Attributes:
      planes: ``(3, N, S)`` the samples, coordinate-major; ``x``, ``y``, ``z`` ``(N, S)``.
      ground: ``(N, S)`` the terrain's (bilinear) height under each sample;
        ``clearance = z - ground``.
      points: ``(N, max_points, 3)`` control points; counts: ``(N,)``.
      terrain, mission: the plan's data; lower, upper: ``(3,)`` the flight box.
      samples: S (static int).
    """

    planes: jax.Array
    ground: jax.Array
    points: jax.Array
    counts: jax.Array
    terrain: Terrain
    mission: Mission
    lower: jax.Array
    upper: jax.Array
    config: CostConfig

    @property
    def x(self) -> jax.Array:
        return self.planes[0]

    @property
    def y(self) -> jax.Array:
        return self.planes[1]

    @property
    def z(self) -> jax.Array:
        return self.planes[2]

    @property
    def clearance(self) -> jax.Array:
        """``(N, S)`` height of each sample above the ground under it."""
        return self.planes[2] - self.ground

    @property
    def samples(self) -> int:
        return self.config.samples


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Costs of a population of N paths under T terms, C of them hard constraints.

    Attributes:
      names: the T term names (static); constraints: the C constraint names (static).
      raw: ``(N, T)`` raw terms; parts: named raw sub-terms ``(N,)`` (e.g. ``f21``).
      scaled: ``(N, T)`` terms normalised by their bounds (whatever the mode).
      normalised: ``(N, T)`` terms normalised as the config says.
      cost: ``(N,)`` ``sum_i w_i * normalised_i``; the paper's fitness is ``1 / cost``.
      satisfied: ``(N, C)`` bool per constraint; feasible: ``(N,)`` all of them.
      sample_cost: ``(N, S)`` per-sample constraint cost (bound-normalised, weighted), from
        which the mutations' segment costs are summed.
      planes: ``(3, N, S)`` the curve samples; :attr:`curve` is ``(N, S, 3)``.
    """

    raw: jax.Array
    parts: dict[str, jax.Array]
    scaled: jax.Array
    normalised: jax.Array
    cost: jax.Array
    satisfied: jax.Array
    feasible: jax.Array
    sample_cost: jax.Array
    planes: jax.Array
    names: tuple[str, ...] = dataclasses.field(metadata={"static": True}, default=())
    constraints: tuple[str, ...] = dataclasses.field(metadata={"static": True}, default=())

    @property
    def curve(self) -> jax.Array:
        """``(N, S, 3)`` the curve samples."""
        return jnp.moveaxis(self.planes, -3, -1)

    def term(self, name: str) -> jax.Array:
        """``(N,)`` raw values of the term ``name``."""
        if name not in self.names:
            raise KeyError(f"no cost term {name!r}; terms: {self.names}")
        return self.raw[..., self.names.index(name)]


def weights(terms: Sequence[Any]) -> jax.Array:
    """``(T,)`` float32 weights of the terms (traced where the terms are)."""
    return jnp.stack([jnp.asarray(t.weight, jnp.float32) for t in terms])


def normalise(raw: jax.Array, scaled: jax.Array, config: CostConfig) -> jax.Array:
    """``(N, T)`` normalised terms: ``scaled`` (bounds mode) or eq. 14 over the rows of
    ``raw`` (population mode: ``(f - min) / (max - min)``, 0 where max = min)."""
    if config.normalisation == "bounds":
        return scaled
    lo, top = jnp.min(raw, axis=0), jnp.max(raw, axis=0)
    span = top - lo
    return jnp.where(span > 0, (raw - lo) / jnp.where(span > 0, span, 1.0), 0.0)


def evaluate_population(terrain: Terrain, mission: Mission, terms: Sequence[Any],
                        points: jax.Array, counts: jax.Array, config: CostConfig) -> Evaluation:
    """Every term of a padded population (traceable; no validation).

    ``points`` ``(N, max_points, 3)`` float32, ``counts`` ``(N,)`` int32.
    """
    chex.assert_shape(points, (None, config.max_points, 3))
    chex.assert_shape(counts, (points.shape[0],))
    # The barriers materialise the curve and each term's penalties once; left to itself XLA
    # fuses them into each consumer (the sums, the sample cost) and recomputes them there.
    planes = jax.lax.optimization_barrier(spline.curve_xyz(
        points, counts, config.min_points, config.max_points, config.samples))
    lo, hi = box(terrain, mission)
    s = Samples(planes=planes, ground=height_at(terrain, planes[0], planes[1]), points=points,
                counts=counts, terrain=terrain, mission=mission, lower=lo, upper=hi,
                config=config)
    n = points.shape[0]
    raws, scaled, parts = [], [], {}
    sample_cost = jnp.zeros((n, config.samples), jnp.float32)
    for t in terms:
        p = jax.lax.optimization_barrier(t.penalty(s))
        if isinstance(p, dict):
            parts.update({k: jnp.sum(v, axis=-1) for k, v in p.items()})
            p = sum(p.values())
        raw = jnp.sum(p, axis=-1) if p.ndim == 2 else p
        bottom = t.lower(s) if callable(getattr(t, "lower", None)) else 0.0
        span = t.bound(s) - bottom
        raws.append(raw)
        scaled.append(jnp.clip((raw - bottom) / span, 0.0, 1.0))
        if t.constraint and p.ndim == 2:
            sample_cost = sample_cost + t.weight * p / jnp.reshape(span, (-1, 1))
    raw = jnp.stack(raws, axis=-1)
    scaled = jnp.stack(scaled, axis=-1)
    normalised = normalise(raw, scaled, config)
    hard = [i for i, t in enumerate(terms) if t.constraint]
    satisfied = raw[:, hard] == 0
    return Evaluation(
        raw=raw, parts=parts, scaled=scaled, normalised=normalised,
        cost=jnp.sum(normalised * weights(terms), axis=-1), satisfied=satisfied,
        feasible=jnp.all(satisfied, axis=-1), sample_cost=sample_cost, planes=planes,
        names=tuple(t.name for t in terms),
        constraints=tuple(t.name for t in terms if t.constraint))
