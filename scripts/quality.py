"""Issue-3 quality check: feasibility on the dense re-check and length, paper vs vectorised mode.

    python scripts/quality.py [--runs 20] [--generations 1000] [--json]

Both modes plan on the paper's hill terrain (``jaxpath.experiments.PAPER_SETUPS`` terrain 2,
128 x 128) from (2, 2) to (125, 125), endpoints mid-band (17.5 above the ground), with the
paper's d_min 5, d_max 30, angle 120 and 5..16 control points:

* paper mode: population 200, λ = 1, ``update``, weighted ranking, S = 100, no margin;
* vectorised mode: λ = 32, ``random_insert_delete_update`` at mutation rate 0.3 with half
  the mutations smoothing, feasible-first ranking, S = 300 and a 2-unit margin (see README,
  "What jaxpath decides where the paper is silent").

"Shortest feasible" is the shortest dense-feasible best path either mode found; the excess
length of a mode is its dense-feasible paths' mean length over that, minus one.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import jaxpath
from jaxpath.experiments import PAPER_SETUPS, paper_terrains


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    setup = PAPER_SETUPS[1]
    terrain = paper_terrains()[setup.name]
    h = terrain.height
    src = (2.0, 2.0, float(h(2.0, 2.0)) + 17.5)
    dst = (125.0, 125.0, float(h(125.0, 125.0)) + 17.5)
    base = dict(d_min=5.0, d_max=30.0, min_angle_deg=120.0, min_points=5, max_points=16)
    modes = {
        "paper (λ=1)": (
            jaxpath.CostSettings(**base, samples=100),
            jaxpath.GASettings(generations=a.generations, strategy="update", n_init=setup.n_init),
        ),
        "vectorised (λ=32)": (
            jaxpath.CostSettings(**base, samples=300, margin=2.0),
            jaxpath.GASettings(generations=a.generations, offspring_pairs=32,
                               strategy="random_insert_delete_update", n_init=setup.n_init,
                               ranking="feasible_first", mutation_rate=0.3, smooth_rate=0.5),
        ),
    }
    results = {}
    for name, (cs, gs) in modes.items():
        t0 = time.perf_counter()
        r = jaxpath.run(terrain, src, dst, cs, gs, seeds=range(a.runs))
        results[name] = (r, time.perf_counter() - t0)
    lengths = np.concatenate([r.dense[r.dense_feasible, 3] for r, _ in results.values()])
    shortest = float(lengths.min()) if lengths.size else float("nan")
    report = {"shortest_feasible": shortest, "runs": a.runs, "generations": a.generations,
              "modes": {}}
    for name, (r, wall) in results.items():
        ok = r.dense_feasible
        excess = float(r.dense[ok, 3].mean() / shortest - 1) if ok.any() else float("nan")
        report["modes"][name] = {
            "feasible_at_S": float(r.feasible.mean()),
            "dense_feasible": float(ok.mean()),
            "mean_excess_length": excess,
            "wall_s": wall,
            "dense_samples": r.dense_samples,
        }
    if a.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{a.runs} runs x {a.generations} generations; shortest dense-feasible path "
          f"{shortest:.2f} (straight line {np.linalg.norm(np.subtract(dst, src)):.2f})")
    print(f"{'mode':20s} {'feasible@S':>10s} {'dense':>8s} {'excess len':>11s} {'wall s':>8s}")
    for name, m in report["modes"].items():
        print(f"{name:20s} {m['feasible_at_S']:10.0%} {m['dense_feasible']:8.0%} "
              f"{m['mean_excess_length']:11.2%} {m['wall_s']:8.1f}")


if __name__ == "__main__":
    main()
