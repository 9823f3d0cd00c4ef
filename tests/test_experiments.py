"""Tests for jaxpath.experiments, the paper's presets it runs (jaxpath.presets) and
scripts/reproduce_paper.py (one shared quick run)."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from jaxpath import experiments as ex  # noqa: E402
from jaxpath import presets  # noqa: E402
from jaxpath.ga import STRATEGIES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig9b", "fig10",
           "fig10b")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """``reproduce(quick=True)`` once for the module: ``(out_dir, written)``."""
    out = tmp_path_factory.mktemp("results")
    return out, ex.reproduce(out, quick=True)


def _markdown_tables(text: str) -> list[list[list[str]]]:
    """Each Markdown table of ``text`` as rows of cells (header and separator dropped)."""
    tables, cur = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if cur is None:
                cur = [cells]
            elif not set("".join(cells)) <= set("-:"):
                cur.append(cells)
        elif cur is not None:
            tables.append(cur[1:])
            cur = None
    if cur is not None:
        tables.append(cur[1:])
    return tables


def test_setups_in_one_place():
    # The setups are presets (data); experiments runs them and re-exports the same objects.
    assert ex.PAPER_SETUPS is presets.PAPER_SETUPS and ex.PaperSetup is presets.PaperSetup
    names = [s.name for s in presets.PAPER_SETUPS]
    assert names == ["terrain1", "terrain2"]
    t1, t2 = presets.PAPER_SETUPS
    assert (t1.generator, t1.n_init, t2.generator, t2.n_init) == ("midpoint", 5, "hill", 8)
    assert presets.paper_setup("terrain2") is presets.paper_setup("hill") is t2
    for s in presets.PAPER_SETUPS:
        assert (s.d_min, s.d_max, s.min_angle_deg, s.min_points) == (5.0, 30.0, 120.0, 5)
        cs = s.cost_settings()
        assert cs.normalisation == "population" and cs.max_points == s.max_points
        assert s.ga_settings(ex.QUICK).n_init == s.n_init
        hash(s)  # frozen and hashable, kwargs included
    with pytest.raises(ValueError, match="generator"):
        presets.PaperSetup(name="x", title="x", generator="nope", generator_kwargs={}, seed=0)
    with pytest.raises(ValueError, match="n_init"):
        presets.PaperSetup(name="x", title="x", generator="hill", generator_kwargs={}, seed=0,
                           n_init=20)
    with pytest.raises(ValueError, match="unknown setup"):
        presets.paper_setup("terrain3")


def test_experiments_run_the_paper_mode():
    """A setup's settings are the paper mode's presets with the terrain's own fields (and
    the scale's sizes); nothing else changes."""
    for s in presets.PAPER_SETUPS:
        assert s.cost_settings("bounds") == presets.PAPER_COST.replace(**s.cost_overrides())
        assert s.cost_settings(d_min=4.0).d_min == 4.0
        gs = s.ga_settings(ex.FULL)
        assert gs == presets.PAPER_GA.replace(n_init=s.n_init, **dict(s.ga_overrides))
        assert s.ga_settings() == gs  # FULL is the paper's scale: the GA's defaults
        assert s.ga_settings(ex.QUICK, n_init=6) == gs.replace(
            population=ex.QUICK.population, generations=ex.QUICK.generations, n_init=6)


def test_modes_are_frozen_presets():
    CostSettings, GASettings = type(presets.PAPER_COST), type(presets.PAPER_GA)
    assert set(presets.MODES) == {"safe", "paper"} and presets.DEFAULT_MODE == "safe"
    assert presets.MODES["safe"] == (presets.SAFE_COST, presets.SAFE_GA)
    assert presets.MODES["paper"] == (presets.PAPER_COST, presets.PAPER_GA)
    assert presets.PAPER_COST == CostSettings() and presets.PAPER_GA == GASettings()
    assert presets.SAFE_COST == CostSettings(samples=100, margin=2.5, max_step_cells=4.0,
                                             ground_clearance=True)
    assert presets.SAFE_GA == GASettings(
        offspring_pairs=12, strategy="random_insert_delete_update", ranking="feasible_first",
        mutation_rate=0.3, smooth_rate=0.5, islands=2, polish_steps=200)
    with pytest.raises(TypeError):
        presets.MODES["fast"] = presets.MODES["safe"]  # read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        presets.SAFE_GA.population = 3
    assert presets.SAFE_GA.replace(population=50).population == 50


def test_default_setup():
    """The command line's default problem: the paper's terrain 2 and its endpoints at the
    paper's size; 2 cells in from the corners otherwise; the setup's overrides."""
    t2 = presets.paper_setup("hill")
    d = presets.default_setup()
    np.testing.assert_array_equal(np.asarray(d.terrain.heights),
                                  np.asarray(t2.terrain().heights))
    src, dst = t2.endpoints(d.terrain)
    np.testing.assert_allclose(d.source, src, rtol=1e-6)
    np.testing.assert_allclose(d.destination, dst, rtol=1e-6)
    assert d.ga == {"n_init": 8} and d.cost["d_max"] == 30.0
    cost, ga = d.settings("safe")
    assert (cost.margin, ga.n_init, ga.offspring_pairs) == (2.5, 8, 12)
    assert d.settings("paper").ga == presets.PAPER_GA.replace(n_init=8)
    small = presets.default_setup("midpoint", size=33, altitude=20.0)
    assert small.terrain.shape == (33, 33) and small.ga == {"n_init": 5}
    assert small.source[:2] == (2.0, 2.0) and small.destination[:2] == (30.0, 30.0)
    assert small.source[2] == pytest.approx(float(small.terrain.height(2.0, 2.0)) + 20.0)
    with pytest.raises(ValueError, match="generated terrains"):
        presets.default_setup("dem.npz", size=33)


def test_paper_terrains():
    ts = ex.paper_terrains(quick=True)
    assert set(ts) == {"terrain1", "terrain2"}
    for setup in ex.PAPER_SETUPS:
        h = np.asarray(ts[setup.name].heights)
        assert h.shape == (128, 128)
        assert h.min() == 0.0
        assert h.max() == pytest.approx(dict(setup.generator_kwargs)["height_range"])
    src, dst = ex.PAPER_SETUPS[0].endpoints(ts["terrain1"])
    assert src[2] == pytest.approx(float(ts["terrain1"].height(2.0, 2.0)) + 15.0)
    assert tuple(dst[:2]) == (125.0, 125.0)


def test_reproduce_writes_every_file(quick):
    out, written = quick
    assert set(FIGURES) <= set(written)
    assert {"tables_md", "tables_csv", "summary"} <= set(written)
    for key in FIGURES:
        assert written[key].parent == out
        assert written[key].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", key
    leftovers = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert not leftovers  # atomic writes leave no temporaries
    summary = json.loads(written["summary"].read_text())
    assert summary["quick"] is True
    assert summary["normalisation"] == "population"
    # The grid is one program per distinct n_init, shared by both terrains.
    n_values = set(ex.QUICK.sweep) | {s.n_init for s in ex.PAPER_SETUPS}
    assert summary["compiled_programs"] == len(n_values)
    assert len(summary["batches"]) == len(n_values) * len(ex.PAPER_SETUPS)
    assert set(summary["files"]) == set(written)


def test_tables_csv_matches_markdown(quick):
    _, written = quick
    with open(written["tables_csv"], newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header == ["terrain", *ex.StrategyRow.HEADER]
    md = _markdown_tables(written["tables_md"].read_text())
    assert len(md) == 2  # table 1 and table 2
    by_terrain = {}
    for r in body:
        by_terrain.setdefault(r[0], []).append(r[1:])
    assert list(by_terrain) == ["terrain1", "terrain2"]
    for table, name in zip(md, ("terrain1", "terrain2"), strict=True):
        assert table == by_terrain[name]
        assert [r[0] for r in table] == list(STRATEGIES)  # 4 rows per terrain


def test_tables_have_paper_values_beside_ours(quick):
    _, written = quick
    with open(written["tables_csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    for r in rows:
        pmin, pmean = ex.PAPER_TABLES[r["terrain"]][r["strategy"]]
        assert float(r["paper_min_cost"]) == pytest.approx(pmin, abs=1e-6)
        assert float(r["paper_mean_cost"]) == pytest.approx(pmean, abs=1e-6)
        assert int(r["runs"]) == ex.QUICK.seeds
        assert 0 <= int(r["feasible_dense"]) <= int(r["runs"])
        assert 0.0 <= float(r["min_cost"]) <= float(r["mean_cost"])
    assert ex.PAPER_TABLES["terrain1"]["update"] == (0.001161, 0.081276)
    assert ex.PAPER_TABLES["terrain2"]["threshold_insert_delete"] == (0.001126, 0.104528)
    text = written["tables_md"].read_text()
    assert "relative to that run's final population" in text
    assert "Quick mode" in text


def test_strategy_table_is_one_batch_and_deterministic(quick):
    """Called directly with the quick settings, ``strategy_table`` runs the same batch as
    the reproduction (a compiled-program cache hit) and gives the same rows."""
    _, written = quick
    setup = ex.PAPER_SETUPS[0]
    seeds = ex.QUICK.seed_list()
    table = ex.strategy_table(setup, seeds, ex.QUICK.generations,
                              ga_settings=setup.ga_settings(ex.QUICK))
    assert [r.strategy for r in table.rows] == list(STRATEGIES)
    assert table.rows[0].paper_mean_cost == 0.081276
    with open(written["tables_csv"], newline="") as f:
        saved = [r for r in csv.reader(f) if r[0] == setup.name]
    # Same numbers as the reproduction; only the wall time (last column) differs.
    assert [r[:-1] for r in table.csv_rows()] == [r[:-1] for r in saved]
    assert table.markdown(1).count("\n| ") == 1 + len(STRATEGIES)

    res = ex.convergence_runs(setup, setup.ga_settings(ex.QUICK), seeds, strategy=STRATEGIES)
    assert list(res.strategies) == [i for i in range(len(STRATEGIES)) for _ in seeds]
    assert list(res.seeds) == seeds * len(STRATEGIES)
    upd = ex.select_runs(res, res.strategies == 0)
    assert upd.history.best_cost.shape == (len(seeds), ex.QUICK.generations)
    # The tables' costs are the best paths' normalised costs (the paper's columns).
    assert table.rows[0].min_cost == pytest.approx(upd.best_cost.min())
    assert table.rows[0].mean_cost == pytest.approx(upd.best_cost.mean())
    length = upd.best_terms[:, upd.term_names.index("length")]
    assert table.rows[0].mean_length_feasible == pytest.approx(length[upd.feasible].mean()
                                                               if upd.feasible.any()
                                                               else np.nan, nan_ok=True)
    assert table.rows[0].feasible == int(upd.feasible.sum())
    assert table.rows[0].dense_feasible == int(upd.dense_feasible.sum())
    again = ex.strategy_table(setup, seeds, ex.QUICK.generations, result=res)
    assert [r[:-1] for r in again.csv_rows()] == [r[:-1] for r in table.csv_rows()]
    with pytest.raises(ValueError, match="generations"):
        ex.strategy_table(setup, seeds, 7, result=res)
    with pytest.raises(ValueError, match="lacks"):
        ex.strategy_table(setup, seeds, ex.QUICK.generations, result=upd)


def test_script_bad_arguments_exit_nonzero_with_one_line():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"),
                           "--bogus"], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--bogus" in lines[0]


def test_select_runs_carries_every_field():
    """Every per-run field of a Result (the named terms, costs, constraint flags, dense
    re-check, history and final state) is sliced; names and settings are kept."""
    setup = ex.PAPER_SETUPS[0]
    gs = setup.ga_settings(ex.QUICK).replace(population=12, generations=3)
    res = ex.convergence_runs(setup, gs, [0, 1, 2])
    assert res.term_names == ("collision", "clearance", "turning", "length")
    assert res.constraint_names == res.term_names[:3]
    pick = [2, 0]
    sub = ex.select_runs(res, pick)
    same = ex.select_runs(res, np.array([True, False, True]))
    assert list(same.seeds) == [0, 2]
    for f in dataclasses.fields(res):
        a, b = getattr(res, f.name), getattr(sub, f.name)
        if f.name in ("term_names", "constraint_names", "dense_samples", "cost_settings",
                      "ga_settings", "wall_s"):
            assert b == a, f.name
            continue
        a_leaves, b_leaves = (jax.tree.leaves(x) for x in (a, b))
        assert a_leaves and len(a_leaves) == len(b_leaves), f.name
        for x, y in zip(a_leaves, b_leaves, strict=True):
            np.testing.assert_array_equal(np.asarray(y), np.asarray(x)[pick], err_msg=f.name)
    assert sub.best_satisfied.shape == (2, len(res.constraint_names))
    np.testing.assert_array_equal(sub.feasible, res.feasible[pick])
    np.testing.assert_array_equal(sub.dense_feasible, res.dense_feasible[pick])
    assert sub.terms(0) == res.terms(2) and sub.terms(1, dense=True) == res.terms(0, dense=True)
    with pytest.raises(ValueError, match="no runs"):
        ex.select_runs(res, [])
    with pytest.raises(ValueError, match="mask"):
        ex.select_runs(res, np.array([True, False]))
