#!/usr/bin/env python3
"""Real-DEM missions: how often jaxpath plans a certified-safe path, how long it is against
the straight line and an independent near-shortest reference, and how long it takes from a
cold process.

    python scripts/missions.py [--seeds 8] [--band 30 150] [--zones] [--reference]
    python scripts/missions.py --peer [--seeds 8]

Each mission runs ``jaxpath plan`` in a fresh process on matplotlib's Jacksboro DEM (344 x
403 cells of 74.6 x 92.5 m, lon/lat) with its defaults (safe mode, 1000 generations) and
reads its ``result.json``. ``--zones`` puts two no-fly cylinders (600 m radius) across each
straight line. ``--reference`` adds the lattice search with string pulling of
``tests/shortest.py`` (the band and the clearance term's grid-point distance, no zones;
about a minute a mission). Prints one line per mission: safe runs, wall time, the best
safe path's length and its excess over the straight line and the reference, and what the
runs that are not safe fail (each dense-checked constraint and the certificate).

``--peer``: the scenario of a published planner (a spherical-vector PSO, 2021): a DEM of
about 1000 x 1000 cells (here Jacksboro resampled bilinearly to 860 x 1008 cells of 30 x 37
m, written as a lon/lat GeoTIFF), six no-fly cylinders between the endpoints, the band
100..200 m, turns of at most 45 degrees between curve steps (``--min-angle 135``).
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


def failures(runs: list[dict]) -> str:
    """What the runs that are not safe fail, counted: each constraint of the dense re-check,
    and the certificate (``band``: the clearance bound; ``other``: a term's own check, such as
    the zones' exact chords); empty when every run is safe."""
    count: dict[str, int] = {}
    for r in runs:
        if r["safe"]:
            continue
        bad = [k for k, ok in r["dense_satisfied"].items() if not ok]
        if not r["clearance"]["in_band"]:
            bad.append("certificate: band")
        if not r["clearance"].get("other_constraints_certified", True):
            bad.append("certificate: other")
        for k in bad or ["?"]:
            count[k] = count.get(k, 0) + 1
    return ", ".join(f"{k} {n}" for k, n in count.items())


def plan(cmd: list[str], cwd: str, out: Path, name: str = "") -> tuple[dict | None, float]:
    """Run ``jaxpath plan`` (``cmd``) from a cold process: its result.json (None, with the
    error printed, when it failed otherwise than "no safe path") and its wall time, s."""
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 3):
        print(f"{name + ': ' if name else ''}failed ({done.returncode}): "
              f"{done.stderr.strip()[-300:]}")
        return None, wall
    return json.loads((out / "result.json").read_text()), wall


def peer_dem(folder: Path) -> Path:
    """Jacksboro resampled 2.5x (bilinear) as a lon/lat GeoTIFF: about 1000 x 1000 cells."""
    import rasterio
    from rasterio.transform import from_origin

    with np.load(dem_path()) as z:
        h = np.asarray(z["elevation"], np.float64)  # north row first
        west, east = float(z["xmin"]), float(z["xmax"])  # outer cell edges
        north, south = float(z["ymin"]), float(z["ymax"])  # ymin is the northern edge here
    ny, nx = h.shape
    k = 2.5
    ry, rx = np.linspace(0, ny - 1, int(ny * k)), np.linspace(0, nx - 1, int(nx * k))
    iy, ix = np.minimum(ry.astype(int), ny - 2), np.minimum(rx.astype(int), nx - 2)
    ty, tx = (ry - iy)[:, None], (rx - ix)[None, :]
    big = ((h[iy][:, ix] * (1 - tx) + h[iy][:, ix + 1] * tx) * (1 - ty)
           + (h[iy + 1][:, ix] * (1 - tx) + h[iy + 1][:, ix + 1] * tx) * ty)
    path = folder / "peer.tif"
    with rasterio.open(path, "w", driver="GTiff", height=big.shape[0], width=big.shape[1],
                       count=1, dtype="float32", crs="EPSG:4326",
                       transform=from_origin(west, north, (east - west) / big.shape[1],
                                             (north - south) / big.shape[0])) as f:
        f.write(big.astype(np.float32), 1)
    return path


def peer(seeds: int) -> None:
    from jaxpath.terrain import read

    src, dst = (36.48, -84.38), (36.55, -84.29)
    with tempfile.TemporaryDirectory() as tmp:
        dem = peer_dem(Path(tmp))
        terrain, georef = read(dem)
        a = np.array(georef.from_lonlat(src[1], src[0]))
        b = np.array(georef.from_lonlat(dst[1], dst[0]))
        side = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
        feats = []
        for k, f in enumerate(np.linspace(0.2, 0.8, 6)):  # staggered across the line
            c = a + f * (b - a) + side * (300.0 if k % 2 else -300.0)
            lon, lat = georef.to_lonlat(*c)
            feats.append({"type": "Feature", "properties": {"radius": 350.0},
                          "geometry": {"type": "Point",
                                       "coordinates": [float(lon), float(lat)]}})
        zones = Path(tmp) / "zones.geojson"
        zones.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "jaxpath", "plan", "--terrain", str(dem),
               "--from", *map(str, src), "--to", *map(str, dst), "--altitude", "150",
               "--d-min", "100", "--d-max", "200", "--min-angle", "135", "--zones",
               str(zones), "--seeds", str(seeds), "--no-progress", "--out", str(out)]
        meta, wall = plan(cmd, tmp, out)
        if meta is None:
            return
    safe = [r for r in meta["runs"] if r["safe"]]
    straight = float(np.linalg.norm(b - a))
    line = (f"peer scenario ({terrain.shape[0]} x {terrain.shape[1]} cells, six cylinders, band "
            f"100..200 m, turns <= 45 deg): {len(safe)}/{len(meta['runs'])} safe, {wall:.1f} s "
            f"cold ({wall / seeds:.1f} s a run), straight {straight / 1000:.2f} km")
    if safe:
        best = min(r["dense_terms"]["length"] for r in safe)
        line += f", best safe {best / 1000:.2f} km ({100 * (best / straight - 1):+.1f}%)"
    if len(safe) < len(meta["runs"]):
        line += f"; the others fail: {failures(meta['runs'])}"
    print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--band", type=float, nargs=2, default=(30.0, 150.0))
    ap.add_argument("--altitude", type=float, default=None,
                    help="endpoints' height above the ground (default the band's middle)")
    ap.add_argument("--generations", type=int, default=None)
    ap.add_argument("--zones", action="store_true")
    ap.add_argument("--reference", action="store_true")
    ap.add_argument("--peer", action="store_true",
                    help="the published peer's scenario instead (see above)")
    args = ap.parse_args()
    if args.peer:
        peer(args.seeds)
        return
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
            meta, wall = plan(cmd, tmp, out, name)
            if meta is None:
                continue
        runs = meta["runs"]
        safe = [r for r in runs if r["safe"]]
        a = georef.from_lonlat(src[1], src[0])
        b = georef.from_lonlat(dst[1], dst[0])
        straight = math.dist((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
        line = (f"{name}: {len(safe)}/{len(runs)} safe, {wall:.1f} s cold, straight "
                f"{straight / 1000:.2f} km")
        if safe:
            best = min(r["dense_terms"]["length"] for r in safe)
            line += f", best safe {best / 1000:.2f} km ({100 * (best / straight - 1):+.1f}%)"
            if args.reference:
                ref = reference(terrain, georef, src, dst, alt, args.band)
                line += f", reference {ref / 1000:.2f} km (best {100 * (best / ref - 1):+.1f}%)"
        if len(safe) < len(runs):
            line += f"; the others fail: {failures(runs)}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
