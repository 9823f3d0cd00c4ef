"""The paper's f3: the turning angle between consecutive curve steps (eq. 12), a hard
constraint.

``f3 = sum_{s=1}^{S-2} max(0, (Θ - θ_s) / Θ)``, ``θ_s`` the angle at ``c_s`` between
``c_{s-1} - c_s`` and ``c_{s+1} - c_s`` (π when straight). Bound ``S - 2``.

A step no longer than ``1e-5`` of the control points' extent counts as zero length (in
float32 "coincident" samples differ by rounding noise, whose angles mean nothing). The
literal rule (``stop_turns=False``, docs/model.md) gives a sample next to a zero-length step
θ = π. With
``stop_turns=True`` (default) a run of coincident samples is one stop, and its first sample
gets the angle between the direction arriving at the stop and the one leaving it, so
repeated control points cannot hide a sharp turn.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxpath.backend import arccos
from jaxpath.costs.base import Samples, term


@term(name="turning", constraint=True, static=("stop_turns",))
class Turning:
    """``min_angle_deg``: Θ in degrees, in (0, 180); ``stop_turns`` (static): see above."""

    weight: float = 1.0
    min_angle_deg: float = 120.0
    stop_turns: bool = True

    def check(self) -> None:
        a = self.min_angle_deg
        if not isinstance(a, (int, float)) or not 0 < a < 180:
            raise ValueError(f"Turning.min_angle_deg={a!r} must lie in (0, 180) degrees")
        if not isinstance(self.stop_turns, bool):
            raise ValueError(f"Turning.stop_turns={self.stop_turns!r} must be True or False")

    def penalty(self, s: Samples):
        valid = (jnp.arange(s.config.max_points) < s.counts[:, None])[..., None]
        rel = jnp.where(valid, s.points - s.points[:, :1], 0.0)
        scale2 = jnp.max(jnp.sum(rel * rel, axis=-1), axis=1, keepdims=True)  # (N, 1)
        limit = self.min_angle_deg * (math.pi / 180.0)

        def steps(c):
            v = c[:, :, 1:] - c[:, :, :-1]  # (3, N, S - 1) steps
            vv = jnp.sum(v * v, axis=0)
            return v, vv, vv > 1e-10 * scale2  # moving: |step| > 1e-5 * extent

        def penalty(v, vv, leave, degenerate):
            ll = jnp.sum(leave * leave, axis=0)
            cos = -jnp.sum(v[:, :, :-1] * leave, axis=0) * jax.lax.rsqrt(
                jnp.where(degenerate, 1.0, vv[:, :-1] * ll))
            theta = jnp.where(degenerate, jnp.pi, arccos(cos))
            pen = jnp.maximum(0.0, (limit - theta) / limit)
            zero = jnp.zeros_like(pen[:, :1])
            return jnp.concatenate([zero, pen, zero], axis=1)

        def next_step(c):  # the leaving step: the next one
            v, vv, moving = steps(c)
            return penalty(v, vv, v[:, :, 1:], ~moving[:, :-1] | ~moving[:, 1:])

        def next_moving_step(c):  # the leaving step: the next moving one
            v, vv, moving = steps(c)
            idx = jnp.arange(vv.shape[1])
            big = vv.shape[1]
            nxt = jax.lax.cummin(jnp.where(moving, idx, big), axis=1, reverse=True)[:, 1:]
            leave = jnp.take_along_axis(v, jnp.minimum(nxt, big - 1)[None], axis=2)
            return penalty(v, vv, leave, ~moving[:, :-1] | (nxt >= big))

        if not self.stop_turns:
            return next_step(s.planes)
        # Both rules agree when no step stops, the common case: the gathers of the next
        # moving step are skipped then (jaxpath.evaluate, N = 4096: 12.6 -> 7.8 ms).
        return jax.lax.cond(jnp.all(steps(s.planes)[2]), next_step, next_moving_step,
                            s.planes)

    def bound(self, s: Samples):
        return jnp.float32(s.samples - 2)
