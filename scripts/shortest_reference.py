"""How near the shortest feasible path a polished plan comes: GA length, polished length and
the independent lattice reference (tests/shortest.py), on the bump of tests/test_polish.py
and on hill-algorithm terrains.

    python scripts/shortest_reference.py [--generations 100] [--seeds 4] [--hills 3]

Prints one line per run: the GA's best path, the polished path (and whether
:func:`jaxpath.run` keeps it: certified, dense-feasible, no longer), the reference
in the band alone and with the clearance term's f21 neighbours (what the dense re-check
applies), each length and its excess over the f21 reference.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from shortest import shortest  # noqa: E402

import jaxpath  # noqa: E402
from jaxpath import polish, presets  # noqa: E402


def bump(size: int = 48) -> np.ndarray:
    """The test's terrain: a 40-high Gaussian bump (sigma 6) just south of the line."""
    y, x = np.mgrid[0:size, 0:size]
    return 40.0 * np.exp(-((x - 24.0) ** 2 + (y - 22.0) ** 2) / (2 * 6.0**2))


def cases(hills: int):
    """``(name, heights, source, destination, d_min, d_max)`` of each problem."""
    yield "bump", bump(), (4.0, 24.0, 15.0), (44.0, 24.0, 15.0), 5.0, 30.0
    for seed in range(hills):
        h = np.asarray(jaxpath.terrain.hill(size=48, iterations=60, min_radius=4,
                                            max_radius=12, seed=seed, height_range=60.0)
                       .heights, np.float64)
        src, dst = (3.0, 3.0), (44.0, 44.0)
        yield (f"hill seed {seed}", h, (*src, float(h[3, 3]) + 15.0),
               (*dst, float(h[44, 44]) + 15.0), 5.0, 30.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generations", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--hills", type=int, default=3)
    args = ap.parse_args()
    for name, h, src, dst, d_min, d_max in cases(args.hills):
        terrain = jaxpath.Terrain.from_array(h)
        cs = presets.SAFE_COST.replace(d_min=d_min, d_max=d_max, samples=64, max_points=10)
        gs = presets.SAFE_GA.replace(population=64, generations=args.generations,
                                     offspring_pairs=8, polish_steps=0)
        t0 = time.perf_counter()
        r = jaxpath.run(terrain, src, dst, cs, gs, range(args.seeds))
        t_ga = time.perf_counter() - t0
        t0 = time.perf_counter()  # the same GA (it comes first), then each best path polished
        p = jaxpath.run(terrain, src, dst, cs, gs.replace(polish_steps=200), range(args.seeds))
        t_polish = time.perf_counter() - t0 - t_ga
        kept = p.polished
        t0 = time.perf_counter()
        try:
            band = shortest(h, 1.0, (0.0, 0.0), src, dst, d_min=d_min, d_max=d_max)
            f21 = shortest(h, 1.0, (0.0, 0.0), src, dst, d_min=d_min, d_max=d_max,
                           neighbourhood=cs.neighbourhood)
        except ValueError as e:  # the lattice finds no way: nothing to compare with
            print(f"{name}: {e}")
            continue
        t_ref = time.perf_counter() - t0
        ga = polish.curve_length(r.best_points, r.best_counts)
        pol = polish.curve_length(p.best_points, p.best_counts)
        print(f"{name}: straight {band.straight:.2f}, reference {band.length:.2f} (band) "
              f"{f21.length:.2f} (f21); GA {t_ga:.1f} s, polish {t_polish:.2f} s, "
              f"references {t_ref:.1f} s")
        for i in range(args.seeds):
            print(f"  seed {i}: safe {bool(r.safe[i])} -> {bool(p.safe[i])}, GA {ga[i]:.2f} "
                  f"({100 * (ga[i] / f21.length - 1):+.1f}%), polished {pol[i]:.2f} "
                  f"({100 * (pol[i] / f21.length - 1):+.1f}%), kept {bool(kept[i])}")


if __name__ == "__main__":
    main()
