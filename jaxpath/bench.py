"""Benchmarks: cost throughput (JAX against the vectorised NumPy baseline) and GA throughput.

``python3 scripts/bench.py`` (or ``jaxpath bench``) measures, on this machine:

* **cost**: path evaluations per second of :func:`jaxpath.evaluate` (the public call: host
  validation, transfer, the jitted program; warm; ``block_until_ready``) and of the bare
  jitted :func:`jaxpath.cost.evaluate_population` on device-resident inputs, against
  :func:`jaxpath.baseline.numpy_population_cost` on the same inputs: random populations of N
  paths with 5..16 control points over the 128 x 128 hill terrain, S = 100 samples, r = 1,
  float32. Each figure is the median of ``--repeats`` (>= 5) timings, each of enough calls
  to last more than ``--min-time`` (0.2 s). The JAX and NumPy costs are checked to agree
  within 1e-3.
* **ga**: generations x runs per second of :func:`jaxpath.run` in the paper's setting
  (population 200, 1000 generations, λ = ``offspring_pairs`` = 1) batched over 80 runs
  (seeds 0..79), and with λ = 100 over 2 runs (each of its generations breeds 200 children
  instead of 2, so 2 runs x 1000 generations already take about a minute on 2 CPU cores),
  on the paper's terrain 2 (``jaxpath.experiments.PAPER_SETUPS``, bounds normalisation).
  The first call includes compilation, the second (new seeds) is warm. Also the fraction
  of runs whose best path is feasible at S samples and on the dense re-check.

``--quick`` is a smoke test (N = 200 and 1024, 100 generations, 8 runs at λ = 1 and 2 at
λ = 100); ``--json`` prints one JSON object instead of the table; ``--only cost|ga`` runs one
part. The sizes can be overridden (``--n``, ``--generations``, ``--runs``, ``--lambda-runs``,
``--repeats``, ``--min-time``), e.g. to keep a test fast.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["bench_cost", "bench_ga", "cost_inputs", "main", "machine_info", "time_call"]

COST_TOL = 1e-3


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
    fn()  # warm-up (compilation, caches)
    calls = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        dt = time.perf_counter() - t0
        if dt > min_time:
            break
        calls *= 2 if dt <= 0 else max(2, min(10, int(1.2 * min_time / dt) + 1))
    times = [dt]
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append(time.perf_counter() - t0)
    return {
        "seconds_per_call": statistics.median(times) / calls,
        "calls": calls,
        "repeats": len(times),
        "repeat_seconds": times,
    }


def _setup():
    from jaxpath.cli import default_setup

    return default_setup("hill")


def cost_inputs(n: int, setup=None, *, seed: int = 0, samples: int = 100,
                neighbourhood: int = 1):
    """``(terrain, points (n, 16, 3), counts (n,), CostSettings)``: a random population.

    Counts uniform in 5..16; interior control points uniform over the terrain in x and y
    and from 10 below to 60 above the ground in z (a mix of feasible and infeasible paths);
    the setup's source and destination; padding repeats the destination.
    """
    import numpy as np

    from jaxpath.cost import CostSettings

    setup = setup or _setup()
    t = setup.terrain
    cs = CostSettings(samples=samples, neighbourhood=neighbourhood)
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
               log: Callable[[str], None] = lambda s: None) -> list[dict]:
    """Cost throughput for each population size (see the module docstring)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxpath
    from jaxpath.baseline import numpy_population_cost
    from jaxpath.cost import evaluate_population

    kernel = jax.jit(evaluate_population, static_argnames="settings")
    setup = _setup()
    rows = []
    for n in sizes:
        t, pts, counts, cs = cost_inputs(n, setup)
        baseline_kwargs = dict(
            d_min=cs.d_min, d_max=cs.d_max, min_angle_deg=cs.min_angle_deg,
            samples=cs.samples, neighbourhood=cs.neighbourhood, weights=cs.weights,
            n_max=cs.max_points, normalisation=cs.normalisation, z_floor=cs.z_floor,
            z_ceiling=cs.z_ceiling)
        numpy_call = functools.partial(
            numpy_population_cost, np.asarray(t.heights), np.asarray(t.spacing),
            np.asarray(t.origin), pts, counts, **baseline_kwargs)
        api_call = functools.partial(_blocking, jaxpath.evaluate, t, pts, counts, cs)
        kernel_call = functools.partial(_blocking, kernel, t, jnp.asarray(pts),
                                        jnp.asarray(counts), cs)

        log(f"cost N={n}: compiling and timing jaxpath.evaluate")
        t0 = time.perf_counter()
        ev = api_call()
        compile_s = time.perf_counter() - t0
        api = time_call(api_call, repeats=repeats, min_time=min_time)
        log(f"cost N={n}: timing jit(evaluate_population)")
        ker = time_call(kernel_call, repeats=repeats, min_time=min_time)
        log(f"cost N={n}: timing numpy_population_cost")
        ref = numpy_call()
        base = time_call(numpy_call, repeats=repeats, min_time=min_time)

        diff = np.abs(np.asarray(ev.cost, np.float64) - np.asarray(ref["cost"], np.float64))
        feasible_jax = np.asarray(ev.feasible)
        rows.append({
            "n": int(n),
            "samples": cs.samples,
            "neighbourhood": cs.neighbourhood,
            "jax_evaluate_per_s": n / api["seconds_per_call"],
            "jax_kernel_per_s": n / ker["seconds_per_call"],
            "numpy_per_s": n / base["seconds_per_call"],
            "speedup": base["seconds_per_call"] / api["seconds_per_call"],
            "speedup_kernel": base["seconds_per_call"] / ker["seconds_per_call"],
            "first_call_s": compile_s,
            "max_abs_cost_diff": float(diff.max()),
            "agree": bool(diff.max() <= COST_TOL),
            "feasible_fraction": float(feasible_jax.mean()),
            "feasible_agree": float(np.mean(feasible_jax == ref["feasible"])),
            "timing": {"jax_evaluate": api, "jax_kernel": ker, "numpy": base},
        })
    return rows


def bench_ga(configs: Sequence[tuple[int, int]], *, generations: int, population: int = 200,
             log: Callable[[str], None] = lambda s: None) -> list[dict]:
    """GA throughput: for each ``(offspring_pairs, runs)``, two batched :func:`jaxpath.run`
    calls (seeds ``0..runs-1``, compile included; then ``runs..2 runs-1``, warm)."""
    import numpy as np

    import jaxpath

    setup = _setup()
    cs = jaxpath.CostSettings(**setup.cost)
    rows = []
    for lam, runs in configs:
        gs = jaxpath.GASettings(population=population, generations=generations,
                                offspring_pairs=lam, **setup.ga)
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
                "best_cost_median": float(np.median(r.best_terms[:, 4])),
            }
        row["compile_s_estimate"] = max(0.0, row["first"]["wall_s"] - row["warm"]["wall_s"])
        rows.append(row)
    return rows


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
            f"{'N':>6}  {'evaluate':>10}  {'jit kernel':>10}  {'numpy':>10}  "
            f"{'speedup':>8}  {'kernel':>7}  {'max|dcost|':>10}  agree",
        ]
        for r in c["rows"]:
            lines.append(
                f"{r['n']:>6}  {_si(r['jax_evaluate_per_s']):>10}  "
                f"{_si(r['jax_kernel_per_s']):>10}  {_si(r['numpy_per_s']):>10}  "
                f"{r['speedup']:>7.1f}x  {r['speedup_kernel']:>6.1f}x  "
                f"{r['max_abs_cost_diff']:>10.2e}  {'yes' if r['agree'] else 'NO'}")
        ok = all(r["agree"] for r in c["rows"])
        lines.append(
            f"JAX and NumPy costs {'agree' if ok else 'DISAGREE'} within {COST_TOL:g} "
            f"(max |dcost| {max(r['max_abs_cost_diff'] for r in c['rows']):.2e}). "
            "'evaluate' is jaxpath.evaluate (host checks + transfer + jit), 'jit kernel' "
            "jit(evaluate_population) on device arrays; speedups are over NumPy.")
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
    return "\n".join(lines)


# ------------------------------------------------------------------------------- main


def build_parser(prog: str = "bench.py") -> argparse.ArgumentParser:
    from jaxpath.cli import ArgumentParser, _HelpFormatter

    p = ArgumentParser(
        prog=prog, formatter_class=_HelpFormatter,
        description="Benchmark the jaxpath cost (against the NumPy baseline) and the GA.",
        epilog="Full run: N = 200, 4096; λ = 1 over 80 runs and λ = 100 over 2 runs, 1000 "
               "generations (a few minutes on 2 cores). --quick: N = 200, 1024; 100 "
               "generations; 8 runs at λ = 1, 2 at λ = 100.",
    )
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (machine readable) instead of the table")
    p.add_argument("--quick", action="store_true",
                   help="small sizes for a smoke test (N=200,1024; 100 generations; 8 runs "
                        "at λ = 1, 2 at λ = 100)")
    p.add_argument("--only", choices=("cost", "ga"), help="run only one part")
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


def _run(a, sizes, generations, runs, lambda_runs, log) -> dict[str, Any]:
    import jaxpath

    report: dict[str, Any] = {
        "jaxpath_version": jaxpath.__version__,
        "quick": bool(a.quick),
        "machine": machine_info(),
    }
    t0 = time.perf_counter()
    setup = _setup()
    if a.only in (None, "cost"):
        rows = bench_cost(sizes, repeats=a.repeats, min_time=a.min_time, log=log)
        report["cost"] = {"terrain": setup.description, "samples": rows[0]["samples"],
                          "neighbourhood": rows[0]["neighbourhood"], "repeats": a.repeats,
                          "min_time": a.min_time, "tolerance": COST_TOL, "rows": rows}
    if a.only in (None, "ga"):
        rows = bench_ga([(1, runs), (a.big_lambda, lambda_runs)], generations=generations,
                        population=a.population, log=log)
        report["ga"] = {"terrain": setup.description, "source": list(setup.source),
                        "destination": list(setup.destination), "rows": rows}
    report["total_s"] = time.perf_counter() - t0
    report["load_average_end"] = _load()
    return report


def main(argv: Sequence[str] | None = None, prog: str = "bench.py") -> int:
    """Run the benchmarks; print the table (or ``--json``). Returns 0, or 1 if the JAX and
    NumPy costs disagree."""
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
        from jaxpath.ga import GASettings

        for lam in (1, a.big_lambda):  # check the GA settings before any timing
            GASettings(population=a.population, generations=generations, offspring_pairs=lam)

        report = _run(a, sizes, generations, runs, lambda_runs, log)
    except ValueError as e:  # settings the library rejects (e.g. --population 3)
        return _fail(prog, " ".join(str(e).split()))
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(format_table(report))
        print(f"\ntotal {report['total_s']:.1f} s")
    agree = all(r["agree"] for r in report.get("cost", {}).get("rows", []))
    return 0 if agree else 1


def _fail(prog: str, message: str) -> int:
    print(f"jaxpath: error: {message} (see '{prog} --help')", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
