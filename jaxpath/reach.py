"""Where a minimum turn radius makes a mission impossible, proved before any compiled work.

A curve whose curvature is at most ``1 / R`` everywhere cannot wind in a small region. By
Schur's comparison theorem (a space curve of curvature at most ``1 / R`` has a chord at
least as long as the circular arc of radius ``R`` and the same length, up to a semicircle),
a piece of the curve of length ``pi R`` spans at least ``2 R``. So in a region of diameter
``D < 2 R`` the whole curve is shorter than ``pi R`` and, by the theorem again, at most

    L_max = 2 R asin(d / (2 R))      (d: the distance between its ends)

long: the arc of radius ``R`` through both ends. Every safe path flies over the terrain
(the planner keeps its control points there: the GA's operators and the polish clip them to
the flight box, initial paths off the terrain are refused, and the curve stays in their
convex hull) and inside the band, so its region is the terrain's extent times the heights
``[min ground + d_min, max ground + d_max]`` (narrowed by the flight box's floor and
ceiling). When the mission forces every path to be longer than ``L_max``, no path can keep
the radius:

- a no-fly cylinder without floor or ceiling (or one whose floor and ceiling span those
  heights) that the straight line crosses: going round it takes at least the tangent-arc-
  tangent way about its disc (in plan; with the climb between the endpoints, at least the
  hypotenuse of that and the height difference);
- a climb or descent limit: gaining the height difference ``dz`` at no more than ``a``
  takes at least ``|dz| / sin(a)``.

These are lower bounds and ``L_max`` an upper one, so a refusal is never wrong; a mission
they let through may still have no path (the report after the run then names the tightest
radius found). Prisms are not counted.

Example:
  >>> round(longest_path(diameter=100.0, chord=80.0, min_radius=60.0), 2)
  87.57
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from jaxpath.costs.settings import CostSettings
from jaxpath.terrain import Terrain
from jaxpath.zones import Cylinder, Zone, ZoneArrays, unpack

__all__ = ["around_disc", "longest_path", "turn_radius_refusal"]


def longest_path(diameter: float, chord: float, min_radius: float) -> float:
    """The longest curve of curvature at most ``1 / min_radius`` between two points
    ``chord`` apart inside a region ``diameter`` across (the same units): ``2 R asin(d /
    2 R)``, or ``inf`` when ``diameter >= 2 R`` (the curve can then wind)."""
    r = float(min_radius)
    if diameter >= 2.0 * r:
        return math.inf
    return 2.0 * r * math.asin(min(1.0, chord / (2.0 * r)))


def around_disc(a: Sequence[float], b: Sequence[float], centre: Sequence[float],
                radius: float) -> float:
    """The shortest plane path from ``a`` to ``b`` (``(x, y)``, outside the disc) that keeps
    out of the open disc: the straight line where it misses the disc, else the tangent from
    each end and the arc between the tangent points."""
    if not (_outside(a, centre, radius) and _outside(b, centre, radius)):
        raise ValueError(f"around_disc: an end lies in the disc (centre {tuple(centre)}, "
                         f"radius {radius})")
    a, b, c = (np.asarray(v, np.float64)[:2] for v in (a, b, centre))
    ab = b - a
    t = float(np.clip(np.dot(c - a, ab) / max(float(np.dot(ab, ab)), 1e-300), 0.0, 1.0))
    if np.linalg.norm(a + t * ab - c) >= radius:
        return float(np.linalg.norm(ab))
    da, db = float(np.linalg.norm(a - c)), float(np.linalg.norm(b - c))
    ua, ub = (a - c) / da, (b - c) / db
    angle = math.acos(float(np.clip(np.dot(ua, ub), -1.0, 1.0)))  # at the centre, a to b
    arc = angle - math.acos(radius / da) - math.acos(radius / db)
    return math.sqrt(da * da - radius * radius) + math.sqrt(db * db - radius * radius) + (
        radius * max(arc, 0.0))


def _outside(p: Sequence[float], centre: Sequence[float], radius: float) -> bool:
    """Whether ``p``'s ``(x, y)`` lies outside the closed disc."""
    d = np.asarray(p, np.float64)[:2] - np.asarray(centre, np.float64)[:2]
    return float(np.linalg.norm(d)) > radius


def turn_radius_refusal(terrain: Terrain, source: Sequence[float],
                        destination: Sequence[float], cs: CostSettings,
                        zones: Sequence[Zone] | ZoneArrays = (), unit: str = ""
                        ) -> str | None:
    """Why no path between the endpoints can meet ``cs``'s turn-radius constraint (see the
    module docstring), or None when these bounds cannot tell.

    Args:
      terrain: one :class:`~jaxpath.terrain.Terrain` (metres or terrain units).
      source, destination: ``(x, y, z)``, outside the zones.
      cs: the settings; their :class:`~jaxpath.costs.limits.TurnRadius` and
        :class:`~jaxpath.costs.limits.Climb` constraint terms, band and flight box count.
      zones: the no-fly zones the paths must keep out of, a list or packed
        (:func:`jaxpath.zones.pack`; their true shapes: the buffer is the GA's and is not
        counted).
      unit: appended to each length in the message (e.g. ``" m"``).
    """
    from jaxpath.costs.limits import Climb, TurnRadius

    terms = [t for t in cs.terms() if t.constraint]
    radii = [t.min_radius for t in terms if isinstance(t, TurnRadius)]
    if not radii:
        return None
    r = max(radii)
    a, b = np.asarray(source, np.float64), np.asarray(destination, np.float64)
    if isinstance(zones, ZoneArrays):
        zones = unpack(zones)
    h = np.asarray(terrain.heights, np.float64)
    x0, x1, y0, y1 = terrain.extent
    z_lo, z_hi = float(h.min()) + cs.d_min, float(h.max()) + cs.d_max
    if cs.z_floor is not None:
        z_lo = max(z_lo, cs.z_floor)
    if cs.z_ceiling is not None:
        z_hi = min(z_hi, cs.z_ceiling)
    diameter = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + max(z_hi - z_lo, 0.0) ** 2)
    longest = longest_path(diameter, float(np.linalg.norm(b - a)), r)
    if not math.isfinite(longest):
        return None
    dz = float(b[2] - a[2])
    needs = []
    for z in zones:
        # A zone blocks every height of the band when its floor lies below them all and
        # its ceiling above (at a floor of exactly z_lo a path may fly under it). An
        # endpoint in a zone leaves no safe path at all: refused on its own, elsewhere.
        blocks = isinstance(z, Cylinder) and (z.floor is None or z.floor < z_lo) and (
            z.ceiling is None or z.ceiling > z_hi) and _outside(a, z.centre, z.radius) and (
            _outside(b, z.centre, z.radius))
        if blocks:
            plan = around_disc(a, b, z.centre, z.radius)
            cx, cy = z.centre
            needs.append((math.hypot(plan, dz),
                          f"going round the no-fly cylinder of radius {z.radius:g}{unit} at "
                          f"({cx:.6g}, {cy:.6g}) takes at least"))
    for t in terms:
        if isinstance(t, Climb) and dz:
            deg = t.max_climb_deg if dz > 0 else (t.max_descent_deg or t.max_climb_deg)
            needs.append((abs(dz) / math.sin(math.radians(deg)),
                          f"{'climbing' if dz > 0 else 'descending'} {_length(abs(dz))}{unit} at "
                          f"{deg:g} degrees or less takes at least"))
    if not needs:
        return None
    need, why = max(needs)
    if need <= longest * (1.0 + 1e-9):
        return None
    return (f"no path can keep a turn radius of {r:g}{unit} or more here: over this terrain "
            f"(at most {_length(diameter)}{unit} across, the band's heights included) such a "
            f"path between the endpoints is at most {_length(longest)}{unit} long, and {why} "
            f"{_length(need)}{unit}")


def _length(v: float) -> str:
    """Four significant digits, whole units from 10000 up (no exponent)."""
    return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
