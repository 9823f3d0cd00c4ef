"""Tests for jaxpath.plotting: every figure, on a tiny terrain and a tiny shared GA run."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.image import AxesImage  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

import jaxpath  # noqa: E402
from jaxpath import plotting  # noqa: E402
from jaxpath.terrain import hill  # noqa: E402

TERRAIN = hill(size=33, iterations=30, min_radius=3, max_radius=8, seed=3, height_range=40.0)
COST = jaxpath.CostSettings(d_min=3.0, d_max=15.0, samples=32, min_points=5, max_points=8)
GA = jaxpath.GASettings(population=20, generations=10, n_init=5)


@pytest.fixture(scope="module")
def result() -> jaxpath.Result:
    """One tiny batched run (2 seeds), shared by every test of this module."""
    src = (1.0, 1.0, float(TERRAIN.height(1.0, 1.0)) + 8.0)
    dst = (31.0, 31.0, float(TERRAIN.height(31.0, 31.0)) + 8.0)
    return jaxpath.run(TERRAIN, src, dst, COST, GA, seeds=[0, 1])


def _lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_label() != "_nolegend_"]


def _legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    assert leg is not None
    return [t.get_text() for t in leg.get_texts()]


def test_path_3d_draws_surface_curves_polygons_and_endpoints(result):
    paths = [result.path(0), result.path(1)]
    fig = plotting.plot_path_3d(TERRAIN, paths, title="tiny", labels=["a", "b"])
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.name == "3d"
    assert any(isinstance(c, Poly3DCollection) for c in ax.collections)  # the surface
    lines = ax.get_lines()
    # Per path a dense curve and a dashed control polygon; then source and destination.
    assert len(lines) == 2 * len(paths) + 2
    curve, polygon = lines[0], lines[1]
    assert len(curve.get_data_3d()[0]) == plotting.PATH_SAMPLES
    assert polygon.get_linestyle() == "--" and polygon.get_marker() == "o"
    assert len(polygon.get_data_3d()[0]) == result.best_counts[0]
    # The curve is clamped: it starts at the source and ends at the destination.
    x, y, z = curve.get_data_3d()
    np.testing.assert_allclose([x[0], y[0], z[0]], result.path(0)[0], atol=1e-4)
    np.testing.assert_allclose([x[-1], y[-1], z[-1]], result.path(0)[-1], atol=1e-4)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(t.startswith("a (") for t in texts) and "source" in texts
    assert ax.get_title() == "tiny"
    assert len(fig.axes) == 2  # the colorbar


def test_path_3d_on_given_axes_terrain_only_and_downsampling():
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    big = jaxpath.Terrain.from_array(np.random.default_rng(0).random((300, 260)))
    assert plotting.plot_path_3d(big, [], ax=ax) is fig
    surf = [c for c in ax.collections if isinstance(c, Poly3DCollection)][0]
    assert len(surf.get_facecolors()) <= 128 * 128
    assert not ax.get_lines()
    with pytest.raises(ValueError, match="3-D axes"):
        plotting.plot_path_3d(TERRAIN, [], ax=Figure().add_subplot())
    with pytest.raises(ValueError, match="shape"):
        plotting.plot_path_3d(TERRAIN, [np.zeros((5, 2))])
    with pytest.raises(ValueError, match="labels"):
        plotting.plot_path_3d(TERRAIN, [np.zeros((5, 3))], labels=["a", "b"])


def test_plan_profile_panels(result):
    path = result.path(0)
    fig = plotting.plot_plan_profile(TERRAIN, path, COST, title="profile")
    plan, prof = fig.axes[0], fig.axes[1]
    assert any(isinstance(im, AxesImage) for im in plan.get_images())
    x0, x1, y0, y1 = TERRAIN.extent
    np.testing.assert_allclose(plan.get_images()[0].get_extent(),
                               (x0 - 0.5, x1 + 0.5, y0 - 0.5, y1 + 0.5))
    assert plan.get_aspect() == 1.0
    # Ground fill and the d_min..d_max band.
    assert sum(isinstance(c, PolyCollection) for c in prof.collections) >= 2
    labels = _legend_texts(prof)
    assert any("band" in t for t in labels)
    assert any("out of band" in t for t in labels)
    # In-band plus out-of-band samples are the cost's S samples.
    marks = [ln for ln in prof.get_lines() if ln.get_label().startswith("cost samples")]
    assert sum(len(ln.get_xdata()) for ln in marks) == COST.samples
    out = [ln for ln in marks if "out of band" in ln.get_label()][0]
    assert out.get_color() == "red"
    assert fig._suptitle.get_text() == "profile"


def test_convergence_median_band_and_single_run(result):
    fig = plotting.plot_convergence(result.history, title="conv")
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in _lines(ax)]
    assert labels[:2] == ["cost of the best-ranked path", "mean cost"]
    # The first generation whose best path meets every constraint, of any run, is marked.
    ok = (np.asarray(result.history.best_terms)[..., :3] == 0).all(axis=-1)
    if ok.any():
        first = int(np.argmax(ok.any(axis=0))) + 1
        assert labels[2] == (
            f"best-ranked path feasible from generation {first} (first of 2 runs)")
        assert _lines(ax)[2].get_xdata()[0] == first
    else:
        assert labels[2] == "no feasible best-ranked path in any generation"
    assert len(ax.collections) == 2  # 10-90 percentile bands
    assert len(ax.get_lines()[0].get_xdata()) == GA.generations
    assert ax.get_yscale() in ("log", "linear")
    fig1 = plotting.plot_convergence(result.history, run=1, label="t", series=("best",))
    ax1 = fig1.axes[0]
    np.testing.assert_allclose(ax1.get_lines()[0].get_ydata(), result.history.best_cost[1])
    assert not ax1.collections and _legend_texts(ax1)[0] == "t: cost of the best-ranked path"
    with pytest.raises(ValueError, match="series"):
        plotting.plot_convergence(result.history, series=("worst",))
    with pytest.raises(IndexError):
        plotting.plot_convergence(result.history, run=5)


def test_convergence_log_scale_when_positive():
    rec = jaxpath.ga.Records(
        best_cost=np.array([[0.5, 0.2, 0.1]]), mean_cost=np.array([[0.9, 0.6, 0.4]]),
        best_terms=np.zeros((1, 3, 4)), satisfied=np.zeros((1, 3, 3)),
        feasible=np.zeros((1, 3)), best_count=np.full((1, 3), 5))
    ax = plotting.plot_convergence(rec).axes[0]
    assert ax.get_yscale() == "log"
    assert _legend_texts(ax)[-1] == (
        "best-ranked path feasible from generation 1 (first of 1 run)")
    never = jaxpath.ga.Records(**{**rec.__dict__, "best_terms": np.ones((1, 3, 4))})
    assert _legend_texts(plotting.plot_convergence(never).axes[0])[-1] == (
        "no feasible best-ranked path in any generation")
    feasible_late = jaxpath.ga.Records(**{**rec.__dict__,
                                          "best_terms": np.array([[[1.0, 0, 0, 9]] * 2
                                                                  + [[0, 0, 0, 9.0]]])})
    assert _legend_texts(plotting.plot_convergence(feasible_late).axes[0])[-1] == (
        "best-ranked path feasible from generation 3 (first of 1 run)")
    zero = jaxpath.ga.Records(**{**rec.__dict__, "best_cost": np.array([[0.5, 0.0, 0.0]])})
    assert plotting.plot_convergence(zero).axes[0].get_yscale() == "linear"
    with pytest.raises(TypeError):
        plotting.plot_convergence({"best_cost": [1.0]})


def test_best_length(result):
    ax = plotting.plot_best_length(result.history).axes[0]
    line = _lines(ax)[0]
    np.testing.assert_allclose(line.get_ydata(), np.median(result.history.best_terms[..., 3], 0))


def test_penalties(result):
    ax = plotting.plot_penalties(result.history, run=1).axes[0]
    lines = _lines(ax)
    assert len(lines) == 3
    for j, ln in enumerate(lines):
        np.testing.assert_allclose(ln.get_ydata(), result.history.best_terms[1, :, j])
    assert [t.split(" (0")[0] for t in _legend_texts(ax)] == [
        "collision (samples)", "clearance band", "turning angle"]
    assert ax.get_yscale() == "symlog"


def test_feasibility(result):
    ax = plotting.plot_feasibility(result.history, GA).axes[0]
    lines = _lines(ax)
    assert len(lines) == 4 + 1  # three constraints, all three, the population line
    assert ax.get_ylim()[1] == pytest.approx(GA.population * 1.05)
    texts = _legend_texts(ax)
    assert len(texts) == 4 and texts[-1].startswith("all of them")
    ax1 = plotting.plot_feasibility(result.history, 20, run=0).axes[0]
    feas = [ln for ln in ax1.get_lines() if ln.get_label().startswith("all of them")][0]
    np.testing.assert_array_equal(feas.get_ydata(), result.history.feasible[0])
    with pytest.raises(ValueError):
        plotting.plot_feasibility(result.history, 0)


def test_save_figure_atomic_png_and_closes(tmp_path, result):
    import matplotlib.pyplot as plt

    fig = plt.figure()  # a pyplot-managed figure is released too
    plotting.plot_penalties(result.history, ax=fig.add_subplot())
    path = plotting.save_figure(fig, tmp_path / "sub" / "f.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.png"]  # no temporary left
    fig2 = plotting.plot_best_length(result.history)
    plotting.save_figure(fig2, tmp_path / "g.png", dpi=50)
    assert (tmp_path / "g.png").stat().st_size > 0


def test_plan_view_draws_the_zones_and_the_units():
    from matplotlib.patches import Circle, Polygon

    from jaxpath.zones import Cylinder, Prism

    zones = [Cylinder((16.0, 16.0), 3.0), Prism([(2, 20), (8, 20), (8, 28)], ceiling=90.0)]
    path = np.array([[1.0, 1.0, 50.0], [10.0, 12.0, 55.0], [20.0, 22.0, 55.0],
                     [31.0, 31.0, 50.0]])
    fig = plotting.plot_plan_profile(TERRAIN, path, COST, units="m", zones=zones)
    plan, prof = fig.axes[0], fig.axes[1]
    circles = [p for p in plan.patches if isinstance(p, Circle)]
    polys = [p for p in plan.patches if isinstance(p, Polygon)]
    assert len(circles) == 1 and circles[0].radius == 3.0
    assert tuple(circles[0].center) == (16.0, 16.0)
    assert len(polys) == 1 and np.allclose(polys[0].get_xy()[:3], [(2, 20), (8, 20), (8, 28)])
    assert "no-fly zones (2)" in _legend_texts(plan)
    assert plan.get_xlabel() == "x (east, m)" and prof.get_xlabel().endswith("(m)")
    assert prof.get_ylabel() == "altitude z (m above mean sea level)"


def test_3d_view_crops_to_the_path():
    short = np.array([[4.0, 4.0, 50.0], [6.0, 5.0, 55.0], [8.0, 6.0, 55.0], [10.0, 8.0, 50.0]])
    fig = plotting.plot_path_3d(TERRAIN, [short], crop=True, units="m")
    ax = fig.axes[0]
    x0, x1 = ax.get_xlim()
    assert 0.0 <= x0 <= 4.0 and 10.0 <= x1 < 20.0  # not the whole 0..32 grid
    assert re.fullmatch(r"z \(altitude, m; vertical x[0-9.]+\)", ax.get_zlabel())


def test_stations_and_out_of_sight_stretches_are_drawn():
    from jaxpath.stations import Station

    wall = np.zeros((33, 33), np.float32)
    wall[:, 14:17] = 40.0  # a wall west of x = 14 .. 16 hides the east from a west station
    t = jaxpath.Terrain.from_array(wall)
    path = np.array([[2.0, 4.0, 45.0], [10.0, 12.0, 50.0], [22.0, 20.0, 50.0],
                     [30.0, 28.0, 3.0]])
    fig = plotting.plot_plan_profile(t, path, COST, stations=[Station((2.0, 30.0), 2.0)])
    plan, prof = fig.axes[0], fig.axes[1]
    texts = _legend_texts(plan)
    assert "ground station" in texts
    assert any(x.startswith("out of sight (") for x in texts)  # the low end behind the wall
    assert any(x.startswith("out of the stations' sight (") for x in _legend_texts(prof))
    # The band (a hard constraint) is drawn over the stations' sight.
    (red,) = [ln for ln in prof.get_lines() if ln.get_gid() == "out of band"]
    (orange,) = [ln for ln in prof.get_lines() if ln.get_gid() == "out of sight"]
    assert red.get_zorder() > orange.get_zorder()
    assert np.isfinite(red.get_ydata()).any() and np.isfinite(orange.get_ydata()).any()


def test_plan_view_crops_to_the_mission():
    path = np.array([[2.0, 2.0, 50.0], [4.0, 3.0, 55.0], [6.0, 5.0, 55.0], [8.0, 6.0, 50.0]])
    fig = plotting.plot_plan_profile(TERRAIN, path, COST, crop=True)
    x0, x1 = fig.axes[0].get_xlim()
    assert x0 <= 2.0 and 8.0 <= x1 < 20.0  # not the whole 0..32 grid


def test_path_3d_draws_each_station_as_a_mast_to_its_antenna():
    from jaxpath.stations import Station

    h = np.asarray(TERRAIN.heights, np.float64)
    sts = [Station((3.0, 28.0), height=6.0, name="north mast"), Station((30.0, 2.0))]
    short = np.array([[4.0, 4.0, 50.0], [6.0, 5.0, 55.0], [8.0, 6.0, 55.0], [10.0, 8.0, 50.0]])
    fig = plotting.plot_path_3d(TERRAIN, [short], stations=sts, crop=True)
    ax = fig.axes[0]
    masts = [ln for ln in ax.get_lines() if ln.get_gid() == "station mast"]
    tops = [ln for ln in ax.get_lines() if ln.get_gid() == "station"]
    assert len(masts) == len(tops) == 2
    for st, mast, top in zip(sts, masts, tops, strict=True):
        (ix, iy), ground = st.position, h[int(st.position[1]), int(st.position[0])]
        x, y, z = (np.asarray(v, np.float64) for v in mast.get_data_3d())
        assert x.tolist() == [ix, ix] and y.tolist() == [iy, iy]
        np.testing.assert_allclose(z, [ground, ground + st.height], atol=1e-4)
        np.testing.assert_allclose([np.ravel(v)[0] for v in top.get_data_3d()],
                                   [ix, iy, ground + st.height], atol=1e-4)
        assert top.get_marker() == "^"
    assert "ground stations (antenna)" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert [t.get_text().strip() for t in ax.texts] == ["north mast"]
    # The crop keeps the stations in view, far as they are from the short path.
    assert ax.get_xlim()[1] >= 30.0 and ax.get_ylim()[1] >= 28.0
    assert ax.get_zlim()[1] >= max(h[28, 3] + 6.0, 55.0)
    # Terrain and stations alone: the masts and a legend, no path.
    alone = plotting.plot_path_3d(TERRAIN, [], stations=sts[1:])
    assert [ln.get_gid() for ln in alone.axes[0].get_lines()] == ["station mast", "station"]
    assert [t.get_text() for t in alone.legends[0].get_texts()] == ["ground station (antenna)"]


def test_path_3d_draws_the_zones_from_floor_to_ceiling():
    from jaxpath.zones import Cylinder, Prism

    cyl = Cylinder(centre=(16.0, 16.0), radius=5.0, ceiling=52.0)
    prism = Prism(vertices=[(2.0, 20.0), (8.0, 20.0), (8.0, 26.0), (2.0, 26.0)], floor=30.0)
    path = np.array([[2.0, 2.0, 50.0], [10.0, 10.0, 55.0], [24.0, 12.0, 55.0],
                     [30.0, 30.0, 50.0]])
    fig = plotting.plot_path_3d(TERRAIN, [path], zones=[cyl, prism])
    ax = fig.axes[0]
    assert len([c for c in ax.collections if c.get_gid() == "zone"]) == 2
    rings = [np.column_stack([np.asarray(v, np.float64) for v in ln.get_data_3d()])
             for ln in ax.get_lines() if ln.get_gid() == "zone outline"]
    assert len(rings) == 4  # each zone's bottom and top
    zlo, zhi = ax.get_zlim()
    assert zlo < 30.0 and 52.0 < zhi  # the floor and the ceiling inside the view
    # The cylinder: its circle, from the view's floor (no floor given) to its ceiling.
    for ring, z in zip(rings[:2], (zlo, 52.0), strict=True):
        np.testing.assert_allclose(np.hypot(ring[:, 0] - 16.0, ring[:, 1] - 16.0), 5.0)
        np.testing.assert_allclose(ring[:, 2], z, rtol=1e-6)
    # The prism: its corners, from its floor to the view's top (no ceiling given).
    for ring, z in zip(rings[2:], (30.0, zhi), strict=True):
        assert {tuple(p) for p in ring[:, :2]} == {(2.0, 20.0), (8.0, 20.0), (8.0, 26.0),
                                                   (2.0, 26.0)}
        np.testing.assert_allclose(ring[:, 2], z, rtol=1e-6)
    assert "no-fly zones (2)" in [t.get_text() for t in fig.legends[0].get_texts()]


def _drawn(fig: Figure) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()  # lays out the figure (constrained layout, extents)
    return fig


def test_profile_shows_a_one_cell_valley_between_sparse_samples():
    """Control points stacked at the ends: the curve crosses the middle within a few
    parameter steps, so evenly spaced parameters step over a valley one cell wide."""
    h = np.zeros((9, 257), np.float32)
    h[:, 128] = -8.0  # bilinear: clearance above 15 only for |x - 128| < 3/8
    t = jaxpath.Terrain.from_array(h)
    ctrl = np.array([[2.0, 4.0, 10.0]] * 8 + [[254.0, 4.0, 10.0]] * 8)
    coarse = plotting._dense_curve(ctrl, 404)  # what the profile drew before
    assert np.diff(coarse[:, 0]).max() > 5.0  # 6 cells apart mid-way
    assert not plotting.out_of_band(t, coarse, COST.d_min, COST.d_max).any()
    prof = plotting.plot_plan_profile(t, ctrl, COST).axes[1]
    (ground,) = [ln for ln in prof.get_lines() if ln.get_gid() == "ground"]
    assert np.diff(ground.get_xdata()).max() <= 0.5 + 1e-9  # half a cell along the curve
    assert ground.get_ydata().min() <= -6.0 + 1e-6  # within a quarter cell of its floor
    (red,) = [ln for ln in prof.get_lines() if ln.get_gid() == "out of band"]
    s = np.asarray(red.get_xdata())[np.isfinite(red.get_ydata())]
    valley = 128.0 - 2.0  # its arc length (a straight level path from x = 2)
    assert s.size >= 2 and s.min() <= valley <= s.max() and s.max() - s.min() < 2.0
    assert any(x.startswith("out of the band (") for x in _legend_texts(prof))


def test_profile_spacing_is_capped_on_a_long_path():
    ctrl = np.array([[0.0, 1.0, 9.0], [1000.0, 1.0, 9.0], [3000.0, 2.0, 9.0],
                     [3999.0, 1.0, 9.0]])
    dense, s, _ = plotting._by_arc_length(ctrl, 0.05)
    assert len(dense) == plotting.PROFILE_MAX_SAMPLES
    np.testing.assert_allclose(np.diff(s), s[-1] / (len(s) - 1))
    np.testing.assert_allclose(dense[[0, -1]], ctrl[[0, -1]], atol=1e-9)


def test_sweep_cells_lie_under_the_path_in_colours_off_the_terrain_map():
    from matplotlib.colors import to_rgb

    from jaxpath.sweep import area_from_mask

    mask = np.zeros((33, 33), bool)
    mask[10:24, 4:28] = True
    area = area_from_mask(mask, TERRAIN)
    path = np.array([[1.0, 16.0, 50.0], [10.0, 16.0, 55.0], [20.0, 17.0, 55.0],
                     [31.0, 16.0, 50.0]])
    plan = plotting.plot_plan_profile(TERRAIN, path, COST, area=(area, 2.0)).axes[0]
    (curve,) = [ln for ln in plan.get_lines() if ln.get_label() == "path (B-spline)"]
    cells = {ln.get_gid(): ln for ln in plan.get_lines() if ln.get_gid() in (
        "area seen", "area not seen")}
    assert set(cells) == {"area seen", "area not seen"}
    for ln in cells.values():
        assert ln.get_zorder() < curve.get_zorder()
        for c in (ln.get_markerfacecolor(), ln.get_markeredgecolor()):
            if c != "none":  # not the terrain map's greens: white/grey, or magenta
                r, g, b = to_rgb(c)
                assert not (g > r + 0.1 and g > b + 0.1), c
    texts = _legend_texts(plan)
    shares = [float(re.search(r"\(([0-9.]+)%\)", x).group(1)) for x in texts
              if x.startswith("area ")]
    assert len(shares) == 2 and sum(shares) == pytest.approx(100.0, abs=0.11)


def test_plan_legend_lies_outside_the_plan_view():
    from jaxpath.zones import Cylinder

    path = np.array([[1.0, 1.0, 50.0], [10.0, 12.0, 55.0], [20.0, 22.0, 55.0],
                     [31.0, 31.0, 50.0]])
    fig = _drawn(plotting.plot_plan_profile(TERRAIN, path, COST, zones=[Cylinder((22, 10), 4)]))
    plan = fig.axes[0]
    box, leg = plan.get_window_extent(), plan.get_legend().get_window_extent()
    assert leg.y1 <= box.y0  # below the axes: it covers neither the path nor the zones
    assert fig.bbox.y0 <= leg.y0 and fig.bbox.x0 <= leg.x0 and leg.x1 <= fig.bbox.x1


def test_long_convergence_title_is_wrapped_inside_the_figure(result):
    title = ("NOT SAFE (no run passed the dense check): cost per generation (bounds "
             "normalisation)")
    fig = _drawn(plotting.plot_convergence(result.history, run=0, title=title))
    text = fig.axes[0].title
    assert "\n" in text.get_text() and text.get_text().replace("\n", " ") == title
    assert text.get_text().startswith("NOT SAFE (no run passed the dense check):\n")
    ext = text.get_window_extent()
    assert fig.bbox.x0 <= ext.x0 and ext.x1 <= fig.bbox.x1 and ext.y1 <= fig.bbox.y1
    short = plotting.plot_convergence(result.history, title="conv").axes[0]
    assert short.get_title() == "conv"


def test_convergence_legend_says_which_runs_each_entry_is(result):
    """As the command line draws it: the best run, then the median of all runs."""
    fig = plotting.plot_convergence(result.history, run=1, label="seed 1")
    plotting.plot_convergence(result.history, ax=fig.axes[0], label="all runs",
                              series=("best",))
    leg = fig.axes[0].get_legend()
    assert leg.get_title().get_text() == ""  # no "median of 2 runs" over seed 1's entries
    texts = _legend_texts(fig.axes[0])
    assert texts[:2] == ["seed 1: cost of the best-ranked path", "seed 1: mean cost"]
    assert "all runs: cost of the best-ranked path, median of 2 runs (10-90 % band)" in texts
    assert not any("best cost" in x for x in texts)  # it need not fall: no "best" promised
