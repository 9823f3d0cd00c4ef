"""Batched GA runs: many seeds (and strategies, and same-shaped terrains) as one program.

``run`` validates everything on the host, then maps :func:`jaxpath.ga.init` and
:func:`jaxpath.ga.run_scan_packed` over the batch and scans the generations in chunks (one compile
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
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxpath import ga
from jaxpath.baseline import numpy_population_cost
from jaxpath.compiler import O1_OPTIONS, ONCE_OPTIONS, SCAN_OPTIONS, Program
from jaxpath.cost import CostSettings, check_population, evaluate_population
from jaxpath.ga import GASettings, GAState, Records
from jaxpath.terrain import Terrain

try:  # jax >= 0.6
    from jax import shard_map as _shard_map
except ImportError:  # older jax
    from jax.experimental.shard_map import shard_map as _shard_map

__all__ = ["RUNS", "Result", "dense_check", "dense_samples", "run", "run_mesh"]

RUNS = "runs"
"""The mesh axis the runs (seeds) shard over."""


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
    top = max(float(t.height(arr[0], arr[1])) for t in _each(terrain))
    if arr[2] <= top:
        raise ValueError(
            f"{name}={tuple(arr.tolist())} is not above the ground (height {top:.3f} there)"
        )
    return arr.astype(np.float32)


def _warn_if_outside_band(terrain: Terrain, src: np.ndarray, dst: np.ndarray,
                          cs: CostSettings, stacklevel: int = 3) -> None:
    """Warn when an endpoint itself violates the clearance band (of any terrain in a batch):
    then no path is feasible. Scored with the NumPy cost, so nothing compiles."""
    pts = np.stack([np.repeat(src[None], 4, 0), np.repeat(dst[None], 4, 0)])
    f2 = np.zeros(2)
    for t in _each(terrain):
        f2 = np.maximum(f2, numpy_population_cost(
            np.asarray(t.heights), np.asarray(t.spacing), np.asarray(t.origin), pts,
            np.full((2,), 4), d_min=cs.d_min, d_max=cs.d_max, min_angle_deg=cs.min_angle_deg,
            samples=3, neighbourhood=cs.neighbourhood, weights=cs.weights, n_max=4)["f2"])
    for name, f, p in zip(("source", "destination"), f2, (src, dst), strict=True):
        if f > 0:
            warnings.warn(
                f"{name}={tuple(float(v) for v in p)} is outside the clearance band "
                f"[d_min={cs.d_min}, d_max={cs.d_max}] of the terrain near it: no path "
                "from it can be feasible", stacklevel=stacklevel)


def _each(terrain: Terrain) -> list[Terrain]:
    """The terrains of a batch (or the terrain itself); a batch's on the host."""
    if terrain.heights.ndim == 2:
        return [terrain]
    host = jax.device_get(terrain)
    return [jax.tree.map(lambda x, i=i: x[i], host) for i in range(host.heights.shape[0])]


def _first(terrain: Terrain) -> Terrain:
    """The first terrain of a batch (or the terrain itself), on the host."""
    return _each(terrain)[0]


def _init_runs(keys, terrain, src, dst, strategies, n_init, threshold, cs, gs, batched_terrain):
    # lax.map, not vmap, over runs: every run is computed by the same per-run program
    # whatever the batch size, so run i of a batch is bit-identical to run i alone (a
    # vmapped batch changes XLA's vectorisation, and with it the rounding).
    def one(key, t, strategy):
        return ga.init(key, t, src, dst, cs, gs, strategy, n_init, threshold)

    if batched_terrain:
        return jax.lax.map(lambda a: one(*a), (keys, terrain, strategies))
    return jax.lax.map(lambda a: one(a[0], terrain, a[1]), (keys, strategies))


def _scan_runs(state, terrain, cs, gs, length, batched_terrain):
    if batched_terrain:  # see _init_runs for why runs are mapped, not vmapped
        return jax.lax.map(lambda a: ga.run_scan_packed(a[0], a[1], cs, gs, length),
                           (state, terrain))
    return jax.lax.map(lambda st: ga.run_scan_packed(st, terrain, cs, gs, length), state)


_init_batch = Program(_init_runs, options=ONCE_OPTIONS,
                      static_argnames=("cs", "gs", "batched_terrain"))
_scan_batch = Program(_scan_runs, options=SCAN_OPTIONS, donate_argnums=0,
                      static_argnames=("cs", "gs", "length", "batched_terrain"))


# Sharded over a mesh: every device runs the mapped program above on its block of runs
# (shard_map: no collectives, so a run's numbers do not depend on the device count).


def _init_sharded_runs(keys, terrain, src, dst, strategies, n_init, threshold, cs, gs,
                       batched_terrain, mesh):
    f = functools.partial(_init_runs, cs=cs, gs=gs, batched_terrain=batched_terrain)
    t_spec = P(RUNS) if batched_terrain else P()
    return _shard_map(f, mesh=mesh, in_specs=(P(RUNS), t_spec, P(), P(), P(RUNS), P(), P()),
                      out_specs=P(RUNS))(keys, terrain, src, dst, strategies, n_init, threshold)


def _scan_sharded_runs(state, terrain, cs, gs, length, batched_terrain, mesh):
    f = functools.partial(_scan_runs, cs=cs, gs=gs, length=length,
                          batched_terrain=batched_terrain)
    t_spec = P(RUNS) if batched_terrain else P()
    return _shard_map(f, mesh=mesh, in_specs=(P(RUNS), t_spec), out_specs=P(RUNS))(
        state, terrain)


_init_sharded = Program(_init_sharded_runs, options=ONCE_OPTIONS,
                        static_argnames=("cs", "gs", "batched_terrain", "mesh"))
_scan_sharded = Program(_scan_sharded_runs, options=SCAN_OPTIONS, donate_argnums=0,
                        static_argnames=("cs", "gs", "length", "batched_terrain", "mesh"))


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


def _pad_runs(tree, size: int):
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
    need = max(20 * samples, math.ceil(4.0 * poly / cell) + 1)
    return int(math.ceil(need / 1000) * 1000)


def _evaluate_runs(terrain, points, counts, cs, batched_terrain):
    """Row i of ``points`` ``(B, n_max, 3)`` on terrain i of a batch (or all on one terrain)."""
    if batched_terrain:
        ev = jax.vmap(evaluate_population, in_axes=(0, 0, 0, None))(
            terrain, points[:, None], counts[:, None], cs)
    else:  # one population: a plain call traces in half the time of the vmapped one
        ev = evaluate_population(terrain, points, counts, cs)
    cols = [ev.f1, ev.f2, ev.f3, ev.f4, ev.feasible.astype(jnp.float32)]
    return jnp.stack([c.reshape(-1) for c in cols], -1)


_evaluate_each = Program(_evaluate_runs, options=O1_OPTIONS,
                         static_argnames=("cs", "batched_terrain"))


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
    out = _evaluate_each(terrain, jnp.asarray(points), jnp.asarray(counts), cs=dense,
                         batched_terrain=terrain.heights.ndim == 3)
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
    devices: int | Sequence[jax.Device] | None = None,
) -> Result:
    """Run the GA for a batch of seeds as one compiled program (runs mapped with ``lax.map``).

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
      devices: the devices the runs shard over (see :func:`run_mesh`): ``None`` (default)
        all of this process's devices, a count, or a sequence of ``jax.Device``. With more
        than one, the seeds (and strategies, and a batch of terrains) are padded with copies
        of the last run to a multiple of the device count and split over a 1-D mesh (axis
        ``"runs"``); every device runs its block without communication, the padding is
        dropped, and the result equals the single-device one. The dense re-check runs on
        the default device.

    Returns:
      :class:`Result`.

    Example:
      >>> t = jaxpath.terrain.hill(size=32, seed=1)                       # doctest: +SKIP
      >>> r = jaxpath.run(t, (1, 1, 300), (30, 30, 300), CostSettings(),
      ...                 GASettings(generations=50), seeds=range(4))      # doctest: +SKIP
    """
    t0 = time.perf_counter()
    seeds, strat, state, history = _evolve(
        terrain, source, destination, cost_settings, ga_settings, seeds,
        strategies=strategies, chunk=chunk, progress=progress, checkpoint=checkpoint,
        resume=resume, devices=devices)
    return _result(terrain, state, history, seeds, strat, cost_settings, ga_settings, t0)


def _evolve(terrain, source, destination, cs, gs, seeds, *, strategies=None, chunk=None,
            progress=False, checkpoint=None, resume=None, devices=None):
    """Validate, then run the GA: ``(seeds, strategies, final state, history)`` on the host
    (unpadded)."""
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
    _warn_if_outside_band(terrain, src, dst, cs, stacklevel=4)  # the caller of run()
    chunk = gs.generations if chunk is None else int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk={chunk} must be >= 1")
    n = seeds.size
    mesh = run_mesh(devices, n)
    program = ga.program_settings(gs, cs)  # n_init and threshold travel traced

    from jaxpath import io  # local: io imports this module's Result

    if mesh is None:  # one device: the plain program
        size = n
        # On the default device, as the programs' outputs are: a resumed (host) state then
        # has the same layout as a chunk's output, and so the same compiled scan.
        place = on_device = jax.device_put
        init, scan, on_mesh = _init_batch, _scan_batch, {}
        runs_sharding = None
    else:  # pad the runs to a multiple of the device count; shard them over the mesh
        size = -(-n // mesh.size) * mesh.size
        runs_sharding = NamedSharding(mesh, P(RUNS))
        replicated = NamedSharding(mesh, P())

        def place(tree):
            return jax.device_put(_pad_runs(tree, size), runs_sharding)

        def on_device(x):
            return jax.device_put(x, replicated)

        terrain = place(terrain) if batched else on_device(terrain)
        init, scan, on_mesh = _init_sharded, _scan_sharded, {"mesh": mesh}

    def to_host(tree):
        return jax.tree.map(lambda x: np.asarray(x)[:n], jax.device_get(tree))

    if resume is not None:
        state, history = io.load_checkpoint(resume, seeds, strat, cs, gs)
        state = place(state)
    else:
        keys = place(_seed_keys(_pad_runs(seeds, size)))
        args = (keys, terrain, on_device(jnp.asarray(src)), on_device(jnp.asarray(dst)),
                place(jnp.asarray(strat)), on_device(jnp.int32(gs.n_init)),
                on_device(jnp.int32(gs.effective_threshold())))
        static = {"cs": cs, "gs": program, "batched_terrain": batched, **on_mesh}
        # The scan compiles in the background while the initial population's program
        # compiles here. Its state has init's output shapes: read from a kept init, else
        # traced (the trace that init's compile then reuses), laid out like the keys.
        kept = init.kept(*args, **static)
        spec = kept.out_info if kept is not None else jax.tree.map(
            lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type,
                                           sharding=runs_sharding or keys.sharding),
            init.eval_shape(*args, **static))
        scan.prepare(spec, terrain, cs=cs, gs=program, length=min(chunk, gs.generations),
                     batched_terrain=batched, **on_mesh)
        state = init(*args, **static)
        history = []
    done = sum(int(np.asarray(h.best_cost).shape[1]) for h in history)
    while done < gs.generations:
        length = min(chunk, gs.generations - done)
        state, packed = scan(state, terrain, cs=cs, gs=program, length=length,
                             batched_terrain=batched, **on_mesh)
        rec = ga.unpack_records(to_host(packed))
        history.append(rec)
        done += length
        if checkpoint is not None:
            io.save_checkpoint(checkpoint, to_host(state), history, seeds, strat, cs, gs)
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
    return seeds, strat, to_host(state), history


def _result(terrain: Terrain, state: GAState, history: Records, seeds: np.ndarray,
            strat: np.ndarray, cs: CostSettings, gs: GASettings, t0: float) -> Result:
    """Each run's best (dense-checked) path, as a :class:`Result`."""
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
