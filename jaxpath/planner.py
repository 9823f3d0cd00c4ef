"""Batched GA runs: many seeds (and strategies, and same-shaped terrains) as one program.

``run`` validates everything on the host, then vmaps :func:`jaxpath.ga.init` and
:func:`jaxpath.ga.run_scan` over the batch and scans the generations in chunks (one compile
per chunk length), which is where progress is printed and checkpoints are written. The best
path of every run is re-checked on a dense curve, because a path feasible at S samples can
still clip the ground between them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import ga
from jaxpath.cost import CostSettings, check_population, evaluate, evaluate_population
from jaxpath.ga import GASettings, GAState, Records
from jaxpath.terrain import Terrain, height_at

__all__ = ["Result", "dense_check", "dense_samples", "run"]


@dataclasses.dataclass(frozen=True)
class Result:
    """A batch of B runs, on the host (numpy arrays lead with B).

    Attributes:
      best_points: ``(B, n_max, 3)``; ``best_counts``: ``(B,)``.
      best_terms: ``(B, 5)`` raw f1, f2, f3, f4 and the cost of each run's best path.
      history: :class:`~jaxpath.ga.Records` with ``(B, G, ...)`` leaves.
      final: the final :class:`~jaxpath.ga.GAState` (``(B, ...)`` leaves).
      dense: ``(B, 5)`` f1, f2, f3, f4 and feasible (0/1) of the best paths on the dense
        curve (``dense_samples`` samples).
      dense_samples: samples of the dense re-check.
      seeds: ``(B,)``; strategies: ``(B,)`` strategy indices.
      cost_settings, ga_settings: the settings.
      wall_s: wall time of the run (compile included).
    """

    best_points: np.ndarray
    best_counts: np.ndarray
    best_terms: np.ndarray
    history: Records
    final: GAState
    dense: np.ndarray
    dense_samples: int
    seeds: np.ndarray
    strategies: np.ndarray
    cost_settings: CostSettings
    ga_settings: GASettings
    wall_s: float = 0.0

    @property
    def feasible(self) -> np.ndarray:
        """``(B,)`` bool: the best path is feasible at S samples."""
        return (self.best_terms[:, :3] == 0).all(axis=1)

    @property
    def dense_feasible(self) -> np.ndarray:
        """``(B,)`` bool: the best path is feasible on the dense curve."""
        return self.dense[:, 4] > 0

    def path(self, i: int = 0) -> np.ndarray:
        """Control points ``(n, 3)`` of run ``i``'s best path."""
        return self.best_points[i, : self.best_counts[i]]


def _as_seeds(seeds) -> np.ndarray:
    if isinstance(seeds, (int, np.integer)):
        seeds = [seeds]
    arr = np.asarray(seeds)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"seeds must be a non-empty 1-D sequence of integers, got {seeds!r}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"seeds must be integers, got dtype {arr.dtype}")
    return arr.astype(np.int64)


def _as_strategies(strategies, default: str, batch: int) -> np.ndarray:
    if strategies is None:
        strategies = [default]
    if isinstance(strategies, (str, int, np.integer)):
        strategies = [strategies]
    idx = []
    for s in strategies:
        if isinstance(s, str):
            idx.append(ga.strategy_index(s))
        elif isinstance(s, (int, np.integer)) and 0 <= s < len(ga.STRATEGIES):
            idx.append(int(s))
        else:
            raise ValueError(f"unknown strategy {s!r}; expected one of {ga.STRATEGIES}")
    arr = np.asarray(idx, np.int32)
    if arr.size == 1:
        arr = np.repeat(arr, batch)
    if arr.size != batch:
        raise ValueError(f"got {arr.size} strategies for {batch} seeds; give one or one per seed")
    return arr


def _check_endpoint(name: str, p, terrain: Terrain) -> np.ndarray:
    """A finite point inside the terrain's extent and above the ground (of every terrain in a
    batch)."""
    arr = np.asarray(p, np.float64)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be three finite numbers (x, y, z), got {p!r}")
    single = _first(terrain)
    x0, x1, y0, y1 = single.extent
    if not (x0 <= arr[0] <= x1 and y0 <= arr[1] <= y1):
        raise ValueError(
            f"{name}={tuple(arr.tolist())} lies outside the terrain "
            f"(x in [{x0}, {x1}], y in [{y0}, {y1}])"
        )
    if terrain.heights.ndim == 3:
        ground = jax.vmap(height_at, in_axes=(0, None, None))(terrain, arr[0], arr[1])
    else:
        ground = height_at(terrain, arr[0], arr[1])
    top = float(jnp.max(ground))
    if arr[2] <= top:
        raise ValueError(
            f"{name}={tuple(arr.tolist())} is not above the ground (height {top:.3f} there)"
        )
    return arr.astype(np.float32)


def _warn_if_outside_band(terrain: Terrain, src: np.ndarray, dst: np.ndarray,
                          cs: CostSettings) -> None:
    """Warn when an endpoint itself violates the clearance band: then no path is feasible."""
    probe = cs.replace(samples=3, min_points=4, max_points=4, margin=0.0)
    pts = np.stack([np.repeat(src[None], 4, 0), np.repeat(dst[None], 4, 0)])
    t = _first(terrain)
    ev = evaluate(t, pts, np.full((2,), 4, np.int32), probe)
    for name, f2, p in zip(("source", "destination"), np.asarray(ev.f2), (src, dst),
                           strict=True):
        if f2 > 0:
            warnings.warn(
                f"{name}={tuple(float(v) for v in p)} is outside the clearance band "
                f"[d_min={cs.d_min}, d_max={cs.d_max}] of the terrain near it: no path "
                "from it can be feasible", stacklevel=3)


def _first(terrain: Terrain) -> Terrain:
    """The first terrain of a batch (or the terrain itself)."""
    if terrain.heights.ndim == 2:
        return terrain
    return jax.tree.map(lambda x: x[0], terrain)


@functools.partial(jax.jit, static_argnames=("cs", "gs", "batched_terrain"))
def _init_batch(keys, terrain, src, dst, strategies, cs, gs, batched_terrain):
    t_axis = 0 if batched_terrain else None
    return jax.vmap(ga.init, in_axes=(0, t_axis, None, None, None, None, 0))(
        keys, terrain, src, dst, cs, gs, strategies
    )


@functools.partial(jax.jit, static_argnames=("cs", "gs", "length", "batched_terrain"),
                   donate_argnums=0)
def _scan_batch(state, terrain, cs, gs, length, batched_terrain):
    t_axis = 0 if batched_terrain else None
    return jax.vmap(ga.run_scan, in_axes=(0, t_axis, None, None, None))(
        state, terrain, cs, gs, length
    )


def dense_samples(points: np.ndarray, counts: np.ndarray, terrain: Terrain, samples: int) -> int:
    """Samples for the dense re-check: at least ``20 * samples`` and a spacing of at most a
    quarter cell along the longest control polygon (which bounds the curve's length),
    rounded up to a multiple of 1000 so that few distinct sizes compile."""
    pts = np.asarray(points, np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=-1)
    valid = np.arange(pts.shape[1] - 1)[None, :] < (np.asarray(counts)[:, None] - 1)
    poly = float((seg * valid).sum(axis=1).max())
    cell = float(np.min(np.asarray(terrain.spacing)))
    need = max(20 * samples, math.ceil(4.0 * poly / cell) + 1)
    return int(math.ceil(need / 1000) * 1000)


@functools.partial(jax.jit, static_argnames=("cs", "batched_terrain"))
def _evaluate_each(terrain, points, counts, cs, batched_terrain):
    """Row i of ``points`` ``(B, n_max, 3)`` on terrain i of a batch (or all on one terrain)."""
    t_axis = 0 if batched_terrain else None
    ev = jax.vmap(evaluate_population, in_axes=(t_axis, 0, 0, None))(
        terrain, points[:, None], counts[:, None], cs
    )
    return jnp.stack([ev.f1, ev.f2, ev.f3, ev.f4, ev.feasible.astype(jnp.float32)], -1)[:, 0]


def dense_check(
    terrain: Terrain, points, counts, settings: CostSettings, samples: int | None = None
) -> tuple[np.ndarray, int]:
    """Re-evaluate B paths on a dense curve: ``((B, 5) f1, f2, f3, f4, feasible, samples)``.

    ``terrain`` may be a batch of B terrains (path i on terrain i).
    """
    points = np.asarray(points, np.float32)
    counts = np.asarray(counts, np.int32)
    samples = samples or dense_samples(points, counts, _first(terrain), settings.samples)
    dense = settings.replace(samples=samples, margin=0.0)
    check_population(points, counts, dense)
    out = _evaluate_each(terrain, points, counts, dense, terrain.heights.ndim == 3)
    return np.asarray(out, np.float64), samples


def _pick_best(terrain: Terrain, state: GAState, cs: CostSettings, candidates: int = 16):
    """Each run's best path that passes the dense re-check.

    The ``candidates`` best-ranked individuals of every run are re-checked on the dense
    curve and the best-ranked dense-feasible one is chosen (the best-ranked one when none
    is). Returns ``(index (B,), dense terms (B, 5), dense samples)``.
    """
    runs, pop = state.rank.shape
    k = min(candidates, pop)
    order = np.argsort(state.rank, axis=1, kind="stable")[:, :k]  # (B, k)
    rows = np.arange(runs)[:, None]
    pts = state.points[rows, order].reshape(runs * k, *state.points.shape[2:])
    cnt = state.counts[rows, order].reshape(runs * k)
    if terrain.heights.ndim == 3:
        terrain = jax.tree.map(lambda x: jnp.repeat(x, k, axis=0), terrain)
    dense, n_dense = dense_check(terrain, pts, cnt, cs)
    dense = dense.reshape(runs, k, 5)
    ok = dense[..., 4] > 0
    pick = np.where(ok.any(axis=1), np.argmax(ok, axis=1), 0)
    return order[np.arange(runs), pick], dense[np.arange(runs), pick], n_dense


def run(
    terrain: Terrain,
    source,
    destination,
    cost_settings: CostSettings,
    ga_settings: GASettings,
    seeds: int | Sequence[int] | np.ndarray,
    *,
    strategies: str | int | Sequence[str | int] | None = None,
    chunk: int | None = None,
    progress: bool = False,
    checkpoint: str | Path | None = None,
    resume: str | Path | None = None,
) -> Result:
    """Run the GA for a batch of seeds as one compiled, vmapped program.

    Args:
      terrain: a :class:`Terrain`, or a batch of same-shaped terrains (leaves stacked on a
        leading axis of the batch size, e.g. ``jax.tree.map(lambda *x: jnp.stack(x), *ts)``).
      source, destination: ``(3,)`` world points inside the terrain, above the ground.
      cost_settings, ga_settings: the settings.
      seeds: B integer seeds; run ``i`` equals a run of ``seeds[i]`` alone.
      strategies: one strategy (name or index) for all runs, or one per seed; default
        ``ga_settings.strategy``.
      chunk: generations per compiled scan (default all). Progress and checkpoints happen
        between chunks.
      progress: print generation, best cost and feasible count after each chunk (stderr).
      checkpoint: write the state to this ``.npz`` after every chunk (atomically).
      resume: continue from a checkpoint written by a run with the same arguments.

    Returns:
      :class:`Result`.

    Example:
      >>> t = jaxpath.terrain.hill(size=32, seed=1)                       # doctest: +SKIP
      >>> r = jaxpath.run(t, (1, 1, 300), (30, 30, 300), CostSettings(),
      ...                 GASettings(generations=50), seeds=range(4))      # doctest: +SKIP
    """
    t0 = time.perf_counter()
    cs, gs = cost_settings, ga_settings
    gs.check(cs)
    seeds = _as_seeds(seeds)
    batched = terrain.heights.ndim == 3
    if batched and terrain.heights.shape[0] != seeds.size:
        raise ValueError(
            f"a batch of {terrain.heights.shape[0]} terrains needs as many seeds, got {seeds.size}"
        )
    strat = _as_strategies(strategies, gs.strategy, seeds.size)
    src = _check_endpoint("source", source, terrain)
    dst = _check_endpoint("destination", destination, terrain)
    _warn_if_outside_band(terrain, src, dst, cs)
    chunk = gs.generations if chunk is None else int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk={chunk} must be >= 1")

    from jaxpath import io  # local: io imports this module's Result

    if resume is not None:
        state, history = io.load_checkpoint(resume, seeds, strat, cs, gs)
    else:
        keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds))
        state = _init_batch(keys, terrain, jnp.asarray(src), jnp.asarray(dst),
                            jnp.asarray(strat), cs, gs, batched)
        history = []
    done = sum(int(np.asarray(h.best_cost).shape[1]) for h in history)
    while done < gs.generations:
        length = min(chunk, gs.generations - done)
        state, rec = _scan_batch(state, terrain, cs, gs, length, batched)
        history.append(jax.device_get(rec))
        done += length
        if checkpoint is not None:
            io.save_checkpoint(checkpoint, state, history, seeds, strat, cs, gs)
        if progress:
            best = np.asarray(rec.best_cost[:, -1])
            feas = np.asarray(rec.feasible[:, -1])
            print(
                f"generation {done}/{gs.generations}  best cost {best.min():.5f} "
                f"(median {np.median(best):.5f})  feasible individuals "
                f"{int(feas.min())}..{int(feas.max())}/{gs.population}",
                file=sys.stderr, flush=True,
            )
    history = jax.tree.map(lambda *h: np.concatenate(h, axis=1), *history)
    state = jax.device_get(state)
    b, dense, n_dense = _pick_best(terrain, state, cs)
    rows = np.arange(seeds.size)
    best_points = state.points[rows, b]
    best_counts = state.counts[rows, b]
    best_terms = np.concatenate([state.terms[rows, b], state.cost[rows, b][:, None]], axis=1)
    return Result(
        best_points=best_points,
        best_counts=best_counts,
        best_terms=best_terms.astype(np.float64),
        history=history,
        final=state,
        dense=dense,
        dense_samples=n_dense,
        seeds=seeds,
        strategies=strat,
        cost_settings=cs,
        ga_settings=gs,
        wall_s=time.perf_counter() - t0,
    )
