"""Batched GA runs: many seeds (and strategies, and same-shaped terrains) as one program.

:func:`run` validates everything on the host, then maps :func:`jaxpath.ga.init` and
:func:`jaxpath.ga.run_scan` over the batch and scans the generations in chunks (one compile
per chunk length), which is where progress is printed and checkpoints are written. The best
path of every run is re-checked on a dense curve (:func:`dense_check`), because a path
feasible at S samples can still clip the ground between them.

Only shapes and structure are static (:class:`jaxpath.ga.Config`); the terrain, the mission,
the cost terms and the GA's rates are traced, so changing a weight, the band, the angle,
the margin or a rate between two runs of the same shapes compiles nothing.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxpath import ga, io, polish
from jaxpath.backend import ONCE_OPTIONS, SCAN_OPTIONS, Program
from jaxpath.certify import Certificate, certify, clearance_rates, compile_ahead, sample_count
from jaxpath.costs import CostSettings, check_population, evaluate_population
from jaxpath.ga import Config, GASettings, GAState, Problem, Records
from jaxpath.mission import Mission, box
from jaxpath.reach import turn_radius_refusal
from jaxpath.result import Result
from jaxpath.terrain import Terrain
from jaxpath.zones import unpack

try:  # jax >= 0.6
    from jax import shard_map as _shard_map
except ImportError:  # older jax
    from jax.experimental.shard_map import shard_map as _shard_map

__all__ = ["RUNS", "Evolution", "Inputs", "check_inputs", "dense_check", "dense_samples",
           "evolve", "pad_runs", "result_of", "run", "run_mesh"]

RUNS = "runs"
"""The mesh axis the runs (seeds) shard over."""
Batching = Literal["map", "vmap"]
BATCHINGS = ("map", "vmap")


def _as_seeds(seeds) -> np.ndarray:
    if isinstance(seeds, (int, np.integer)):
        seeds = [seeds]
    arr = np.asarray(seeds)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"seeds must be a non-empty 1-D sequence of integers, got {seeds!r}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"seeds must be integers, got dtype {arr.dtype}")
    # A seed is a 32-bit integer, as jax.random.PRNGKey takes it here (without x64):
    # a larger one would silently share its key with another seed.
    lo, hi = np.iinfo(np.int32).min, np.iinfo(np.int32).max
    out = (arr < lo) | (arr > hi)
    if out.any():
        i = int(np.argmax(out))
        raise ValueError(f"seeds[{i}]={int(arr[i])} is outside the 32-bit range [{lo}, {hi}]")
    return arr.astype(np.int64)


def _seed_keys(seeds: np.ndarray) -> np.ndarray:
    """``jax.random.PRNGKey(seed)`` of each 32-bit seed, ``(B, 2)`` uint32, made on the host:
    threefry's key of such a seed is ``(0, seed mod 2^32)``, and an eager vmap of PRNGKey
    would compile a program (about 0.05 s in a fresh process)."""
    return np.stack([np.zeros(seeds.shape, np.uint32), seeds.astype(np.uint32)], axis=-1)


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


def run_mesh(devices=None, runs: int | None = None) -> Mesh | None:
    """The 1-D mesh (axis :data:`RUNS`) that :func:`run` shards its runs over.

    ``devices``: ``None`` (all of this process's devices, ``jax.local_devices()``), a count
    (the first that many of them) or a sequence of devices. At most ``runs`` devices are
    used. Returns ``None`` for one device chosen by default or by count: then ``run`` is
    the plain single-device program.
    """
    if devices is None or isinstance(devices, (int, np.integer)):
        local = jax.local_devices()
        n = len(local) if devices is None else int(devices)
        if isinstance(devices, bool) or not 1 <= n <= len(local):
            raise ValueError(f"devices={devices!r}: this process has {len(local)} device(s)")
        devs, explicit = local[:n], False
    else:
        devs, explicit = list(devices), True
        if not devs or not all(isinstance(d, jax.Device) for d in devs):
            raise ValueError(f"devices must be None, a count or jax devices, got {devices!r}")
        if len({d.id for d in devs}) != len(devs):
            raise ValueError(f"devices repeats a device: {devs}")
        if any(d.process_index != jax.process_index() for d in devs):
            raise ValueError("devices must belong to this process (see jaxpath.distributed "
                             "for several processes)")
    if runs is not None:
        devs = devs[: max(1, int(runs))]
    if len(devs) == 1 and not explicit:
        return None
    return Mesh(np.asarray(devs, dtype=object), (RUNS,))


def pad_runs(tree, size: int):
    """Pad every leaf's leading (run) axis to ``size`` with copies of its last row."""
    def pad(x):
        x = np.asarray(x)
        extra = size - x.shape[0]
        return x if extra == 0 else np.concatenate([x, np.repeat(x[-1:], extra, 0)])
    return jax.tree.map(pad, tree)


def dense_samples(points: np.ndarray, counts: np.ndarray, terrain: Terrain, samples: int) -> int:
    """Samples for the dense re-check: at least ``20 * samples`` and a spacing of at most a
    quarter cell along the longest control polygon (which bounds the curve's length),
    rounded up to a multiple of 1000 so that few distinct sizes compile."""
    pts = np.asarray(points, np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=-1)
    valid = np.arange(pts.shape[1] - 1)[None, :] < (np.asarray(counts)[:, None] - 1)
    poly = float((seg * valid).sum(axis=1).max())
    cell = float(np.min(np.asarray(terrain.spacing)))
    return _thousands(max(20 * samples, math.ceil(4.0 * poly / cell) + 1))


def _thousands(need: int) -> int:
    """``need`` rounded up to a multiple of 1000 (the dense re-check's sample counts)."""
    return int(math.ceil(need / 1000) * 1000)


CANDIDATES = 16
"""Each run's best-ranked individuals that :func:`result_of` re-checks and certifies (shared
among its islands)."""


def _candidates(gs: GASettings) -> int:
    """Candidates per island (:data:`CANDIDATES` shared among them)."""
    size = gs.population // gs.islands
    return max(1, min(CANDIDATES // gs.islands, size))


def _islands_as_runs(state: GAState, islands: int) -> GAState:
    """Each run's islands as runs of their own, run-major: ``(B, P, ...)`` population leaves
    become ``(B * islands, P // islands, ...)``, the run's scalars repeat."""
    runs, pop = state.rank.shape

    def split(x):
        x = np.asarray(x)
        if x.ndim >= 2 and x.shape[:2] == (runs, pop):
            return x.reshape(runs * islands, pop // islands, *x.shape[2:])
        return np.repeat(x, islands, axis=0)

    return jax.tree.map(split, state)


def _candidates_terrain(terrain: Terrain, k: int) -> Terrain:
    """The terrain of each run's ``k`` candidates: the terrain, or a batch's k times over."""
    if terrain.heights.ndim == 2 or k == 1:
        return terrain
    return jax.tree.map(lambda x: jnp.repeat(x, k, axis=0), terrain)


def _compile_dense_ahead(terrain: Terrain, cs: CostSettings, gs: GASettings, runs: int) -> None:
    """Compile the dense re-check of the runs' candidates at its least sample count, ``20 *
    samples`` (its count wherever the candidates' control polygons are shorter than 5 S
    cells: nearly always), so that a thread can compile it while other work runs."""
    terrain = _candidates_terrain(terrain, gs.islands)
    runs, k = runs * gs.islands, _candidates(gs)
    dense = cs.replace(samples=_thousands(20 * cs.samples), margin=0.0)
    # The candidates' terrains as _pick_best makes them (a spec would lower for a placed
    # array, and the call's are not: it would compile again).
    _evaluate_each.lower(_candidates_terrain(terrain, k), dense.mission(), dense.terms(),
                         np.zeros((runs * k, cs.max_points, 3), np.float32),
                         np.zeros(runs * k, np.int32), config=dense.config(),
                         batched_terrain=terrain.heights.ndim == 3).compile()


def _each(terrain: Terrain) -> list[Terrain]:
    """The terrains of a batch (or the terrain itself); a batch's on the host."""
    if terrain.heights.ndim == 2:
        return [terrain]
    host = jax.device_get(terrain)
    return [jax.tree.map(lambda x, i=i: x[i], host) for i in range(host.heights.shape[0])]


def _first(terrain: Terrain) -> Terrain:
    """The first terrain of a batch (or the terrain itself), on the host."""
    return _each(terrain)[0]

def _check_endpoint(name: str, p, terrain: Terrain) -> np.ndarray:
    """A finite point inside the terrain's extent and above the ground (of every terrain in a
    batch)."""
    arr = np.asarray(p, np.float64)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be three finite numbers (x, y, z), got {p!r}")
    x0, x1, y0, y1 = _first(terrain).extent
    if not (x0 <= arr[0] <= x1 and y0 <= arr[1] <= y1):
        raise ValueError(f"{name}={tuple(arr.tolist())} lies outside the terrain "
                         f"(x in [{x0}, {x1}], y in [{y0}, {y1}])")
    top = max(float(t.height(arr[0], arr[1])) for t in _each(terrain))
    if arr[2] <= top:
        raise ValueError(
            f"{name}={tuple(arr.tolist())} is not above the ground (height {top:.3f} there)")
    return arr.astype(np.float32)


def endpoints_outside_band(terrain: Terrain, source, destination,
                           cs: CostSettings) -> list[tuple[str, float]]:
    """``[(name, height above the ground), ...]`` of the endpoints ("source",
    "destination") whose height above the ground under them lies outside the band
    ``[cs.d_min, cs.d_max]`` on some terrain of a batch: no path from them can be feasible."""
    out = []
    for name, p in (("source", source), ("destination", destination)):
        for t in _each(terrain):
            above = float(p[2]) - float(t.height(p[0], p[1]))
            if not cs.d_min <= above <= cs.d_max:
                out.append((name, above))
                break
    return out


def _warn_if_no_turn_radius_fits(terrain: Terrain, src: np.ndarray, dst: np.ndarray,
                                 cs: CostSettings, stacklevel: int) -> None:
    """Warn when no path can meet the turn radius (:func:`jaxpath.reach.turn_radius_refusal`,
    with the zones of the no-fly constraint terms)."""
    from jaxpath.costs.zones import NoFly

    zones = [z for t in cs.terms() if t.constraint and isinstance(t, NoFly)
             for z in unpack(t.zones)]  # every term's, in one list
    for t in _each(terrain):
        why = turn_radius_refusal(t, src, dst, cs, zones)
        if why:
            warnings.warn(why, stacklevel=stacklevel)
            return


def _warn_if_outside_band(terrain: Terrain, src: np.ndarray, dst: np.ndarray,
                          cs: CostSettings, stacklevel: int) -> None:
    """Warn when an endpoint lies outside the band (:func:`endpoints_outside_band`)."""
    points = {"source": src, "destination": dst}
    for name, above in endpoints_outside_band(terrain, src, dst, cs):
        warnings.warn(
            f"{name}={tuple(float(v) for v in points[name])} is {above:.3f} above the ground, "
            f"outside the clearance band [d_min={cs.d_min}, d_max={cs.d_max}]: no "
            "path from it can be feasible", stacklevel=stacklevel)


@dataclasses.dataclass(frozen=True)
class Inputs:
    """A run's validated inputs (host side): what :func:`evolve` compiles and runs."""

    terrain: Terrain
    mission: Mission
    seeds: np.ndarray
    strategies: np.ndarray
    cost_settings: CostSettings
    ga_settings: GASettings
    initial: tuple[np.ndarray, np.ndarray] | None = None


def _pack_initial(paths, src: np.ndarray, dst: np.ndarray, cs: CostSettings,
                  gs: GASettings, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """Given initial paths (each ``(n_i, 3)`` control points from the source to the
    destination) padded like the GA's: ``(points (K, max_points, 3) float32, counts (K,))``."""
    paths = [np.asarray(p, np.float64) for p in paths]
    # Path i starts island i mod islands (ga.init), each island holding population/islands.
    most = gs.islands * (gs.population // gs.islands)
    if not 1 <= len(paths) <= most:
        per = f" in islands={gs.islands}" if gs.islands > 1 else ""
        raise ValueError(f"initial_paths: give 1 to {most} paths (population="
                         f"{gs.population}{per}), got {len(paths)}")
    pts = np.repeat(np.repeat(dst[None, None].astype(np.float32), cs.max_points, 1),
                    len(paths), 0)
    for i, p in enumerate(paths):
        if p.ndim != 2 or p.shape[1] != 3 or not cs.min_points <= len(p) <= cs.max_points:
            raise ValueError(f"initial_paths[{i}] has shape {p.shape}: needs (n, 3) with n in "
                             f"[min_points={cs.min_points}, max_points={cs.max_points}]")
        if not np.isfinite(p).all():
            raise ValueError(f"initial_paths[{i}] is not finite")
        for t in _each(terrain):  # the GA keeps every control point over the terrain
            x0, x1, y0, y1 = t.extent
            off = np.flatnonzero((p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0)
                                 | (p[:, 1] > y1))
            if off.size:
                raise ValueError(f"initial_paths[{i}]'s control point {int(off[0])}, "
                                 f"{p[off[0]].tolist()}, lies off the terrain (x in [{x0:g}, "
                                 f"{x1:g}], y in [{y0:g}, {y1:g}])")
        for name, end, want in (("source", p[0], src), ("destination", p[-1], dst)):
            if not np.allclose(end, want, rtol=1e-6, atol=1e-4):
                raise ValueError(f"initial_paths[{i}] must start at the source and end at the "
                                 f"destination: its {name} end is {end.tolist()}, not "
                                 f"{want.tolist()}")
        pts[i, :len(p)] = p
        pts[i, 0], pts[i, len(p) - 1] = src, dst
    return pts, np.array([len(p) for p in paths], np.int32)


def check_inputs(terrain: Terrain, source, destination, cost_settings: CostSettings,
                 ga_settings: GASettings, seeds, strategies=None, *,
                 stacklevel: int = 3, initial_paths=None) -> Inputs:
    """Validate a run's inputs on the host, before any compiled work (a ``ValueError``
    naming the bad value; a warning where an endpoint lies outside the band or no path
    can meet the turn radius, :func:`jaxpath.reach.turn_radius_refusal`).

    ``initial_paths``: optional paths placed first in every run's initial population, each
    ``(n, 3)`` control points (``min_points <= n <= max_points``) from the source to the
    destination, e.g. :func:`jaxpath.sweep.lawnmower`'s waypoints; default none."""
    if not isinstance(terrain, Terrain):
        raise ValueError(f"terrain must be a jaxpath.Terrain, got {type(terrain).__name__}")
    if not isinstance(cost_settings, CostSettings):
        raise ValueError(f"cost_settings must be a CostSettings, got {cost_settings!r}")
    if not isinstance(ga_settings, GASettings):
        raise ValueError(f"ga_settings must be a GASettings, got {ga_settings!r}")
    cs, gs = cost_settings, ga_settings
    gs.check(cs)
    seeds = _as_seeds(seeds)
    if terrain.heights.ndim == 3 and terrain.heights.shape[0] != seeds.size:
        raise ValueError(f"a batch of {terrain.heights.shape[0]} terrains needs as many "
                         f"seeds, got {seeds.size}")
    strat = _as_strategies(strategies, gs.strategy, seeds.size)
    src = _check_endpoint("source", source, terrain)
    dst = _check_endpoint("destination", destination, terrain)
    if float(np.linalg.norm(dst - src)) <= 1e-6 * max(1.0, float(np.abs(src).max())):
        raise ValueError(f"source={tuple(src.tolist())} and destination coincide: there is "
                         "no path to plan")
    _warn_if_outside_band(terrain, src, dst, cs, stacklevel=stacklevel + 1)
    _warn_if_no_turn_radius_fits(terrain, src, dst, cs, stacklevel=stacklevel + 1)
    initial = (None if initial_paths is None
               else _pack_initial(initial_paths, src, dst, cs, gs, terrain))
    return Inputs(terrain=terrain, mission=cs.mission(src, dst), seeds=seeds,
                  strategies=strat, cost_settings=cs, ga_settings=gs, initial=initial)


def _batched(f, batching: Batching, args):
    """``f`` over the leading (run) axis of ``args``: ``lax.map`` keeps every run computed
    by the same per-run program whatever the batch size, so run i of a batch is
    bit-identical to run i alone; ``vmap`` vectorises the runs (faster on accelerators;
    equal within float rounding)."""
    if batching == "vmap":
        return jax.vmap(lambda a: f(*a))(args)
    return jax.lax.map(lambda a: f(*a), args)


def _init_runs(keys, problem: Problem, strategies, n_init, threshold, params, initial=None,
               *, cfg, batched_terrain: bool, batching: Batching):
    def one(key, terrain, strategy):
        return ga.init(key, dataclasses.replace(problem, terrain=terrain), cfg, params,
                       strategy, n_init, threshold, initial)

    if batched_terrain:
        return _batched(one, batching, (keys, problem.terrain, strategies))
    return _batched(lambda k, s: one(k, problem.terrain, s), batching, (keys, strategies))


def _scan_runs(state, problem: Problem, params, *, cfg, length: int, batched_terrain: bool,
               batching: Batching):
    def one(st, terrain):
        return ga.run_scan(st, dataclasses.replace(problem, terrain=terrain), cfg, params,
                           length)

    if batched_terrain:
        return _batched(one, batching, (state, problem.terrain))
    return _batched(lambda st: one(st, problem.terrain), batching, (state,))


_STATIC = ("cfg", "batched_terrain", "batching")
_AHEAD = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="jaxpath")
_init_batch = Program(_init_runs, static_argnames=_STATIC, options=ONCE_OPTIONS)
_scan_batch = Program(_scan_runs, static_argnames=(*_STATIC, "length"), donate_argnums=0,
                      options=SCAN_OPTIONS)


# Sharded over a mesh: every device runs the batched program above on its block of runs
# (shard_map: no collectives, so a run's numbers do not depend on the device count).


def _problem_spec(problem: Problem, batched_terrain: bool):
    t_spec = P(RUNS) if batched_terrain else P()
    return Problem(terrain=jax.tree.map(lambda _: t_spec, problem.terrain),
                   mission=jax.tree.map(lambda _: P(), problem.mission),
                   terms=jax.tree.map(lambda _: P(), problem.terms))


def _init_sharded_runs(keys, problem, strategies, n_init, threshold, params, initial=None, *,
                       cfg, batched_terrain, batching, mesh):
    f = functools.partial(_init_runs, cfg=cfg, batched_terrain=batched_terrain,
                          batching=batching)
    return _shard_map(f, mesh=mesh,
                      in_specs=(P(RUNS), _problem_spec(problem, batched_terrain), P(RUNS),
                                P(), P(), P(), P()),
                      out_specs=P(RUNS))(keys, problem, strategies, n_init, threshold, params,
                                         initial)


def _scan_sharded_runs(state, problem, params, *, cfg, length, batched_terrain, batching,
                       mesh):
    f = functools.partial(_scan_runs, cfg=cfg, length=length,
                          batched_terrain=batched_terrain, batching=batching)
    return _shard_map(f, mesh=mesh,
                      in_specs=(P(RUNS), _problem_spec(problem, batched_terrain), P()),
                      out_specs=P(RUNS))(state, problem, params)


_init_sharded = Program(_init_sharded_runs, static_argnames=(*_STATIC, "mesh"),
                        options=ONCE_OPTIONS)
_scan_sharded = Program(_scan_sharded_runs, static_argnames=(*_STATIC, "length", "mesh"),
                        donate_argnums=0, options=SCAN_OPTIONS)


def _evaluate_runs(terrain, mission, terms, points, counts, *, config, batched_terrain):
    """Row i of ``points`` ``(B, n_max, 3)`` on terrain i of a batch (or all on one)."""
    if batched_terrain:
        ev = jax.vmap(lambda t, p, c: evaluate_population(t, mission, terms, p, c, config))(
            terrain, points[:, None], counts[:, None])
        return ev.raw[:, 0], ev.satisfied[:, 0], ev.scaled[:, 0], ev.cost[:, 0]
    ev = evaluate_population(terrain, mission, terms, points, counts, config)
    return ev.raw, ev.satisfied, ev.scaled, ev.cost


_evaluate_each = Program(_evaluate_runs, static_argnames=("config", "batched_terrain"))


def dense_check(terrain: Terrain, points, counts, settings: CostSettings,
                samples: int | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Re-evaluate B paths on a dense curve, in the true band (no margin).

    Returns ``(raw (B, T) terms, satisfied (B, C) per constraint, samples)``. ``terrain``
    may be a batch of B terrains (path i on terrain i).
    """
    points = np.asarray(points, np.float32)
    counts = np.asarray(counts, np.int32)
    samples = samples or dense_samples(points, counts, _first(terrain), settings.samples)
    dense = settings.replace(samples=samples, margin=0.0)
    check_population(points, counts, dense)
    raw, sat, _, _ = _evaluate_each(terrain, dense.mission(), dense.terms(), points, counts,
                                    config=dense.config(),
                                    batched_terrain=terrain.heights.ndim == 3)
    return np.asarray(raw, np.float64), np.asarray(sat), samples


def default_batching() -> Batching:
    """``"vmap"`` on GPUs and TPUs (a wide kernel per generation), ``"map"`` on the CPU
    (as fast there, and run i alone is bit-identical to run i in a batch)."""
    return "map" if jax.default_backend() == "cpu" else "vmap"


@dataclasses.dataclass(frozen=True)
class Evolution:
    """What :func:`evolve` returns: the inputs, the final state and the records (host)."""

    inputs: Inputs
    state: GAState
    history: Records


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
    devices: int | Sequence[jax.Device] | None = None,
    batching: Batching | None = None,
    initial_paths: Sequence[np.ndarray] | None = None,
) -> Result:
    """Run the GA for a batch of seeds as one compiled program.

    Args:
      terrain: a :class:`Terrain`, or a batch of same-shaped terrains (leaves stacked on a
        leading axis of the batch size, e.g. ``jax.tree.map(lambda *x: jnp.stack(x), *ts)``).
      source, destination: ``(3,)`` world points inside the terrain, above the ground.
      cost_settings, ga_settings: the settings (see :mod:`jaxpath.presets`).
      seeds: B integer seeds; run ``i`` equals a run of ``seeds[i]`` alone.
      strategies: one strategy (name or index) for all runs, or one per seed; default
        ``ga_settings.strategy``.
      chunk: generations per compiled scan (default all). Progress and checkpoints happen
        between chunks.
      progress: print the generation, the best-ranked path's cost and the feasible
        count after each chunk (stderr).
      checkpoint: write the state to this ``.npz`` after every chunk (atomically).
      resume: continue from a checkpoint written by a run with the same arguments.
      devices: the devices the runs shard over (see :func:`run_mesh`): ``None`` (default)
        all of this process's devices, a count, or a sequence of ``jax.Device``. With more
        than one, the runs are padded with copies of the last run to a multiple of the
        device count and split over a 1-D mesh (axis ``"runs"``); every device runs its
        block without communication, and the result equals the single-device one.
      batching: ``"map"`` (``lax.map``: run i alone is bit-identical to run i in a batch)
        or ``"vmap"`` (vectorised runs, equal within float rounding); default
        :func:`default_batching` (map on the CPU, vmap on GPUs and TPUs).
      initial_paths: paths placed first in every run's initial population (each ``(n, 3)``
        control points from the source to the destination, ``min_points <= n <=
        max_points``; e.g. :func:`jaxpath.sweep.lawnmower`'s waypoints); default none, the
        population drawn at random. Ignored when resuming.

    Returns:
      :class:`~jaxpath.result.Result`.

    Example:
      >>> t = jaxpath.terrain.hill(size=32, seed=1)                       # doctest: +SKIP
      >>> r = jaxpath.run(t, (1, 1, 300), (30, 30, 300), CostSettings(),
      ...                 GASettings(generations=50), seeds=range(4))      # doctest: +SKIP
    """
    t0 = time.perf_counter()
    inputs = check_inputs(terrain, source, destination, cost_settings, ga_settings, seeds,
                          strategies, initial_paths=initial_paths)
    evo = evolve(inputs, chunk=chunk, progress=progress, checkpoint=checkpoint,
                 resume=resume, devices=devices, batching=batching)
    return result_of(evo, t0)


def evolve(inputs: Inputs, *, chunk: int | None = None, progress: bool = False,
           checkpoint: str | Path | None = None, resume: str | Path | None = None,
           devices=None, batching: Batching | None = None,
           result_runs: int | None = None) -> Evolution:
    """Run the GA on validated :class:`Inputs`: the final state and records on the host.

    ``result_runs``: how many runs :func:`result_of` will pick from, whose programs compile
    while the generation scan does (default these inputs' runs; 0: none, e.g. a process
    that only evolves its share).
    """
    cs, gs = inputs.cost_settings, inputs.ga_settings
    seeds, strat, terrain = inputs.seeds, inputs.strategies, inputs.terrain
    batching = default_batching() if batching is None else batching
    if batching not in BATCHINGS:
        raise ValueError(f"batching={batching!r} must be one of {BATCHINGS}")
    batched = terrain.heights.ndim == 3
    chunk = gs.generations if chunk is None else int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk={chunk} must be >= 1")
    n = seeds.size
    mesh = run_mesh(devices, n)
    cfg = Config(cost=cs.config(), ga=gs.config())
    params = gs.params()
    problem = Problem(terrain=terrain, mission=inputs.mission, terms=cs.terms())

    if mesh is None:  # one device: the plain program
        # A map of one run would be inlined by XLA (a loop of one trip), which fuses and
        # rounds differently; two runs keep run i alone bit-identical to run i in a batch.
        size = max(n, 2) if batching == "map" else n

        def place(tree):
            return jax.device_put(pad_runs(tree, size))

        on_device = jax.device_put
        init, scan, on_mesh = _init_batch, _scan_batch, {}
        runs_sharding = None  # as the programs' outputs are laid out (no annotation)
    else:  # pad the runs to a multiple of the device count; shard them over the mesh
        size = -(-n // mesh.size) * mesh.size
        runs_sharding = NamedSharding(mesh, P(RUNS))
        replicated = NamedSharding(mesh, P())

        def place(tree):
            return jax.device_put(pad_runs(tree, size), runs_sharding)

        def on_device(x):
            return jax.device_put(x, replicated)

        init, scan, on_mesh = _init_sharded, _scan_sharded, {"mesh": mesh}
    problem = Problem(terrain=place(terrain) if batched else on_device(terrain),
                      mission=on_device(problem.mission), terms=on_device(problem.terms))
    params = on_device(params)
    static = {"cfg": cfg, "batched_terrain": batched, "batching": batching, **on_mesh}

    def to_host(tree):
        return jax.tree.map(lambda x: np.asarray(x)[:n], jax.device_get(tree))

    if resume is not None:
        state, history = io.load_checkpoint(resume, seeds, strat, cs, gs)
        state = place(state)
    else:
        keys = place(_seed_keys(pad_runs(seeds, size)))
        # NumPy in, never eager jnp: each eager op is a program to compile (or load).
        args = (keys, problem, place(strat), on_device(np.int32(gs.n_init)),
                on_device(np.int32(gs.effective_threshold())), params,
                None if inputs.initial is None else on_device(inputs.initial))
        # The first scan compiles in a thread while the initial population's program compiles
        # here (jit's cache then holds it): a cold 4-run plan 4.9 -> 3.8 s on 2 cores.
        spec = jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type,
                                                           sharding=runs_sharding),
                            init.eval_shape(*args, **static))
        ahead = _AHEAD.submit(lambda: scan.lower(spec, problem, params,
                                                 length=min(chunk, gs.generations),
                                                 **static).compile())
        state = init(*args, **static)
        # Then, while the scan still compiles, the certificate's and the dense re-check's
        # programs that result_of runs: terrain 1's cold 40 runs, one device, 5.9-6.1 ->
        # 5.6-5.7 s with the first, -> 5.2-5.5 s with both; the paper grid from a cold
        # process (b1) 7.2-7.9 -> 6.8-7.5 s with the second.
        picks = n if result_runs is None else int(result_runs)
        if picks:
            compile_ahead(inputs.terrain, cs.max_points)
        if picks and not (batched and picks != n):  # (a batch's terrains are the runs')
            _compile_dense_ahead(inputs.terrain, cs, gs, picks)
        ahead.result()
        history = []
    done = sum(int(np.asarray(h.best_cost).shape[1]) for h in history)
    while done < gs.generations:
        length = min(chunk, gs.generations - done)
        state, rec = scan(state, problem, params, length=length, **static)
        rec = to_host(rec)
        history.append(rec)
        done += length
        if checkpoint is not None:
            io.save_checkpoint(checkpoint, to_host(state), history, seeds, strat, cs, gs)
        if progress:
            best = np.asarray(rec.best_cost[:, -1])
            feas = np.asarray(rec.feasible[:, -1])
            # The best-ranked path's cost: with feasible-first ranking and no feasible
            # path yet it can rise, as the ranking puts the least violation first.
            print(f"generation {done}/{gs.generations}  cost of the best-ranked path "
                  f"{best.min():.5f} "
                  f"(median {np.median(best):.5f})  feasible individuals "
                  f"{int(feas.min())}..{int(feas.max())}/{gs.population}",
                  file=sys.stderr, flush=True)
    history = jax.tree.map(lambda *h: np.concatenate(h, axis=1), *history)
    return Evolution(inputs=inputs, state=to_host(state), history=history)


def _pick_best(terrain: Terrain, state: GAState, cs: CostSettings,
               candidates: int = CANDIDATES):
    """Each run's best path that is certified and passes the dense re-check.

    The ``candidates`` best-ranked individuals of every run are re-checked on the dense
    curve (every cost constraint) and certified (:func:`jaxpath.certify.certify`: the
    clearance over the whole curve); the best-ranked one that passes both is chosen, else
    the best-ranked one passing the dense re-check, else the best-ranked one. Returns
    ``(index (B,), dense raw (B, T), dense satisfied (B, C), dense samples, certificate)``.
    """
    runs, pop = state.rank.shape
    k = min(candidates, pop)
    order = np.argsort(state.rank, axis=1, kind="stable")[:, :k]  # (B, k)
    rows = np.arange(runs)[:, None]
    pts = state.points[rows, order].reshape(runs * k, *state.points.shape[2:])
    cnt = state.counts[rows, order].reshape(runs * k)
    terrain = _candidates_terrain(terrain, k)
    raw, sat, n_dense = dense_check(terrain, pts, cnt, cs)
    raw, sat = raw.reshape(runs, k, -1), sat.reshape(runs, k, -1)
    dense_ok = sat.all(axis=-1)
    r = np.arange(runs)

    def on(flat):
        return terrain if terrain.heights.ndim == 2 else jax.tree.map(lambda x: x[flat], terrain)

    # First certify each run's best-ranked dense-feasible candidate (nearly always the
    # answer); only runs where it fails certify their other dense-feasible candidates. One
    # sample count for all of them, so the certificates compare.
    pick = np.where(dense_ok.any(axis=1), np.argmax(dense_ok, axis=1), 0)
    asked = np.union1d(np.flatnonzero(dense_ok.ravel()), r * k + pick)
    samples = sample_count(clearance_rates(on(asked), pts[asked], cnt[asked]),
                           d_min=cs.d_min, d_max=cs.d_max)

    def certify_at(flat):
        return certify(on(flat), pts[flat], cnt[flat], d_min=cs.d_min, d_max=cs.d_max,
                       samples=samples, terms=cs.terms())

    cert = certify_at(r * k + pick)
    retry = np.flatnonzero(dense_ok.any(axis=1) & ~cert.certified)
    if retry.size:
        cand = dense_ok[retry]  # (R, k)
        rr, cc = np.nonzero(cand)
        more = certify_at(retry[rr] * k + cc)
        ok = np.zeros_like(cand)
        ok[rr, cc] = more.certified
        pos = np.zeros(cand.shape, np.int64)
        pos[rr, cc] = np.arange(rr.size)
        found = ok.any(axis=1)
        best = np.argmax(ok, axis=1)[found]  # the best-ranked certified candidate
        runs_found = retry[found]
        pick[runs_found] = best
        cert = jax.tree.map(lambda a, b: _with_rows(a, runs_found, b[pos[found, best]]),
                            cert, more)
    return order[r, pick], raw[r, pick], sat[r, pick], n_dense, cert


def _with_rows(a: np.ndarray, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A copy of ``a`` with ``a[rows] = values``."""
    a = np.array(a)
    a[rows] = values
    return a


def _polish_best(inputs: Inputs, terrain: Terrain, points: np.ndarray, counts: np.ndarray,
                 n_dense, cert, *, margin: float, samples: int):
    """Polish each run's best path (:func:`jaxpath.polish.polish` with this ``margin`` and
    curve ``samples``, kept
    out of the no-fly zones and within the flight limits of the constraint terms) and check
    the polished paths as the GA's: certificate, dense re-check and every term at the GA's
    samples.
    Returns ``(safe (B,), points, counts, dense raw, dense satisfied, certificate, raw,
    satisfied, scaled, cost)`` of the polished paths."""
    from jaxpath.costs.limits import Climb, TurnRadius
    from jaxpath.costs.zones import NoFly

    cs, gs = inputs.cost_settings, inputs.ga_settings
    batched = terrain.heights.ndim == 3
    lo, hi = jax.device_get(jax.vmap(box, in_axes=(0, None))(terrain, inputs.mission)
                            if batched else box(terrain, inputs.mission))
    z_limits = (float(np.max(np.asarray(lo)[..., 2])), float(np.min(np.asarray(hi)[..., 2])))
    zones = tuple((t.zones, float(t.buffer)) for t in cs.terms()
                  if t.constraint and isinstance(t, NoFly))  # kept out of, as the GA's
    limits = tuple(t for t in cs.terms() if t.constraint and isinstance(t, (TurnRadius, Climb)))
    q, m = polish.polish(terrain, points, counts, d_min=cs.d_min, d_max=cs.d_max, samples=samples,
                         steps=gs.polish_steps, neighbourhood=cs.neighbourhood,
                         margin=margin, z_limits=z_limits, zones=zones, limits=limits)
    q_cert = certify(terrain, q, m, d_min=cs.d_min, d_max=cs.d_max, samples=cert.samples,
                     terms=cs.terms())
    q_raw, q_sat, _ = dense_check(terrain, q, m, cs, samples=n_dense)
    at_s = jax.device_get(_evaluate_each(terrain, inputs.mission, cs.terms(), jnp.asarray(q),
                                         jnp.asarray(m), config=cs.config(),
                                         batched_terrain=batched))
    return (q_cert.certified & q_sat.all(axis=1), q, m, q_raw, q_sat, q_cert, *at_s)


def _objectives(scaled: np.ndarray, terms) -> np.ndarray:
    """``(B,)`` the weighted, bound-normalised objective (not constraint) terms."""
    w = np.asarray([0.0 if t.constraint else float(t.weight) for t in terms])
    return np.asarray(scaled, np.float64) @ w


def _best_islands(cur: dict, cert: Certificate, islands: int,
                  terms) -> tuple[dict, Certificate]:
    """Each run's best island of ``cur`` (per-island rows, run-major) and ``cert``: the safe
    ones first (certified and dense-feasible), by their objectives; then the dense-feasible,
    then the rest, by the GA's rank (over the whole population, so the islands' compare)."""
    dense_ok = cur["dense_sat"].all(axis=1)
    safe = cert.certified & dense_ok
    tier = np.where(safe, 0, np.where(dense_ok, 1, 2)).reshape(-1, islands)
    score = np.where(safe, _objectives(cur["scaled"], terms), cur["rank"]).reshape(-1, islands)
    best = np.lexsort((score, tier), axis=1)[:, 0]
    keep = np.arange(best.size) * islands + best

    def at(x):
        return np.asarray(x)[keep]

    return {name: at(v) for name, v in cur.items()}, jax.tree.map(at, cert)


def result_of(evo: Evolution, t0: float | None = None) -> Result:
    """Each run's best (dense-checked, certified; polished where the settings ask) path, as
    a :class:`~jaxpath.result.Result`; ``t0``: the ``time.perf_counter()`` the run started
    at (for ``wall_s``)."""
    inputs, state = evo.inputs, evo.state
    cs, islands = inputs.cost_settings, inputs.ga_settings.islands
    terms = cs.terms()
    # Each island's best path is picked, checked and polished as a run's own; then each
    # run keeps its best island's (islands settle on different ways through the terrain,
    # which no polish changes, and neither the GA's lengths nor the first pass's tell
    # which polishes shortest: midpoint terrain seed 5, 16 runs of 2 islands seeded with
    # the line and the ground's shortest way, choosing after the first pass +0.86%, after
    # the last +0.80% over the reference; 4 islands by GA rank +0.50%, by the polished
    # paths -0.33% against an older reference).
    terrain = _candidates_terrain(inputs.terrain, islands)
    sub = _islands_as_runs(state, islands)
    b, dense, dense_sat, n_dense, cert = _pick_best(terrain, sub, cs,
                                                    _candidates(inputs.ga_settings))
    rows = np.arange(sub.rank.shape[0])  # a row per island of each run
    cur = {"points": sub.points[rows, b], "counts": sub.counts[rows, b],
           "raw": sub.raw[rows, b], "satisfied": sub.satisfied[rows, b],
           "scaled": sub.scaled[rows, b], "cost": sub.cost[rows, b].astype(np.float64),
           "dense": np.asarray(dense), "dense_sat": np.asarray(dense_sat),
           "rank": sub.rank[rows, b], "kept": np.zeros(rows.size, bool)}
    passes = polish.PASSES_BAND if inputs.ga_settings.polish_steps else ()
    # The first pass starts from the GA's curves on as many control points as keep them.
    # Every pass takes the samples of the GA's control polygons (which bound the GA's
    # curves, and a kept polish only shortens them): one program for all passes, whatever
    # the refinement and the earlier passes make of the polygons.
    if passes:
        cur["start"], cur["start_counts"] = polish.refined(cur["points"], cur["counts"])
        samples = polish.polish_samples(inputs.terrain, cur["points"], cur["counts"])
    for share in passes:
        # Each pass starts from the last kept path; a polished path replaces it where it is
        # safe and its objectives (the length; a coverage, a soft sight) are no worse, or
        # where the kept one is not safe.
        # An island's rows of every run at a time, so that all calls share one shape: the
        # later passes compile nothing (on 16 runs of 4 islands, 64 rows then 16 compiled
        # again, 4 s).
        blocks = [_polish_best(inputs, inputs.terrain, cur["start"][j::islands],
                               cur["start_counts"][j::islands], n_dense, cert,
                               margin=share * (cs.d_max - cs.d_min), samples=samples)
                  for j in range(islands)]
        safe, q, m, q_raw, q_sat, q_cert, e_raw, e_sat, e_scaled, e_cost = jax.tree.map(
            lambda *x: np.stack(x, axis=1).reshape(-1, *np.shape(x[0])[1:]), *blocks)
        was_safe = cert.certified & cur["dense_sat"].all(axis=1)
        better = _objectives(e_scaled, terms) <= _objectives(cur["scaled"], terms) + 1e-9
        now = safe & (better | ~was_safe)
        cur["kept"] = cur["kept"] | now

        def pick(new, old, now=now):
            k = now.reshape(-1, *([1] * (np.ndim(old) - 1)))
            return np.where(k, np.asarray(new).astype(np.asarray(old).dtype), old)

        for name, new in (("points", q), ("counts", m), ("start", q), ("start_counts", m),
                          ("raw", e_raw), ("satisfied", e_sat), ("scaled", e_scaled),
                          ("cost", e_cost), ("dense", q_raw), ("dense_sat", q_sat)):
            cur[name] = pick(new, cur[name])
        cert = jax.tree.map(pick, q_cert, cert)
    if islands > 1:
        cur, cert = _best_islands(cur, cert, islands, terms)
    points, counts, raw, satisfied = cur["points"], cur["counts"], cur["raw"], cur["satisfied"]
    scaled, cost, dense, dense_sat = cur["scaled"], cur["cost"], cur["dense"], cur["dense_sat"]
    kept = cur["kept"]
    if cs.normalisation == "population":  # over the final population, as the GA ranked
        lo, hi = state.raw.min(axis=1), state.raw.max(axis=1)
        span = hi - lo
        normalised = np.where(span > 0, (raw - lo) / np.where(span > 0, span, 1), 0.0)
        if kept.any():
            w = np.asarray([float(t.weight) for t in terms])
            cost = np.where(kept, np.asarray(normalised, np.float64) @ w, cost)
    else:
        normalised = scaled
    return Result(
        term_names=tuple(t.name for t in terms),
        constraint_names=tuple(t.name for t in terms if t.constraint),
        best_points=points,
        best_counts=counts,
        best_terms=np.asarray(raw, np.float64),
        best_normalised=np.asarray(normalised, np.float64),
        best_cost=np.asarray(cost, np.float64),
        best_satisfied=satisfied,
        history=evo.history,
        final=state,
        dense=dense,
        dense_satisfied=dense_sat,
        dense_samples=n_dense,
        certificate=cert,
        seeds=inputs.seeds,
        strategies=inputs.strategies,
        cost_settings=cs,
        ga_settings=inputs.ga_settings,
        wall_s=0.0 if t0 is None else time.perf_counter() - t0,
        polished=kept,
    )
