"""Figures of terrains, paths and GA runs (matplotlib, headless-safe).

Every function draws on an ``ax`` (or ``fig``) you pass, or on a new
:class:`matplotlib.figure.Figure` that is *not* registered with ``pyplot`` (so nothing here
needs a display, a GUI backend or ``plt.show``), and returns the Figure.
:func:`save_figure` writes a PNG atomically and closes the figure.

- :func:`plot_path_3d`: shaded terrain surface with one or more B-spline paths (paper
  figs. 9-10).
- :func:`plot_plan_profile`: plan view and altitude profile with the ``d_min .. d_max`` band.
- :func:`plot_convergence`: best and mean cost per generation (figs. 3-4).
- :func:`plot_best_length`: the best path's raw length per generation.
- :func:`plot_penalties`: the best path's raw f1, f2, f3 per generation (fig. 5).
- :func:`plot_feasibility`: individuals satisfying each hard constraint (fig. 6).

Histories are :class:`jaxpath.ga.Records` with ``(B, G, ...)`` leaves (``Result.history``)
or ``(G, ...)`` leaves (a single run).
"""

from __future__ import annotations

import math
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LightSource, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import offset_copy

from jaxpath import spline
from jaxpath.costs import PAPER_TERMS, CostSettings
from jaxpath.ga import GASettings, Records
from jaxpath.io import write_atomic
from jaxpath.terrain import Terrain

__all__ = [
    "plot_best_length",
    "plot_convergence",
    "plot_feasibility",
    "plot_path_3d",
    "plot_penalties",
    "plot_plan_profile",
    "save_figure",
]

TERRAIN_CMAP = "terrain"
MAX_SURFACE_SIDE = 128
PATH_SAMPLES = 400
PROFILE_MAX_SAMPLES = 20_000
"""Most points of the profile's curve (they are half a grid cell apart up to this many)."""
_PATH_COLOURS = ("#d62728", "#1f77b4", "#9467bd", "#ff7f0e", "#17becf", "#e377c2", "#8c564b")
_SOURCE_STYLE = dict(marker="^", color="#2ca02c", markeredgecolor="k", markersize=9, ls="none")
_DEST_STYLE = dict(marker="*", color="#ffd700", markeredgecolor="k", markersize=13, ls="none")
_STATION_STYLE = dict(marker="^", markersize=9, markerfacecolor="#1f1fbf",
                      markeredgecolor="white", ls="none")
_MAST_COLOUR = "0.1"  # dark: the 3-D surface's low ground is blue


# ------------------------------------------------------------------------------ helpers


def _new_figure(figsize: tuple[float, float]) -> Figure:
    """A Figure detached from pyplot (no GUI backend, no global registry)."""
    return Figure(figsize=figsize, layout="constrained")


def _axes(ax: Axes | None, figsize=(6.4, 4.2), **subplot_kw) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.get_figure(), ax
    fig = _new_figure(figsize)
    return fig, fig.add_subplot(**subplot_kw)


def _grid(terrain: Terrain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x (nx,), y (ny,), heights (ny, nx))`` on the host, float64."""
    h = np.asarray(terrain.heights, np.float64)
    if h.ndim != 2:
        raise ValueError(f"plot one terrain at a time; got heights of shape {h.shape}")
    ox, oy = (float(v) for v in np.asarray(terrain.origin))
    dx, dy = (float(v) for v in np.asarray(terrain.spacing))
    ny, nx = h.shape
    return ox + dx * np.arange(nx), oy + dy * np.arange(ny), h


def _as_path(path, name: str = "path") -> np.ndarray:
    p = np.asarray(path, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must be control points of shape (n, 3), got {p.shape}")
    if p.shape[0] < spline.DEGREE + 1:
        raise ValueError(f"{name} needs at least 4 control points, got {p.shape[0]}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} has non-finite control points")
    return p


def _count_label(ctrl: np.ndarray) -> str:
    """``"n control points"``, with the number of distinct ones when some coincide (the GA's
    variable-length crossover can repeat a control point)."""
    n = ctrl.shape[0]
    distinct = np.unique(ctrl, axis=0).shape[0]
    return f"{n} control points" + (f", {distinct} distinct" if distinct < n else "")


def _dense_curve(ctrl: np.ndarray, samples: int = PATH_SAMPLES) -> np.ndarray:
    """The clamped cubic B-spline of ``ctrl`` at ``samples`` evenly spaced parameters."""
    return spline.basis_matrix(ctrl.shape[0], samples) @ ctrl


def _curve_at(ctrl: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The clamped cubic B-spline of ``ctrl`` at the parameters ``u`` ``(M,)``: ``(M, 3)``."""
    return spline.basis_at(ctrl.shape[0], u) @ ctrl


def _by_arc_length(ctrl: np.ndarray, step: float,
                   cap: int = PROFILE_MAX_SAMPLES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The curve of ``ctrl`` at points evenly spaced by 3-D arc length, at most ``step``
    apart (at least :data:`PATH_SAMPLES` points, at most ``cap``, where the spacing grows).

    Evenly spaced parameters would not do: where control points stack up the curve's speed
    varies a lot, and two of 400 samples can lie hundreds of metres apart. The curve is
    sampled finely enough in ``u`` for its chords to measure the arc length (about four
    per ``step``), then at the parameters of the evenly spaced lengths.

    Returns:
      ``(points (M, 3), s (M,), (u_fine, s_fine))``: the points, their arc lengths, and the
      fine samples' parameters and arc lengths (``np.interp(u, u_fine, s_fine)`` is the arc
      length at any parameter ``u``).
    """
    u0 = np.linspace(0.0, 1.0, 4097)
    seg = np.linalg.norm(np.diff(_curve_at(ctrl, u0), axis=0), axis=1)
    fine = max(float(step), float(seg.sum()) / cap) / 4.0
    m = np.maximum(np.ceil(seg / fine), 1).astype(np.int64) if fine > 0 else np.ones(
        len(seg), np.int64)
    start = np.repeat(np.cumsum(m) - m, m)
    frac = (np.arange(int(m.sum())) - start) / np.repeat(m, m)
    i = np.repeat(np.arange(len(seg)), m)
    u1 = np.r_[u0[i] + frac * (u0[i + 1] - u0[i]), 1.0]
    s1 = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(_curve_at(ctrl, u1), axis=0), axis=1))]
    length = float(s1[-1])
    n = int(np.clip(math.ceil(length / step) + 1 if step > 0 else cap, PATH_SAMPLES, cap))
    s = np.linspace(0.0, length, n)
    return _curve_at(ctrl, np.interp(s, s1, u1)), s, np.stack([u1, s1])


def _stretches(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one sample at each end of every run, so that a run of one sample
    still draws as a line (to its neighbours)."""
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    return grown


def _hillshade(h: np.ndarray, spacing: float = 1.0) -> np.ndarray:
    """RGB(A) of ``h`` coloured by the terrain colormap and lit from the north-west."""
    ls = LightSource(azdeg=315, altdeg=45)
    cmap = matplotlib.colormaps[TERRAIN_CMAP]
    lo, hi = float(h.min()), float(h.max())
    norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    return ls.shade(h, cmap=cmap, norm=norm, blend_mode="soft", dx=spacing, dy=spacing)


def _history(history: Records) -> dict[str, np.ndarray]:
    """Records leaves as host arrays with a leading run axis ``(B, G, ...)``."""
    if not isinstance(history, Records):
        raise TypeError(f"history must be a jaxpath.ga.Records, got {type(history).__name__}")
    out = {}
    single = np.ndim(history.best_cost) == 1
    for name in ("best_cost", "mean_cost", "best_terms", "satisfied", "feasible",
                 "best_count"):
        a = np.asarray(getattr(history, name), np.float64)
        out[name] = a[None] if single else a
    if out["best_cost"].ndim != 2 or out["best_cost"].shape[1] == 0:
        raise ValueError(
            f"history.best_cost must be (G,) or (B, G) with G >= 1, got "
            f"{np.shape(history.best_cost)}"
        )
    return out


def _pick_run(a: np.ndarray, run: int | None) -> np.ndarray:
    if run is None:
        return a
    if not -a.shape[0] <= run < a.shape[0]:
        raise IndexError(f"run={run} out of range for {a.shape[0]} runs")
    return a[run : run + 1] if run >= 0 else a[run:][:1]


def _band(ax: Axes, g: np.ndarray, runs: np.ndarray, colour, label: str, lw=1.6, ls="-"):
    """Median over runs (a line) with the 10-90 percentile band; one run: just the line.

    The legend's title says which (:func:`_legend_title`)."""
    if runs.shape[0] == 1:
        ax.plot(g, runs[0], color=colour, lw=lw, ls=ls, label=label)
        return
    med = np.median(runs, axis=0)
    lo, hi = np.percentile(runs, [10, 90], axis=0)
    ax.plot(g, med, color=colour, lw=lw, ls=ls, label=label)
    ax.fill_between(g, lo, hi, color=colour, alpha=0.2, lw=0)


def _final(runs: np.ndarray) -> str:
    """The last generation's (median) value, for a legend label (lines at 0 or at the
    population size hide each other)."""
    return f"{float(np.median(runs[:, -1])):g} at the end"


def _legend_title(runs: int, run: int | None) -> str:
    if run is not None:
        return f"run {run}"
    return "one run" if runs == 1 else f"median of {runs} runs, 10-90 % band"


# ------------------------------------------------------------------------------ 3-D paths


def out_of_band(terrain: Terrain, curve: np.ndarray, d_min: float, d_max: float) -> np.ndarray:
    """``(M,)`` bool: the points of ``curve`` ``(M, 3)`` whose height above the (bilinear)
    ground lies outside ``[d_min, d_max]``."""
    clearance = curve[:, 2] - np.asarray(terrain.height(curve[:, 0], curve[:, 1]))
    return (clearance < d_min) | (clearance > d_max)


def _unit(label: str, units: str) -> str:
    """``"x (east"`` -> ``"x (east, m)"`` or ``"x (east)"``."""
    return f"{label}, {units})" if units else f"{label})"


def _window(gx: np.ndarray, gy: np.ndarray, pts: np.ndarray) -> tuple[slice, slice]:
    """Column and row slices of the grid around ``pts`` ``(M, >= 2)``: their bounding box
    grown by a fifth, at least 4 cells."""
    def keep(g, lo, hi):
        pad = max(0.2 * (hi - lo), 4 * (g[1] - g[0] if g.size > 1 else 1.0))
        i = np.flatnonzero((g >= lo - pad) & (g <= hi + pad))
        return slice(max(i[0] - 1, 0), min(i[-1] + 2, g.size)) if i.size else slice(None)

    return (keep(gx, pts[:, 0].min(), pts[:, 0].max()),
            keep(gy, pts[:, 1].min(), pts[:, 1].max()))


def _crop(gx: np.ndarray, gy: np.ndarray, h: np.ndarray, pts: np.ndarray):
    """The grid around ``pts`` (:func:`_window`)."""
    sx, sy = _window(gx, gy, pts)
    return gx[sx], gy[sy], h[sy, sx]


def _zone_ring(zone, points: int = 64) -> np.ndarray:
    """``(m, 2)`` a zone's outline in x, y: a cylinder's circle, a prism's polygon."""
    if hasattr(zone, "radius"):
        a = np.linspace(0.0, 2.0 * np.pi, points, endpoint=False)
        return np.asarray(zone.centre) + zone.radius * np.column_stack([np.cos(a), np.sin(a)])
    return np.asarray(zone.vertices, np.float64)


_ZONE_FACE, _ZONE_EDGE = (0.85, 0.1, 0.1, 0.18), "#b00000"


def _zone_patch(zones: Sequence) -> list:
    """The zones' legend handle (none without zones)."""
    from matplotlib.patches import Patch

    if not zones:
        return []
    return [Patch(facecolor=_ZONE_FACE, edgecolor=_ZONE_EDGE, hatch="//",
                  label=f"no-fly zone{'s' if len(zones) > 1 else ''} ({len(zones)})")]


def _draw_zones_3d(ax, zones: Sequence, zmin: float, zmax: float) -> None:
    """No-fly zones in a 3-D view: translucent walls (gid ``"zone"``) from the zone's floor
    to its ceiling, clipped to ``[zmin, zmax]`` (an open end at the view's edge)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for z in zones:
        ring = _zone_ring(z)
        lo = zmin if z.floor is None else max(zmin, z.floor)
        hi = zmax if z.ceiling is None else min(zmax, z.ceiling)
        if hi <= lo:
            continue
        nxt = np.roll(ring, -1, axis=0)
        walls = [[(*a, lo), (*b, lo), (*b, hi), (*a, hi)] for a, b in zip(ring, nxt, strict=True)]
        ax.add_collection3d(Poly3DCollection(walls, facecolor=_ZONE_FACE, edgecolor="none",
                                             zorder=3, gid="zone"))
        closed = np.vstack([ring, ring[:1]])
        for zz in (lo, hi):
            ax.plot(closed[:, 0], closed[:, 1], np.full(len(closed), zz), color=_ZONE_EDGE,
                    lw=1.0, zorder=3, gid="zone outline")


def _draw_zones(ax: Axes, zones: Sequence) -> list:
    """No-fly zones on a plan view: hatched red outlines; returns a legend handle."""
    from matplotlib.patches import Circle, Polygon

    for z in zones:
        style = {"facecolor": _ZONE_FACE, "edgecolor": _ZONE_EDGE, "lw": 1.4, "hatch": "//",
                 "zorder": 3}
        if hasattr(z, "radius"):
            ax.add_patch(Circle(z.centre, z.radius, **style))
        else:
            ax.add_patch(Polygon(np.asarray(z.vertices), closed=True, **style))
    return _zone_patch(zones)


def plot_path_3d(
    terrain: Terrain,
    paths: Sequence[np.ndarray] | np.ndarray,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    labels: Sequence[str] | None = None,
    band: tuple[float, float] | None = None,
    units: str = "",
    crop: bool = False,
    stations: Sequence = (),
    zones: Sequence = (),
) -> Figure:
    """Shaded terrain surface with one or more paths in 3-D (paper figs. 9-10).

    Each path is drawn as its dense clamped cubic B-spline (400 samples, through
    :func:`jaxpath.spline.basis_matrix`) over its control polygon (thin, dashed, with
    markers), with the source (green triangle) and destination (gold star) marked. Grids
    larger than 128 per side are subsampled for the surface only.

    Args:
      terrain: a single :class:`~jaxpath.terrain.Terrain`.
      paths: control points ``(n_i, 3)`` per path (a list, or one ``(n, 3)`` array); may
        be empty to draw the terrain alone.
      ax: a 3-D axes (``projection="3d"``) to draw on; default a new figure.
      title: axes title.
      labels: one legend label per path (default "path 1", ...).
      band: ``(d_min, d_max)``: draw the stretches of each curve whose height above the
        ground lies outside this band in red (a path through a mountain is hidden by it).
      units: the length unit for the axis labels (e.g. ``"m"``; default none).
      crop: show only the terrain around the paths (their bounding box grown by a fifth of
        its size, at least 4 cells), so that a short mission on a large DEM is readable.
      stations: ground stations (:mod:`jaxpath.stations`): each drawn as its mast (gid
        ``"station mast"``), from the ground to the antenna, topped by the plan view's
        marker (gid ``"station"``) and its name, if any.
      zones: no-fly zones (:mod:`jaxpath.zones`): translucent red walls (gid ``"zone"``)
        from each zone's floor to its ceiling, within the view's heights, outlined at both
        ends (gid ``"zone outline"``).

    Returns:
      The Figure.
    """
    if isinstance(paths, np.ndarray) and paths.ndim == 2:
        paths = [paths]
    paths = [_as_path(p, f"paths[{i}]") for i, p in enumerate(paths)]
    if labels is not None and len(labels) != len(paths):
        raise ValueError(f"got {len(labels)} labels for {len(paths)} paths")
    own_figure = ax is None
    if own_figure:
        fig = _new_figure((8.0, 6.4 + 0.18 * (len(paths) + 1) // 2))
        ax = fig.add_subplot(projection="3d", computed_zorder=False)
    else:
        fig = ax.get_figure()
        if getattr(ax, "name", "") != "3d":
            raise ValueError("plot_path_3d needs a 3-D axes (add_subplot(projection='3d'))")
        ax.computed_zorder = False

    gx, gy, h = _grid(terrain)
    cell = float(np.abs(np.asarray(terrain.spacing, np.float64)).min())
    masts = np.zeros((len(stations), 4))  # x, y, ground, antenna
    if len(stations):
        masts[:, :2] = [st.position for st in stations]
        masts[:, 2] = np.asarray(terrain.height(masts[:, 0], masts[:, 1]), np.float64)
        masts[:, 3] = masts[:, 2] + [st.height for st in stations]
    if crop and paths:
        gx, gy, h = _crop(gx, gy, h, np.concatenate([_dense_curve(p)[:, :2] for p in paths]
                                                    + [masts[:, :2]]))
    step = max(1, math.ceil(max(h.shape) / MAX_SURFACE_SIDE))
    iy = np.unique(np.r_[np.arange(0, h.shape[0], step), h.shape[0] - 1])
    ix = np.unique(np.r_[np.arange(0, h.shape[1], step), h.shape[1] - 1])
    hs = h[np.ix_(iy, ix)]
    X, Y = np.meshgrid(gx[ix], gy[iy])
    rgb = _hillshade(hs, spacing=float(gx[1] - gx[0]) * step if gx.size > 1 else 1.0)
    ax.plot_surface(X, Y, hs, facecolors=rgb, rstride=1, cstride=1, linewidth=0,
                    antialiased=False, shade=False, zorder=1)

    handles = []
    for i, ctrl in enumerate(paths):
        colour = _PATH_COLOURS[i % len(_PATH_COLOURS)]
        label = labels[i] if labels is not None else f"path {i + 1}"
        c = _dense_curve(ctrl)
        (line,) = ax.plot(c[:, 0], c[:, 1], c[:, 2], color=colour, lw=2.2, zorder=5,
                          label=f"{label} ({_count_label(ctrl)})")
        ax.plot(ctrl[:, 0], ctrl[:, 1], ctrl[:, 2], color=colour, lw=0.8, ls="--",
                marker="o", ms=3.5, alpha=0.85, zorder=4)
        handles.append(line)
        if band is not None:  # at most half a cell apart: no dip over a cell is missed
            cb, _, _ = _by_arc_length(ctrl, 0.5 * cell)
            bad = np.where(_stretches(out_of_band(terrain, cb, *band)), cb[:, 2], np.nan)
            if np.isfinite(bad).any():
                (red,) = ax.plot(cb[:, 0], cb[:, 1], bad, color="red", lw=4.0, zorder=7,
                                 label=f"out of the band [{band[0]:g}, {band[1]:g}]")
                if i == 0:
                    handles.append(red)
    if paths:
        src, dst = paths[0][0], paths[0][-1]
        ax.plot([src[0]], [src[1]], [src[2]], zorder=6, **_SOURCE_STYLE)
        ax.plot([dst[0]], [dst[1]], [dst[2]], zorder=6, **_DEST_STYLE)
        handles += [
            Line2D([], [], **_SOURCE_STYLE, label="source"),
            Line2D([], [], **_DEST_STYLE, label="destination"),
            Line2D([], [], color="0.3", lw=0.8, ls="--", marker="o", ms=3.5,
                   label="control polygon"),
        ]
    for st, (x, y, ground, top) in zip(stations, masts, strict=True):
        ax.plot([x, x], [y, y], [ground, top], color=_MAST_COLOUR, lw=2.5, zorder=6,
                solid_capstyle="butt", gid="station mast")
        ax.plot([x], [y], [top], zorder=7, gid="station", **_STATION_STYLE)
        if st.name:
            ax.text(x, y, top, f"  {st.name}", fontsize=8, color=_MAST_COLOUR, zorder=8,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
    if len(stations):
        handles.append(Line2D([], [], **_STATION_STYLE,
                              label=f"ground station{'s' * (len(stations) > 1)} (antenna)"))
    handles += _zone_patch(zones)
    if handles:
        if own_figure:  # below the axes, outside the plot
            fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8,
                       frameon=False)
        else:
            ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.85)

    zmax = max([float(h.max())] + [float(p[:, 2].max()) for p in paths]
               + [float(v) for v in masts[:, 3]])
    zmin = float(h.min())
    _draw_zones_3d(ax, zones, zmin, zmax + 0.05 * (zmax - zmin + 1.0))
    ax.set_xlim(gx[0], gx[-1])
    ax.set_ylim(gy[0], gy[-1])
    ax.set_zlim(zmin, zmax + 0.05 * (zmax - zmin + 1.0))
    xr, yr = gx[-1] - gx[0], gy[-1] - gy[0]
    zr = zmax + 0.05 * (zmax - zmin + 1.0) - zmin
    # zoom < 1 leaves room inside the axes for the tick and axis labels.
    ax.set_box_aspect((xr, yr, 0.45 * max(xr, yr)), zoom=0.9)
    ax.view_init(elev=38, azim=-120)
    ax.set_xlabel(_unit("x (east", units))
    ax.set_ylabel(_unit("y (north", units))
    exaggeration = 0.45 * max(xr, yr) / zr if zr > 0 else 1.0
    notes = [units] if units else []
    if abs(exaggeration - 1.0) > 0.05:  # say how much taller the relief is drawn
        notes.append(f"vertical x{exaggeration:.2g}")
    ax.set_zlabel(f"z (altitude, {'; '.join(notes)})" if notes else "z (altitude)")
    if title:
        ax.set_title(title)
    fig.colorbar(
        ScalarMappable(Normalize(zmin, max(float(h.max()), zmin + 1e-6)), TERRAIN_CMAP),
        ax=ax, shrink=0.55, pad=0.02,
        label=f"ground height ({units})" if units else "ground height",
    )
    return fig


# ------------------------------------------------------------------------------ plan + profile


def plot_plan_profile(
    terrain: Terrain,
    path: np.ndarray,
    cost_settings: CostSettings,
    *,
    fig: Figure | None = None,
    title: str | None = None,
    units: str = "",
    zones: Sequence = (),
    stations: Sequence = (),
    crop: bool = False,
    area=None,
) -> Figure:
    """Plan view and altitude profile of one path.

    Left: the terrain as a hillshade with height contours (world extent: the origin is the
    centre of cell (0, 0)), the curve in x-y and its control points. Right: along the
    curve's arc length, the ground under the path, the ``[ground + d_min, ground + d_max]``
    band, the path's altitude and the cost's ``S = cost_settings.samples`` samples, red where
    the vertical clearance is outside the band. The curve is drawn at points half a grid
    cell apart along it (up to :data:`PROFILE_MAX_SAMPLES`), so a dip out of the band over a
    single cell shows. (The cost's ``f21`` uses the 3-D distance to
    the neighbouring grid points, so near steep slopes a sample can be penalised while its
    vertical clearance is inside the band.)

    Args:
      terrain: a single terrain.
      path: control points ``(n, 3)``.
      cost_settings: supplies ``d_min``, ``d_max`` and ``samples``.
      fig: a figure to draw on (two axes are added); default a new one.
      title: figure title.
      units: the length unit for the axis labels (e.g. ``"m"``; default none).
      zones: no-fly zones (:mod:`jaxpath.zones`) to draw on the plan view.
      stations: ground stations (:mod:`jaxpath.stations`): drawn on the plan view with the
        stretches of the curve out of their sight (exact ray checks), which the profile
        marks too.
      crop: zoom the plan view to the path (and the zones and stations) with a fifth of
        its size around it, at least 4 cells, so that a short mission on a large DEM is
        readable.
      area: ``(jaxpath.sweep.Area, footprint)`` of a sweep: its cells drawn on the plan
        view, seen (within the footprint of the curve) or not, with the share seen.

    Returns:
      The Figure.
    """
    ctrl = _as_path(path)
    gx, gy, h = _grid(terrain)
    d_min, d_max, S = cost_settings.d_min, cost_settings.d_max, cost_settings.samples
    if fig is None:
        fig = _new_figure((12.5, 5.0))
    ax_plan, ax_prof = fig.subplots(1, 2, width_ratios=(1.0, 1.45))

    dx = float(gx[1] - gx[0]) if gx.size > 1 else 1.0
    dy = float(gy[1] - gy[0]) if gy.size > 1 else 1.0
    extent = (gx[0] - dx / 2, gx[-1] + dx / 2, gy[0] - dy / 2, gy[-1] + dy / 2)
    ax_plan.imshow(_hillshade(h, dx), origin="lower", extent=extent, interpolation="bilinear")
    if float(h.max()) > float(h.min()):
        cs = ax_plan.contour(gx, gy, h, levels=8, colors="k", linewidths=0.4, alpha=0.45)
        ax_plan.clabel(cs, fontsize=6, fmt="%.0f")
    # The curve at most half a grid cell apart along its length, so that the profile shows
    # every dip out of the band over a single cell; the cost's S samples at their lengths.
    dense, s, (u_fine, s_fine) = _by_arc_length(ctrl, 0.5 * min(abs(dx), abs(dy)))
    cost_pts = spline.basis_matrix(ctrl.shape[0], S) @ ctrl
    cost_s = np.interp(spline.parameters(S), u_fine, s_fine)
    ax_plan.plot(dense[:, 0], dense[:, 1], color="#d62728", lw=2.0, zorder=4,
                 label="path (B-spline)")
    ax_plan.plot(ctrl[:, 0], ctrl[:, 1], color="k", lw=0.8, ls="--", marker="o", ms=4,
                 mfc="white", zorder=4, label=_count_label(ctrl))
    ax_plan.plot(*ctrl[0, :2], **_SOURCE_STYLE, zorder=7, label="source")
    ax_plan.plot(*ctrl[-1, :2], **_DEST_STYLE, zorder=7, label="destination")
    if crop:
        pts = [dense[:, :2]] + [np.asarray([st.position]) for st in stations]
        for z in zones:
            r = getattr(z, "radius", 0.0)
            v = np.asarray([z.centre]) if hasattr(z, "radius") else np.asarray(z.vertices)
            pts.append(np.vstack([v - r, v + r]))
        sx, sy = _window(gx, gy, np.vstack(pts))
        ax_plan.set_xlim(gx[sx][0] - dx / 2, gx[sx][-1] + dx / 2)
        ax_plan.set_ylim(gy[sy][0] - dy / 2, gy[sy][-1] + dy / 2)
    else:
        ax_plan.set_xlim(extent[0], extent[1])
        ax_plan.set_ylim(extent[2], extent[3])
    ax_plan.set_aspect("equal")
    ax_plan.xaxis.set_major_locator(MaxNLocator(5))  # wide labels (metres) do not run together
    ax_plan.set_xlabel(_unit("x (east", units))
    ax_plan.set_ylabel(_unit("y (north", units))
    ax_plan.set_title("plan view")
    if area is not None:
        from jaxpath.sweep import seen

        cells, footprint = area[0].cells(), float(area[1])
        hit = seen(area[0], dense, footprint)[np.asarray(area[0].live, bool)]
        # Under the path (zorder 1.5, below the contours too), in colours the terrain's
        # colour map has not: translucent white squares seen, magenta outlines not seen.
        for mask, style, label in (
                (hit, dict(color="white", mec="0.35", mew=0.3, alpha=0.55), "area seen"),
                (~hit, dict(mfc="none", mec="#c2188b", mew=0.7, alpha=0.7), "area not seen")):
            if mask.any():
                ax_plan.plot(cells[mask, 0], cells[mask, 1], ls="none", marker="s", ms=2.6,
                             zorder=1.5, gid=label, label=f"{label} ({100 * mask.mean():.1f}%)",
                             **style)
    hidden = np.zeros(len(dense), bool)
    if stations:
        from jaxpath.stations import covered, pack

        hidden = ~covered(pack(stations, terrain), terrain, dense)
        pos = np.asarray([st.position for st in stations], np.float64)
        ax_plan.plot(pos[:, 0], pos[:, 1], ls="none", marker="^", ms=9, mfc="#1f1fbf",
                     mec="white", zorder=6, label=f"ground station{'s' * (len(stations) > 1)}")
        if hidden.any():
            ax_plan.plot(dense[:, 0], np.where(_stretches(hidden), dense[:, 1], np.nan),
                         color="#ff7f0e", lw=3.5, zorder=5, gid="out of sight",
                         label=f"out of sight ({100 * hidden.mean():.1f}% of the curve)")
    handles, _ = ax_plan.get_legend_handles_labels()
    # Outside the axes, below them: a legend inside covers the path or the zones somewhere.
    handles += _draw_zones(ax_plan, zones)
    # Anchored a fixed 30 points below the axes (clear of the tick and axis labels), not a
    # share of their height: a long mission's flat plan view put it over its x label.
    below = offset_copy(ax_plan.transAxes, fig=fig, y=-30, units="points")
    ax_plan.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                   bbox_transform=below, ncol=2 if len(handles) > 3 else len(handles),
                   fontsize=7, frameon=False)
    fig.colorbar(ScalarMappable(Normalize(float(h.min()), max(float(h.max()), 1e-6)),
                                TERRAIN_CMAP), ax=ax_plan, shrink=0.8,
                 label=f"ground height ({units})" if units else "ground height")

    ground = np.asarray(terrain.height(dense[:, 0], dense[:, 1]), np.float64)
    base = min(float(ground.min()), float(h.min()))
    ax_prof.fill_between(s, base, ground, color="#8c6d46", alpha=0.55, lw=0, label="ground")
    ax_prof.fill_between(s, ground + d_min, ground + d_max, color="#2ca02c", alpha=0.18, lw=0,
                         label=f"band: ground + [{d_min:g}, {d_max:g}]")
    ax_prof.plot(s, ground, color="#5b4427", lw=1.0, gid="ground")
    ax_prof.plot(s, dense[:, 2], color="#1f77b4", lw=1.8, zorder=3, label="path altitude")
    outside = out_of_band(terrain, dense, d_min, d_max)
    if hidden.any():
        ax_prof.plot(s, np.where(_stretches(hidden), dense[:, 2], np.nan), color="#ff7f0e",
                     lw=3.0, zorder=4, gid="out of sight",
                     label=f"out of the stations' sight ({100 * hidden.mean():.1f}%)")
    if outside.any():  # over the out-of-sight line: the band is a hard constraint
        ax_prof.plot(s, np.where(_stretches(outside), dense[:, 2], np.nan), color="red",
                     lw=3.5, zorder=5, solid_capstyle="butt", gid="out of band",
                     label=f"out of the band ({100 * outside.mean():.1f}% of the curve)")
    clear = cost_pts[:, 2] - np.asarray(terrain.height(cost_pts[:, 0], cost_pts[:, 1]))
    out = (clear < d_min) | (clear > d_max)
    ax_prof.plot(cost_s[~out], cost_pts[~out, 2], ls="none", marker="o", ms=2.5,
                 color="#1f77b4", zorder=3.5,  # under the red and orange stretches
                 label=f"cost samples in band ({int((~out).sum())}/{S})")
    ax_prof.plot(cost_s[out], cost_pts[out, 2], ls="none", marker="o", ms=4, color="red",
                 zorder=6, label=f"cost samples out of band ({int(out.sum())}/{S})")
    ax_prof.set_xlim(0.0, s[-1] if s[-1] > 0 else 1.0)
    ax_prof.set_xlabel(f"arc length along the path ({units})" if units
                       else "arc length along the path")
    ax_prof.set_ylabel("altitude z (m above mean sea level)" if units == "m"
                       else f"altitude z ({units})" if units else "altitude z")
    ax_prof.set_title("altitude profile")
    ax_prof.legend(loc="best", fontsize=7, framealpha=0.85)
    if title:
        fig.suptitle(title)
    return fig


# ------------------------------------------------------------------------------ GA histories


PAPER_NAMES = tuple(name for name, _ in PAPER_TERMS)
PAPER_CONSTRAINTS = PAPER_NAMES[:3]
_LABELS = {"collision": "collision (samples)", "clearance": "clearance band",
           "turning": "turning angle"}
_COLOURS = ("#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#bcbd22")
_STYLES = ("-", "--", ":", "-.")


_SERIES = {"best": "cost of the best-ranked path", "mean": "mean cost"}


def _fit_title(ax: Axes, title: str) -> str:
    """``title`` broken into lines that fit the axes' width (estimated from the font size):
    first after a ``": "``, then between words. Constrained layout makes room for more
    lines, not for a wider title (a long one is cut at both sides)."""
    fig = ax.get_figure()
    width = ax.get_position().width * fig.get_figwidth() * 72.0  # points
    chars = max(20, int(width / (0.55 * ax.title.get_fontsize())))
    if len(title) <= chars:
        return title
    head, sep, tail = title.partition(": ")
    parts = [head + sep.rstrip(), tail] if sep and tail else [title]
    return "\n".join(textwrap.fill(part, chars) for part in parts)


def plot_convergence(
    history: Records,
    *,
    ax: Axes | None = None,
    run: int | None = None,
    title: str | None = None,
    label: str | None = None,
    series: Sequence[str] = ("best", "mean"),
    names: tuple[str, ...] | None = None,
    constraints: tuple[str, ...] | None = None,
) -> Figure:
    """Best and mean cost per generation (paper figs. 3-4, as cost rather than fitness).

    With ``(B, G)`` records and ``run=None`` each series is the median over the B runs with
    a 10-90 percentile band; ``run=i`` plots run i alone. The y-axis is logarithmic when
    every plotted value is positive. With ``population`` normalisation the costs are
    relative to each generation's population, so they need not decrease as the GA improves
    (pair the plot with :func:`plot_best_length` or :func:`plot_penalties`). "best" is the
    cost of the best-ranked path: ranking puts the smallest constraint violation first, so
    while no path is feasible its cost can rise.

    Args:
      history: :class:`~jaxpath.ga.Records` (``Result.history``).
      ax: axes to draw on; default a new figure.
      run: one run's index, or ``None`` for the median over runs.
      title: axes title (broken into lines where it is wider than the axes).
      label: prefix of the legend labels (e.g. the terrain's name); with a label, each call
        on the same axes takes the next colour of the cycle, and the legend has no title
        (a median over runs says so in its label).
      series: which of ``"best"`` and ``"mean"`` to draw.
      names, constraints: the term names and the hard constraints' names
        (``Result.term_names``, ``Result.constraint_names``; default the paper's). The first
        generation whose best path meets every constraint (at the GA's samples; of any run
        with ``run=None``) is marked with a dotted line, or the legend says there is none.

    Returns:
      The Figure.
    """
    names = PAPER_NAMES if names is None else tuple(names)
    constraints = PAPER_CONSTRAINTS if constraints is None else tuple(constraints)
    series = tuple(series)
    if not series or any(x not in ("best", "mean") for x in series):
        raise ValueError(f"series must be a non-empty subset of ('best', 'mean'), got {series}")
    hist = _history(history)
    fig, ax = _axes(ax)
    B, G = hist["best_cost"].shape
    g = np.arange(1, G + 1)
    prefix = f"{label}: " if label else ""
    colours = {"best": "#1f77b4", "mean": "#ff7f0e"}
    if label is not None:  # several calls on one axes: one colour per call
        colours = dict.fromkeys(("best", "mean"), f"C{len(ax.get_legend_handles_labels()[0])}")
    # With a label the calls on one axes may select different runs: each label says which
    # (the legend's title would head every call's entries).
    which_runs = "" if label is None or run is not None or B == 1 else (
        f", median of {B} runs (10-90 % band)")
    plotted = []
    for name in series:
        runs = _pick_run(hist[f"{name}_cost"], run)
        _band(ax, g, runs, colours[name], f"{prefix}{_SERIES[name]}{which_runs}",
              ls="-" if name == "best" else "--")
        plotted.append(runs)
    values = np.concatenate([p.ravel() for p in plotted])
    if np.all(values > 0):
        ax.set_yscale("log")
    cols = [names.index(c) for c in constraints]
    feasible = np.all(_pick_run(hist["best_terms"], run)[..., cols] == 0, axis=-1)  # (R, G)
    which = "" if run is not None else f" (first of {B} run{'s' if B > 1 else ''})"
    if feasible.any():
        first = int(np.argmax(feasible.any(axis=0))) + 1
        ax.axvline(first, color="0.3", ls=":", lw=1.2,
                   label=f"{prefix}best-ranked path feasible from generation {first}{which}")
    else:
        ax.plot([], [], " ", label=f"{prefix}no feasible best-ranked path in any generation")
    ax.set_xlim(1, max(G, 2))
    ax.set_xlabel("generation")
    ax.set_ylabel("normalised cost")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, title=None if label is not None else _legend_title(B, run),
              title_fontsize=7)
    if title:
        ax.set_title(_fit_title(ax, title))
    return fig


def plot_best_length(history: Records, *, ax: Axes | None = None, run: int | None = None,
                     title: str | None = None, label: str | None = None,
                     names: tuple[str, ...] = PAPER_NAMES) -> Figure:
    """The best path's raw length f4 per generation (an absolute companion of
    :func:`plot_convergence`: it does not depend on the normalisation).

    Args:
      history: :class:`~jaxpath.ga.Records`.
      ax: axes to draw on; default a new figure.
      run: one run's index, or ``None`` for the median over runs (10-90 percentile band).
      title: axes title.
      label: legend label (default "length of the best path").
      names: the history's term names (``Result.term_names``); one must be ``"length"``.

    Returns:
      The Figure.
    """
    hist = _history(history)
    fig, ax = _axes(ax)
    B, G = hist["best_cost"].shape
    if "length" not in names:
        raise ValueError(f"no length term among {names}")
    length = _pick_run(hist["best_terms"][..., names.index("length")], run)
    colour = f"C{len(ax.get_legend_handles_labels()[0]) + 2}" if label else "#8c564b"
    _band(ax, np.arange(1, G + 1), length, colour, label or "length f4 of the best path")
    ax.set_xlim(1, max(G, 2))
    ax.set_xlabel("generation")
    ax.set_ylabel("length f4 (world units)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, title=_legend_title(B, run), title_fontsize=7)
    if title:
        ax.set_title(title)
    return fig


def plot_penalties(history: Records, *, ax: Axes | None = None, run: int = 0,
                   title: str | None = None, names: tuple[str, ...] = PAPER_NAMES,
                   constraints: tuple[str, ...] = PAPER_CONSTRAINTS) -> Figure:
    """The best path's raw hard-constraint terms per generation (paper fig. 5: f1, f2, f3).

    f1 is a count of colliding samples; f2 (clearance band) and f3 (curvature) are sums of
    per-sample relative violations. The y-axis is symmetric-log so that exact zeros (the
    constraint met) sit just above the axis while small violations stay visible.

    Args:
      history: :class:`~jaxpath.ga.Records`.
      ax: axes to draw on; default a new figure.
      run: the run to plot (the best path of one run; a median would mix paths).
      title: axes title.
      names, constraints: the term names and the hard constraints' names
        (``Result.term_names``, ``Result.constraint_names``; default the paper's).

    Returns:
      The Figure.
    """
    hist = _history(history)
    terms = _pick_run(hist["best_terms"], run)[0][:, [names.index(c) for c in constraints]]
    fig, ax = _axes(ax)
    g = np.arange(1, terms.shape[0] + 1)
    for j, name in enumerate(constraints):
        zero = " (0 throughout)" if not np.any(terms[:, j]) else ""
        ax.plot(g, terms[:, j], color=_COLOURS[j % 6], lw=2.4 if j == 0 else 1.6,
                label=_LABELS.get(name, name) + zero, ls=_STYLES[j % 4])
    linthresh = 1e-2
    ax.set_yscale("symlog", linthresh=linthresh)
    top = max(float(terms.max()), 1.0)
    ax.set_ylim(-0.25 * linthresh, top * 2.0)
    ax.set_xlim(1, max(terms.shape[0], 2))
    ax.set_xlabel("generation")
    ax.set_ylabel("raw penalty of the best path")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, title=f"run {run}", title_fontsize=7)
    if title:
        ax.set_title(title)
    return fig


def plot_feasibility(history: Records, population: int | GASettings, *, ax: Axes | None = None,
                     run: int | None = None, title: str | None = None,
                     constraints: tuple[str, ...] = PAPER_CONSTRAINTS) -> Figure:
    """Individuals satisfying each hard constraint, and all of them, per generation (fig. 6).

    Args:
      history: :class:`~jaxpath.ga.Records`.
      population: the population size (or the :class:`~jaxpath.ga.GASettings`), the
        y-axis' top.
      ax: axes to draw on; default a new figure.
      run: one run's index, or ``None`` for the median over runs (10-90 percentile band).
      title: axes title.
      constraints: the hard constraints' names (``Result.constraint_names``).

    Returns:
      The Figure.
    """
    pop = int(getattr(population, "population", population))
    if pop < 1:
        raise ValueError(f"population must be >= 1, got {pop}")
    hist = _history(history)
    sat = _pick_run(hist["satisfied"], run)
    feas = _pick_run(hist["feasible"], run)
    fig, ax = _axes(ax)
    g = np.arange(1, sat.shape[1] + 1)
    ax.axhline(pop, color="0.75", lw=0.8, zorder=0)
    for j, name in enumerate(constraints):
        _band(ax, g, sat[:, :, j], _COLOURS[j % 6],
              f"{_LABELS.get(name, name)} met: {_final(sat[:, :, j])}", lw=1.6,
              ls=_STYLES[j % 4])
    _band(ax, g, feas, "k", f"all of them (feasible): {_final(feas)}", lw=2.4)
    ax.set_ylim(-0.03 * pop, pop * 1.05)
    ax.set_xlim(1, max(sat.shape[1], 2))
    ax.set_xlabel("generation")
    ax.set_ylabel(f"individuals (of {pop})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="center right", title=_legend_title(sat.shape[0], run),
              title_fontsize=7)
    if title:
        ax.set_title(title)
    return fig


# ------------------------------------------------------------------------------ saving


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (temporary file, then rename), then
    close it. Returns the path."""
    path = Path(path)
    try:
        write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=dpi))
    finally:
        # A figure made through pyplot must be released there; if pyplot was never imported
        # the figure cannot be one of its figures (and importing it here is not needed).
        plt = sys.modules.get("matplotlib.pyplot")
        if plt is not None:
            plt.close(fig)
    return path
