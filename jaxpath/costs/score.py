"""Scoring a padded population from the host: validation, then one compiled call."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath import spline
from jaxpath.backend import jit
from jaxpath.costs.base import Evaluation, evaluate_population
from jaxpath.costs.settings import CostSettings
from jaxpath.terrain import Terrain

__all__ = ["check_population", "evaluate", "sample_curve"]


def check_population(points, counts, settings: CostSettings) -> None:
    """Host-side checks of a padded population, before any compiled work.

    Shapes are always checked; values only when they are concrete (not traced).
    """
    shape = np.shape(points)
    n_max = settings.max_points
    if len(shape) != 3 or shape[1:] != (n_max, 3):
        raise ValueError(
            f"points must have shape (N, max_points={n_max}, 3), got {tuple(shape)}")
    if np.shape(counts) != (shape[0],):
        raise ValueError(f"counts must have shape (N,) = ({shape[0]},), got {np.shape(counts)}")
    if shape[0] < 1:
        raise ValueError("the population is empty (N = 0)")
    if isinstance(counts, jax.core.Tracer) or isinstance(points, jax.core.Tracer):
        return
    c = np.asarray(counts)
    if not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"counts must be integers, got dtype {c.dtype}")
    if c.min() < settings.min_points or c.max() > n_max:
        out = (c < settings.min_points) | (c > n_max)
        i = int(np.argmax(out))
        raise ValueError(f"counts[{i}]={int(c[i])} outside [min_points={settings.min_points}, "
                         f"max_points={n_max}]")
    p = np.asarray(points)
    if np.isfinite(p.sum()):  # then every value is finite (1 ms less at N = 4096)
        return
    valid = np.arange(n_max)[None, :] < c[:, None]
    bad = valid & ~np.isfinite(p).all(axis=-1)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        raise ValueError(f"points[{i}, {k}] = {p[i, k]} is not finite")


def sample_curve(points, counts, settings: CostSettings) -> jax.Array:
    """Curve samples ``(N, samples, 3)`` (float32) of a padded population.

    Example:
      >>> s = CostSettings(samples=8, min_points=4, max_points=4)
      >>> sample_curve(np.zeros((1, 4, 3)), np.array([4]), s).shape
      (1, 8, 3)
    """
    check_population(points, counts, settings)
    return _sample_curve(jnp.asarray(points, jnp.float32), jnp.asarray(counts, jnp.int32),
                         settings.min_points, settings.max_points, settings.samples)


@functools.partial(jit, static_argnums=(2, 3, 4))
def _sample_curve(points, counts, min_points: int, max_points: int, samples: int):
    return spline.curve(points, counts, min_points, max_points, samples)


@functools.partial(jit, static_argnames="config")
def _evaluate(terrain, mission, terms, points, counts, config):
    return evaluate_population(terrain, mission, terms, points, counts, config)


def evaluate(terrain: Terrain, points, counts, settings: CostSettings) -> Evaluation:
    """Score a padded population of paths in one compiled call.

    Args:
      terrain: the :class:`~jaxpath.terrain.Terrain`.
      points: ``(N, max_points, 3)`` control points (world units); row 0 the source, row
        ``counts - 1`` the destination, later rows padding (never read).
      counts: ``(N,)`` int control-point counts in ``[min_points, max_points]``.
      settings: :class:`CostSettings`; only its shapes and structure compile (a new weight,
        band or angle reuses the program).
    Returns:
      :class:`~jaxpath.costs.Evaluation`: ``raw`` ``(N, T)`` terms by ``names``, ``cost``,
      ``feasible``.

    Example:
      >>> t = Terrain.from_array(np.zeros((16, 16)))
      >>> s = CostSettings(min_points=4, max_points=4)
      >>> p = np.array([[[0, 0, 10], [5, 5, 10], [10, 10, 10], [15, 15, 10]]], float)
      >>> float(evaluate(t, p, np.array([4]), s).term("collision")[0])
      0.0
    """
    check_population(points, counts, settings)
    return _evaluate(terrain, settings.mission(), settings.terms(),
                     jnp.asarray(points, jnp.float32), jnp.asarray(counts, jnp.int32),
                     settings.config())
