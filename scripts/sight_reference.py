"""How near the shortest in-sight path a plan kept in a station's sight comes (issue 17's
figure): the hill mission of tests/sight_reference.py (a 15 m hill hides most of the
straight line from the station), planned in safe mode with the hard sight term, against
the independent lattice reference (tests/shortest.py with the station: NumPy and scipy
only).

    python scripts/sight_reference.py [--generations 400] [--seeds 8]

Prints the reference, then per run: safe and certified in sight, the length and its ratio
to the reference, the way it takes (over the hill's shoulder or round its station side),
whether the planner kept its polish, and what the polish does when it may move (at the
cost's margin): it does not know the sight term, so it cuts back into the shadow towards
the straight line, and the planner refuses it. Last, the planner's answer (its shortest
safe run) over the reference.

Measured (jaxlib 0.10, CPU, defaults, 8 seeds of 400 generations): reference 55.02 m
(x1.376 the straight 40 m, over the hill's shoulder); 7 of 8 runs safe, all 8 certified in
sight; 6 runs over the shoulder at x1.032-1.064 the reference, 2 round the hill's station
side at x1.091 and x1.130 (another way, which neither the GA nor the polish leaves); the
answer 56.79 m, x1.032 (within 5%). The polish left free (at the cost's margin) cuts the
shoulder runs back to 40.0-40.5 m, 10-13% of the curve in sight: it minimises the length
in the band, blind to the sight term, so the planner can only refuse it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import sight_reference as mission  # noqa: E402

import jaxpath  # noqa: E402
from jaxpath import polish, presets  # noqa: E402
from jaxpath.costs.sight import sight  # noqa: E402
from jaxpath.stations import Station, covered  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generations", type=int, default=400)
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args()
    heights = mission.gaussian_hill()
    hill = jaxpath.Terrain.from_array(heights)
    term = sight([Station(mission.STATION, height=mission.MAST)], hill, buffer=1.0,
                 capacity=1)
    cs = presets.SAFE_COST.replace(d_min=mission.D_MIN, d_max=mission.D_MAX, margin=0.5,
                                   samples=64, max_points=10, extra_terms=(term,))
    gs = presets.SAFE_GA.replace(population=64, generations=args.generations,
                                 offspring_pairs=8)
    t0 = time.perf_counter()
    ref = mission.reference()
    print(f"reference {ref.length:.2f} m (x{ref.length / ref.straight:.3f} the straight "
          f"{ref.straight:.2f} m; {time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    r = jaxpath.run(hill, mission.SOURCE, mission.DESTINATION, cs, gs, range(args.seeds))
    print(f"GA: {args.seeds} seeds x {args.generations} generations, "
          f"{time.perf_counter() - t0:.1f} s")
    length = polish.curve_length(r.best_points, r.best_counts)
    seen = term.certify(r.best_points, r.best_counts)
    free, m = polish.polish(hill, r.best_points, r.best_counts, d_min=cs.d_min,
                            d_max=cs.d_max, neighbourhood=cs.neighbourhood, margin=cs.margin)
    free_len = polish.curve_length(free, m)
    free_ok = term.certify(free, m)
    curves = np.asarray(jaxpath.sample_curve(free, m, cs.replace(samples=2000)), np.float64)
    for i in range(args.seeds):
        c = np.asarray(jaxpath.sample_curve(r.best_points[i:i + 1], r.best_counts[i:i + 1],
                                            cs.replace(samples=2000)))[0]
        way = "over the shoulder" if c[:, 1].min() > mission.HILL["centre"][1] else \
            "round the station side"
        share = covered(term.stations, hill, curves[i]).mean()
        print(f"  seed {i}: safe {bool(r.safe[i])}, certified in sight {bool(seen[i])}, "
              f"{length[i]:.2f} m (x{length[i] / ref.length:.3f} the reference), {way}; "
              f"polish kept {bool(r.polished[i])}; free polish {free_len[i]:.2f} m, "
              f"{100 * share:.0f}% in sight, certified {bool(free_ok[i])}")
    ok = r.safe & seen
    if ok.any():
        best = float(length[ok].min())
        print(f"answer (shortest safe run): {best:.2f} m, x{best / ref.length:.3f} the "
              f"reference ({'within' if best <= 1.05 * ref.length else 'beyond'} 5%)")
    else:
        print("no safe run")


if __name__ == "__main__":
    main()
