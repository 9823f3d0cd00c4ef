"""No-fly zones as a hard-constraint cost term: how deep each sample lies inside a zone.

A sample's penalty is its *depth* in the zones: the Euclidean distance from the sample to
the surface of the zone solid it lies in, the largest over the zones, 0 outside them (and on
their surface). For a zone ``R x [floor, ceiling]`` (a disc or polygon ``R``) and a sample
inside it, that is

    depth = min(horizontal distance to R's boundary, z - floor, ceiling - z)

(a cylinder: ``radius - |(x, y) - centre|``; a prism: the distance to the polygon's nearest
edge), the shortest move that leaves the zone, so the GA is pulled out through the nearer
side, over a low ceiling or under a high floor as well as around. Unbounded floors and
ceilings (``-inf`` / ``inf``) leave only the horizontal distance.

Bound: ``S`` times the largest horizontal depth any zone allows (a cylinder's radius, half a
polygon's smaller bounding-box side, which its inscribed circle cannot exceed).

Example:
  >>> import jaxpath
  >>> from jaxpath.zones import Cylinder
  >>> term = no_fly([Cylinder(centre=(24.0, 24.0), radius=6.0)])
  >>> cs = jaxpath.CostSettings(extra_terms=(term,))
  >>> cs.terms()[-1].name, term.zones.capacity
  ('no_fly', (4, 0, 0))
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxpath.costs.base import Samples, term
from jaxpath.zones import Zone, ZoneArrays, pack

__all__ = ["NoFly", "depth", "no_fly"]


def _vertical(z: jax.Array, span: jax.Array, buffer) -> jax.Array:
    """``(..., Z)``: ``min(z - floor, ceiling - z) + buffer`` per zone (negative outside the
    span grown by ``buffer``)."""
    return jnp.minimum(z - span[:, 0], span[:, 1] - z) + buffer


def _cylinders(zones: ZoneArrays, x: jax.Array, y: jax.Array, z: jax.Array,
               buffer=0.0) -> jax.Array:
    """``(..., C)`` depth of points ``(...)`` in each cylinder grown by ``buffer`` (0
    outside and for padding)."""
    c = zones.circles
    plane = c[:, 2] + buffer - jnp.hypot(x[..., None] - c[:, 0], y[..., None] - c[:, 1])
    d = jnp.maximum(0.0, jnp.minimum(plane, _vertical(z[..., None], zones.circle_span,
                                                      buffer)))
    return jnp.where(zones.circle_live, d, 0.0)


def _prisms(zones: ZoneArrays, x: jax.Array, y: jax.Array, z: jax.Array,
            buffer=0.0) -> jax.Array:
    """``(..., P)`` depth of points ``(...)`` in each prism (0 outside and for padding).

    Padded vertices repeat a polygon's first vertex: their zero-length edges never straddle
    a point (inside test) and lie on a vertex (distance), so they change nothing.
    """
    a = zones.polygons  # (P, V, 2)
    e = jnp.roll(a, -1, axis=1) - a
    px, py = x[..., None, None], y[..., None, None]  # (..., 1, 1)
    wx, wy = px - a[..., 0], py - a[..., 1]  # (..., P, V)
    ee = jnp.sum(e * e, axis=-1)
    t = jnp.clip((wx * e[..., 0] + wy * e[..., 1]) / jnp.where(ee > 0, ee, 1.0), 0.0, 1.0)
    edge = jnp.sqrt(jnp.min((wx - t * e[..., 0]) ** 2 + (wy - t * e[..., 1]) ** 2, axis=-1))
    # Even-odd rule: count the edges a ray towards +x crosses.
    ay, by = a[..., 1], a[..., 1] + e[..., 1]
    straddle = (ay > py) != (by > py)
    x_cross = a[..., 0] + (py - ay) * e[..., 0] / jnp.where(e[..., 1] != 0, e[..., 1], 1.0)
    inside = jnp.sum(straddle & (px < x_cross), axis=-1) % 2 == 1  # (..., P)
    plane = jnp.where(inside, edge, -edge) + buffer  # signed: > 0 inside the grown polygon
    d = jnp.maximum(0.0, jnp.minimum(plane, _vertical(z[..., None], zones.polygon_span,
                                                      buffer)))
    return jnp.where(zones.polygon_live, d, 0.0)


def depth(zones: ZoneArrays, x: jax.Array, y: jax.Array, z: jax.Array,
          buffer=0.0) -> jax.Array:
    """Depth (metres) of points ``x, y, z`` (same shape, any) in the zones grown by
    ``buffer`` metres (default 0: the zones as they are), the largest over them, 0 outside
    (traceable; see the module docstring).

    Example:
      >>> from jaxpath.zones import Cylinder, pack
      >>> zs = pack([Cylinder((0.0, 0.0), 5.0, ceiling=100.0)])
      >>> depth(zs, jnp.array([1.0, 9.0]), jnp.zeros(2), jnp.array([50.0, 50.0])).tolist()
      [4.0, 0.0]
    """
    out = jnp.zeros(jnp.shape(x), jnp.float32)
    if zones.circles.shape[0]:  # shapes are static: a zone kind that is absent costs nothing
        out = jnp.maximum(out, jnp.max(_cylinders(zones, x, y, z, buffer), axis=-1))
    if zones.polygons.shape[0]:
        out = jnp.maximum(out, jnp.max(_prisms(zones, x, y, z, buffer), axis=-1))
    return out


def extent(zones: ZoneArrays) -> jax.Array:
    """The largest horizontal depth any live zone allows (metres; 0 without zones)."""
    r = jnp.max(jnp.where(zones.circle_live, zones.circles[:, 2], 0.0), initial=0.0)
    p = zones.polygons
    if p.shape[0]:
        side = jnp.min(jnp.max(p, axis=1) - jnp.min(p, axis=1), axis=-1)  # (P,)
        r = jnp.maximum(r, jnp.max(jnp.where(zones.polygon_live, side / 2.0, 0.0)))
    return r


@term(name="no_fly", constraint=True)
class NoFly:
    """Keep out of no-fly zones: per sample, its depth inside them (metres, 0 outside).

    Attributes:
      zones: the packed zones (:func:`jaxpath.zones.pack`; traced, so other zones of the
        same capacities compile nothing).
      weight: the term's weight (default 1).
      buffer: how far outside the zones the GA keeps, metres (default 0; traced). The GA
        sees each zone grown by it (sideways, and below its floor and above its ceiling);
        :meth:`certify` checks the true zones, and the curve between its samples, so a
        buffer of a few metres lets a path that skirts a zone be certified.
    """

    zones: ZoneArrays
    weight: float = 1.0
    buffer: float = 0.0

    def check(self) -> None:
        z = self.zones
        if not isinstance(z, ZoneArrays):
            raise ValueError(f"NoFly.zones must be jaxpath.zones.ZoneArrays (see pack), got "
                             f"{type(z).__name__}")
        c, p, v = z.capacity
        want = {"circles": (c, 3), "circle_span": (c, 2), "circle_live": (c,),
                "polygons": (p, v, 2), "polygon_span": (p, 2), "polygon_live": (p,)}
        for name, shape in want.items():
            if np.shape(getattr(z, name)) != shape:
                raise ValueError(f"NoFly.zones.{name} has shape {np.shape(getattr(z, name))}, "
                                 f"expected {shape}")

    def penalty(self, s: Samples) -> jax.Array:
        return depth(self.zones, s.x, s.y, s.z, self.buffer)

    def bound(self, s: Samples) -> jax.Array:
        return s.samples * jnp.maximum(extent(self.zones) + self.buffer, 1e-6)

    def certify(self, points: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """``(B,)`` bool: each padded path's whole curve stays out of the true zones (host;
        :func:`jaxpath.certify.chords`: its samples' chords, each kept farther from every
        zone than the curve can stray from it)."""
        from jaxpath.certify import chords
        from jaxpath.zones import clear_of_zones, unpack

        zones = unpack(self.zones)
        out = np.ones(len(counts), bool)
        for i, n in enumerate(np.asarray(counts)):  # host check of a few chosen paths
            curve, deviation = chords(np.asarray(points[i][:n], np.float64))
            out[i] = clear_of_zones(curve, zones, deviation)[0]
        return out


def no_fly(zones: Sequence[Zone] | ZoneArrays, weight: float = 1.0, buffer: float = 0.0,
           **capacity: int) -> NoFly:
    """The :class:`NoFly` term of ``zones`` (a list of zones, packed with ``capacity``
    passed to :func:`jaxpath.zones.pack`, or already packed :class:`ZoneArrays`).

    Example:
      >>> from jaxpath.zones import Prism
      >>> no_fly([Prism([(0, 0), (10, 0), (0, 10)])], weight=2.0).weight
      2.0
    """
    if not isinstance(zones, ZoneArrays):
        zones = pack(zones, **capacity)
    elif capacity:
        raise ValueError("no_fly: capacities apply to a list of zones, not to packed ZoneArrays")
    return NoFly(zones=zones, weight=weight, buffer=buffer)
