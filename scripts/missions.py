#!/usr/bin/env python3
"""Real-DEM missions: how often jaxpath plans a certified-safe path, how long it is against
the straight line and an independent near-shortest reference, and how long it takes from a
cold process.

    python scripts/missions.py [--seeds 8] [--band 30 150] [--zones] [--reference]

Each mission runs ``jaxpath plan`` in a fresh process on matplotlib's Jacksboro DEM (344 x
403 cells of 74.6 x 92.5 m, lon/lat) with its defaults (safe mode, 1000 generations) and
reads its ``result.json``. ``--zones`` puts two no-fly cylinders (600 m radius) across each
straight line. ``--reference`` adds the lattice search with string pulling of
``tests/shortest.py`` (the band and the clearance term's grid-point distance, no zones;
about a minute a mission). Prints one line per mission: safe runs, wall time, the best
safe path's length and its excess over the straight line and the reference.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = {  # name: (lat, lon) of the source and the destination
    "A 12.6 km NE": ((36.48, -84.38), (36.56, -84.28)),
    "B 22 km NE": ((36.47, -84.40), (36.60, -84.22)),
    "C 14 km E": ((36.55, -84.40), (36.50, -84.25)),
}


def dem_path() -> str:
    from matplotlib.cbook import get_sample_data

    return str(get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))


def zones_file(folder: Path, src, dst, georef) -> Path:
    """Two 600 m cylinders on the straight line, at 35% and 65% of it."""
    a = np.array(georef.from_lonlat(src[1], src[0]))
    b = np.array(georef.from_lonlat(dst[1], dst[0]))
    feats = []
    for f in (0.35, 0.65):
        lon, lat = georef.to_lonlat(*(a + f * (b - a)))
        feats.append({"type": "Feature", "properties": {"radius": 600.0},
                      "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]}})
    p = folder / "zones.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return p


def reference(terrain, georef, src, dst, altitude: float, band) -> float:
    sys.path.insert(0, str(ROOT / "tests"))
    from shortest import shortest

    pts = []
    for lat, lon in (src, dst):
        x, y = (float(v) for v in georef.from_lonlat(lon, lat))
        pts.append((x, y, float(terrain.height(x, y)) + altitude))
    return shortest(np.asarray(terrain.heights, np.float64),
                    tuple(np.asarray(terrain.spacing, np.float64)), (0.0, 0.0), *pts,
                    d_min=band[0], d_max=band[1], neighbourhood=1, stride=4).length


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--band", type=float, nargs=2, default=(30.0, 150.0))
    ap.add_argument("--altitude", type=float, default=None,
                    help="endpoints' height above the ground (default the band's middle)")
    ap.add_argument("--generations", type=int, default=None)
    ap.add_argument("--zones", action="store_true")
    ap.add_argument("--reference", action="store_true")
    args = ap.parse_args()
    from jaxpath.terrain import read

    dem = dem_path()
    terrain, georef = read(dem)
    alt = args.altitude if args.altitude is not None else sum(args.band) / 2
    print(f"Jacksboro DEM, band {args.band[0]:g}..{args.band[1]:g} m, endpoints {alt:g} m up, "
          f"{args.seeds} runs a mission, zones: {'two 600 m cylinders' if args.zones else 'none'}")
    for name, (src, dst) in MISSIONS.items():
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out"
            cmd = [sys.executable, "-m", "jaxpath", "plan", "--terrain", dem,
                   "--from", *map(str, src), "--to", *map(str, dst), "--altitude", str(alt),
                   "--d-min", str(args.band[0]), "--d-max", str(args.band[1]),
                   "--seeds", str(args.seeds), "--no-progress", "--out", str(out)]
            if args.generations:
                cmd += ["--generations", str(args.generations)]
            if args.zones:
                cmd += ["--zones", str(zones_file(Path(tmp), src, dst, georef))]
            t0 = time.perf_counter()
            done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
            wall = time.perf_counter() - t0
            if done.returncode not in (0, 3):
                print(f"{name}: failed ({done.returncode}): {done.stderr.strip()[-300:]}")
                continue
            meta = json.loads((out / "result.json").read_text())
        runs = meta["runs"]
        safe = [r for r in runs if r["safe"]]
        a = georef.from_lonlat(src[1], src[0])
        b = georef.from_lonlat(dst[1], dst[0])
        straight = math.dist((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
        line = (f"{name}: {len(safe)}/{len(runs)} safe, {wall:.1f} s cold, straight "
                f"{straight / 1000:.2f} km")
        if safe:
            best = min(r["dense_terms"]["length"] for r in safe)
            line += f", best safe {best / 1000:.2f} km (+{100 * (best / straight - 1):.1f}%)"
            if args.reference:
                ref = reference(terrain, georef, src, dst, alt, args.band)
                line += f", reference {ref / 1000:.2f} km (best +{100 * (best / ref - 1):.1f}%)"
        print(line, flush=True)


if __name__ == "__main__":
    main()
