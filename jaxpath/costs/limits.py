"""Flight limits in physical units, as hard constraints: the tightest turn and the steepest
climb and descent, measured on the curve's analytic derivatives.

Both are properties of the curve at each sample, not of the steps between samples (unlike
the paper's angle term, f3), so they mean the same at any sample count: the GA's samples
and the dense re-check agree up to what lies between the samples.

- :class:`TurnRadius` (``"turn_radius"``): curvature ``kappa = |c' x c''| / |c'|^3``
  (``c'``, ``c''`` the derivatives in the curve parameter ``u``; the curvature does not
  depend on the parametrisation), penalty ``min(cap, max(0, kappa * min_radius - 1))`` per
  sample: 0 where the local turn radius ``1 / kappa`` is at least ``min_radius``.
- :class:`Climb` (``"climb"``): flight-path angle ``gamma = atan2(z', |(x', y')|)``,
  penalty ``max(0, gamma - max_climb) + max(0, -gamma - max_descent)`` radians per sample.

*Stops.* Where the curve's speed ``|c'|`` is below :data:`STOP_TOL` of the control polygon's
extent (stacked control points: a triple point, or a double source or destination), its
direction is undefined. There a B-spline generally turns on the spot (a cusp) or has
unbounded curvature, so :func:`curvature` is ``inf`` and the turn-radius penalty is ``cap``
(a stop along a straight line counts too: conservative). :func:`flight_path_angle` is 0 at
a stop; the samples either side measure the arriving and leaving directions, which tend to
the direction of ``c''`` there.

Example:
  >>> from jaxpath import CostSettings
  >>> s = CostSettings(extra_terms=(TurnRadius(min_radius=50.0), Climb(max_climb_deg=15.0)))
  >>> [t.name for t in s.terms()][-2:]
  ['turn_radius', 'climb']
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.costs.base import Samples, term

__all__ = ["STOP_TOL", "Climb", "TurnRadius", "curvature", "flight_path_angle"]

#: A sample is a stop where ``|c'| <= STOP_TOL * extent`` (extent: the largest distance of a
#: control point from the source; ``c'`` per unit ``u``). float32 rounding leaves ``|c'|``
#: of about 5e-6 of the extent at a stop of a 16-point path, and a moving curve's speed is
#: of the order of its length.
STOP_TOL = 1e-4


def _as_float(v):
    """A Python or NumPy integer as a float (an int leaf would trace as int32 and compile a
    second program); anything else (floats, arrays, tracers) unchanged."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return float(v)
    return v


def _number(owner: str, name: str, v) -> float:
    """``v`` as a finite float, or a ValueError naming ``owner.name=v``."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(v, bool) or not math.isfinite(x):
        raise ValueError(f"{owner}.{name}={v!r} must be a finite number")
    return x


def _extent(points: jax.Array, counts: jax.Array) -> jax.Array:
    """``(N, 1)`` the largest distance of a live control point from the source."""
    valid = (jnp.arange(points.shape[1]) < counts[:, None])[..., None]
    rel = jnp.where(valid, points - points[:, :1], 0.0)
    return jnp.sqrt(jnp.max(jnp.sum(rel * rel, axis=-1), axis=1, keepdims=True))


def _scaled_derivatives(points, counts, min_points, max_points, samples, order):
    """``(3, N, S)`` the ``order``-th derivative divided by the extent, and the extent
    ``(N, 1)`` (1 where it is 0): values of order ``(n - 3)^order`` whatever the units."""
    ext = _extent(points, counts)
    ext = jnp.where(ext > 0, ext, 1.0)
    d = spline.derivatives_xyz(points, counts, min_points, max_points, samples, order)
    return d / ext, ext


def curvature(points: jax.Array, counts: jax.Array, min_points: int, max_points: int,
              samples: int) -> jax.Array:
    """Curvature ``kappa = |c' x c''| / |c'|^3`` at the samples, ``(N, samples)`` float32, in
    1 / terrain units (``1 / kappa`` the local turn radius); ``inf`` at a stop.

    Traceable (shapes static). ``points`` ``(N, max_points, 3)``, ``counts`` ``(N,)``.

    Example:
      >>> p = jnp.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]])
      >>> curvature(p, jnp.array([4]), 4, 4, 3)  # a straight line
      Array([[0., 0., 0.]], dtype=float32)
    """
    a, ext = _scaled_derivatives(points, counts, min_points, max_points, samples, 1)
    b, _ = _scaled_derivatives(points, counts, min_points, max_points, samples, 2)
    cross = jnp.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                       a[0] * b[1] - a[1] * b[0]])
    speed2 = jnp.sum(a * a, axis=0)
    stop = speed2 <= STOP_TOL * STOP_TOL
    safe = jnp.where(stop, 1.0, speed2)
    kappa = jnp.sqrt(jnp.sum(cross * cross, axis=0)) / (safe * jnp.sqrt(safe)) / ext
    return jnp.where(stop, jnp.inf, kappa)


def flight_path_angle(points: jax.Array, counts: jax.Array, min_points: int, max_points: int,
                      samples: int) -> jax.Array:
    """Flight-path angle ``gamma = atan2(z', |(x', y')|)`` at the samples, ``(N, samples)``
    float32 radians in ``[-pi/2, pi/2]`` (positive climbing); 0 at a stop.

    Traceable (shapes static). ``points`` ``(N, max_points, 3)``, ``counts`` ``(N,)``.

    Example:
      >>> p = jnp.array([[[0.0, 0, 0], [1, 0, 1], [2, 0, 2], [3, 0, 3]]])
      >>> flight_path_angle(p, jnp.array([4]), 4, 4, 3) * 180 / jnp.pi  # 45 degrees
      Array([[45., 45., 45.]], dtype=float32)
    """
    a, _ = _scaled_derivatives(points, counts, min_points, max_points, samples, 1)
    horizontal = jnp.sqrt(a[0] * a[0] + a[1] * a[1])
    stop = horizontal * horizontal + a[2] * a[2] <= STOP_TOL * STOP_TOL
    return jnp.where(stop, 0.0, jnp.arctan2(a[2], horizontal))


def _shapes(s: Samples) -> tuple:
    return s.points, s.counts, s.config.min_points, s.config.max_points, s.samples


@term(name="turn_radius", constraint=True)
class TurnRadius:
    """The local turn radius at least ``min_radius`` at every sample (a hard constraint).

    Penalty per sample ``min(cap, max(0, kappa * min_radius - 1))`` (dimensionless; ``cap``
    at a stop), bound ``S * cap``.

    Attributes:
      min_radius: the smallest turn radius, terrain units (metres on a DEM in metres), > 0.
      weight: the term's weight (default 1).
      cap: the largest penalty of one sample, > 0 (default 10: a radius of
        ``min_radius / 11`` or tighter, and stops, all count as 10).

    All three are traced: a new radius compiles nothing.

    Example:
      >>> TurnRadius(min_radius=120.0).check()  # 120 m on a DEM in metres
    """

    min_radius: float
    weight: float = 1.0
    cap: float = 10.0

    def __post_init__(self) -> None:
        for name in ("min_radius", "weight", "cap"):
            object.__setattr__(self, name, _as_float(getattr(self, name)))

    def check(self) -> None:
        """ValueError unless ``min_radius`` and ``cap`` are finite and > 0."""
        for name in ("min_radius", "cap"):
            v = getattr(self, name)
            if _number("TurnRadius", name, v) <= 0:
                raise ValueError(f"TurnRadius.{name}={v!r} must be > 0")

    def penalty(self, s: Samples) -> jax.Array:
        kappa = curvature(*_shapes(s))  # inf at stops: min(cap, inf) = cap
        return jnp.minimum(self.cap, jnp.maximum(0.0, kappa * self.min_radius - 1.0))

    def bound(self, s: Samples) -> jax.Array:
        return s.samples * jnp.asarray(self.cap, jnp.float32)


@term(name="climb", constraint=True)
class Climb:
    """The flight-path angle within ``[-max_descent_deg, max_climb_deg]`` at every sample
    (a hard constraint).

    Penalty per sample ``max(0, gamma - max_climb) + max(0, -gamma - max_descent)`` radians,
    bound ``S * pi / 2``.

    Attributes:
      max_climb_deg: the steepest climb, degrees in (0, 90).
      max_descent_deg: the steepest descent, degrees in (0, 90); ``None`` (default) the
        same as ``max_climb_deg``.
      weight: the term's weight (default 1).

    The numbers are traced: new angles compile nothing (switching ``max_descent_deg``
    between ``None`` and a number changes the term's structure and compiles once).

    Example:
      >>> Climb(max_climb_deg=12.0, max_descent_deg=20.0).check()
    """

    max_climb_deg: float
    max_descent_deg: float | None = None
    weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_climb_deg", "max_descent_deg", "weight"):
            object.__setattr__(self, name, _as_float(getattr(self, name)))

    def check(self) -> None:
        """ValueError unless both angles lie in (0, 90) degrees."""
        for name in ("max_climb_deg", "max_descent_deg"):
            v = getattr(self, name)
            if v is None and name == "max_descent_deg":
                continue
            if not 0 < _number("Climb", name, v) < 90:
                raise ValueError(f"Climb.{name}={v!r} must lie in (0, 90) degrees")

    def penalty(self, s: Samples) -> jax.Array:
        descent = self.max_climb_deg if self.max_descent_deg is None else self.max_descent_deg
        gamma = flight_path_angle(*_shapes(s))
        up = jnp.maximum(0.0, gamma - self.max_climb_deg * (math.pi / 180.0))
        return up + jnp.maximum(0.0, -gamma - descent * (math.pi / 180.0))

    def bound(self, s: Samples) -> jax.Array:
        return jnp.float32(s.samples * math.pi / 2)
