"""Named settings: the planner's modes, the paper's terrains and the default problem.

Everything here is data (frozen settings objects and setups); the code that runs it lives
elsewhere (:func:`jaxpath.run`, :mod:`jaxpath.experiments`, the command line, the
benchmarks), and this module imports only the settings and the terrain generators.

Modes (:data:`MODES`), each a :class:`Mode` of frozen :class:`~jaxpath.CostSettings` and
:class:`~jaxpath.GASettings` (change a field with ``.replace(...)``):

* ``"safe"`` (:data:`SAFE_COST`, :data:`SAFE_GA`; the command line's default): λ = 12
  offspring pairs a generation, random insert/delete/update at rate 0.3 with half the
  mutations smoothing, feasible-first ranking, S = 100 samples, a 2.5-unit margin inside
  the clearance band and samples at most 4 cells apart, so that paths feasible at S stay
  feasible between the samples (``scripts/quality.py`` measures it against the paper's
  mode);
* ``"paper"`` (:data:`PAPER_COST`, :data:`PAPER_GA`): the paper's steady-state GA, the
  library's defaults (λ = 1, ``update`` mutation, weighted ranking, no margin).

The paper's terrains (:data:`PAPER_SETUPS`, section 4 of Hasircioglu et al. 2008): terrain 1
(midpoint displacement) and terrain 2 (hill), each a :class:`PaperSetup` with its endpoints,
clearance band, angle threshold and initial control points. :mod:`jaxpath.experiments`
runs them.

The default problem (:func:`default_setup`): the problem ``jaxpath plan`` solves without
arguments, a generated terrain (the paper's terrain 2 by default) or a heightmap file with
default endpoints, as a :class:`PlanSetup`.

Example:
  >>> from jaxpath import presets
  >>> cost, ga = presets.MODES["safe"]
  >>> ga.offspring_pairs, cost.margin
  (12, 2.5)
  >>> presets.PAPER_GA.replace(population=50).population
  50
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple, Protocol

import numpy as np

from jaxpath import spline
from jaxpath import terrain as _terrain
from jaxpath.costs import CostSettings
from jaxpath.ga import GASettings

__all__ = [
    "DEFAULT_MODE",
    "MODES",
    "PAPER_COST",
    "PAPER_GA",
    "PAPER_SETUPS",
    "SAFE_COST",
    "SAFE_GA",
    "PlanSetup",
    "Mode",
    "PaperSetup",
    "default_setup",
    "fit_to_mission",
    "paper_setup",
    "seed_paths",
    "terrain_following",
]


# ------------------------------------------------------------------------------ modes


class Mode(NamedTuple):
    """A planner mode: the cost and the GA settings (unpacks as ``cost, ga``)."""

    cost: CostSettings
    ga: GASettings


SAFE_COST = CostSettings(samples=100, margin=2.5, max_step_cells=4.0, ground_clearance=True)
"""Safe mode, cost side: the paper's S = 100, a 2.5-unit margin inside the band (on terrain
files a tenth of the band, :func:`fit_to_mission`), curve samples at most 4 cells apart
(:mod:`jaxpath.costs.resolution`), so that paths feasible at S samples stay feasible between
them, and the band's floor over the ground itself at every sample
(:mod:`jaxpath.costs.ground`), which the certificate checks. On matplotlib's Jacksboro
DEM, a 12 km mission with the band 30..300 m (2000 generations, 4 seeds): 4 of 4 runs
dense-feasible with the step limit, 0 of 4 without."""

SAFE_GA = GASettings(offspring_pairs=12, strategy="random_insert_delete_update",
                     ranking="feasible_first", mutation_rate=0.3, smooth_rate=0.5,
                     islands=2, polish_steps=200)
"""Safe mode, GA side: λ = 12 pairs a generation, insert/delete/update at rate 0.3 with
half the mutations smoothing, feasible-first ranking, two islands of 100 (each run keeps
the better island's path: on rugged terrain the islands often take different ways, and a
single population settles on one, not always the shortest), and the best paths polished in
three passes of 200 gradient steps (:mod:`jaxpath.polish`, a tenth, 3% then 1.5% of the
band inside its edges; kept where it stays safe and gets no longer; the first pass polishes
each island's path, the later ones the run's kept one)."""

PAPER_COST = CostSettings()
"""The paper's cost settings (the library's defaults)."""

PAPER_GA = GASettings()
"""The paper's steady-state GA (the library's defaults: λ = 1, ``update``, weighted)."""

#: The modes by name: ``{"safe": Mode(SAFE_COST, SAFE_GA), "paper": Mode(PAPER_COST,
#: PAPER_GA)}`` (read-only).
MODES: Mapping[str, Mode] = MappingProxyType({
    "safe": Mode(SAFE_COST, SAFE_GA),
    "paper": Mode(PAPER_COST, PAPER_GA),
})

#: The command line's default mode.
DEFAULT_MODE = "safe"


# ------------------------------------------------------------------------------ the paper

_GENERATORS = {"midpoint": _terrain.midpoint, "hill": _terrain.hill}


class _Scale(Protocol):
    population: int
    generations: int


@dataclasses.dataclass(frozen=True)
class PaperSetup:
    """One terrain of the paper's experiments and everything a run on it needs.

    Attributes:
      name: short key (``"terrain1"``), used in file names and tables.
      title: human-readable name for figures.
      generator: ``"midpoint"`` or ``"hill"`` (:mod:`jaxpath.terrain`).
      generator_kwargs: the generator's arguments except ``seed`` (a mapping; stored as
        sorted ``(key, value)`` pairs so the setup stays hashable).
      seed: the generator's seed.
      source_xy, destination_xy: world ``(x, y)`` of the endpoints.
      endpoint_altitude: height of both endpoints above the ground below them.
      d_min, d_max: the clearance band; min_angle_deg: the curvature threshold Θ.
      n_init: initial control points (5 for terrain 1, 8 for terrain 2: the tables' values).
      min_points, max_points: the control-point range (paper: minimum 5).
      samples: curve samples S of the cost.
      ga_overrides: further :class:`~jaxpath.GASettings` fields for this terrain (the
        paper's ``k`` and ``ε`` of the update mutation are terrain-specific), as a mapping.
    """

    name: str
    title: str
    generator: str
    generator_kwargs: Any
    seed: int
    source_xy: tuple[float, float] = (2.0, 2.0)
    destination_xy: tuple[float, float] = (125.0, 125.0)
    endpoint_altitude: float = 15.0
    d_min: float = 5.0
    d_max: float = 30.0
    min_angle_deg: float = 120.0
    n_init: int = 5
    min_points: int = 5
    max_points: int = 16
    samples: int = 100
    ga_overrides: Any = ()

    def __post_init__(self) -> None:
        if self.generator not in _GENERATORS:
            raise ValueError(f"PaperSetup.generator={self.generator!r}: expected one of "
                             f"{tuple(_GENERATORS)}")
        for name in ("generator_kwargs", "ga_overrides"):
            v = getattr(self, name)
            items = v.items() if isinstance(v, Mapping) else v
            object.__setattr__(self, name, tuple(sorted((str(k), x) for k, x in items)))
        if "seed" in dict(self.generator_kwargs):
            raise ValueError("PaperSetup: give the generator's seed as `seed`, not in kwargs")
        if not self.min_points <= self.n_init <= self.max_points:
            raise ValueError(f"PaperSetup.n_init={self.n_init} outside "
                             f"[{self.min_points}, {self.max_points}]")

    def terrain(self) -> _terrain.Terrain:
        """Generate this setup's terrain (deterministic in ``seed``)."""
        return _GENERATORS[self.generator](seed=self.seed, **dict(self.generator_kwargs))

    def endpoints(self, terrain: _terrain.Terrain | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Source and destination ``(3,)``: the given ``(x, y)`` at ``endpoint_altitude``
        above the (bilinear) ground."""
        t = self.terrain() if terrain is None else terrain
        out = []
        for x, y in (self.source_xy, self.destination_xy):
            out.append(np.array([x, y, float(t.height(x, y)) + self.endpoint_altitude],
                                np.float64))
        return out[0], out[1]

    def cost_overrides(self) -> dict[str, Any]:
        """The :class:`~jaxpath.CostSettings` fields this setup sets (band, angle, samples,
        control-point range)."""
        return {name: getattr(self, name) for name in
                ("d_min", "d_max", "min_angle_deg", "samples", "min_points", "max_points")}

    def ga_changes(self) -> dict[str, Any]:
        """The :class:`~jaxpath.GASettings` fields this setup sets (``n_init`` and
        :attr:`ga_overrides`)."""
        return {"n_init": int(self.n_init), **dict(self.ga_overrides)}

    def cost_settings(self, normalisation: str = "population", **changes) -> CostSettings:
        """The paper's cost settings on this terrain (population normalisation, as the
        tables)."""
        return PAPER_COST.replace(**{**self.cost_overrides(), "normalisation": normalisation,
                                     **changes})

    def ga_settings(self, scale: _Scale | None = None, **changes) -> GASettings:
        """The paper's GA settings with this terrain's ``n_init`` and overrides, at the
        population and generations of ``scale`` (an :class:`jaxpath.experiments.Scale`;
        default the paper's 200 and 1000), then ``changes``."""
        size = ({} if scale is None else
                {"population": scale.population, "generations": scale.generations})
        return PAPER_GA.replace(**{**size, **self.ga_changes(), **changes})


#: What both of section 4's terrains share: the endpoints, the band, the angle and the
#: control-point range.
_SHARED = dict(source_xy=(2.0, 2.0), destination_xy=(125.0, 125.0), endpoint_altitude=15.0,
               d_min=5.0, d_max=30.0, min_angle_deg=120.0, min_points=5, max_points=16)

#: The two terrains of section 4. Tune here, in one place.
PAPER_SETUPS: tuple[PaperSetup, ...] = (
    PaperSetup(
        name="terrain1",
        title="Terrain 1 (midpoint displacement)",
        generator="midpoint",
        generator_kwargs={"size": 128, "roughness": 2.0, "height_range": 100.0},
        seed=11,
        n_init=5,
        **_SHARED,
    ),
    PaperSetup(
        name="terrain2",
        title="Terrain 2 (hill)",
        generator="hill",
        generator_kwargs={"size": 128, "iterations": 100, "min_radius": 10, "max_radius": 40,
                          "height_range": 100.0},
        seed=3,
        n_init=8,
        **_SHARED,
    ),
)


def paper_setup(key: str | PaperSetup) -> PaperSetup:
    """The setup named ``key`` (``"terrain1"``, ``"terrain2"``) or generating ``key``
    (``"midpoint"``, ``"hill"``); a :class:`PaperSetup` is returned as it is."""
    if isinstance(key, PaperSetup):
        return key
    for s in PAPER_SETUPS:
        if key in (s.name, s.generator):
            return s
    raise ValueError(f"unknown setup {key!r}; expected one of "
                     f"{[s.name for s in PAPER_SETUPS]} or {list(_GENERATORS)}")


# ------------------------------------------------------------------------------ the default problem


@dataclasses.dataclass(frozen=True)
class PlanSetup:
    """A planning problem: a terrain with default endpoints and setting overrides.

    Attributes:
      terrain: the :class:`~jaxpath.Terrain`.
      source, destination: ``(3,)`` world points.
      cost, ga: :class:`~jaxpath.CostSettings` / :class:`~jaxpath.GASettings` fields the
        terrain's setup sets (e.g. ``n_init``), applied over a mode (:meth:`settings`).
      description: one line naming the terrain.
      altitude: height above the ground of the default endpoints.
      title: a short name for figure titles.
      georef: the terrain file's :class:`~jaxpath.terrain.Georef` (``None`` for generated
        terrains and files without a coordinate system).
    """

    terrain: Any
    source: tuple[float, float, float]
    destination: tuple[float, float, float]
    cost: dict[str, Any]
    ga: dict[str, Any]
    description: str
    altitude: float = 15.0
    title: str = ""
    georef: Any = None

    def settings(self, mode: str | Mode = DEFAULT_MODE) -> Mode:
        """The ``mode`` (a name of :data:`MODES`, or a :class:`Mode`) with this setup's
        overrides: ``(CostSettings, GASettings)``."""
        cost, ga = MODES[mode] if isinstance(mode, str) else mode
        return Mode(cost.replace(**self.cost), ga.replace(**self.ga))


#: Sizing of the GA to a mission (:func:`fit_to_mission`): curve samples at most this many
#: grid cells apart along the straight line, one control point per this many cells, the
#: largest sample count and capacity it picks, the margin as a share of the band, and the
#: factor the capacity grows by where the ground needs more points, and the fewest samples
#: per control point of the capacity.
FIT_CELLS_PER_SAMPLE = 1.0
FIT_CELLS_PER_POINT = 5.0
FIT_MAX_SAMPLES = 400
FIT_MAX_POINTS = 64
FIT_MARGIN_SHARE = 0.1
FIT_POINTS_GROWTH = 1.25
FIT_SAMPLES_PER_POINT = 5


def fit_to_mission(cs: CostSettings, terrain, source, destination, *,
                   fixed: Sequence[str] = ()) -> CostSettings:
    """``cs`` with its sample count, capacity and margin sized for the mission.

    With ``L`` the straight-line length from ``source`` to ``destination`` and ``cell`` the
    smaller grid spacing:

    - ``samples = ceil(L / cell)``: the GA's samples about a cell apart (more on a path
      longer than the straight line), and at least :data:`FIT_SAMPLES_PER_POINT` per
      control point of the capacity, between ``cs.samples`` and :data:`FIT_MAX_SAMPLES`;
    - ``max_points = ceil(L / (5 cell))``: a control point per five cells, between
      ``cs.max_points`` and :data:`FIT_MAX_POINTS` (room for :func:`terrain_following`),
      grown by :data:`FIT_POINTS_GROWTH` at a time (up to :data:`FIT_MAX_POINTS`) while
      that many points along the straight line cannot follow the ground inside the band
      narrowed by the margin (:func:`band_heights`): on matplotlib's ``topobathy.npz``, a
      143 km mission across Vancouver Island (cells of 2.4 km, band 50..300 m) gets 50
      where a point per five cells gives 12 (raised to the safe preset's 16);
    - ``margin``: a tenth of the band's width when ``cs`` has a margin (the safe mode), so
      that it means the same on 1 m and 100 m cells; 0 stays 0 (the paper's mode).

    Measured with the :func:`terrain_following` seeds and ``jaxpath plan``'s defaults (8
    runs, 1000 generations; ``python scripts/missions.py --zones --seeds 8``: three
    Jacksboro missions of 12.6, 22 and 14.5 km, band 30..150 m, two 600 m no-fly cylinders
    on each line): 8, 8 and 8 of 8 runs certified; with the paper's 100 samples and 16
    points and no seed, 0 of 8 on each (without the zones). The command line applies it on
    terrain files (the paper's generated terrains keep their setups). Fields named in
    ``fixed`` (those the user set) are kept.

    Example:
      >>> import numpy as np
      >>> from jaxpath.terrain import Terrain
      >>> t = Terrain.from_array(np.zeros((400, 400)), spacing=75.0)
      >>> fit_to_mission(SAFE_COST.replace(d_min=30.0, d_max=300.0), t, (0, 0, 100),
      ...                (20000, 20000, 100)).samples
      378
    """
    length = math.dist(source, destination)
    cell = float(min(np.asarray(terrain.spacing, np.float64)))
    fit = {
        "samples": min(max(cs.samples, math.ceil(length / (FIT_CELLS_PER_SAMPLE * cell))),
                       max(cs.samples, FIT_MAX_SAMPLES)),
        "max_points": min(max(cs.max_points, math.ceil(length / (FIT_CELLS_PER_POINT * cell))),
                          max(cs.max_points, FIT_MAX_POINTS)),
        "margin": FIT_MARGIN_SHARE * (cs.d_max - cs.d_min) if cs.margin > 0 else 0.0,
    }
    out = cs.replace(**{k: v for k, v in fit.items() if k not in fixed})
    if "max_points" in fixed:
        return out
    a, b = np.asarray(source, np.float64), np.asarray(destination, np.float64)
    n = out.max_points
    while n < FIT_MAX_POINTS:  # more points where n cannot follow the ground
        xy = a[:2] + np.linspace(0.0, 1.0, n)[:, None] * (b[:2] - a[:2])
        _, worst = band_heights(terrain, xy, a[2], b[2], out.d_min + out.margin,
                                out.d_max - out.margin, neighbourhood=out.neighbourhood)
        if worst == 0.0:
            break
        n = min(FIT_MAX_POINTS, math.ceil(FIT_POINTS_GROWTH * n))
    out = out.replace(max_points=n)
    if "samples" not in fixed:  # a few samples a span, or the GA flies between them
        out = out.replace(samples=min(max(out.samples, FIT_SAMPLES_PER_POINT * n),
                                      max(cs.samples, FIT_MAX_SAMPLES)))
    return out


def terrain_following(terrain, source, destination, cs: CostSettings,
                      points: int | None = None, *, zones: Sequence = (),
                      side: float = 1.0, buffer: float | None = None,
                      ground: int | None = None) -> np.ndarray:
    """A path to seed the GA with: ``(points, 3)`` control points from ``source`` to
    ``destination`` whose curve keeps out of ``zones`` and, where the terrain allows it,
    inside the band narrowed by the margin.

    The route in plan (:func:`detour_route`): the straight line, bent around each zone
    (:mod:`jaxpath.zones`; a prism by its circumscribed circle about its vertices' mean) on
    an arc of a circle ``buffer + cell`` wider than it, to the left of the line for
    ``side > 0``, to the right for ``side < 0``, on the side the line already passes for
    ``side == 0``; seed one path each way. With ``ground = i``, the route is instead the
    ground's i-th way (:func:`ground_routes`; 0: the shortest), round the zones' circles
    (the straight line or detour where it has no such way). The control points lie
    evenly along it, and the arcs (or circles) are widened until the clamped spline
    (which cuts the corners) keeps ``buffer + cell / 2`` from every zone. The heights
    (:func:`band_heights`): least squares to the band's middle on a dense curve,
    reweighted until the curve's height above the ground, and its distance to the grid
    points the clearance term's f21 sees, lie inside ``[d_min + margin, d_max - margin]``
    (where one control point per ``points`` cannot follow the ground, the least-violating
    fit).

    ``points``: default three quarters of ``cs.max_points`` (room for the GA's insertions),
    at least ``cs.min_points``. ``buffer``: how far out of the zones (metres; default
    ``cs.margin``, the command line's ``--zone-buffer``). Pass the paths as
    ``jaxpath.run(..., initial_paths=[...])``.

    Example:
      >>> from jaxpath.terrain import Terrain
      >>> t = Terrain.from_array(np.zeros((40, 40)))
      >>> p = terrain_following(t, (2, 2, 15), (37, 37, 15), SAFE_COST)
      >>> p.shape, round(float(p[6, 2]), 1)  # the band narrowed by the margin: 7.5..27.5
      ((12, 3), 17.5)
    """
    n = points if points is not None else max(cs.min_points, (3 * cs.max_points) // 4)
    if not cs.min_points <= n <= cs.max_points:
        raise ValueError(f"points={n} must lie in [min_points={cs.min_points}, "
                         f"max_points={cs.max_points}]")
    buffer = float(cs.margin if buffer is None else buffer)
    if not (math.isfinite(buffer) and buffer >= 0):
        raise ValueError(f"buffer={buffer!r} must be a finite number >= 0")
    a, b = np.asarray(source, np.float64), np.asarray(destination, np.float64)
    discs = _discs(zones)
    tries = [n] if points is not None else sorted({n, *np.linspace(
        n, cs.max_points, SEED_COUNT_TRIES).round().astype(int).tolist()})
    best, worst = None, np.inf
    for k in tries:  # more points where k cannot follow the ground
        xy = _plan_points(terrain, a[:2], b[:2], discs, k, buffer, side, ground)
        z, out = band_heights(terrain, xy, a[2], b[2], cs.d_min + cs.margin,
                              cs.d_max - cs.margin, neighbourhood=cs.neighbourhood)
        if out < worst:
            best, worst = (xy, z), out
        if out == 0.0:
            break
    xy, z = best
    path = np.column_stack([xy, z])
    path[0], path[-1] = a, b
    return path


#: :func:`seed_paths` drops a detour more than this many times as long as the shortest.
SEED_DETOUR_SLACK = 1.1


def seed_paths(terrain, source, destination, cs: CostSettings, *, zones: Sequence = (),
               buffer: float | None = None) -> list[np.ndarray]:
    """The paths the command line seeds the GA with (``jaxpath.run(..., initial_paths=)``),
    each a :func:`terrain_following` path: along the straight line, or with zones the
    detours to the left, to the right and on the nearer side of each (``side`` +1, -1, 0)
    without those more than :data:`SEED_DETOUR_SLACK` times as long as the shortest (a seed
    on the far side of the zones draws runs to a long way round); then the ground's two
    shortest ways apart (``ground`` 0 and 1, :func:`ground_routes`; with zones, round
    them), each where its seed's control polygon is no longer than the shortest of those.

    With islands (``GASettings.islands``), path ``i`` starts island ``i mod islands``: the
    islands start on different ways and each run keeps the best. The line and the ground's
    ways differ where a valley or a ridge lies across the line: on the paper's hill
    terrain seed 2 the line dips into a valley whose rim the shortest path follows (16 runs
    of 2 islands: +1.10% over the reference with the line's seed alone, +0.04% with the
    ground's ways; ``docs/design.md``, "Which way round").

    Example:
      >>> from jaxpath.terrain import Terrain
      >>> from jaxpath.zones import Cylinder
      >>> t = Terrain.from_array(np.zeros((40, 40)))
      >>> len(seed_paths(t, (2, 20, 15), (37, 20, 15), SAFE_COST,
      ...                zones=[Cylinder((19.5, 20.0), 4.0)]))  # 3 detours, 2 ground ways
      5
    """
    sides = (1.0, -1.0, 0.0) if zones else (1.0,)
    paths = [terrain_following(terrain, source, destination, cs, zones=zones, side=side,
                               buffer=buffer) for side in sides]
    lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths])
    paths = [p for p, n in zip(paths, lengths, strict=True)
             if n <= SEED_DETOUR_SLACK * lengths.min()]
    a, b = (np.asarray(v, np.float64)[:2] for v in (source, destination))
    cell = float(np.min(np.asarray(terrain.spacing, np.float64)))
    wide = _discs(zones) + (0.0, 0.0, float(cs.margin if buffer is None else buffer) + cell)
    ways = len(ground_routes(terrain, a, b, wide, SEED_GROUND_WAYS))  # the zones may close all
    ground = [terrain_following(terrain, source, destination, cs, zones=zones, buffer=buffer,
                                ground=i) for i in range(ways)]
    # A ground way is another way only where it is no longer: on a coarse DEM whose band
    # flies over the hills (topobathy, cells of 2.4 km) the line's seed is the shorter, and
    # an island started on the ground's way instead certified 11 of 16 runs, against 15.
    ground = [p for p in ground  # (and not a detour again, where no way was found)
              if np.linalg.norm(np.diff(p, axis=0), axis=1).sum() <= lengths.min()
              and not any(q.shape == p.shape and np.array_equal(q, p) for q in paths)]
    return paths + ground


#: :func:`seed_paths` seeds this many of the ground's ways (:func:`ground_routes`).
SEED_GROUND_WAYS = 2


#: The seed's dense curve: samples per control point (:func:`terrain_following`), the
#: tries at widening its arcs, and the reweighting rounds of :func:`band_heights`.
SEED_SAMPLES_PER_POINT = 40
SEED_WIDEN_TRIES = 8
SEED_FIT_ROUNDS = 60
SEED_COUNT_TRIES = 4


def _plan_points(terrain, a: np.ndarray, b: np.ndarray, discs: np.ndarray, n: int,
                 buffer: float, side: float, ground: int | None = None) -> np.ndarray:
    """``(n, 2)`` control points evenly along :func:`detour_route` (or the ground's
    ``ground``-th way, :func:`ground_routes`), its arcs (circles) widened until the
    clamped spline keeps ``buffer + cell / 2`` from every disc (see
    :func:`terrain_following`)."""
    cell = float(np.min(np.asarray(terrain.spacing, np.float64)))
    need = discs[:, 2] + buffer + 0.5 * cell  # how far the curve keeps from each centre
    basis = spline.basis_matrix(n, SEED_SAMPLES_PER_POINT * n)
    grow = np.full(len(discs), buffer + cell)
    # The ground's search keeps its circles off the endpoints (else the way's first step,
    # from an endpoint to the nearest point outside them, would cross the zone).
    room = np.minimum(*(np.hypot(*(p - discs[:, :2]).T) for p in (a, b))) - discs[:, 2]
    best, worst = None, np.inf
    for _ in range(SEED_WIDEN_TRIES):
        wide = np.column_stack([discs[:, :2], discs[:, 2] + grow])
        ways = [] if ground is None else ground_routes(
            terrain, a, b, np.column_stack([wide[:, :2], discs[:, 2] + np.minimum(
                grow, 0.9 * np.maximum(room, 0.0))]), ground + 1)
        # The straight line or detour where the wider circles leave no such way.
        route = ways[ground] if len(ways) > (ground or 0) else detour_route(a, b, wide,
                                                                          side=side)
        xy = _along(route, n)
        x0, x1, y0, y1 = terrain.extent  # a detour by the edge stays over the terrain
        xy = np.clip(xy, (x0, y0), (x1, y1))
        xy[0], xy[-1] = a, b
        if not len(discs):
            return xy
        c = basis @ xy
        gap = np.hypot(c[:, None, 0] - discs[:, 0], c[:, None, 1] - discs[:, 1]).min(axis=0)
        short = need - gap
        if short.max() < worst:  # where no try keeps out, the one that comes least near
            best, worst = xy, short.max()
        if (short <= 0).all():
            break
        grow += np.maximum(short, 0.0) * 1.5 + (short > 0) * 0.1 * cell
    return best


def _discs(zones: Sequence) -> np.ndarray:
    """``(Z, 3)`` ``(x, y, radius)``: each zone's circle in plan (a prism's circumscribed
    circle about its vertices' mean)."""
    out = []
    for z in zones:
        if hasattr(z, "radius"):
            out.append((*map(float, z.centre), float(z.radius)))
        else:
            v = np.asarray(z.vertices, np.float64)
            c = v.mean(axis=0)
            out.append((float(c[0]), float(c[1]), float(np.linalg.norm(v - c, axis=1).max())))
    return np.asarray(out, np.float64).reshape(-1, 3)


def detour_route(a, b, discs, *, side: float = 1.0, samples: int = 2048) -> np.ndarray:
    """``(samples, 2)`` a plan route from ``a`` to ``b`` (``(2,)``) around the discs
    ``(Z, 3)`` ``(x, y, radius)``: the straight line with every stretch inside a disc moved
    onto its circle, on an arc to the left of the line (``side > 0``), to the right
    (``side < 0``) or on the side the line passes the centre (``side == 0``). Overlapping
    discs are passed in turn (three rounds); the result is then not always outside all.

    Example:
      >>> r = detour_route((0, 0), (10, 0), np.array([[5.0, 0.0, 2.5]]), samples=11)
      >>> r[5].round(6).tolist(), r[1].tolist()
      ([5.0, 2.5], [1.0, 0.0])
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    discs = np.asarray(discs, np.float64).reshape(-1, 3)
    s = np.linspace(0.0, 1.0, samples)[:, None]
    p = a + s * (b - a)
    along = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
    left = np.array([-along[1], along[0]])
    for _ in range(3 if len(discs) > 1 else 1):
        for cx, cy, r in discs:
            q = p - (cx, cy)
            # Strictly inside: a point an earlier round put on this circle (within rounding)
            # is not a run of its own, whose arc could go round the other way.
            inside = np.hypot(q[:, 0], q[:, 1]) < r * (1.0 - 1e-9)
            inside[0] = inside[-1] = False  # the endpoints stay
            edges = np.flatnonzero(np.diff(inside.astype(np.int8)))
            for i, j in zip(edges[::2] + 1, edges[1::2] + 1, strict=True):  # runs [i, j)
                # The arc from the last point before the run to the first after it.
                t0 = math.atan2(q[i - 1, 1], q[i - 1, 0])
                t1 = math.atan2(q[j, 1], q[j, 0])
                ccw = (t1 - t0) % (2 * math.pi)  # counter-clockwise sweep, [0, 2 pi)
                if side == 0:  # the side the run passes the centre
                    mid = q[i:j].mean(axis=0)
                    way = 1.0 if float(mid @ left) >= 0 else -1.0
                else:
                    way = 1.0 if side > 0 else -1.0
                # The sweep (counter-clockwise or clockwise) whose middle is on that side.
                for sweep in (ccw, ccw - 2 * math.pi):
                    tm = t0 + 0.5 * sweep
                    if (math.cos(tm) * left[0] + math.sin(tm) * left[1]) * way >= 0:
                        break
                ang = t0 + sweep * (np.arange(i, j) - (i - 1)) / (j - (i - 1))
                p[i:j] = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
    return p


#: :func:`ground_routes` searches at most this many grid points (every k-th of the
#: mission's window on a larger grid): about 0.5 s on one core.
GEODESIC_MAX_NODES = 250_000
#: ... in a window this share of the endpoints' distance wider than their box, each side.
GEODESIC_PAD = 0.25
#: ... each way after the first through a point at least this share of the endpoints'
#: distance from the earlier ways.
GEODESIC_APART = 0.2
#: The moves between grid points: 16 directions (the knight's moves too), so that a way
#: at any angle is at most 2.7% longer on a grid of square cells than off it.
_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2))


def ground_routes(terrain, a, b, discs=None, ways: int = 1) -> list[np.ndarray]:
    """Up to ``ways`` routes ``(K, 2)`` from ``a`` to ``b`` (``(2,)``, plan) over the ground:
    the shortest, then each the shortest through a point at least :data:`GEODESIC_APART`
    of the endpoints' distance from the earlier ones (another way round a hill); none
    where the discs ``(Z, 3)`` ``(x, y, radius)`` close every way in the window.

    A Dijkstra search on the grid points outside the discs, 16 moves each (a move's length
    is its length over the ground through the bilinear height at its middle, so that it
    cannot hop a one-cell ridge), in the endpoints' box widened by :data:`GEODESIC_PAD` of
    their distance (a way outside it is not found), on at most :data:`GEODESIC_MAX_NODES`
    points: on a larger window every k-th point, whose heights alone count (a ridge
    narrower than k cells can be missed). A route starts and ends at ``a`` and ``b``,
    through the grid points nearest them outside the discs. A heuristic for the seeds: the
    band's shortest way can fly over what the ground's climbs.

    Example:
      >>> from jaxpath.terrain import Terrain
      >>> ridge = np.zeros((21, 21)); ridge[:, 10] = 50.0; ridge[7:9, 10] = 0.0  # a gap
      >>> first, second = ground_routes(Terrain.from_array(ridge), (2, 10), (18, 10), ways=2)
      >>> first[np.argmin(abs(first[:, 0] - 10))].tolist()  # through the gap
      [10.0, 8.0]
    """
    from scipy.ndimage import distance_transform_edt  # scipy: a dependency of jax's
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    h = np.asarray(terrain.heights, np.float64)
    (ox, oy), (dx, dy) = (np.asarray(v, np.float64) for v in (terrain.origin, terrain.spacing))
    pad = GEODESIC_PAD * float(np.linalg.norm(b - a))
    lo, hi = np.minimum(a, b) - pad, np.maximum(a, b) + pad
    i0, i1 = (int(np.clip(np.floor((lo[0] - ox) / dx), 0, h.shape[1] - 1)),
              int(np.clip(np.ceil((hi[0] - ox) / dx), 0, h.shape[1] - 1)))
    j0, j1 = (int(np.clip(np.floor((lo[1] - oy) / dy), 0, h.shape[0] - 1)),
              int(np.clip(np.ceil((hi[1] - oy) / dy), 0, h.shape[0] - 1)))
    k = max(1, math.ceil(math.sqrt((i1 - i0 + 1) * (j1 - j0 + 1) / GEODESIC_MAX_NODES)))
    ix, iy = np.arange(i0, i1 + 1, k), np.arange(j0, j1 + 1, k)
    g = h[np.ix_(iy, ix)]
    x, y = np.meshgrid(ox + ix * dx, oy + iy * dy)
    apart = GEODESIC_APART * float(np.linalg.norm(b - a))
    discs = np.asarray([] if discs is None else discs, np.float64).reshape(-1, 3)
    free = np.ones(g.shape, bool)
    for cx, cy, r in discs:
        free &= np.hypot(x - cx, y - cy) > r
    ny, nx = g.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, w = [], [], []
    for mx, my in _MOVES:
        y0, y1 = max(0, -my), ny - max(0, my)
        x0, x1 = max(0, -mx), nx - max(0, mx)

        def at(u: int, v: int, y0=y0, y1=y1, x0=x0, x1=x1) -> np.ndarray:
            return g[y0 + v:y1 + v, x0 + u:x1 + u]

        ok = free[y0:y1, x0:x1] & free[y0 + my:y1 + my, x0 + mx:x1 + mx]
        ex, ey = mx * k * dx, my * k * dy
        for cx, cy, r in discs:  # and no move cuts through a disc between its ends
            qx, qy = cx - x[y0:y1, x0:x1], cy - y[y0:y1, x0:x1]
            t = np.clip((qx * ex + qy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            ok &= np.hypot(qx - t * ex, qy - t * ey) > r
        # A move climbs to the bilinear ground's height at its middle and down again: a
        # two-cell move's middle lies between two grid points, a diagonal's at its cell's
        # centre (so that no move hops a one-cell ridge).
        if abs(mx) == abs(my):
            mid = 0.25 * (at(0, 0) + at(mx, 0) + at(0, my) + at(mx, my))
        else:
            ux, uy = (mx // 2, (mx + 1) // 2), (my // 2, (my + 1) // 2)
            mid = 0.5 * (at(ux[0], uy[0]) + at(ux[1], uy[1]))
        half = 0.5 * math.hypot(mx * k * dx, my * k * dy)
        w.append((np.hypot(half, mid - at(0, 0)) + np.hypot(half, at(mx, my) - mid))[ok])
        rows.append(idx[y0:y1, x0:x1][ok])
        cols.append(idx[y0 + my:y1 + my, x0 + mx:x1 + mx][ok])
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(idx.size, idx.size)).tocsr()

    def nearest(p: np.ndarray) -> int:
        d = np.where(free, np.hypot(x - p[0], y - p[1]), np.inf).ravel()
        return int(np.argmin(d)) if np.isfinite(d).any() else -1

    start, end = nearest(a), nearest(b)
    if start < 0:
        return []
    dist, pred = dijkstra(graph, directed=False, indices=[start, end],
                          return_predecessors=True)
    if not np.isfinite(dist[0, end]):
        return []

    def walk(v: int, tree: int) -> list[int]:  # v back to the root of the search tree
        out = [v]
        while out[-1] != (start, end)[tree]:
            out.append(int(pred[tree, out[-1]]))
        return out

    through = dist[0] + dist[1]  # the shortest way through each point
    near = np.zeros(g.shape, bool)
    found = []
    for _ in range(ways):
        far = ~near.ravel() & np.isfinite(through)
        if not far.any():
            break
        v = int(np.flatnonzero(far)[np.argmin(through[far])])
        way = np.asarray(walk(v, 0)[::-1] + walk(v, 1)[1:])
        found.append(np.vstack([a, np.column_stack([x.ravel()[way], y.ravel()[way]]), b]))
        on = np.zeros(g.shape, bool)
        on.ravel()[way] = True
        near |= distance_transform_edt(~on, sampling=(k * dy, k * dx)) < apart
    return found


def _along(route: np.ndarray, n: int) -> np.ndarray:
    """``(n, 2)`` points evenly spaced by arc length along the polyline ``route``."""
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))])
    t = np.linspace(0.0, d[-1], n)
    return np.column_stack([np.interp(t, d, route[:, 0]), np.interp(t, d, route[:, 1])])


def _floor(terrain, x: np.ndarray, y: np.ndarray, lo: float, r: int) -> np.ndarray:
    """The lowest height at ``(x, y)`` keeping ``lo`` above the ground and ``lo`` from every
    grid point within ``r + 1`` cells (a superset of those the clearance term's f21 sees)."""
    h = np.asarray(terrain.heights, np.float64)
    ny, nx = h.shape
    (ox, oy), (dx, dy) = (np.asarray(v, np.float64) for v in (terrain.origin, terrain.spacing))
    fx, fy = (x - ox) / dx, (y - oy) / dy
    out = terrain.height(x, y) + lo
    base_x, base_y = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    for j in range(-r, r + 2):
        jy = np.clip(base_y + j, 0, ny - 1)
        for i in range(-r, r + 2):
            jx = np.clip(base_x + i, 0, nx - 1)
            flat2 = (x - (ox + jx * dx)) ** 2 + (y - (oy + jy * dy)) ** 2
            # A grid point more than lo away in plan is lo away at any height.
            out = np.where(flat2 < lo * lo, np.maximum(
                out, h[jy, jx] + np.sqrt(np.maximum(lo * lo - flat2, 0.0))), out)
    return out


def band_heights(terrain, xy, z_first: float, z_last: float, lo: float, hi: float, *,
                 neighbourhood: int = 1, rounds: int | None = None
                 ) -> tuple[np.ndarray, float]:
    """``(heights (n,), worst)``: control-point heights for the plan positions ``xy``
    ``(n, 2)`` (the first and the last heights given) whose clamped cubic B-spline flies
    between ``lo`` and ``hi`` above the ground, and ``lo`` from the grid points within
    ``neighbourhood + 1`` cells.

    Weighted least squares to the middle of that range on a dense curve (40 samples a
    control point); samples outside it get 4x the weight and a target moved a quarter of
    the range inside, for ``rounds`` (default :data:`SEED_FIT_ROUNDS`) rounds or until none
    is outside. Where no heights fit (ground steeper than the points can follow), the last
    fit, the least violating found, is returned; ``worst`` is its largest excess outside
    the range on the dense curve, metres (0 where it fits).
    """
    xy = np.asarray(xy, np.float64)
    n = len(xy)
    basis = spline.basis_matrix(n, SEED_SAMPLES_PER_POINT * n)
    c = basis @ xy
    low = _floor(terrain, c[:, 0], c[:, 1], lo, neighbourhood)
    high = terrain.height(c[:, 0], c[:, 1]) + hi
    target = 0.5 * (low + high)
    inner = basis[:, 1:-1]
    fixed = basis[:, 0] * z_first + basis[:, -1] * z_last
    w = np.ones(len(c))
    best, worst = None, np.inf
    for _ in range(SEED_FIT_ROUNDS if rounds is None else rounds):
        sw = np.sqrt(w)
        z_in, *_ = np.linalg.lstsq(inner * sw[:, None], (target - fixed) * sw, rcond=None)
        z = inner @ z_in + fixed
        out = np.maximum(low - z, 0.0) + np.maximum(z - high, 0.0)
        # The endpoints' own neighbourhood may lie outside; only the interior counts.
        if out.max() < worst:
            best, worst = z_in, float(out.max())
        if worst == 0.0:
            break
        quarter = 0.25 * np.maximum(high - low, 0.0)
        bad_lo, bad_hi = z < low, z > high
        target = np.where(bad_lo, np.maximum(target, low + quarter), target)
        target = np.where(bad_hi, np.minimum(target, high - quarter), target)
        w = np.where(bad_lo | bad_hi, 4.0 * w, w)
    return np.concatenate([[z_first], best, [z_last]]), worst


def _grid_point(terrain, ij) -> tuple[float, float]:
    ox, oy = (float(v) for v in terrain.origin)
    dx, dy = (float(v) for v in terrain.spacing)
    return ox + float(ij[0]) * dx, oy + float(ij[1]) * dy


def default_setup(
    terrain: str = "hill",
    *,
    size: int | None = None,
    seed: int | None = None,
    height_range: float | None = None,
    spacing: float | None = None,
    height_scale: float = 1.0,
    altitude: float | None = None,
) -> PlanSetup:
    """The default planning problem: a generated terrain (``"hill"``, the paper's terrain 2;
    ``"midpoint"``, terrain 1; :data:`PAPER_SETUPS`) or a terrain file
    (:func:`jaxpath.terrain.read`), with default endpoints.

    A generated terrain is the setup's (128 x 128) unless ``size``, ``seed``,
    ``height_range`` or ``spacing`` change it; hill radii scale with ``size / 128``, so the
    landscape keeps its shape. At the setup's size the endpoints are the setup's; otherwise,
    and on files, they lie 2 cells in from the south-west and north-east corners (the
    corners of a grid under 6 cells a side). They fly ``altitude`` above the ground
    (default: the setup's, 15). The setup's band, angle, samples, control points and
    ``n_init`` are its overrides (:attr:`PlanSetup.cost`, :attr:`PlanSetup.ga`); a file has
    none.

    Raises:
      ValueError: ``size``, ``seed`` or ``height_range`` given for a terrain file.
    """
    if terrain in _GENERATORS:
        setup = paper_setup(terrain)
        kw = dict(setup.generator_kwargs)
        base_size = int(kw.pop("size", 128))
        step = float(kw.get("spacing", 1.0))
        n = base_size if size is None else int(size)
        kw["seed"] = int(setup.seed) if seed is None else seed
        if height_range is not None:
            kw["height_range"] = height_range
        if spacing is not None:
            kw["spacing"] = spacing
        if terrain == "hill" and n != base_size:
            for r in ("min_radius", "max_radius"):
                if r in kw:
                    kw[r] = float(kw[r]) * n / base_size
        t = _GENERATORS[terrain](size=n, **kw)
        desc = f"{terrain} {n}x{n} (" + ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in kw.items())
        desc += f") [{setup.name}, jaxpath.presets.PAPER_SETUPS]"
        title = f"{terrain} {n}x{n}, terrain seed {kw['seed']}"
        if n == base_size:
            src_ij = tuple(float(v) / step for v in setup.source_xy)
            dst_ij = tuple(float(v) / step for v in setup.destination_xy)
        else:
            src_ij, dst_ij = (2, 2), (n - 3, n - 3)
        alt = float(setup.endpoint_altitude) if altitude is None else float(altitude)
        cost, ga = setup.cost_overrides(), setup.ga_changes()
        georef = None
    else:
        if size is not None or seed is not None or height_range is not None:
            raise ValueError("size, seed and height_range apply to generated terrains "
                             f"({', '.join(_GENERATORS)}), not to the file {terrain}")
        t, georef = _terrain.read(terrain, spacing=spacing, height_scale=height_scale)
        ny, nx = t.shape
        if nx < 6 or ny < 6:
            src_ij, dst_ij = (0, 0), (nx - 1, ny - 1)
        else:
            src_ij, dst_ij = (2, 2), (nx - 3, ny - 3)
        desc = f"{terrain} ({nx} x {ny} cells)"
        title = Path(terrain).name
        alt = 15.0 if altitude is None else float(altitude)
        cost, ga = {}, {}
    src = _grid_point(t, src_ij)
    dst = _grid_point(t, dst_ij)
    return PlanSetup(
        terrain=t,
        source=(*src, float(t.height(*src)) + alt),
        destination=(*dst, float(t.height(*dst)) + alt),
        cost=cost, ga=ga, description=desc,
        altitude=alt, title=title, georef=georef,
    )
