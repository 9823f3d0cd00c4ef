"""Synthetic terrains after jMonkeyEngine: the hill algorithm and midpoint displacement.

Both generators work on the host with numpy (they run once per experiment), draw every random
number from ``numpy.random.default_rng(seed)`` in a fixed order, and so give the same terrain
for the same arguments. They return a :class:`~jaxpath.terrain.grid.Terrain` with
``heights[iy, ix]`` (float32) min-max normalised to ``[0, height_range]`` and grid point
``(ix, iy)`` at world ``(ix * spacing, iy * spacing)``.

The algorithms follow the descriptions in docs/model.md ("Terrain") and the
jMonkeyEngine classes they are named after (``HillHeightMap``, jME2 ``MidPointHeightMap`` and
jME3 ``MidpointDisplacementHeightMap``); the code is our own, vectorised with numpy. Known,
deliberate differences from jME are listed in each docstring.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from jaxpath.terrain.grid import Terrain

__all__ = ["hill", "midpoint"]


# --------------------------------------------------------------------------- validation helpers


def _check_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def _check_positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _check_spacing(spacing: object) -> float | tuple[float, float]:
    if isinstance(spacing, numbers.Real) and not isinstance(spacing, bool):
        return _check_positive("spacing", spacing)
    try:
        dx, dy = spacing  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(
            f"spacing must be a number or a pair (dx, dy) of numbers > 0, got {spacing!r}"
        ) from None
    return (_check_positive("spacing dx", dx), _check_positive("spacing dy", dy))


def _normalise(h: np.ndarray, height_range: float) -> np.ndarray:
    """Min-max normalise to ``[0, height_range]`` (float64); a flat array becomes all zeros."""
    lo = float(h.min())
    hi = float(h.max())
    if hi <= lo:
        return np.zeros_like(h, dtype=np.float64)
    out = (h - lo) / (hi - lo)
    out *= height_range
    # Pin the extremes so the range is exactly [0, height_range] despite rounding.
    out[h == lo] = 0.0
    out[h == hi] = height_range
    return out


# --------------------------------------------------------------------------------------- hill


def hill(
    size: int = 128,
    iterations: int = 200,
    min_radius: float = 5.0,
    max_radius: float = 20.0,
    seed: int = 0,
    height_range: float = 255.0,
    flattening: float = 1.0,
    spacing: float | tuple[float, float] = 1.0,
) -> Terrain:
    """Hill-algorithm terrain (jMonkeyEngine ``HillHeightMap``), the paper's terrain 2.

    Starting from zeros, each of ``iterations`` hills draws a radius ``r`` uniform in
    ``[min_radius, max_radius]`` and a centre ``(cx, cy)`` uniform in ``[-r, size + r]`` on
    both axes (grid-index units), and adds ``r**2 - ((ix - cx)**2 + (iy - cy)**2)`` to every
    grid point where that is positive. The sum is then min-max normalised to
    ``[0, height_range]``. With ``flattening != 1`` it is first normalised to ``[0, 1]``,
    raised to the power ``flattening`` (jME2's valley flattening; > 1 widens valleys) and
    normalised again. A terrain with no grid point under any hill is all zeros.

    Args:
      size: grid points per side (>= 2); the result is ``size x size``. Default 128.
      iterations: number of hills (>= 1). Default 200.
      min_radius: smallest hill radius in grid cells (> 0). Default 5.
      max_radius: largest hill radius in grid cells (>= min_radius; equal gives one radius).
        Default 20.
      seed: non-negative integer seed for ``numpy.random.default_rng``. Default 0.
      height_range: height of the highest point, in world length units (> 0). Default 255,
        jME's ``NORMALIZE_RANGE``.
      flattening: exponent applied to the [0, 1]-normalised heights (> 0). Default 1 (none).
        jME2 allowed integers >= 1 only; any positive real is accepted here.
      spacing: world grid spacing ``dx`` (or a pair ``(dx, dy)``), > 0. Default 1.

    Returns:
      A :class:`Terrain` of shape ``(size, size)``, heights float32 in ``[0, height_range]``,
      origin ``(0, 0)``.

    Differences from jME: jME draws its uniforms as ``nextInt() * (max - min) /
    Integer.MAX_VALUE + min``, which (``nextInt`` being signed) actually spans
    ``[2 min - max, max]``; we use the uniform ranges stated above. jME also requires
    ``min_radius < max_radius``; equal radii are allowed here.

    Example:
      >>> t = hill(size=32, iterations=20, seed=1)
      >>> t.shape, float(t.heights.min()), float(t.heights.max())
      ((32, 32), 0.0, 255.0)
    """
    size = _check_int("size", size, 2)
    iterations = _check_int("iterations", iterations, 1)
    min_radius = _check_positive("min_radius", min_radius)
    max_radius = _check_positive("max_radius", max_radius)
    if min_radius > max_radius:
        raise ValueError(
            f"min_radius must be <= max_radius, got min_radius={min_radius!r} > "
            f"max_radius={max_radius!r}"
        )
    seed = _check_seed(seed)
    height_range = _check_positive("height_range", height_range)
    flattening = _check_positive("flattening", flattening)
    spacing = _check_spacing(spacing)

    rng = np.random.default_rng(seed)
    radii = rng.uniform(min_radius, max_radius, size=iterations)
    u = rng.random((iterations, 2))
    centres = -radii[:, None] + u * (size + 2.0 * radii[:, None])  # (iterations, 2): cx, cy

    h = np.zeros((size, size), dtype=np.float64)
    coords = np.arange(size, dtype=np.float64)
    for r, (cx, cy) in zip(radii, centres, strict=True):
        # Only the bounding box of the disc can change; the cap there is separable:
        # (r^2 - (x - cx)^2) - (y - cy)^2.
        x0 = max(0, math.floor(cx - r))
        x1 = min(size, math.ceil(cx + r) + 1)
        y0 = max(0, math.floor(cy - r))
        y1 = min(size, math.ceil(cy + r) + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        cap = (r * r - (coords[x0:x1] - cx) ** 2)[None, :] - ((coords[y0:y1] - cy) ** 2)[:, None]
        h[y0:y1, x0:x1] += np.maximum(cap, 0.0)

    if flattening != 1.0:
        h = _normalise(h, 1.0) ** flattening
    h = _normalise(h, height_range)
    return Terrain.from_array(h.astype(np.float32), spacing=spacing)


# ----------------------------------------------------------------------------------- midpoint


def _is_power_of_two(n: int) -> bool:
    return n >= 1 and (n & (n - 1)) == 0


def _diamond_square_wrap(size: int, persistence: float, rng: np.random.Generator) -> np.ndarray:
    """Raw (un-normalised) jME2-style midpoint displacement on a ``size``-periodic grid.

    ``size`` is a power of two; every neighbour index is taken modulo ``size``, so column
    ``size - 1`` neighbours column 0 (and the same for rows) and the map tiles seamlessly.
    Offsets at the first level are uniform in ``[-size/4, size/4]`` (jME2: ``height = size /
    2``, offsets ``random * height - height / 2``) and shrink by ``persistence`` per level.

    Random draws, in order: the corner (one value: the four corners coincide modulo
    ``size``), then per level (step ``s = size, size/2, ..., 2``) the square-centre offsets
    ``(m, m)``, the offsets of the edge midpoints between vertically adjacent corners
    ``(m, m)`` and those between horizontally adjacent corners ``(m, m)``, ``m = size / s``.
    """
    h = np.zeros((size, size), dtype=np.float64)
    half_range = size / 4.0
    # The single corner: irrelevant after min-max normalisation (every point is a weighted
    # average of it plus offsets), drawn for the "corners random" rule.
    h[0, 0] = rng.uniform(-half_range, half_range)
    s = size
    while s >= 2:
        hs = s // 2
        m = size // s
        a = h[0::s, 0::s]  # level corners, (m, m); neighbours wrap around
        a_r = np.roll(a, -1, axis=1)  # corner to the right (+x), modulo size
        a_d = np.roll(a, -1, axis=0)  # corner below (+y), modulo size
        a_rd = np.roll(a_r, -1, axis=0)
        # Square step: centres (iy, ix) = (j*s + hs, i*s + hs).
        c = (a + a_r + a_d + a_rd) / 4.0 + rng.uniform(-half_range, half_range, (m, m))
        h[hs::s, hs::s] = c
        # Diamond step. Points (j*s + hs, i*s): between corners (j, i) and (j+1, i) in y and
        # the square centres (j, i-1) and (j, i) in x.
        e_y = (a + a_d + np.roll(c, 1, axis=1) + c) / 4.0
        e_y += rng.uniform(-half_range, half_range, (m, m))
        # Points (j*s, i*s + hs): between corners (j, i) and (j, i+1) in x and the square
        # centres (j-1, i) and (j, i) in y.
        e_x = (a + a_r + np.roll(c, 1, axis=0) + c) / 4.0
        e_x += rng.uniform(-half_range, half_range, (m, m))
        h[hs::s, 0::s] = e_y
        h[0::s, hs::s] = e_x
        s = hs
        half_range *= persistence
    return h


def _diamond_square_clamped(size: int, persistence: float, rng: np.random.Generator) -> np.ndarray:
    """Raw (un-normalised) jME3-style midpoint displacement on a ``(2^N + 1)`` grid, no wrap.

    Corners uniform in ``[0, 1)``, first-level offsets uniform in ``[-1, 1]`` (jME3 with
    ``range = 1``), shrinking by ``persistence`` per level. A diamond point on the border
    averages its three neighbours inside the grid.

    Random draws, in order: the corners ``(2, 2)`` (``[0, 0], [0, -1], [-1, 0], [-1, -1]``),
    then per level (step ``s = size - 1, ..., 2``, ``m = (size - 1) / s``) the square-centre
    offsets ``(m, m)``, the offsets of the midpoints between vertically adjacent corners
    ``(m, m + 1)`` and those between horizontally adjacent corners ``(m + 1, m)``.
    """
    h = np.zeros((size, size), dtype=np.float64)
    h[0 :: size - 1, 0 :: size - 1] = rng.random((2, 2))
    half_range = 1.0
    s = size - 1
    while s >= 2:
        hs = s // 2
        m = (size - 1) // s
        a = h[0::s, 0::s]  # (m + 1, m + 1)
        c = (a[:-1, :-1] + a[:-1, 1:] + a[1:, :-1] + a[1:, 1:]) / 4.0
        c = c + rng.uniform(-half_range, half_range, (m, m))
        h[hs::s, hs::s] = c
        # Points (j*s + hs, i*s), i = 0..m: corners (j, i), (j+1, i) and, where they exist,
        # the square centres (j, i-1) and (j, i).
        c_sum = np.zeros((m, m + 1))
        c_cnt = np.zeros((1, m + 1))
        c_sum[:, 1:] += c
        c_sum[:, :-1] += c
        c_cnt[:, 1:] += 1.0
        c_cnt[:, :-1] += 1.0
        e_y = (a[:-1, :] + a[1:, :] + c_sum) / (2.0 + c_cnt)
        e_y += rng.uniform(-half_range, half_range, (m, m + 1))
        # Points (j*s, i*s + hs), j = 0..m: corners (j, i), (j, i+1) and the square centres
        # (j-1, i) and (j, i) where they exist.
        r_sum = np.zeros((m + 1, m))
        r_cnt = np.zeros((m + 1, 1))
        r_sum[1:, :] += c
        r_sum[:-1, :] += c
        r_cnt[1:, :] += 1.0
        r_cnt[:-1, :] += 1.0
        e_x = (a[:, :-1] + a[:, 1:] + r_sum) / (2.0 + r_cnt)
        e_x += rng.uniform(-half_range, half_range, (m + 1, m))
        h[hs::s, 0::s] = e_y
        h[0::s, hs::s] = e_x
        s = hs
        half_range *= persistence
    return h


def midpoint(
    size: int = 128,
    roughness: float = 1.0,
    seed: int = 0,
    height_range: float = 255.0,
    spacing: float | tuple[float, float] = 1.0,
) -> Terrain:
    """Midpoint-displacement (diamond-square) terrain, the paper's terrain 1.

    Corners random, then per level a square step (each square's centre = mean of its four
    corners + a random offset) and a diamond step (each edge midpoint = mean of its two edge
    ends and the two adjacent square centres + a random offset); the offset range is
    multiplied by ``persistence = 2 ** -roughness`` after every level. The result is min-max
    normalised to ``[0, height_range]``.

    Two grid forms, chosen by ``size``:

    * ``size`` a power of two (e.g. 128, the paper's terrain, from jME2's
      ``MidPointHeightMap``): indices wrap around (modulo ``size``), so the last row/column
      neighbours the first and the map tiles seamlessly. Offsets start uniform in
      ``[-size/4, size/4]`` as in jME2.
    * ``size = 2**N + 1`` (e.g. 129, jME3's ``MidpointDisplacementHeightMap``): no wrap; a
      diamond point on the border averages its three in-grid neighbours. Corners uniform in
      ``[0, 1)``, offsets start uniform in ``[-1, 1]`` (jME3 with ``range = 1``).

    (``size = 2`` counts as a power of two.) Only the ratio of offset ranges between levels
    matters after normalisation, so the starting range is a convention.

    Args:
      size: grid points per side: a power of two >= 2 (wrapping) or ``2**N + 1`` >= 3.
        Default 128.
      roughness: > 0; persistence ``2 ** -roughness`` (1 halves the range at each level;
        larger is smoother). Default 1.
      seed: non-negative integer seed for ``numpy.random.default_rng``. Default 0.
      height_range: height of the highest point (> 0). Default 255.
      spacing: world grid spacing ``dx`` (or ``(dx, dy)``), > 0. Default 1.

    Returns:
      A :class:`Terrain` of shape ``(size, size)``, heights float32 in ``[0, height_range]``,
      origin ``(0, 0)``.

    Differences from jME2: its loop continues to a degenerate step of 1, where the integer
    "midpoint" is the corner itself and the cells are re-averaged in place with a last,
    smallest offset; that pass adds no new points and is order-dependent, so it is omitted.
    jME2 also allowed ``roughness = 0``; here it must be > 0.

    Example:
      >>> midpoint(128, seed=3).shape, midpoint(129, seed=3).shape
      ((128, 128), (129, 129))
    """
    size = _check_int("size", size, 2)
    wrap = _is_power_of_two(size)
    if not wrap and not _is_power_of_two(size - 1):
        raise ValueError(
            f"midpoint size must be a power of two (2^N, e.g. 128: wrap-around edges, jME2) "
            f"or a power of two plus one (2^N + 1, e.g. 129: no wrap, jME3), got size={size}"
        )
    roughness = _check_positive("roughness", roughness)
    seed = _check_seed(seed)
    height_range = _check_positive("height_range", height_range)
    spacing = _check_spacing(spacing)

    persistence = 2.0 ** (-roughness)
    rng = np.random.default_rng(seed)
    if wrap:
        raw = _diamond_square_wrap(size, persistence, rng)
    else:
        raw = _diamond_square_clamped(size, persistence, rng)
    h = _normalise(raw, height_range)
    return Terrain.from_array(h.astype(np.float32), spacing=spacing)
