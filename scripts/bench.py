#!/usr/bin/env python3
"""Benchmarks: cost throughput (JAX against the vectorised NumPy baseline) and GA throughput.

``python scripts/bench.py`` (from the repository root; ``--help``) measures, on this
machine, through jaxpath's public API only (:func:`jaxpath.run`, :func:`jaxpath.evaluate`,
:mod:`jaxpath.presets`, :mod:`jaxpath.terrain`, :mod:`jaxpath.backend`):

* **cost**: path evaluations per second of :func:`jaxpath.evaluate` on NumPy inputs (the
  public call: host validation, transfer, the compiled program; warm;
  ``block_until_ready``) and on inputs already on the device (no transfer), against
  :func:`baseline.numpy_population_cost` (``scripts/baseline.py``, beside this file) on the
  same inputs: random populations of N paths with 5..16 control points over the 128 x 128
  hill terrain, S = 100 samples, r = 1, float32. Each figure is the median of
  ``--repeats`` (>= 5) timings, each of enough calls to last more than ``--min-time``
  (0.2 s); the three are timed in turn, repeat by repeat (:func:`time_calls`), so that
  other work on the machine slows them alike. The JAX and NumPy costs are checked to agree
  within 1e-3.
* **ga**: generations x runs per second of :func:`jaxpath.run` in the paper's mode
  (:data:`jaxpath.presets.PAPER_GA`: population 200, 1000 generations, λ =
  ``offspring_pairs`` = 1) batched over 80 runs (seeds 0..79), and with λ = 100 over 2
  runs (each of its generations breeds 200 children instead of 2, so 2 runs x 1000
  generations already take about a minute on 2 CPU cores), on the default problem
  (:func:`jaxpath.presets.default_setup`: the paper's terrain 2, bounds normalisation). The
  first call includes compilation, the second (new seeds) is warm. Also the fraction of
  runs whose best path is feasible at S samples and on the dense re-check.
* **targets** (issue 5; on by default, off with ``--quick`` unless ``--targets``), each
  printed with its measured value and pass/fail (``"targets"`` in ``--json``):

  a. cost: >= 500k paths/s of :func:`jaxpath.evaluate` at N = 4096, S = 100, r = 1, and
     >= 15x the NumPy baseline timed in the same run (device-resident inputs are reported
     beside it);
  b. the paper's whole grid (both :data:`jaxpath.presets.PAPER_SETUPS` terrains x 4
     strategies x 10 seeds x 1000 generations, population 200, λ = 1; one
     :func:`jaxpath.run` of 40 runs per terrain, population normalisation as the tables)
     in a fresh ``python -c`` process that, like ``jaxpath reproduce``, splits the host into
     one XLA device per core (:func:`jaxpath.backend.use_host_devices`), timed from
     process start to exit: <= 8 s cold, and <= 3 s with the cache warm: like ``jaxpath
     reproduce``, the child turns on JAX's persistent compilation cache
     (:func:`jaxpath.backend.use_cache`) in a temporary folder, runs twice, and the second
     is reported. Peak memory (the child's ``ru_maxrss`` via ``os.wait4``, the largest of
     the three processes) < 1.5 GB. The two setups differ in ``n_init`` (5 and 8, the
     tables' values), which is traced, so the grid shares its programs;
  c. compile time of one GA configuration: in a fresh process (one device, no cache), the
     first :func:`jaxpath.run` of terrain 1's paper setting (40 runs, 1000 generations,
     population 200) minus a second, warm call of the same seeds: everything the first
     call compiles (initial population, generation scan, dense re-check), <= 2 s;
  d. linear scaling of warm GA runs (1000 generations, λ = 1, the best of 5 warm calls of
     :func:`jaxpath.run` repeating the first call's seeds, interleaved between the
     configurations): 16 vs 8 seeds at population 200, and population 200 vs 100 at 8
     seeds, each <= 2.1x the time.

  The exit status does not depend on the targets (a 2-core CPU misses most of them).
* **scaling** (``--scaling``, off by default): cost throughput (evaluate on host and on
  device inputs, NumPy) against the population N (256 .. 65536, powers of 4), the samples
  S (50 .. 400 at N = 4096) and the terrain side (hill terrains of 128, 512, 2048 at
  N = 4096, radii scaled with the side), and GA wall time against the number of seeds
  (1, 4, .., 1024 in powers of 4; population 64, only 20 generations so that it stays
  short; the first call with its compile and the best of 2 warm calls of the same seeds),
  written atomically to ``--out`` (default ``out/bench``) as ``scaling.json`` and a 4-panel
  log-log ``scaling.png``.

``--quick`` is a smoke test (N = 200 and 1024, 100 generations, 8 runs at λ = 1 and 2 at
λ = 100; with ``--targets`` or ``--scaling`` their sizes shrink too, flagged as not the
targets' settings); ``--json`` prints one JSON object instead of the table; ``--only
cost|ga|targets|scaling`` runs one part. The sizes can be overridden (``--n``,
``--generations``, ``--runs``, ``--lambda-runs``, ``--repeats``, ``--min-time``), e.g. to
keep a test fast. Every report records the machine, the versions and the load average (at
the start and the end, and around the targets and the scaling curves: other work on the
machine slows every figure).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:  # baseline.py lives beside this file
    sys.path.insert(0, str(_HERE))

__all__ = ["TARGETS", "bench_compile", "bench_cost", "bench_ga", "bench_grid", "bench_linear",
           "bench_scaling", "bench_targets", "cost_inputs", "main", "machine_info",
           "plot_scaling", "time_call", "time_calls", "write_scaling"]

PROG = "bench.py"

COST_TOL = 1e-3

#: Issue 5's targets: cost paths/s and speedup over NumPy at N = 4096, S = 100, r = 1; the
#: paper grid's wall time from a cold start and with a warm persistent compilation cache
#: (seconds), its peak memory (bytes); one GA configuration's compile time (seconds); the
#: time ratio for twice the seeds or twice the population.
TARGETS: dict[str, float] = {
    "cost_per_s": 500e3,
    "cost_speedup": 15.0,
    "grid_cold_s": 8.0,
    "grid_cached_s": 3.0,
    "grid_peak_bytes": 1.5e9,
    "compile_s": 2.0,
    "linear_ratio": 2.1,
}


def machine_info() -> dict[str, Any]:
    """Versions and hardware of this run (jax, numpy, device, cpu count, platform)."""
    import jax
    import numpy as np

    dev = jax.devices()[0]
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "jax_version": jax.__version__,
        "jaxlib_version": getattr(jax.lib, "__version__", None) or _version("jaxlib"),
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "backend": jax.default_backend(),
        "device": str(dev),
        "device_kind": getattr(dev, "device_kind", ""),
        "device_count": jax.device_count(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "load_average": _load(),
    }


def _load() -> list[float] | None:
    """1, 5 and 15 minute load averages (other work on the machine skews timings)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _version(dist: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # best effort: a missing distribution is not an error here
        return None


def time_call(fn: Callable[[], Any], *, repeats: int = 5, min_time: float = 0.2) -> dict:
    """Time ``fn`` (which must block until its work is done) after one warm-up call.

    The number of calls per repeat doubles until one repeat lasts more than ``min_time``;
    then ``repeats`` repeats are timed. Returns ``{"seconds_per_call": median, "calls":
    calls per repeat, "repeats", "repeat_seconds": [...]}``.
    """
    return time_calls({"fn": fn}, repeats=repeats, min_time=min_time)["fn"]


def time_calls(fns: dict[str, Callable[[], Any]], *, repeats: int = 5,
               min_time: float = 0.2) -> dict[str, dict]:
    """:func:`time_call` for several functions, their repeats interleaved (a, b, a, b, ...)
    so that a burst of other work on the machine hits each alike and their ratio holds.

    Each is warmed up and calibrated to its own calls per repeat first, and each repeat
    follows one untimed call (else the first of a round pays for the caches the last one
    left). Returns one :func:`time_call` dict per name.
    """
    calls: dict[str, int] = {}
    times: dict[str, list[float]] = {}
    for name, fn in fns.items():
        fn()  # warm-up (compilation, caches)
        n = 1
        while True:
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            dt = time.perf_counter() - t0
            if dt > min_time:
                break
            n *= 2 if dt <= 0 else max(2, min(10, int(1.2 * min_time / dt) + 1))
        calls[name], times[name] = n, [dt]
    for _ in range(repeats - 1):
        for name, fn in fns.items():
            fn()  # untimed: the previous function's work has just left the caches cold
            t0 = time.perf_counter()
            for _ in range(calls[name]):
                fn()
            times[name].append(time.perf_counter() - t0)
    return {name: {"seconds_per_call": statistics.median(times[name]) / calls[name],
                   "calls": calls[name], "repeats": len(times[name]),
                   "repeat_seconds": times[name]} for name in fns}


def _setup(**kwargs):
    """The default problem (:func:`jaxpath.presets.default_setup`): the paper's terrain 2."""
    from jaxpath.presets import default_setup

    return default_setup("hill", **kwargs)


def _paper(setup):
    """The paper mode with ``setup``'s overrides: ``(CostSettings, GASettings)``."""
    return setup.settings("paper")


def cost_inputs(n: int, setup=None, *, seed: int = 0, samples: int = 100,
                neighbourhood: int = 1):
    """``(terrain, points (n, 16, 3), counts (n,), CostSettings)``: a random population.

    Counts uniform in 5..16; interior control points uniform over the terrain in x and y
    and from 10 below to 60 above the ground in z (a mix of feasible and infeasible paths);
    the setup's source and destination; padding repeats the destination.
    """
    import numpy as np

    from jaxpath.presets import PAPER_COST

    setup = setup or _setup()
    t = setup.terrain
    cs = PAPER_COST.replace(samples=samples, neighbourhood=neighbourhood)
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = t.extent
    n_max = cs.max_points
    counts = rng.integers(cs.min_points, n_max + 1, size=n).astype(np.int32)
    xy = rng.uniform([x0, y0], [x1, y1], size=(n, n_max, 2))
    ground = np.asarray(t.height(xy[..., 0], xy[..., 1]), np.float64)
    z = ground + rng.uniform(-10.0, 60.0, size=(n, n_max))
    pts = np.concatenate([xy, z[..., None]], axis=-1)
    k = np.arange(n_max)[None, :, None]
    src = np.asarray(setup.source)
    dst = np.asarray(setup.destination)
    pts = np.where(k == 0, src, np.where(k >= counts[:, None, None] - 1, dst, pts))
    return t, pts.astype(np.float32), counts, cs


def _blocking(fn, *args):
    import jax

    return jax.block_until_ready(fn(*args))


def bench_cost(sizes: Sequence[int], *, repeats: int = 5, min_time: float = 0.2,
               samples: int = 100, neighbourhood: int = 1, setup=None,
               log: Callable[[str], None] = lambda s: None) -> list[dict]:
    """Cost throughput for each population size (see the module docstring), at ``samples``
    curve samples and neighbourhood ``r`` on ``setup``'s terrain (default the paper's hill
    terrain 2, 128 x 128)."""
    import jax
    import numpy as np
    from baseline import numpy_population_cost

    import jaxpath

    setup = setup or _setup()
    rows = []
    for n in sizes:
        t, pts, counts, cs = cost_inputs(n, setup, samples=samples,
                                         neighbourhood=neighbourhood)
        baseline_kwargs = dict(
            d_min=cs.d_min, d_max=cs.d_max, min_angle_deg=cs.min_angle_deg,
            samples=cs.samples, neighbourhood=cs.neighbourhood, weights=cs.weights,
            n_max=cs.max_points, normalisation=cs.normalisation, z_floor=cs.z_floor,
            z_ceiling=cs.z_ceiling)
        numpy_call = functools.partial(
            numpy_population_cost, np.asarray(t.heights), np.asarray(t.spacing),
            np.asarray(t.origin), pts, counts, **baseline_kwargs)
        api_call = functools.partial(_blocking, jaxpath.evaluate, t, pts, counts, cs)
        device_call = functools.partial(_blocking, jaxpath.evaluate, t, jax.device_put(pts),
                                        jax.device_put(counts), cs)

        tag = f"cost N={n} S={cs.samples} r={cs.neighbourhood} terrain {t.shape[1]}"
        log(f"{tag}: compiling jaxpath.evaluate")
        t0 = time.perf_counter()
        ev = api_call()
        compile_s = time.perf_counter() - t0
        log(f"{tag}: timing it on host and on device inputs and numpy_population_cost, "
            "interleaved")
        ref = numpy_call()
        timed = time_calls({"api": api_call, "device": device_call, "numpy": numpy_call},
                           repeats=repeats, min_time=min_time)
        api, dev, base = timed["api"], timed["device"], timed["numpy"]

        diff = np.abs(np.asarray(ev.cost, np.float64) - np.asarray(ref["cost"], np.float64))
        feasible_jax = np.asarray(ev.feasible)
        rows.append({
            "n": int(n),
            "samples": cs.samples,
            "neighbourhood": cs.neighbourhood,
            "terrain_shape": [int(v) for v in t.shape],
            "jax_evaluate_per_s": n / api["seconds_per_call"],
            "jax_device_per_s": n / dev["seconds_per_call"],
            "numpy_per_s": n / base["seconds_per_call"],
            "speedup": base["seconds_per_call"] / api["seconds_per_call"],
            "speedup_device": base["seconds_per_call"] / dev["seconds_per_call"],
            "first_call_s": compile_s,
            "max_abs_cost_diff": float(diff.max()),
            "agree": bool(diff.max() <= COST_TOL),
            "feasible_fraction": float(feasible_jax.mean()),
            "feasible_agree": float(np.mean(feasible_jax == ref["feasible"])),
            "timing": {"jax_evaluate": api, "jax_device": dev, "numpy": base},
        })
    return rows


def bench_ga(configs: Sequence[tuple[int, int]], *, generations: int, population: int = 200,
             log: Callable[[str], None] = lambda s: None) -> list[dict]:
    """GA throughput: for each ``(offspring_pairs, runs)``, two batched :func:`jaxpath.run`
    calls (seeds ``0..runs-1``, compile included; then ``runs..2 runs-1``, warm)."""
    import numpy as np

    import jaxpath

    setup = _setup()
    cs, paper_ga = _paper(setup)
    rows = []
    for lam, runs in configs:
        gs = paper_ga.replace(population=population, generations=generations,
                              offspring_pairs=lam)
        row: dict[str, Any] = {"offspring_pairs": lam, "runs": runs, "population": population,
                               "generations": generations, "n_init": gs.n_init,
                               "strategy": gs.strategy, "samples": cs.samples}
        for label, first in (("first", 0), ("warm", runs)):
            log(f"ga λ={lam}: {runs} runs x {generations} generations ({label} call)")
            seeds = np.arange(first, first + runs)
            t0 = time.perf_counter()
            r = jaxpath.run(setup.terrain, setup.source, setup.destination, cs, gs, seeds=seeds)
            wall = time.perf_counter() - t0
            row[label] = {
                "seeds": [int(seeds[0]), int(seeds[-1])],
                "wall_s": wall,
                "generation_runs_per_s": generations * runs / wall,
                "offspring_per_s": generations * runs * 2 * lam / wall,
                "feasible_fraction": float(np.mean(r.feasible)),
                "dense_feasible_fraction": float(np.mean(r.dense_feasible)),
            }
        row["compile_s_estimate"] = max(0.0, row["first"]["wall_s"] - row["warm"]["wall_s"])
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------- targets

#: The paper-grid child process (``python -c``): imports jaxpath, builds both
#: PAPER_SETUPS terrains and runs each terrain's grid (strategies x seeds) as one
#: jaxpath.run; prints one line ``JAXPATH_BENCH {json}`` of its own timings.
_GRID_CHILD = r"""
import time
t_start = time.perf_counter()
import json, sys
args = json.loads(sys.argv[1])
import jax
from jaxpath.backend import use_cache, use_host_devices
use_host_devices()  # as `jaxpath reproduce` and scripts/reproduce_paper.py do
if args["cache_dir"]:
    use_cache(args["cache_dir"])  # as they do, in a folder of its own
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
import numpy as np
import jaxpath
from jaxpath.presets import PAPER_SETUPS
t_import = time.perf_counter()
strategies = list(jaxpath.STRATEGIES)
seeds = np.tile(np.arange(args["seeds"]), len(strategies))
strategies = [s for s in strategies for _ in range(args["seeds"])]
out = {"import_s": t_import - t_start, "terrains": []}
for setup in PAPER_SETUPS:
    t0 = time.perf_counter()
    terrain = setup.terrain()
    src, dst = setup.endpoints(terrain)
    cs = setup.cost_settings("population")
    gs = setup.ga_settings(population=args["population"], generations=args["generations"],
                           offspring_pairs=args["offspring_pairs"])
    t1 = time.perf_counter()
    r = jaxpath.run(terrain, src, dst, cs, gs, seeds, strategies=strategies)
    t2 = time.perf_counter()
    out["terrains"].append({
        "name": setup.name, "shape": list(terrain.shape), "runs": int(seeds.size),
        "n_init": gs.n_init, "terrain_s": t1 - t0, "run_s": t2 - t1,
        "feasible_fraction": float(np.mean(r.feasible)),
        "dense_feasible_fraction": float(np.mean(r.dense_feasible))})
out["devices"] = jax.device_count()
out["in_process_s"] = time.perf_counter() - t_start
print("JAXPATH_BENCH " + json.dumps(out), flush=True)
"""

#: The compile-time child (``python -c``, one device, no compilation cache): terrain 1's
#: paper setting, one jaxpath.run that compiles and a second, warm one of the same seeds.
_COMPILE_CHILD = r"""
import json, sys, time
args = json.loads(sys.argv[1])
import jax
import numpy as np
import jaxpath
from jaxpath.presets import paper_setup
jax.block_until_ready(jax.numpy.zeros(1) + 1)  # start the backend before any timing
setup = paper_setup("terrain1")
terrain = setup.terrain()
src, dst = setup.endpoints(terrain)
cs = setup.cost_settings("population")
gs = setup.ga_settings(population=args["population"], generations=args["generations"])
strategies = [s for s in jaxpath.STRATEGIES for _ in range(args["seeds"])]
seeds = np.tile(np.arange(args["seeds"]), len(jaxpath.STRATEGIES))
walls = []
for _ in range(2):
    t0 = time.perf_counter()
    jaxpath.run(terrain, src, dst, cs, gs, seeds, strategies=strategies)
    walls.append(time.perf_counter() - t0)
print("JAXPATH_BENCH " + json.dumps({
    "setup": setup.name, "runs": int(seeds.size), "generations": gs.generations,
    "population": gs.population, "n_init": gs.n_init, "devices": jax.device_count(),
    "first_s": walls[0], "warm_s": walls[1]}), flush=True)
"""


def _child_env(*, host_devices: bool = True) -> dict[str, str]:
    """This environment without JAX compilation-cache settings, with this jaxpath first on
    the path (the child must import the same package); without a host device count in
    ``XLA_FLAGS`` unless ``host_devices`` (then the child's own ``use_host_devices``
    decides, as in ``jaxpath reproduce``)."""
    import jaxpath

    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT_CACHE"))}
    if not host_devices:
        flags = [f for f in env.get("XLA_FLAGS", "").split()
                 if not f.startswith("--xla_force_host_platform_device_count")]
        env["XLA_FLAGS"] = " ".join(flags)
    root = str(Path(jaxpath.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run_child(code: str, args: dict, *, timeout: float = 3600.0,
               env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``python -c code json(args)`` and time it from process start to exit.

    Returns ``{"wall_s", "peak_rss_bytes" (the child's ru_maxrss via os.wait4; None where
    unavailable), "child": its JSON line}``.
    """
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        # -P: no working folder first on the child's path, so that it imports the jaxpath
        # of PYTHONPATH (this bench's), also when run from another checkout's root.
        p = subprocess.Popen([sys.executable, "-P", "-c", code, json.dumps(args)],
                             stdout=subprocess.PIPE, stderr=err,
                             env=_child_env() if env is None else env)
        try:
            out = p.stdout.read()
            p.stdout.close()
            if hasattr(os, "wait4"):
                _, status, usage = os.wait4(p.pid, 0)
                wall = time.perf_counter() - t0
                p.returncode = os.waitstatus_to_exitcode(status)
                # Linux reports kilobytes, macOS bytes.
                rss = usage.ru_maxrss * (1 if sys.platform == "darwin" else 1024)
            else:  # no per-child rusage here
                p.wait(timeout)
                wall = time.perf_counter() - t0
                rss = None
        except BaseException:
            p.kill()
            raise
        if p.returncode != 0:
            err.seek(0)
            tail = err.read().decode(errors="replace").strip().splitlines()[-5:]
            raise RuntimeError(f"benchmark child exited with {p.returncode}: "
                               + " | ".join(tail))
    child = {}
    for line in out.decode(errors="replace").splitlines():
        if line.startswith("JAXPATH_BENCH "):
            child = json.loads(line[len("JAXPATH_BENCH "):])
    return {"wall_s": wall, "peak_rss_bytes": rss, "child": child}


def bench_grid(*, generations: int = 1000, population: int = 200, seeds: int = 10,
               offspring_pairs: int = 1,
               log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Target b: the paper's grid in fresh processes (see the module docstring).

    Returns ``{"cold", "cache_fill", "cached"}`` (each :func:`_run_child`'s dict), the
    cache's size and the settings.
    """
    args = {"generations": generations, "population": population, "seeds": seeds,
            "offspring_pairs": offspring_pairs, "cache_dir": None}
    runs = 4 * seeds
    what = f"2 terrains x {runs} runs x {generations} generations, population {population}"
    out: dict[str, Any] = {"generations": generations, "population": population,
                           "seeds": seeds, "strategies": 4, "runs_per_terrain": runs,
                           "offspring_pairs": offspring_pairs}
    log(f"grid: {what}, cold start (fresh process, no compilation cache)")
    out["cold"] = _run_child(_GRID_CHILD, args)
    with tempfile.TemporaryDirectory(prefix="jaxpath-bench-cache-") as cache:
        args["cache_dir"] = cache
        log(f"grid: {what}, filling a persistent compilation cache")
        out["cache_fill"] = _run_child(_GRID_CHILD, args)
        log(f"grid: {what}, persistent compilation cache warm")
        out["cached"] = _run_child(_GRID_CHILD, args)
        out["cache_bytes"] = sum(f.stat().st_size for f in Path(cache).rglob("*")
                                 if f.is_file())
    return out


def bench_compile(*, generations: int = 1000, population: int = 200, seeds: int = 10,
                  log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Target c: in a fresh process (one XLA device, no compilation cache), the first
    :func:`jaxpath.run` of terrain 1's paper setting (4 strategies x ``seeds`` runs,
    ``generations``) minus a second, warm call of the same seeds.

    Returns the child's ``first_s`` and ``warm_s``, their difference ``compile_s`` (what the
    first call compiles: the initial population, the generation scan, the dense re-check)
    and the settings.
    """
    args = {"generations": generations, "population": population, "seeds": seeds}
    log(f"compile: terrain1, {4 * seeds} runs, {generations} generations, population "
        f"{population}; a fresh process, first and warm call")
    proc = _run_child(_COMPILE_CHILD, args, env=_child_env(host_devices=False))
    child = proc["child"]
    return {**child, "compile_s": max(0.0, child["first_s"] - child["warm_s"]),
            "process_wall_s": proc["wall_s"]}


def _warm_runs(setup, cs, configs: Sequence[tuple[Any, int]], repeats: int,
               log) -> list[dict[str, Any]]:
    """For each ``(GASettings, runs)``: one compiling call of ``jaxpath.run`` over seeds
    ``0..runs-1``; then ``repeats`` rounds of one warm call per configuration (interleaved,
    so that a burst of other work on the machine hits every configuration alike).
    ``warm_s`` is a configuration's best warm wall time.

    The warm calls repeat the same seeds: new seeds can end on paths whose dense re-check
    needs another sample count, whose compile would then be timed as GA time.
    """
    import numpy as np

    import jaxpath

    walls: list[list[float]] = [[] for _ in configs]
    for i in range(repeats + 1):
        for (gs, runs), w in zip(configs, walls, strict=True):
            t0 = time.perf_counter()
            jaxpath.run(setup.terrain, setup.source, setup.destination, cs, gs,
                        seeds=np.arange(runs))
            w.append(time.perf_counter() - t0)
            log(f"  {runs} runs, population {gs.population}, {gs.generations} generations: "
                f"{'first' if i == 0 else 'warm'} call {w[-1]:.2f} s")
    return [{"runs": runs, "population": gs.population, "generations": gs.generations,
             "first_s": w[0], "warm_calls_s": w[1:], "warm_s": min(w[1:])}
            for (gs, runs), w in zip(configs, walls, strict=True)]


def bench_linear(*, generations: int = 1000, seeds: int = 8, population: int = 200,
                 repeats: int = 5, log: Callable[[str], None] = lambda s: None
                 ) -> dict[str, Any]:
    """Target d: warm GA wall time for (seeds, population), (2 seeds, population) and
    (seeds, population / 2) on the bench's terrain (λ = 1); the ratios of twice the seeds
    and of twice the population. 1000 generations, not fewer: at 200 a warm call lasts a
    tenth of a second on 2 cores, and other work on the machine swings the ratio from 1.4x
    to 4x."""
    setup = _setup()
    cs, paper_ga = _paper(setup)
    out: dict[str, Any] = {"terrain": setup.description, "offspring_pairs": 1,
                           "repeats": repeats}
    keys = ("base", "seeds_x2", "population_half")
    shapes = ((seeds, population), (2 * seeds, population), (seeds, population // 2))
    configs = [(paper_ga.replace(population=pop, generations=generations, offspring_pairs=1),
                runs) for runs, pop in shapes]
    log(f"linear: {', '.join(f'{r} runs x population {p}' for r, p in shapes)}; "
        f"{generations} generations")
    out.update(zip(keys, _warm_runs(setup, cs, configs, repeats, log), strict=True))
    out["seeds_ratio"] = out["seeds_x2"]["warm_s"] / out["base"]["warm_s"]
    out["population_ratio"] = out["base"]["warm_s"] / out["population_half"]["warm_s"]
    return out


def _target(key: str, what: str, value: float | None, target: float, op: str, unit: str,
            setting: str, **detail) -> dict[str, Any]:
    ok = None if value is None else {"<=": value <= target, "<": value < target,
                                     ">=": value >= target}[op]
    return {"id": key, "what": what, "value": value, "target": target, "op": op,
            "unit": unit, "pass": ok, "setting": setting, **detail}


def bench_targets(cost_rows: Sequence[dict] | None = None, *, quick: bool = False,
                  repeats: int = 5, min_time: float = 0.2, ga_rows: Sequence[dict] = (),
                  log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Measure issue 5's targets (:data:`TARGETS`); see the module docstring.

    ``cost_rows``: rows of :func:`bench_cost` already measured in this run (the one at
    N = 4096, S = 100, r = 1 is reused); ``ga_rows`` of :func:`bench_ga` add the first-minus-
    warm compile estimate. ``quick`` shrinks every size (then the values are not the
    targets' settings). Returns ``{"rows": [...], "cost", "grid", "compile", "linear",
    "quick", "load_average": [start, end]}``.
    """
    load0 = _load()
    n_cost = 1024 if quick else 4096
    row = next((r for r in cost_rows or () if r["n"] == n_cost and r["samples"] == 100
                and r["neighbourhood"] == 1 and r.get("terrain_shape") == [128, 128]), None)
    if row is None:
        (row,) = bench_cost([n_cost], repeats=repeats, min_time=min_time, log=log)
    gen, seeds = (20, 2) if quick else (1000, 10)
    grid = bench_grid(generations=gen, seeds=seeds, log=log)
    comp = bench_compile(generations=gen, seeds=seeds, log=log)
    # Best of 5: a ratio of two minima, each of calls that other work slows by 5-20%.
    lin = bench_linear(generations=20 if quick else 1000, seeds=2 if quick else 8,
                       repeats=2 if quick else 5, log=log)

    tag = "quick sizes, NOT the target's setting: " if quick else ""
    cost_set = f"{tag}N={row['n']}, S=100, r=1, 128x128"
    grid_set = (f"{tag}2 terrains x 4 strategies x {seeds} seeds x {gen} generations, "
                "population 200, λ=1; fresh process")
    peaks = [grid[k]["peak_rss_bytes"] for k in ("cold", "cache_fill", "cached")]
    peak = None if None in peaks else max(peaks)
    compile_est = next((r["compile_s_estimate"] for r in ga_rows
                        if r["offspring_pairs"] == 1), None)
    rows = [
        _target("a1", "cost throughput, jaxpath.evaluate", row["jax_evaluate_per_s"],
                TARGETS["cost_per_s"], ">=", "paths/s", cost_set,
                device=row["jax_device_per_s"], numpy=row["numpy_per_s"]),
        _target("a2", "cost speedup over NumPy (same run)", row["speedup"],
                TARGETS["cost_speedup"], ">=", "x", cost_set, device=row["speedup_device"]),
        _target("b1", "paper grid wall, cold start", grid["cold"]["wall_s"],
                TARGETS["grid_cold_s"], "<=", "s", grid_set, child=grid["cold"]["child"]),
        _target("b2", "paper grid wall, compilation cache warm", grid["cached"]["wall_s"],
                TARGETS["grid_cached_s"], "<=", "s", grid_set + " (2nd of 2 with the cache)",
                cache_fill_s=grid["cache_fill"]["wall_s"], child=grid["cached"]["child"]),
        _target("b3", "paper grid peak memory (max RSS)", peak, TARGETS["grid_peak_bytes"],
                "<", "bytes", grid_set, per_process=dict(zip(
                    ("cold", "cache_fill", "cached"), peaks, strict=True))),
        _target("c", "compile one GA configuration", comp["compile_s"],
                TARGETS["compile_s"], "<=", "s",
                f"{tag}{comp['setup']}, {comp['runs']} runs, {gen} generations, population "
                "200; first minus warm jaxpath.run, fresh process", first_s=comp["first_s"],
                warm_s=comp["warm_s"], ga_first_minus_warm_s=compile_est),
        _target("d1", "2x seeds: time ratio", lin["seeds_ratio"], TARGETS["linear_ratio"],
                "<=", "x", f"{tag}{lin['base']['runs']} -> {lin['seeds_x2']['runs']} runs, "
                f"population {lin['base']['population']}, {lin['base']['generations']} "
                "generations, warm", seconds=[lin["base"]["warm_s"],
                                             lin["seeds_x2"]["warm_s"]]),
        _target("d2", "2x population: time ratio", lin["population_ratio"],
                TARGETS["linear_ratio"], "<=", "x",
                f"{tag}population {lin['population_half']['population']} -> "
                f"{lin['base']['population']}, {lin['base']['runs']} runs, "
                f"{lin['base']['generations']} generations, warm",
                seconds=[lin["population_half"]["warm_s"], lin["base"]["warm_s"]]),
    ]
    return {"quick": quick, "rows": rows, "cost": row, "grid": grid, "compile": comp,
            "linear": lin, "load_average": [load0, _load()]}


# ------------------------------------------------------------------------------- scaling

SCALING_FULL = {"n": (256, 1024, 4096, 16384, 65536), "samples": (50, 100, 200, 400),
                "terrain": (128, 512, 2048), "seeds": (1, 4, 16, 64, 256, 1024),
                "n_fixed": 4096, "ga_population": 64, "ga_generations": 20}
SCALING_QUICK = {"n": (256, 1024), "samples": (50, 100), "terrain": (128, 256),
                 "seeds": (1, 4), "n_fixed": 1024, "ga_population": 32, "ga_generations": 5}


def bench_scaling(*, quick: bool = False, repeats: int = 5, min_time: float = 0.2,
                  log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Scaling curves (see the module docstring): ``{"cost_vs_n", "cost_vs_samples",
    "cost_vs_terrain": rows of bench_cost, "ga_vs_seeds": rows (first call, best of 2 warm
    calls of the same seeds), "settings", "load_average"}``."""
    sizes = SCALING_QUICK if quick else SCALING_FULL
    load0 = _load()
    base = _setup()
    kw = dict(repeats=repeats, min_time=min_time, log=log)
    out: dict[str, Any] = {"quick": quick, "settings": dict(sizes), "terrain": base.description}
    out["cost_vs_n"] = bench_cost(sizes["n"], setup=base, **kw)
    nf = sizes["n_fixed"]
    rows = []
    for s in sizes["samples"]:
        reuse = [r for r in out["cost_vs_n"] if r["n"] == nf and r["samples"] == s]
        rows += reuse or bench_cost([nf], samples=s, setup=base, **kw)
    out["cost_vs_samples"] = rows
    rows = []
    for side in sizes["terrain"]:
        reuse = [r for r in out["cost_vs_n"] if r["n"] == nf
                 and r["terrain_shape"] == [side, side]]
        rows += reuse or bench_cost([nf], setup=_setup(size=side), **kw)
    out["cost_vs_terrain"] = rows

    cs, paper_ga = _paper(base)
    gs = paper_ga.replace(population=sizes["ga_population"],
                          generations=sizes["ga_generations"], offspring_pairs=1)
    rows = []
    for runs in sizes["seeds"]:
        log(f"scaling ga: {runs} runs x {gs.generations} generations, population "
            f"{gs.population}")
        (row,) = _warm_runs(base, cs, [(gs, runs)], 2, log)
        row["generation_runs_per_s"] = runs * gs.generations / row["warm_s"]
        rows.append(row)
    out["ga_vs_seeds"] = rows
    out["load_average"] = [load0, _load()]
    return out


def _log_axes(ax, x: Sequence[int]) -> None:
    """Log-log axes with the measured x values as plain tick labels."""
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(list(x), [str(v) for v in x])
    ax.xaxis.set_minor_formatter(NullFormatter())


def plot_scaling(scaling: dict[str, Any], machine: dict[str, Any] | None = None):
    """The 4-panel log-log figure of :func:`bench_scaling`'s curves (a matplotlib Figure)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 9.0), layout="constrained")
    axes = fig.subplots(2, 2)
    series = (("jax_evaluate_per_s", "jaxpath.evaluate", "o-"),
              ("jax_device_per_s", "jaxpath.evaluate, device inputs", "s--"),
              ("numpy_per_s", "NumPy baseline", "^:"))
    panels = (("cost_vs_n", "n", "population N", "cost throughput vs N (S=100, 128x128)"),
              ("cost_vs_samples", "samples", "curve samples S",
               f"cost throughput vs S (N={scaling['settings']['n_fixed']})"),
              ("cost_vs_terrain", "terrain_shape", "terrain side (grid points)",
               f"cost throughput vs terrain (N={scaling['settings']['n_fixed']}, S=100)"))
    for ax, (key, xkey, xlabel, title) in zip(axes.flat, panels, strict=False):
        rows = scaling[key]
        x = [r[xkey][0] if xkey == "terrain_shape" else r[xkey] for r in rows]
        for ykey, label, style in series:
            ax.plot(x, [r[ykey] for r in rows], style, label=label)
        _log_axes(ax, x)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("paths / s")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    ax = axes[1, 1]
    rows = scaling["ga_vs_seeds"]
    x = [r["runs"] for r in rows]
    ax.plot(x, [r["first_s"] for r in rows], "o-", label="first call (compile included)")
    ax.plot(x, [r["warm_s"] for r in rows], "s-", label="warm call")
    mid = rows[len(rows) // 2]
    ax.plot(x, [mid["warm_s"] * v / mid["runs"] for v in x], "k:", alpha=0.6,
            label=f"linear in seeds (through the {mid['runs']}-run warm point)")
    _log_axes(ax, x)
    ax.set_xlabel("runs (seeds) in one jaxpath.run")
    ax.set_ylabel("wall time, s")
    ax.set_title(f"GA wall time vs seeds (population {rows[0]['population']}, only "
                 f"{rows[0]['generations']} generations, λ=1)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    if machine:
        load = scaling.get("load_average") or [None, None]
        fig.suptitle(f"jaxpath bench scaling: jax {machine.get('jax_version')} on "
                     f"{machine.get('device')}, {machine.get('cpu_usable')} CPUs; load "
                     f"{(load[0] or [float('nan')])[0]:.2f} -> "
                     f"{(load[1] or [float('nan')])[0]:.2f}")
    return fig


def write_scaling(scaling: dict[str, Any], out_dir: str | Path,
                  machine: dict[str, Any] | None = None) -> dict[str, str]:
    """Write ``scaling.json`` and ``scaling.png`` into ``out_dir`` atomically; returns their
    paths."""
    from jaxpath.io import write_atomic

    out = Path(out_dir)
    json_path, png_path = out / "scaling.json", out / "scaling.png"
    text = json.dumps({"machine": machine, **scaling}, indent=2) + "\n"
    write_atomic(json_path, lambda f: f.write(text.encode()))
    fig = plot_scaling(scaling, machine)
    write_atomic(png_path, lambda f: fig.savefig(f, format="png", dpi=110))
    return {"json": str(json_path), "png": str(png_path)}


# ------------------------------------------------------------------------------- output


def _si(v: float) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= scale:
            return f"{v / scale:.3g}{unit}"
    return f"{v:.3g}"


def format_table(report: dict) -> str:
    """The report as a readable text table."""
    m = report["machine"]
    lines = [
        f"jaxpath {report['jaxpath_version']} bench"
        f"{' (quick)' if report['quick'] else ''}: jax {m['jax_version']} on {m['device']} "
        f"({m['backend']}), {m['cpu_usable']}/{m['cpu_count']} CPUs, {m['platform']}",
    ]
    if m.get("load_average"):
        start, end = m["load_average"], report.get("load_average_end") or m["load_average"]
        lines.append(f"load average (1 min) {start[0]:.2f} at the start, {end[0]:.2f} at the "
                     "end: other work on the machine slows every figure")
    if "cost" in report:
        c = report["cost"]
        lines += [
            "",
            f"Cost throughput, paths/s ({c['terrain']}, S={c['samples']}, r="
            f"{c['neighbourhood']}, float32, counts 5..16; median of >= {c['repeats']} "
            f"repeats of > {c['min_time']} s)",
            f"{'N':>6}  {'evaluate':>10}  {'device in':>10}  {'numpy':>10}  "
            f"{'speedup':>8}  {'device':>7}  {'max|dcost|':>10}  agree",
        ]
        for r in c["rows"]:
            lines.append(
                f"{r['n']:>6}  {_si(r['jax_evaluate_per_s']):>10}  "
                f"{_si(r['jax_device_per_s']):>10}  {_si(r['numpy_per_s']):>10}  "
                f"{r['speedup']:>7.1f}x  {r['speedup_device']:>6.1f}x  "
                f"{r['max_abs_cost_diff']:>10.2e}  {'yes' if r['agree'] else 'NO'}")
        ok = all(r["agree"] for r in c["rows"])
        lines.append(
            f"JAX and NumPy costs {'agree' if ok else 'DISAGREE'} within {COST_TOL:g} "
            f"(max |dcost| {max(r['max_abs_cost_diff'] for r in c['rows']):.2e}). "
            "'evaluate' is jaxpath.evaluate on NumPy inputs (host checks + transfer + the "
            "compiled program), 'device in' the same call on inputs already on the device; "
            "speedups are over NumPy.")
    if "ga" in report:
        g = report["ga"]
        lines += [
            "",
            f"GA throughput, generations x runs per second ({g['terrain']}, population "
            f"{g['rows'][0]['population']}, {g['rows'][0]['generations']} generations, "
            f"S={g['rows'][0]['samples']})",
            f"{'λ':>4} {'runs':>5}  {'call':<6} {'wall s':>8}  {'gen*runs/s':>10}  "
            f"{'children/s':>10}  {'feasible':>8}  {'dense':>6}",
        ]
        for r in g["rows"]:
            for label in ("first", "warm"):
                x = r[label]
                name = "first" if label == "first" else "warm"
                lines.append(
                    f"{r['offspring_pairs']:>4} {r['runs']:>5}  {name:<6} {x['wall_s']:>8.2f}  "
                    f"{_si(x['generation_runs_per_s']):>10}  {_si(x['offspring_per_s']):>10}  "
                    f"{x['feasible_fraction']:>8.0%}  {x['dense_feasible_fraction']:>6.0%}")
        lines.append(
            "'first' includes compilation (seeds 0..runs-1), 'warm' is a second call with new "
            "seeds; feasible = the best path of a run at S samples, dense = on the dense "
            "re-check; children/s = 2 λ per generation per run.")
    if "targets" in report:
        lines += ["", *_format_targets(report["targets"])]
    if "grid" in report:
        g = report["grid"]
        peak = max(g[k]["peak_rss_bytes"] or 0 for k in ("cold", "cache_fill", "cached"))
        lines += ["", f"Paper grid (target b), fresh processes: cold {g['cold']['wall_s']:.2f} "
                  f"s, filling the cache {g['cache_fill']['wall_s']:.2f} s, cache warm "
                  f"{g['cached']['wall_s']:.2f} s; peak memory {peak / 1e9:.2f} GB"]
    if "compile" in report:
        c = report["compile"]
        lines += ["", f"Compile (target c), fresh process: first jaxpath.run "
                  f"{c['first_s']:.2f} s, warm {c['warm_s']:.2f} s, difference "
                  f"{c['compile_s']:.2f} s"]
    if "scaling" in report:
        lines += ["", *_format_scaling(report["scaling"])]
    return "\n".join(lines)


def _value(v: float | None, unit: str) -> str:
    if v is None:
        return "n/a"
    if unit == "bytes":
        return f"{v / 1e9:.2f} GB"
    if unit == "paths/s":
        return f"{_si(v)}/s"
    if unit == "x":
        return f"{v:.2f}x"
    return f"{v:.2f} {unit}"


def _format_targets(t: dict[str, Any]) -> list[str]:
    load = t.get("load_average") or [None, None]
    head = "Targets (issue 5)" + (" -- QUICK SIZES, not the targets' settings" if t["quick"]
                                  else "")
    if load[0] and load[1]:
        head += f"; load average {load[0][0]:.2f} -> {load[1][0]:.2f}"
    lines = [head, f"{'id':<3} {'what':<48} {'measured':>11} {'target':>12}  result  setting"]
    for r in t["rows"]:
        res = "n/a" if r["pass"] is None else ("pass" if r["pass"] else "FAIL")
        target = f"{r['op']} {_value(r['target'], r['unit'])}"
        lines.append(f"{r['id']:<3} {r['what']:<48} {_value(r['value'], r['unit']):>11} "
                     f"{target:>12}  {res:<6}  {r['setting']}")
    by = {r["id"]: r for r in t["rows"]}
    g, c = t["grid"], t["compile"]
    cold = g["cold"]["child"]
    notes = [
        f"a: on device inputs {_si(by['a1']['device'])}/s ({by['a2']['device']:.1f}x NumPy), "
        f"NumPy {_si(by['a1']['numpy'])}/s.",
        f"b: cold {g['cold']['wall_s']:.1f} s (import {cold.get('import_s', 0):.1f} s, "
        + ", ".join(f"{x['name']} {x['run_s']:.1f} s" for x in cold.get("terrains", []))
        + f"; the setups' n_init {[x['n_init'] for x in cold.get('terrains', [])]}); "
        f"filling the cache {g['cache_fill']['wall_s']:.1f} s, warm cache "
        f"{g['cached']['wall_s']:.1f} s (cache {g.get('cache_bytes', 0) / 1e6:.1f} MB); peak "
        "RSS cold / fill / warm "
        + " / ".join(_value(v, "bytes") for v in by["b3"]["per_process"].values()) + ".",
        f"c: first call {c['first_s']:.2f} s, warm {c['warm_s']:.2f} s"
        + (f"; the GA bench's first-minus-warm call: {by['c']['ga_first_minus_warm_s']:.1f} s"
           if by["c"].get("ga_first_minus_warm_s") is not None else "") + ".",
        f"d: best of {t['linear']['repeats']} warm calls: "
        + ", ".join(f"{v['runs']} runs x population {v['population']} {v['warm_s']:.2f} s"
                    for v in (t["linear"][k] for k in ("population_half", "base", "seeds_x2")))
        + ".",
    ]
    return lines + notes


def _format_scaling(sc: dict[str, Any]) -> list[str]:
    st = sc["settings"]
    load = sc.get("load_average") or [None, None]
    lines = ["Scaling" + (" (quick sizes)" if sc["quick"] else "")
             + (f"; load average {load[0][0]:.2f} -> {load[1][0]:.2f}"
                if load[0] and load[1] else "")
             + (f"; written to {sc['files']['json']} and {sc['files']['png']}"
                if sc.get("files") else "")]
    for key, label, what in (("cost_vs_n", "N", "S=100, 128x128"),
                             ("cost_vs_samples", "S", f"N={st['n_fixed']}, 128x128"),
                             ("cost_vs_terrain", "side", f"N={st['n_fixed']}, S=100")):
        lines.append(f"  cost vs {label} ({what}), paths/s:")
        lines.append(f"    {label:>6}  {'evaluate':>9}  {'device in':>9}  {'numpy':>9}  "
                     f"{'speedup':>7}  {'device':>7}")
        for r in sc[key]:
            x = {"N": r["n"], "S": r["samples"], "side": r["terrain_shape"][0]}[label]
            lines.append(f"    {x:>6}  {_si(r['jax_evaluate_per_s']):>9}  "
                         f"{_si(r['jax_device_per_s']):>9}  {_si(r['numpy_per_s']):>9}  "
                         f"{r['speedup']:>6.1f}x  {r['speedup_device']:>6.1f}x")
    lines.append(f"  GA wall time vs seeds (population {st['ga_population']}, only "
                 f"{st['ga_generations']} generations, λ=1; warm = best of 2 repeats):")
    lines.append(f"    {'runs':>6}  {'first s':>8}  {'warm s':>8}  {'gen*runs/s':>10}")
    for r in sc["ga_vs_seeds"]:
        lines.append(f"    {r['runs']:>6}  {r['first_s']:>8.2f}  {r['warm_s']:>8.3f}  "
                     f"{_si(r['generation_runs_per_s']):>10}")
    return lines


# ------------------------------------------------------------------------------- main


class _Parser(argparse.ArgumentParser):
    """Errors are one ``bench.py: error: ...`` line (status 2); no flag is taken for an
    abbreviation of a longer one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} "
                     f"(see 'python scripts/bench.py --help')\n")


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    p = _Parser(
        prog=prog,
        description="Benchmark the jaxpath cost (against the NumPy baseline) and the GA.",
        epilog="Full run: N = 200, 4096; λ = 1 over 80 runs and λ = 100 over 2 runs, 1000 "
               "generations; then the targets (the paper grid in fresh processes, compile "
               "time, linear scaling). Several minutes on 2 cores; --scaling adds the curves "
               "(several more). --quick: N = 200, 1024; 100 generations; 8 runs at λ = 1, 2 "
               "at λ = 100; no targets. The exit status is 1 only if JAX and NumPy costs "
               "disagree, never for a missed target.",
    )
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (machine readable) instead of the table")
    p.add_argument("--quick", action="store_true",
                   help="small sizes for a smoke test (N=200,1024; 100 generations; 8 runs "
                        "at λ = 1, 2 at λ = 100)")
    p.add_argument("--only", choices=("cost", "ga", "targets", "scaling", "grid", "compile"),
                   help="run only one part (--targets / --scaling still add theirs); grid: "
                        "target b alone (the paper grid cold, filling the cache, cached), "
                        "compile: target c alone (first minus warm jaxpath.run)")
    p.add_argument("--targets", action=argparse.BooleanOptionalAction, default=None,
                   help="check issue 5's targets with pass/fail (default: on, off with "
                        "--quick)")
    p.add_argument("--scaling", action="store_true",
                   help="measure the scaling curves (cost vs N, S, terrain size; GA vs "
                        "seeds) and write scaling.json and scaling.png to --out")
    p.add_argument("--out", default="out/bench", metavar="DIR",
                   help="folder of the scaling files (default out/bench)")
    p.add_argument("--n", type=int, nargs="+", metavar="N",
                   help="override the cost population sizes (default 200 4096; 200 1024 "
                        "with --quick)")
    p.add_argument("--repeats", type=int, default=5, metavar="INT",
                   help="timed repeats per cost figure, >= 5 (default 5)")
    p.add_argument("--min-time", type=float, default=0.2, metavar="S",
                   help="each cost repeat lasts more than this (default 0.2 s)")
    p.add_argument("--generations", type=int, metavar="INT",
                   help="override the GA generations (default 1000; 100 with --quick)")
    p.add_argument("--population", type=int, default=200, metavar="INT",
                   help="GA population (default 200, the paper)")
    p.add_argument("--runs", type=int, metavar="INT",
                   help="override the runs of the λ = 1 GA benchmark (default 80; 8 with "
                        "--quick)")
    p.add_argument("--lambda", dest="big_lambda", type=int, default=100, metavar="L",
                   help="offspring pairs of the second GA benchmark (default 100)")
    p.add_argument("--lambda-runs", type=int, metavar="INT",
                   help="override the runs of the λ = L GA benchmark (default 2)")
    return p


def _parts(a) -> set[str]:
    """The parts this invocation runs."""
    parts = {a.only} if a.only else {"cost", "ga"}
    if a.targets or (a.targets is None and not a.only and not a.quick):
        parts.add("targets")
    if a.scaling:
        parts.add("scaling")
    return parts


def _run(a, sizes, generations, runs, lambda_runs, log) -> dict[str, Any]:
    import jaxpath

    report: dict[str, Any] = {
        "jaxpath_version": jaxpath.__version__,
        "quick": bool(a.quick),
        "machine": machine_info(),
    }
    t0 = time.perf_counter()
    setup = _setup()
    parts = _parts(a)
    report["parts"] = sorted(parts)
    if "cost" in parts:
        rows = bench_cost(sizes, repeats=a.repeats, min_time=a.min_time, log=log)
        report["cost"] = {"terrain": setup.description, "samples": rows[0]["samples"],
                          "neighbourhood": rows[0]["neighbourhood"], "repeats": a.repeats,
                          "min_time": a.min_time, "tolerance": COST_TOL, "rows": rows}
    if "ga" in parts:
        rows = bench_ga([(1, runs), (a.big_lambda, lambda_runs)], generations=generations,
                        population=a.population, log=log)
        report["ga"] = {"terrain": setup.description, "source": list(setup.source),
                        "destination": list(setup.destination), "rows": rows}
    if "targets" in parts:
        report["targets"] = bench_targets(
            report.get("cost", {}).get("rows"), quick=a.quick, repeats=a.repeats,
            min_time=a.min_time, ga_rows=report.get("ga", {}).get("rows", ()), log=log)
    if "grid" in parts:
        report["grid"] = bench_grid(log=log)
    if "compile" in parts:
        report["compile"] = bench_compile(log=log)
    if "scaling" in parts:
        sc = bench_scaling(quick=a.quick, repeats=a.repeats, min_time=a.min_time, log=log)
        sc["files"] = write_scaling(sc, a.out, report["machine"])
        log(f"wrote {sc['files']['json']} and {sc['files']['png']}")
        report["scaling"] = sc
    report["total_s"] = time.perf_counter() - t0
    report["load_average_end"] = _load()
    return report


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Run the benchmarks; print the table (or ``--json``). Returns 0, or 1 if the JAX and
    NumPy costs disagree anywhere (missed targets do not change it)."""
    parser = build_parser(prog)
    try:
        a = parser.parse_args(argv)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else 0
    for name in ("repeats", "generations", "runs", "lambda_runs", "big_lambda", "population"):
        v = getattr(a, name)
        if v is not None and v < 1:
            flag = "--lambda" if name == "big_lambda" else "--" + name.replace("_", "-")
            return _fail(prog, f"{flag} must be >= 1, got {v}")
    if a.repeats < 5:
        return _fail(prog, f"--repeats must be >= 5, got {a.repeats}")
    if a.n is not None and min(a.n) < 1:
        return _fail(prog, f"--n must be >= 1, got {a.n}")

    sizes = a.n or ([200, 1024] if a.quick else [200, 4096])
    generations = a.generations or (100 if a.quick else 1000)
    runs = a.runs or (8 if a.quick else 80)
    lambda_runs = a.lambda_runs or 2

    def log(msg: str) -> None:
        print(f"[bench] {msg}", file=sys.stderr, flush=True)

    try:
        from jaxpath.presets import PAPER_GA

        for lam in (1, a.big_lambda):  # check the GA settings before any timing
            PAPER_GA.replace(population=a.population, generations=generations,
                             offspring_pairs=lam)

        report = _run(a, sizes, generations, runs, lambda_runs, log)
    except ValueError as e:  # settings the library rejects (e.g. --population 3)
        return _fail(prog, " ".join(str(e).split()))
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(format_table(report))
        print(f"\ntotal {report['total_s']:.1f} s")
    return 0 if all(r["agree"] for r in _cost_rows(report)) else 1


def _cost_rows(report: dict[str, Any]) -> list[dict]:
    """Every cost row of the report (the cost part, the targets' and the scaling curves)."""
    rows = list(report.get("cost", {}).get("rows", []))
    if "targets" in report:
        rows.append(report["targets"]["cost"])
    for key in ("cost_vs_n", "cost_vs_samples", "cost_vs_terrain"):
        rows += report.get("scaling", {}).get(key, [])
    return rows


def _fail(prog: str, message: str) -> int:
    print(f"{prog}: error: {message} (see 'python scripts/bench.py --help')", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
