"""The paper's steady-state GA as pure functions: ``init`` then ``step``, all in ``lax.scan``.

A generation (see docs/model.md): ``offspring_pairs = λ`` pairs of parents by tournament;
one-point crossover with rate ``crossover_rate`` (else copies); each child mutated with rate
``mutation_rate`` by the strategy's knowledge-based operator; the better child of each pair
replaces one of the λ worst individuals (λ = 1 is the paper).

As in evosax, the static configuration (:class:`GAConfig`: shapes and structure, hashable)
stays apart from the traced :class:`GAParams` (rates, step sizes) and the traced
:class:`Problem` (terrain, mission, cost terms), so runs that differ only in numbers share
one compiled program. The strategy, ``n_init`` and ``threshold`` travel in the state.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import operators as ops
from jaxpath import spline
from jaxpath.costs import CostConfig, CostSettings, evaluate_population, normalise, weights
from jaxpath.mission import Mission, box
from jaxpath.terrain import Terrain

__all__ = ["DRAW_BLOCK", "STRATEGIES", "Config", "GAConfig", "GAParams", "GASettings",
           "GAState", "Problem", "Records", "draws", "init", "run_scan", "step", "uniforms"]

STRATEGIES = ("update", "random_insert_delete", "threshold_insert_delete",
              "random_insert_delete_update")
Strategy = Literal["update", "random_insert_delete", "threshold_insert_delete",
                   "random_insert_delete_update"]
ANNEALS = ("none", "linear", "cosine", "exponential")
RANKINGS = ("weighted", "feasible_first")
DRAW_BLOCK = 1 << 20
"""Most uniforms :func:`run_scan` draws at once (4 MiB of float32 per run)."""
RESCORE_BLOCK = 8
"""Mutated children re-scored per block (see :func:`step`)."""
INIT_STREAM = 2**31 - 1
"""The stream of the initial population (generation g draws stream g)."""


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GAParams:
    """Traced GA numbers (scalars, and ``mutation_rates`` ``(4,)`` per strategy index)."""

    crossover_rate: jax.Array
    mutation_rates: jax.Array
    update_step: jax.Array
    update_noise: jax.Array
    smooth_rate: jax.Array
    anneal_final: jax.Array


@dataclasses.dataclass(frozen=True)
class GAConfig:
    """Static GA structure (hashable): shapes, the schedule's kind, the ranking rule."""

    population: int
    tournament: int
    offspring_pairs: int
    generations: int
    anneal: str
    ranking: str
    islands: int = 1


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything static about a run: the cost's and the GA's configuration."""

    cost: CostConfig
    ga: GAConfig


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Problem:
    """What a run plans over, all traced: the terrain, the mission and the cost terms."""

    terrain: Terrain
    mission: Mission
    terms: tuple[Any, ...]


@dataclasses.dataclass(frozen=True)
class GASettings:
    """Frozen, hashable GA settings; defaults are the paper's.

    Attributes:
      population: individuals (200; static).
      generations: steady-state generations (1000).
      tournament: tournament size k (5; static).
      crossover_rate: one-point crossover probability p_c (0.8).
      mutation_rate: mutation probability p_m per child; ``None`` means the paper's best
        per strategy: 0.10 for ``update``, 0.15 for the insert/delete strategies.
      strategy: default mutation strategy, one of :data:`STRATEGIES` (``"update"``).
      n_init: control points of the initial paths, source and destination included (5).
      threshold: ``threshold_insert_delete`` inserts while ``count <= threshold`` and
        deletes above; ``None`` means ``n_init``.
      offspring_pairs: λ, pairs per generation (1, the paper; static; > 1 is a vectorised
        generation: the λ better children replace the λ worst).
      update_step: ``k`` of eqs. 15-16 (0.1; dimensionless, times the neighbours' difference).
      update_noise: ``ε`` of eqs. 15-16 as a fraction of the terrain's larger side (0.05);
        the offset is uniform in ``[-ε, ε]`` per axis.
      anneal: schedule shrinking ``k`` and ``ε`` over the run: ``"none"`` (default),
        ``"linear"``, ``"cosine"`` or ``"exponential"`` (static).
      anneal_final: the schedule's final factor (0.1).
      smooth_rate: the fraction of mutations that are ``OP_SMOOTH`` instead of the
        strategy's operator (0, the paper; see :func:`jaxpath.operators.mutate`).
      ranking: what selection, replacement and "best" compare (static): ``"weighted"``
        (default, the paper: the weighted normalised cost) or ``"feasible_first"`` (Deb's
        rule: a feasible path beats every infeasible one; infeasible paths compare by their
        weighted, bound-normalised constraint violation, feasible ones by cost).
      islands: sub-populations of ``population // islands`` individuals each (1, the paper;
        static). Parents of a pair are drawn from one island (pair ``j`` breeds in island
        ``j mod islands``) and its child replaces one of that island's worst, so the islands
        evolve apart and each can settle on its own way through the terrain. The records
        compare the whole population; :func:`jaxpath.run` picks, checks and polishes each
        island's best path and keeps the run's safest, shortest one. ``population`` must be
        a multiple of it. With ``population`` normalisation the costs are normalised over
        the whole population, so the islands share their scale.
      polish_steps: gradient steps of each pass of the local polish of each run's best
        path after the GA (:mod:`jaxpath.polish`, a pass at each of the margins of
        :data:`jaxpath.polish.PASSES_BAND`; 0, the paper: none; static). A polished path
        replaces the kept one only where it is safe and no longer.

    Example:
      >>> GASettings(population=50, generations=100).tournament
      5
    """

    population: int = 200
    generations: int = 1000
    tournament: int = 5
    crossover_rate: float = 0.8
    mutation_rate: float | None = None
    strategy: Strategy = "update"
    n_init: int = 5
    threshold: int | None = None
    offspring_pairs: int = 1
    update_step: float = 0.1
    update_noise: float = 0.05
    anneal: Literal["none", "linear", "cosine", "exponential"] = "none"
    anneal_final: float = 0.1
    ranking: Literal["weighted", "feasible_first"] = "weighted"
    smooth_rate: float = 0.0
    islands: int = 1
    polish_steps: int = 0

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"GASettings.{name}={getattr(self, name)!r}: {why}")

        for name in ("population", "generations", "tournament", "n_init", "offspring_pairs",
                     "islands", "polish_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise bad(name, "must be an integer")
        if self.polish_steps < 0:
            raise bad("polish_steps", "must be >= 0 (0: no polish)")
        if self.population < 2:
            raise bad("population", "must be >= 2")
        if self.tournament < 1:
            raise bad("tournament", "must be >= 1")
        if self.population < self.tournament:
            raise bad("population", f"must be >= tournament={self.tournament}")
        if self.generations < 1:
            raise bad("generations", "must be >= 1")
        if not 1 <= self.offspring_pairs < self.population:
            raise bad("offspring_pairs", f"must lie in [1, population={self.population})")
        if self.islands < 1 or self.population % self.islands:
            raise bad("islands", f"must be >= 1 and divide population={self.population} "
                      "(islands=1 takes any population)")
        per = -(-self.offspring_pairs // self.islands)
        if per >= self.population // self.islands:
            raise bad("islands", f"leaves islands of {self.population // self.islands} "
                      f"individuals, too few: each breeds up to {per} of the "
                      f"{self.offspring_pairs} offspring pairs a generation and needs more "
                      "individuals than that")
        for name in ("crossover_rate", "mutation_rate", "smooth_rate"):
            v = getattr(self, name)
            if v is None and name == "mutation_rate":
                continue
            if not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise bad(name, "must lie in [0, 1]")
        if self.strategy not in STRATEGIES:
            raise bad("strategy", f"must be one of {STRATEGIES}")
        if self.threshold is not None and (
            isinstance(self.threshold, bool) or not isinstance(self.threshold, int)
        ):
            raise bad("threshold", "must be None or an integer")
        for name in ("update_step", "update_noise", "anneal_final"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise bad(name, "must be a finite number >= 0")
        if self.anneal not in ANNEALS:
            raise bad("anneal", f"must be one of {ANNEALS}")
        if self.ranking not in RANKINGS:
            raise bad("ranking", f"must be one of {RANKINGS}")

    def check(self, cost: CostSettings) -> None:
        """Checks that need the cost settings (the control-point range)."""
        lo, hi = cost.min_points, cost.max_points
        if not lo <= self.n_init <= hi:
            raise ValueError(
                f"GASettings.n_init={self.n_init} outside [min_points={lo}, max_points={hi}]"
            )
        if self.threshold is not None and not lo <= self.threshold <= hi:
            raise ValueError(
                f"GASettings.threshold={self.threshold} outside [min_points={lo}, "
                f"max_points={hi}]"
            )

    def replace(self, **changes) -> GASettings:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def effective_threshold(self) -> int:
        """``threshold``, or ``n_init`` where it is None."""
        return self.n_init if self.threshold is None else self.threshold


    def rates(self) -> tuple[float, ...]:
        """Mutation rate per strategy index."""
        if self.mutation_rate is not None:
            return (float(self.mutation_rate),) * len(STRATEGIES)
        return (0.10, 0.15, 0.15, 0.15)

    def config(self) -> GAConfig:
        """The static part: shapes, schedule kind, ranking."""
        return GAConfig(population=self.population, tournament=self.tournament,
                        offspring_pairs=self.offspring_pairs, generations=self.generations,
                        anneal=self.anneal, ranking=self.ranking, islands=self.islands)

    def params(self) -> GAParams:
        """The traced part: rates and step sizes."""
        def f32(v):
            return jnp.asarray(v, jnp.float32)

        return GAParams(crossover_rate=f32(self.crossover_rate),
                        mutation_rates=f32(self.rates()), update_step=f32(self.update_step),
                        update_noise=f32(self.update_noise), smooth_rate=f32(self.smooth_rate),
                        anneal_final=f32(self.anneal_final))


def strategy_index(name: str) -> int:
    """Index of a strategy name in :data:`STRATEGIES` (a clear error for unknown names)."""
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; expected one of {STRATEGIES}")
    return STRATEGIES.index(name)


def schedule(kind: str, final: jax.Array, generations: int, g: jax.Array) -> jax.Array:
    """Factor on ``update_step`` and ``update_noise`` at generation ``g``: 1 falling to
    ``final`` over the run (``kind`` static, ``final`` traced). Linear and cosine are optax's
    schedules; the exponential is written out, as optax's checks its rate on the host."""
    if kind == "none":
        return jnp.float32(1.0)
    import optax  # 0.14 s of import, for annealed runs only

    if kind == "linear":
        return optax.linear_schedule(1.0, final, generations)(g)
    if kind == "cosine":
        return optax.cosine_decay_schedule(1.0, generations, alpha=final)(g)
    if kind == "exponential":
        return jnp.maximum(final, 1e-12) ** jnp.minimum(g / generations, 1.0)
    raise ValueError(f"anneal={kind!r}: no schedule for it")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GAState:
    """One run's state (a pytree; a batch of runs stacks every leaf).

    Attributes:
      points: ``(P, n_max, 3)`` population; ``counts`` ``(P,)``.
      raw: ``(P, T)`` raw cost terms; scaled: ``(P, T)`` bound-normalised;
        satisfied: ``(P, C)`` bool per hard constraint.
      cost: ``(P,)`` normalised weighted cost; rank: ``(P,)`` what the GA minimises
        (``cost``, or feasibility first; see ``GASettings.ranking``).
      key: the run's PRNG key (generation g draws stream g of :func:`draws`);
        generation: generations done (int32 scalar).
      strategy, threshold: strategy index and ``threshold_insert_delete``'s threshold
        (int32 scalars, traced so runs that differ in them share a program).
    """

    points: jax.Array
    counts: jax.Array
    raw: jax.Array
    scaled: jax.Array
    satisfied: jax.Array
    cost: jax.Array
    rank: jax.Array
    key: jax.Array
    generation: jax.Array
    strategy: jax.Array
    threshold: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Records:
    """Per-generation records (each leaf leads with the generation axis).

    Attributes:
      best_cost, mean_cost: ``(G,)``.
      best_terms: ``(G, T)`` raw terms of the best individual.
      satisfied: ``(G, C)`` individuals satisfying each hard constraint.
      feasible: ``(G,)`` individuals satisfying all of them.
      best_count: ``(G,)`` control points of the best individual.
    """

    best_cost: jax.Array
    mean_cost: jax.Array
    best_terms: jax.Array
    satisfied: jax.Array
    feasible: jax.Array
    best_count: jax.Array


def _score(problem: Problem, points, counts, cc: CostConfig):
    return evaluate_population(problem.terrain, problem.mission, problem.terms, points,
                               counts, cc)


def _cost(problem: Problem, raw, scaled, cc: CostConfig, gc: GAConfig):
    """``(cost, rank)`` of rows of raw and bound-normalised terms (population mode
    normalises over these rows)."""
    w = weights(problem.terms)
    cost = jnp.sum(normalise(raw, scaled, cc) * w, axis=-1)
    if gc.ranking == "weighted":
        return cost, cost
    hard = jnp.asarray([t.constraint for t in problem.terms])
    violation = jnp.sum(jnp.where(hard, scaled * w, 0.0), axis=-1)
    feasible = jnp.all(jnp.where(hard, raw == 0, True), axis=-1)
    # Feasible costs lie in [0, sum(w)]; every infeasible rank lies above that.
    return cost, jnp.where(feasible, cost, jnp.sum(w) + 1.0 + violation)


def _uniforms(key: jax.Array, stream: jax.Array, n: int) -> jax.Array:
    """``(n,)`` uniforms in [0, 1) of stream ``stream`` under the run's key."""
    return jax.random.uniform(jax.random.fold_in(key, stream), (n,))


def init(key: jax.Array, problem: Problem, cfg: Config, params: GAParams,
         strategy: jax.Array | int, n_init: jax.Array | int,
         threshold: jax.Array | int,
         initial: tuple[jax.Array, jax.Array] | None = None) -> GAState:
    """The initial population (traceable): ``n_init`` control points per path, interior
    x and y uniform over the terrain, z uniform in the band; padding repeats the
    destination.

    ``key``: a ``jax.random.PRNGKey``; ``strategy``, ``n_init`` and ``threshold`` may be
    traced. ``initial``: optional given paths ``(points (K, n_max, 3), counts (K,))``,
    at most ``population // islands`` to an island: path ``i`` takes island ``i mod
    islands``'s next place from its first, and an island left without one starts from path
    ``j mod K`` (:func:`_island_places`; with one island, all K first); e.g. a lawn-mower
    sweep, or one path each way round a hill (see ``planner.check_inputs``); default none.
    """
    del params  # the initial population uses no rate
    cc, gc = cfg.cost, cfg.ga
    terrain, mission = problem.terrain, problem.mission
    lo, hi = box(terrain, mission)
    p, n_max = gc.population, cc.max_points
    u = _uniforms(key, INIT_STREAM, p * n_max * 3).reshape(p, n_max, 3)
    n = jnp.asarray(n_init, jnp.int32)
    xy = lo[:2] + u[..., :2] * (hi[:2] - lo[:2])
    z = ops.band_z(u[..., 2], terrain, xy[..., 0], xy[..., 1], mission.d_min, mission.d_max)
    pts = jnp.concatenate([xy, jnp.clip(z, lo[2], hi[2])[..., None]], axis=-1)
    k = jnp.arange(n_max)[None, :, None]
    pts = jnp.where(k == 0, mission.source, jnp.where(k >= n - 1, mission.destination, pts))
    counts = jnp.full((p,), n, jnp.int32)
    if initial is not None:
        given, given_counts = initial
        if -(-given.shape[0] // gc.islands) > p // gc.islands:
            raise ValueError(f"{given.shape[0]} initial paths in {gc.islands} island(s): an "
                             f"island of {p // gc.islands} holds at most that many")
        at, which = _island_places(given.shape[0], gc.islands, p // gc.islands)
        pts = pts.at[at].set(given[which])
        counts = counts.at[at].set(given_counts[which])
    ev = _score(problem, pts, counts, cc)
    cost, rank = _cost(problem, ev.raw, ev.scaled, cc, gc)
    return GAState(points=pts, counts=counts, raw=ev.raw, scaled=ev.scaled,
                   satisfied=ev.satisfied, cost=cost, rank=rank, key=key,
                   generation=jnp.int32(0), strategy=jnp.asarray(strategy, jnp.int32),
                   threshold=jnp.asarray(threshold, jnp.int32))


def _island_places(k: int, islands: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Where ``k`` given paths go in a population of ``islands`` islands of ``size``:
    ``(places, which)``, path ``which[i]`` at row ``places[i]``. Path ``i`` starts island
    ``i mod islands`` (so that islands start on different ways through the terrain and keep
    them: each breeds apart); an island left without one starts from path ``j mod k``.

    Example:
      >>> [a.tolist() for a in _island_places(3, 2, 10)]
      [[0, 1, 10], [0, 2, 1]]
    """
    places, which = [], []
    for j in range(islands if k else 0):
        mine = list(range(j, k, islands)) or [j % k]
        places += [j * size + r for r in range(len(mine))]
        which += mine
    return np.asarray(places), np.asarray(which)


def _choose_ops(u_rate, u_op, counts, strategy, rate, threshold, smooth_rate):
    """Mutation operator per child, by strategy (traced) and rate, from two uniforms each
    (a child is mutated when ``u_rate < rate``; by smoothing when ``u_rate < rate *
    smooth_rate``)."""
    ins_del = jnp.where(u_op < 0.5, ops.OP_INSERT, ops.OP_DELETE)
    three = jnp.asarray([ops.OP_UPDATE, ops.OP_INSERT, ops.OP_DELETE])[
        jnp.minimum((u_op * 3).astype(jnp.int32), 2)]
    op = jnp.select(
        [strategy == 0, strategy == 1, strategy == 2],
        [jnp.full(counts.shape, ops.OP_UPDATE), ins_del,
         jnp.where(counts <= threshold, ops.OP_INSERT, ops.OP_DELETE)],
        three)
    op = jnp.where(u_rate < rate * smooth_rate, ops.OP_SMOOTH, op)
    return jnp.where(u_rate < rate, op, ops.OP_NONE)


def _draw_counts(gc: GAConfig) -> tuple[int, int]:
    """``(pair, child)``: uniforms per generation for selection and crossover, and for the
    children."""
    pair = gc.offspring_pairs * (2 * gc.tournament + 2)
    child = 2 * gc.offspring_pairs * (2 + ops.MUTATION_UNIFORMS)
    return pair, child


def draws(key: jax.Array, generations: jax.Array, gc: GAConfig):
    """The randomness of ``generations`` ``(B,)`` (int32): ``(u_pair (B, λ, 2k + 2),
    u_child (B, 2λ, 2 + MUTATION_UNIFORMS))`` uniforms in [0, 1).

    Generation ``g`` draws from ``fold_in(key, g)``, so its draws depend only on the key
    and its index: any split of the generations into scans (chunks, checkpoints, blocks)
    gives the same run.
    """
    lam, k = gc.offspring_pairs, gc.tournament
    pair, child = _draw_counts(gc)
    b = generations.shape[0]
    u = jax.vmap(lambda g: _uniforms(key, g, pair + child))(generations)
    return (u[:, :pair].reshape(b, lam, 2 * k + 2),
            u[:, pair:].reshape(b, 2 * lam, 2 + ops.MUTATION_UNIFORMS))


def uniforms(key: jax.Array, generation: jax.Array, gc: GAConfig):
    """Generation ``generation``'s :func:`draws` (without the batch axis)."""
    u_pair, u_child = draws(key, jnp.reshape(generation, (1,)), gc)
    return u_pair[0], u_child[0]


def step(state: GAState, problem: Problem, cfg: Config, params: GAParams, u=None):
    """One generation. Returns ``(new_state, records of this generation)``.

    ``u``: this generation's :func:`uniforms` (default: drawn here); :func:`run_scan`
    draws a block of generations at once.
    """
    cc, gc = cfg.cost, cfg.ga
    terrain, mission = problem.terrain, problem.mission
    lam, k = gc.offspring_pairs, gc.tournament
    u_pair, u_child = uniforms(state.key, state.generation, gc) if u is None else u
    lo, hi = box(terrain, mission)

    # Selection and crossover of λ pairs, pair j in island j mod islands.
    size = gc.population // gc.islands
    island = jnp.arange(lam) % gc.islands
    start = island * size
    a = ops.tournament(u_pair[:, :k], state.rank, start, size)
    b = ops.tournament(u_pair[:, k: 2 * k], state.rank, start, size)
    c1, n1, c2, n2 = jax.vmap(ops.crossover, in_axes=(0, 0, 0, 0, 0, None))(
        u_pair[:, 2 * k], state.points[a], state.counts[a], state.points[b],
        state.counts[b], cc.min_points)
    cross = u_pair[:, 2 * k + 1] < params.crossover_rate
    c1 = jnp.where(cross[:, None, None], c1, state.points[a])
    n1 = jnp.where(cross, n1, state.counts[a])
    c2 = jnp.where(cross[:, None, None], c2, state.points[b])
    n2 = jnp.where(cross, n2, state.counts[b])
    kids = jnp.concatenate([c1, c2])
    kn = jnp.concatenate([n1, n2])

    # Knowledge-based mutation, driven by each child's own per-sample costs (at the paper's
    # rates most generations mutate none; the loops below run as many trips as needed, so
    # the rate, traced, never changes the program).
    op = _choose_ops(u_child[:, 0], u_child[:, 1], kn, state.strategy,
                     params.mutation_rates[state.strategy], state.threshold,
                     params.smooth_rate)
    cap = 2 * lam
    blk = min(cap, RESCORE_BLOCK)
    factor = schedule(gc.anneal, params.anneal_final, gc.generations, state.generation)
    extent = jnp.max(hi[:2] - lo[:2])
    segs = jnp.asarray(spline.segment_table(cc.min_points, cc.max_points, cc.samples))

    def mutated(u, pts, n, sample_cost, planes, o):
        """Children ``(pts, n)`` mutated by ops ``o`` from their own evaluation."""
        return jax.vmap(
            lambda u, p, c, q, cv, sg, o: ops.mutate(
                u, terrain, p, c, q, cv, sg, o, step=params.update_step * factor,
                noise=params.update_noise * factor * extent, d_min=mission.d_min,
                d_max=mission.d_max, lower=lo, upper=hi, min_points=cc.min_points)
        )(u, pts, n, sample_cost, jnp.moveaxis(planes, 0, -1), segs[n - cc.min_points], o)

    n_terms = len(problem.terms)
    n_hard = sum(t.constraint for t in problem.terms)
    if blk == 2 * lam:
        # All children fit one block (small λ, the paper's 1): one loop body scores them,
        # and on a second trip, taken when any child is mutated, mutates and scores them
        # again, so the program holds one copy of the cost, not two (it compiles faster).
        def score_trip(i, carry):
            pts, n, _, _, _, sample_cost, planes = carry
            pts, n = jax.lax.cond(
                i > 0, lambda: mutated(u_child[:, 2:], pts, n, sample_cost, planes, op),
                lambda: (pts, n))
            ev = _score(problem, pts, n, cc)
            return pts, n, ev.raw, ev.scaled, ev.satisfied, ev.sample_cost, ev.planes

        m, S = 2 * lam, cc.samples
        # Placeholders shaped like the evaluation, made from `kids` so that under shard_map
        # they vary over the mesh as the loop's outputs do.
        zeros = [jax.lax.full_like(kids, 0, dtype=d, shape=sh)
                 for d, sh in ((jnp.float32, (m, n_terms)), (jnp.float32, (m, n_terms)),
                               (bool, (m, n_hard)), (jnp.float32, (m, S)),
                               (jnp.float32, (3, m, S)))]
        kids, kn, kraw, kscaled, ksat, _, _ = jax.lax.fori_loop(
            0, 1 + jnp.any(op != ops.OP_NONE).astype(jnp.int32), score_trip,
            (kids, kn, *zeros))
    else:
        # Children that are not mutated keep this evaluation; the mutated ones (sorted
        # first) are mutated and scored again in blocks of RESCORE_BLOCK, as many as needed.
        ev = _score(problem, kids, kn, cc)
        kraw, kscaled, ksat = ev.raw, ev.scaled, ev.satisfied
        n_blocks = -(-cap // blk)
        order = jnp.argsort(op == ops.OP_NONE, stable=True)  # the mutated children first
        order = order[jnp.minimum(jnp.arange(n_blocks * blk), 2 * lam - 1)]
        n_mut = jnp.minimum(jnp.sum(op != ops.OP_NONE), cap)

        def mutate_block(b, carry):
            pos = b * blk + jnp.arange(blk)
            sel = order[pos]
            m_pts, m_n = mutated(u_child[sel, 2:], kids[sel], kn[sel], ev.sample_cost[sel],
                                 ev.planes[:, sel], op[sel])
            m_ev = _score(problem, m_pts, m_n, cc)
            # Only positions < n_mut write: later ones are unmutated or clamped duplicates.
            sel = jnp.where(pos < n_mut, sel, 2 * lam)  # out of range: the scatter drops it
            new = (m_pts, m_n, m_ev.raw, m_ev.scaled, m_ev.satisfied)
            return tuple(c.at[sel].set(v, mode="drop") for c, v in zip(carry, new,
                                                                         strict=True))

        kids, kn, kraw, kscaled, ksat = jax.lax.fori_loop(
            0, -(-n_mut // blk), mutate_block, (kids, kn, kraw, kscaled, ksat))

    # Survivor selection: each pair's better child replaces one of the λ worst (of its
    # island's: its i-th pair the island's i-th worst).
    all_raw = jnp.concatenate([state.raw, kraw])
    all_scaled = jnp.concatenate([state.scaled, kscaled])
    all_cost, all_rank = _cost(problem, all_raw, all_scaled, cc, gc)
    p = gc.population
    kid_rank = all_rank[p:]
    first = kid_rank[:lam] <= kid_rank[lam:]
    win = jnp.where(first, jnp.arange(lam), jnp.arange(lam) + lam)
    _, worst = jax.lax.top_k(all_rank[:p].reshape(gc.islands, size), -(-lam // gc.islands))
    worst = start + worst[island, jnp.arange(lam) // gc.islands]
    points = state.points.at[worst].set(kids[win])
    counts = state.counts.at[worst].set(kn[win])
    raw = state.raw.at[worst].set(kraw[win])
    scaled = state.scaled.at[worst].set(kscaled[win])
    satisfied = state.satisfied.at[worst].set(ksat[win])
    if cc.normalisation == "population":
        cost, rank = _cost(problem, raw, scaled, cc, gc)
    else:
        cost = all_cost[:p].at[worst].set(all_cost[p:][win])
        rank = all_rank[:p].at[worst].set(kid_rank[win])

    best = jnp.argmin(rank)
    rec = Records(
        best_cost=cost[best],
        mean_cost=jnp.mean(cost),
        best_terms=raw[best],
        satisfied=jnp.sum(satisfied, axis=0, dtype=jnp.int32),
        feasible=jnp.sum(jnp.all(satisfied, axis=1), dtype=jnp.int32),
        best_count=counts[best],
    )
    new = dataclasses.replace(
        state, points=points, counts=counts, raw=raw, scaled=scaled, satisfied=satisfied,
        cost=cost, rank=rank, generation=state.generation + 1)
    return new, rec


def run_scan(state: GAState, problem: Problem, cfg: Config, params: GAParams,
             length: int) -> tuple[GAState, Records]:
    """``length`` generations in one ``lax.scan`` (traceable): the final state and the
    :class:`Records`, each leaf led by the generation axis.

    The generations' uniforms are drawn in blocks (the largest divisor of ``length`` whose
    draws fit in :data:`DRAW_BLOCK` floats).
    """
    per_gen = sum(_draw_counts(cfg.ga))
    block = max(b for b in range(1, length + 1)
                if length % b == 0 and (b * per_gen <= DRAW_BLOCK or b == 1))

    def one_block(st, first):
        u = draws(st.key, first + jnp.arange(block, dtype=jnp.int32), cfg.ga)
        return jax.lax.scan(lambda s, d: step(s, problem, cfg, params, d), st, u)

    if block == length:  # one block: no outer loop
        return one_block(state, state.generation)
    firsts = state.generation + block * jnp.arange(length // block, dtype=jnp.int32)
    state, rec = jax.lax.scan(one_block, state, firsts)
    return state, jax.tree.map(lambda x: x.reshape(length, *x.shape[2:]), rec)
