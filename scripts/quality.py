"""Issue-3 quality check: feasibility on the dense re-check, length and wall time, paper mode
against jaxpath's safe mode.

    python scripts/quality.py [--runs 20] [--generations 1000] [--json]
        [--terrain terrain1|terrain2] [--terrain-seed N] [--modes paper safe]
        [--no-seed-path]

Both modes plan on a paper setup's terrain (``jaxpath.presets.PAPER_SETUPS``; default
terrain 2, the hill, 128 x 128; ``--terrain-seed`` another terrain of its kind) from (2, 2)
to (125, 125), endpoints mid-band (17.5 above the ground), with the setup's band, angle,
S = 100, control points and n_init (terrain 2: d_min 5, d_max 30, angle 120, 5..16 points,
n_init 8):

* paper mode: ``jaxpath.presets.PAPER_COST`` and ``PAPER_GA`` (population 200, λ = 1,
  ``update``, weighted ranking, no margin);
* safe mode: ``jaxpath.presets.SAFE_COST`` and ``SAFE_GA`` (λ = 12, feasible-first ranking,
  smoothing, a 2.5-unit margin, samples at most 4 cells apart, two islands, the polish),
  the runs' islands seeded with terrain-following paths along the straight line and the
  ground's two shortest ways apart (``jaxpath.presets.seed_paths``), as ``jaxpath plan``
  does in the safe mode;
  ``--no-seed-path`` leaves it random, as ``jaxpath.run`` without ``initial_paths``.

Each mode runs two batches of ``--runs`` seeds: seeds 0.. (the first call, compile
included) and the next ``--runs`` seeds (warm: the same compiled program). "Safe" counts
the certified runs (``Result.safe``). A mode's excess length is the mean length of its safe
best paths over the independent reference, minus one: ``tests/shortest.py``'s lattice
search in the band with string pulling (no GA, no polish), which keeps the clearance term's
distance to the grid points as the dense re-check does, every segment checked exactly over
its whole length; the shorter of the 26-neighbour lattice's and one with moves of up to two
steps (about a minute a terrain).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from shortest import shortest as lattice_reference  # noqa: E402

import jaxpath  # noqa: E402
from jaxpath.backend import use_host_devices  # noqa: E402
from jaxpath.presets import MODES, paper_setup, seed_paths  # noqa: E402


def _finite_or_none(x):
    """``x`` with every non-finite float replaced by ``None``."""
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()),
                                 allow_abbrev=False)
    ap.add_argument("--runs", type=int, default=20, help="seeds per batch (default 20)")
    ap.add_argument("--generations", type=int, default=1000,
                    help="GA generations (default 1000; e.g. 20 for a quick check)")
    ap.add_argument("--json", action="store_true",
                    help="print the report as JSON (NaN as null)")
    ap.add_argument("--terrain", choices=("terrain1", "terrain2"), default="terrain2",
                    help="the paper setup (default terrain2, the hill; terrain1: midpoint "
                         "displacement)")
    ap.add_argument("--terrain-seed", type=int, default=None,
                    help="another seed of the setup's generator: a terrain of the same kind "
                         "the GA was not tuned on (default the setup's own)")
    ap.add_argument("--modes", nargs="+", choices=("paper", "safe"), default=("paper", "safe"))
    ap.add_argument("--seed-path", action=argparse.BooleanOptionalAction, default=True,
                    help="seed the safe mode's runs with terrain-following paths, as "
                         "`jaxpath plan` does (default on)")
    a = ap.parse_args()
    use_host_devices()  # as `jaxpath reproduce`: the runs side by side on every core

    setup = paper_setup(a.terrain)
    if a.terrain_seed is not None:
        setup = dataclasses.replace(setup, seed=a.terrain_seed)
    terrain = setup.terrain()
    h = terrain.height
    src = (2.0, 2.0, float(h(2.0, 2.0)) + 17.5)
    dst = (125.0, 125.0, float(h(125.0, 125.0)) + 17.5)
    base = setup.cost_overrides()  # the band, the angle, S = 100, 5..16 control points
    gen = dict(generations=a.generations, n_init=setup.n_init)
    modes = {}
    for mode in a.modes:
        cost, ga = MODES[mode]
        modes[f"{mode} (λ={ga.offspring_pairs})"] = (cost.replace(**base), ga.replace(**gen))
    results: dict[str, list[tuple[jaxpath.Result, float]]] = {}
    for name, (cs, gs) in modes.items():
        results[name] = []
        seeded = a.seed_path and name.startswith("safe")
        for first in (0, a.runs):  # cold (compiles), then warm
            t0 = time.perf_counter()
            initial = seed_paths(terrain, src, dst, cs) if seeded else None
            r = jaxpath.run(terrain, src, dst, cs, gs, seeds=range(first, first + a.runs),
                            initial_paths=initial)
            results[name].append((r, time.perf_counter() - t0))
    def dense_length(r: jaxpath.Result) -> np.ndarray:  # (B,) length on the dense re-check
        return r.dense[:, r.term_names.index("length")]

    # The shorter of two lattices' references, each checked exactly over its whole length
    # (26-neighbour moves, and moves of up to two steps, whose diagonals are truer).
    ref = min(lattice_reference(np.asarray(terrain.heights, np.float64),
                                tuple(np.asarray(terrain.spacing, np.float64)), (0.0, 0.0),
                                src, dst, d_min=base["d_min"], d_max=base["d_max"],
                                neighbourhood=MODES["safe"][0].neighbourhood, reach=reach,
                                exact=True).length
              for reach in (1, 2))
    report = {"reference": ref, "runs": a.runs, "generations": a.generations,
              "safe_seed_path": a.seed_path, "modes": {}}
    for name, batches in results.items():
        ok = np.concatenate([r.safe for r, _ in batches])
        dense_len = np.concatenate([dense_length(r) for r, _ in batches])
        report["modes"][name] = {
            "feasible_at_S": float(np.concatenate([r.feasible for r, _ in batches]).mean()),
            "dense_feasible": float(np.concatenate([r.dense_feasible
                                                    for r, _ in batches]).mean()),
            "safe": float(ok.mean()),
            "mean_excess_length": float(dense_len[ok].mean() / ref - 1)
            if ok.any() else float("nan"),
            "max_excess_length": float(dense_len[ok].max() / ref - 1)
            if ok.any() else float("nan"),
            "wall_first_s": batches[0][1],
            "wall_warm_s": batches[1][1],
            "dense_samples": batches[0][0].dense_samples,
        }
    if a.json:  # strict JSON: a mode without a dense-feasible path has no excess length
        print(json.dumps(_finite_or_none(report), indent=2, allow_nan=False))
        return
    print(f"{setup.name} (seed {setup.seed}): 2 x {a.runs} runs x {a.generations} "
          f"generations; reference path {ref:.2f} "
          f"(straight line {np.linalg.norm(np.subtract(dst, src)):.2f})"
          + ("; the safe mode " + ("seeded with terrain-following paths" if a.seed_path
                                   else "unseeded") if "safe" in a.modes else ""))
    print(f"{'mode':20s} {'feasible@S':>10s} {'dense':>8s} {'safe':>6s} {'excess len':>11s} "
          f"{'worst':>7s} "
          f"{'first s':>8s} {'warm s':>7s}")
    for name, m in report["modes"].items():
        print(f"{name:20s} {m['feasible_at_S']:10.0%} {m['dense_feasible']:8.0%} "
              f"{m['safe']:6.0%} {m['mean_excess_length']:11.2%} "
              f"{m['max_excess_length']:7.2%} {m['wall_first_s']:8.1f} "
              f"{m['wall_warm_s']:7.1f}")


if __name__ == "__main__":
    main()
