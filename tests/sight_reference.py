"""The line-of-sight mission of tests/test_sight.py and scripts/sight_reference.py, and its
independent shortest in-sight reference.

A 15 m Gaussian hill (sigma 4 cells) on a 48 x 48 grid stands between a station (2 m mast,
south of the hill) and the straight line from ``SOURCE`` to ``DESTINATION``, which lies
mostly in the hill's shadow. The reference is :func:`shortest.shortest` with the station:
NumPy and scipy only (a lattice over the band and the shadow's edge, Dijkstra, string
pulling; rays marched at 8 points a cell), no jaxpath code.
"""

from __future__ import annotations

import numpy as np
from shortest import Reference, Stations, bilinear, shortest

N = 48
HILL = {"height": 15.0, "centre": (24.0, 16.0), "sigma": 4.0}
STATION, MAST = (24.0, 2.0), 2.0
SOURCE, DESTINATION = (4.0, 30.0, 3.0), (44.0, 30.0, 3.0)
D_MIN, D_MAX = 2.0, 40.0


def gaussian_hill(height: float = HILL["height"], centre=HILL["centre"],
                  sigma: float = HILL["sigma"], n: int = N) -> np.ndarray:
    """``(n, n)`` heights ``height * exp(-|p - centre|^2 / (2 sigma^2))`` at the grid
    points (spacing 1, origin 0)."""
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
    return height * np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * sigma**2))


def antenna(heights: np.ndarray, position=STATION, mast: float = MAST) -> np.ndarray:
    """``(3,)`` the antenna: ``mast`` above the bilinear ground at ``position``."""
    x, y = position
    return np.array([x, y, float(bilinear(heights, 1.0, (0.0, 0.0), x, y)) + mast])


def reference(heights: np.ndarray | None = None, **kw) -> Reference:
    """The near-shortest path in the band ``[D_MIN, D_MAX]`` and in the station's sight, on
    the mission's hill by default (``kw`` to :func:`shortest.shortest`; default stride 1,
    3 levels: the lowest on the shadow's edge)."""
    h = gaussian_hill() if heights is None else heights
    kw = {"stride": 1, "levels": 3, **kw}
    return shortest(h, 1.0, (0.0, 0.0), SOURCE, DESTINATION, d_min=D_MIN, d_max=D_MAX,
                    stations=Stations([antenna(h)]), **kw)
