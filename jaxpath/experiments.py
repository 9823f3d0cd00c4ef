"""The paper's section-4 experiments (figures 3-10, tables 1-2) as batched runs.

What the experiments run is data: :data:`jaxpath.presets.PAPER_SETUPS` (terrains,
endpoints, thresholds, initial control points; re-exported here as :data:`PAPER_SETUPS`),
whose settings are the paper's mode (:data:`jaxpath.presets.PAPER_COST` and
:data:`~jaxpath.presets.PAPER_GA` with each terrain's overrides), and this module's
:data:`FULL` / :data:`QUICK` (population, generations, seeds, the control-point sweep).
:data:`PAPER_TABLES` holds the paper's own table values, written beside ours.

Batching. Only shapes and structure compile (the batch size, population, samples, the
control-point range, which terms exist); terrains of one grid shape, endpoints, seeds,
strategies, ``n_init``, the threshold, weights, band and rates are traced and share a program.
:func:`reproduce` runs the *whole grid* as one :func:`jaxpath.run` call per (terrain,
``n_init``) with all four strategies x all seeds in the batch: every call runs the same
compiled program. From those calls:

- figures 3-6 (convergence) are the ``update`` runs at the setup's ``n_init``,
- tables 1-2 are all four strategies at the setup's ``n_init``,
- figures 7-8 are the best costs over the ``n_init`` sweep.

Normalisation. The paper's tables report normalised costs of exactly 0, which only the
``population`` normalisation (eq. 14 over the current population) produces, so these
experiments use ``CostSettings(normalisation="population")``. With it, the cost of a run's
best path is *relative to that run's final population*: 0 means "best in the population on
every term", not "perfect", and costs are not comparable in absolute terms across runs,
strategies or terrains. That is why the tables also report absolute quantities (feasible runs
at S samples and on the dense re-check, the mean length of the feasible best paths) and why
figures 5-6 show raw penalties and feasibility counts.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

import jaxpath
from jaxpath.costs import CostSettings
from jaxpath.ga import STRATEGIES, GASettings
from jaxpath.io import write_atomic
from jaxpath.presets import PAPER_SETUPS, PaperSetup, paper_setup
from jaxpath.result import Result
from jaxpath.terrain import Terrain

# PAPER_SETUPS and PaperSetup live in jaxpath.presets (settings as data) and are re-exported
# here, where they are run.
__all__ = [
    "FULL",
    "PAPER_SETUPS",
    "PAPER_TABLES",
    "QUICK",
    "STRATEGY_LABELS",
    "PaperSetup",
    "Scale",
    "StrategyRow",
    "StrategyTable",
    "Sweep",
    "control_point_sweep",
    "convergence_runs",
    "paper_terrains",
    "reproduce",
    "select_runs",
    "strategy_table",
]

# ------------------------------------------------------------------------------ settings


@dataclasses.dataclass(frozen=True)
class Scale:
    """How big a reproduction is.

    Attributes:
      population, generations: GA sizes (paper: 200, 1000).
      seeds: independent seeds per strategy (paper: 10).
      sweep: the ``n_init`` values of figures 7-8 (paper: 5..11); the setups' own ``n_init``
        values are always added. All share one compiled program.
    """

    population: int
    generations: int
    seeds: int
    sweep: tuple[int, ...]

    def seed_list(self) -> list[int]:
        return list(range(self.seeds))


#: The paper's scale (section 4).
FULL = Scale(population=200, generations=1000, seeds=10, sweep=tuple(range(5, 12)))
#: A quick reproduction: same terrains, much smaller runs, and only the two sweep points the
#: tables need anyway (each further point is one more compiled program, ~10 s on 2 cores).
QUICK = Scale(population=40, generations=200, seeds=2, sweep=(5, 8))

#: The paper's tables 1-2: ``{terrain: {strategy: (minimum cost, average cost)}}`` over 10
#: seeds at 1000 generations ("smart insert/delete" is ``threshold_insert_delete``).
PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "terrain1": {
        "update": (0.001161, 0.081276),
        "random_insert_delete": (0.0, 0.096683),
        "threshold_insert_delete": (0.0, 0.085790),
        "random_insert_delete_update": (0.0, 0.110593),
    },
    "terrain2": {
        "update": (0.004935, 0.176629),
        "random_insert_delete": (0.0, 0.125249),
        "threshold_insert_delete": (0.001126, 0.104528),
        "random_insert_delete_update": (0.0, 0.112339),
    },
}

#: The paper's names of the strategies.
STRATEGY_LABELS = {
    "update": "update",
    "random_insert_delete": "random insert/delete",
    "threshold_insert_delete": "smart (threshold) insert/delete",
    "random_insert_delete_update": "random insert/delete/update",
}


def _setup(name_or_setup: str | PaperSetup) -> PaperSetup:
    return paper_setup(name_or_setup)


def paper_terrains(quick: bool = False) -> dict[str, Terrain]:
    """The paper's terrains by setup name: terrain 1 midpoint displacement (128 x 128, wrap
    mode), terrain 2 hill (128 x 128). ``quick`` gives the same terrains (quick mode shrinks
    the runs, not the problem)."""
    del quick  # same terrains either way
    return {s.name: s.terrain() for s in PAPER_SETUPS}


# ------------------------------------------------------------------------------ running


def _strategy_names(strategies: str | Iterable[str]) -> tuple[str, ...]:
    names = (strategies,) if isinstance(strategies, str) else tuple(strategies)
    for s in names:
        if s not in STRATEGIES:
            raise ValueError(f"unknown strategy {s!r}; expected one of {STRATEGIES}")
    if not names:
        raise ValueError("give at least one strategy")
    return names


def _seed_list(seeds: int | Iterable[int]) -> list[int]:
    out = list(range(seeds)) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not out:
        raise ValueError("give at least one seed")
    return out


def _grid_run(setup: PaperSetup, terrain: Terrain, cs: CostSettings, gs: GASettings,
              seeds: Sequence[int], strategies: Sequence[str], progress: bool) -> Result:
    """One :func:`jaxpath.run` of every strategy x every seed (strategy-major order)."""
    src, dst = setup.endpoints(terrain)
    all_seeds = np.tile(np.asarray(seeds, np.int64), len(strategies))
    all_strats = [s for s in strategies for _ in seeds]
    t0 = time.perf_counter()
    res = jaxpath.run(terrain, src, dst, cs, gs, all_seeds, strategies=all_strats,
                      progress=progress)
    if progress:
        print(f"[experiments] {setup.name} n_init={gs.n_init}: {all_seeds.size} runs "
              f"({len(strategies)} strategies x {len(seeds)} seeds) in "
              f"{time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return res


#: The fields of a :class:`~jaxpath.result.Result` that describe the whole batch (names,
#: settings, sizes); :func:`select_runs` slices every other field along its run axis.
_BATCH_FIELDS = frozenset({"term_names", "constraint_names", "dense_samples", "cost_settings",
                           "ga_settings", "wall_s"})


def select_runs(result: Result, runs) -> Result:
    """The runs ``runs`` (indices or a boolean mask) of a batch, as a smaller Result.

    Every per-run field (arrays, ``history``, ``final``) is sliced along its leading (run)
    axis; the names, settings, ``dense_samples`` and ``wall_s`` (that of the whole batch)
    are kept.
    """
    n = int(np.shape(result.seeds)[0])
    idx = np.asarray(runs)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"select_runs: a mask of shape {idx.shape} for {n} runs")
        idx = np.flatnonzero(idx)
    idx = idx.astype(np.int64, copy=False).reshape(-1)
    if idx.size == 0:
        raise ValueError("select_runs: no runs selected")

    def take(name):
        def leaf(x):
            x = np.asarray(x)
            if x.ndim == 0 or x.shape[0] != n:
                raise ValueError(f"select_runs: Result.{name} has shape {x.shape}, not a "
                                 f"leading axis of {n} runs")
            return x[idx]
        return leaf

    return dataclasses.replace(result, **{
        f.name: jax.tree.map(take(f.name), getattr(result, f.name))
        for f in dataclasses.fields(result) if f.name not in _BATCH_FIELDS
    })


def _term(result: Result, name: str) -> np.ndarray:
    """``(B,)`` raw term ``name`` of each run's best path (at the GA's S samples)."""
    if name not in result.term_names:
        raise ValueError(f"no {name!r} term among {result.term_names}")
    return np.asarray(result.best_terms)[:, result.term_names.index(name)]


def _violation(result: Result) -> np.ndarray:
    """``(B,)`` sum of the raw hard-constraint terms of each run's best path."""
    return np.sum([_term(result, c) for c in result.constraint_names], axis=0)


def _strategy_runs(result: Result, strategy: str) -> np.ndarray:
    return np.flatnonzero(result.strategies == STRATEGIES.index(strategy))


def convergence_runs(
    setup: str | PaperSetup,
    ga_settings: GASettings | None = None,
    seeds: int | Iterable[int] = 10,
    *,
    strategy: str = "update",
    cost_settings: CostSettings | None = None,
    terrain: Terrain | None = None,
    progress: bool = False,
) -> Result:
    """Figures 3-6: one strategy (the paper: ``update``) over ``seeds`` on one terrain.

    Args:
      setup: a :class:`PaperSetup` or its name.
      ga_settings: default ``setup.ga_settings(FULL)``; its ``n_init`` is replaced by the
        setup's.
      seeds: seeds (or their count).
      strategy: the mutation strategy.
      cost_settings: default ``setup.cost_settings()`` (population normalisation).
      terrain: the setup's terrain, if already generated.
      progress: print progress to stderr.

    Returns:
      The batch's :class:`~jaxpath.result.Result` (``history`` has ``(B, G)`` leaves).
    """
    setup = _setup(setup)
    terrain = setup.terrain() if terrain is None else terrain
    gs = (ga_settings or setup.ga_settings(FULL)).replace(n_init=setup.n_init)
    cs = cost_settings or setup.cost_settings()
    return _grid_run(setup, terrain, cs, gs, _seed_list(seeds), _strategy_names(strategy),
                     progress)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """Figures 7-8: one batch of runs per initial control-point count.

    Attributes:
      setup: the setup's name.
      n_values: the ``n_init`` values, ascending.
      strategies: the strategies run at every ``n_init``.
      results: ``{n_init: Result}`` (each batch strategy-major, seeds inner).
    """

    setup: str
    n_values: tuple[int, ...]
    strategies: tuple[str, ...]
    results: dict[int, Result]

    def best_costs(self, strategy: str = "update") -> np.ndarray:
        """``(len(n_values), seeds)`` (normalised) cost of each run's best path."""
        return np.stack([self.results[n].best_cost[_strategy_runs(self.results[n], strategy)]
                         for n in self.n_values])

    def best_lengths(self, strategy: str = "update") -> np.ndarray:
        """``(len(n_values), seeds)`` raw length (f4) of each run's best path."""
        return np.stack([_term(self.results[n], "length")[_strategy_runs(self.results[n],
                                                                          strategy)]
                         for n in self.n_values])

    def feasible(self, strategy: str = "update") -> np.ndarray:
        """``(len(n_values), seeds)`` bool: best path feasible at S samples."""
        return np.stack([self.results[n].feasible[_strategy_runs(self.results[n], strategy)]
                         for n in self.n_values])

    def summary(self) -> dict[str, Any]:
        """JSON-able per-strategy, per-``n_init`` statistics."""
        out: dict[str, Any] = {}
        for s in self.strategies:
            c, ln, f = self.best_costs(s), self.best_lengths(s), self.feasible(s)
            out[s] = {
                str(n): {
                    "min_cost": float(c[i].min()),
                    "median_cost": float(np.median(c[i])),
                    "mean_cost": float(c[i].mean()),
                    "feasible": int(f[i].sum()),
                    "runs": int(f[i].size),
                    "mean_length_feasible": _nan_none(_mean_or_nan(ln[i][f[i]])),
                }
                for i, n in enumerate(self.n_values)
            }
        return out


def control_point_sweep(
    setup: str | PaperSetup,
    ga_settings: GASettings | None = None,
    seeds: int | Iterable[int] = 10,
    *,
    n_values: Iterable[int] = range(5, 12),
    strategies: str | Iterable[str] = ("update",),
    cost_settings: CostSettings | None = None,
    terrain: Terrain | None = None,
    progress: bool = False,
) -> Sweep:
    """Figures 7-8: best cost against the initial number of control points.

    Each value is one :func:`jaxpath.run` call; ``n_init`` is traced, so all of them (and
    every terrain of the same grid shape) run one compiled program. Each call runs every
    strategy x every seed.
    With ``update`` (the paper's first experiments) only crossover changes a path's count.

    Args:
      setup: a :class:`PaperSetup` or its name.
      ga_settings: default ``setup.ga_settings(FULL)``; ``n_init`` is set per value.
      seeds: seeds (or their count).
      n_values: initial control points to try, each in the setup's ``[min_points,
        max_points]``.
      strategies: strategies to run at every value.
      cost_settings: default ``setup.cost_settings()``.
      terrain: the setup's terrain, if already generated.
      progress: print progress to stderr.

    Returns:
      :class:`Sweep`.
    """
    setup = _setup(setup)
    terrain = setup.terrain() if terrain is None else terrain
    gs0 = ga_settings or setup.ga_settings(FULL)
    cs = cost_settings or setup.cost_settings()
    ns = tuple(sorted({int(n) for n in n_values}))
    if not ns:
        raise ValueError("n_values is empty")
    for n in ns:
        if not cs.min_points <= n <= cs.max_points:
            raise ValueError(f"n_init={n} outside [min_points={cs.min_points}, "
                             f"max_points={cs.max_points}]")
    names = _strategy_names(strategies)
    seeds = _seed_list(seeds)
    results = {n: _grid_run(setup, terrain, cs, gs0.replace(n_init=n), seeds, names, progress)
               for n in ns}
    return Sweep(setup=setup.name, n_values=ns, strategies=names, results=results)


# ------------------------------------------------------------------------------ tables


def _mean_or_nan(x: np.ndarray) -> float:
    return float(np.mean(x)) if np.size(x) else float("nan")


def _nan_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclasses.dataclass(frozen=True)
class StrategyRow:
    """One strategy's line of tables 1-2 (costs: population-normalised, see the module)."""

    strategy: str
    runs: int
    min_cost: float
    mean_cost: float
    paper_min_cost: float | None
    paper_mean_cost: float | None
    feasible: int
    dense_feasible: int
    mean_length_feasible: float
    batch_wall_s: float

    HEADER = ("strategy", "runs", "min_cost", "mean_cost", "paper_min_cost",
              "paper_mean_cost", "feasible_at_S", "feasible_dense", "mean_length_feasible",
              "batch_wall_s")

    def cells(self) -> list[str]:
        """The row as strings, identical in the Markdown and the CSV."""
        def f6(x):
            return "n/a" if x is None or not math.isfinite(x) else f"{x:.6f}"

        return [self.strategy, str(self.runs), f6(self.min_cost), f6(self.mean_cost),
                f6(self.paper_min_cost), f6(self.paper_mean_cost), str(self.feasible),
                str(self.dense_feasible),
                "n/a" if not math.isfinite(self.mean_length_feasible)
                else f"{self.mean_length_feasible:.2f}",
                f"{self.batch_wall_s:.1f}"]


@dataclasses.dataclass(frozen=True)
class StrategyTable:
    """Table 1 or 2: the four strategies on one terrain.

    Attributes:
      setup: the setup's name; title: its title.
      rows: one :class:`StrategyRow` per strategy, in :data:`STRATEGIES` order.
      seeds: seeds per strategy; generations, population: the GA's sizes.
      samples, dense_samples: the cost's S and the dense re-check's samples.
      normalisation: the cost normalisation the GA ran with.
    """

    setup: str
    title: str
    rows: tuple[StrategyRow, ...]
    seeds: tuple[int, ...]
    generations: int
    population: int
    samples: int
    dense_samples: int
    normalisation: str

    def markdown(self, number: int | None = None) -> str:
        """The table as Markdown, with a caption."""
        cap = f"Table {number}: " if number is not None else ""
        lines = [
            f"### {cap}{self.title}",
            "",
            f"{len(self.seeds)} seeds x {len(self.rows)} strategies in one batch, population "
            f"{self.population}, {self.generations} generations, S = {self.samples} samples "
            f"(dense re-check: {self.dense_samples}); costs normalised over the final "
            f"population (`{self.normalisation}`). `paper_*`: the paper's table.",
            "",
            "| " + " | ".join(StrategyRow.HEADER) + " |",
            "|" + "|".join("---" if i == 0 else "---:" for i in range(len(StrategyRow.HEADER)))
            + "|",
        ]
        lines += ["| " + " | ".join(r.cells()) + " |" for r in self.rows]
        return "\n".join(lines) + "\n"

    def csv_rows(self) -> list[list[str]]:
        """``[terrain, *cells]`` per row (the header is ``["terrain", *StrategyRow.HEADER]``)."""
        return [[self.setup, *r.cells()] for r in self.rows]

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["rows"] = [{k: (_nan_none(v) if isinstance(v, float) else v)
                      for k, v in dataclasses.asdict(r).items()} for r in self.rows]
        return d


def strategy_table(
    setup: str | PaperSetup,
    seeds: int | Iterable[int] = 10,
    generations: int = 1000,
    *,
    ga_settings: GASettings | None = None,
    cost_settings: CostSettings | None = None,
    terrain: Terrain | None = None,
    result: Result | None = None,
    progress: bool = False,
) -> StrategyTable:
    """Tables 1-2: all four strategies x ``seeds`` in ONE :func:`jaxpath.run` call.

    Per strategy: minimum and mean (population-normalised) cost of the runs' best paths,
    runs whose best path is feasible at S samples and on the dense re-check
    (``Result.dense_feasible``), the mean length of the feasible (at S) best paths, and the
    batch's wall time (compile included; the four strategies share it).

    Args:
      setup: a :class:`PaperSetup` or its name.
      seeds: seeds per strategy (or their count); the same seeds for every strategy, so the
        strategies start from the same initial populations.
      generations: GA generations (paper: 1000).
      ga_settings: default ``setup.ga_settings(FULL)``; ``n_init`` is the setup's and
        ``generations`` the argument.
      cost_settings: default ``setup.cost_settings()`` (population normalisation).
      terrain: the setup's terrain, if already generated.
      result: an existing batch of all four strategies x ``seeds`` (e.g. from
        :func:`control_point_sweep` at the setup's ``n_init``) to tabulate instead of
        running.
      progress: print progress to stderr.

    Returns:
      :class:`StrategyTable`.
    """
    setup = _setup(setup)
    seeds = _seed_list(seeds)
    if result is None:
        terrain = setup.terrain() if terrain is None else terrain
        gs = (ga_settings or setup.ga_settings(FULL)).replace(n_init=setup.n_init,
                                                              generations=int(generations))
        cs = cost_settings or setup.cost_settings()
        result = _grid_run(setup, terrain, cs, gs, seeds, STRATEGIES, progress)
    elif result.ga_settings.generations != generations:
        raise ValueError(f"result ran {result.ga_settings.generations} generations, "
                         f"not {generations}")
    paper = PAPER_TABLES.get(setup.name, {})
    rows = []
    for s in STRATEGIES:
        idx = _strategy_runs(result, s)
        if idx.size != len(seeds) or set(result.seeds[idx].tolist()) != set(seeds):
            raise ValueError(f"result lacks the runs of strategy {s!r} for seeds {seeds}")
        cost = result.best_cost[idx]
        feas = result.feasible[idx]
        pmin, pmean = paper.get(s, (None, None))
        rows.append(StrategyRow(
            strategy=s, runs=int(idx.size), min_cost=float(cost.min()),
            mean_cost=float(cost.mean()), paper_min_cost=pmin, paper_mean_cost=pmean,
            feasible=int(feas.sum()), dense_feasible=int(result.dense_feasible[idx].sum()),
            mean_length_feasible=_mean_or_nan(_term(result, "length")[idx][feas]),
            batch_wall_s=float(result.wall_s),
        ))
    return StrategyTable(
        setup=setup.name, title=setup.title, rows=tuple(rows), seeds=tuple(seeds),
        generations=result.ga_settings.generations, population=result.ga_settings.population,
        samples=result.cost_settings.samples, dense_samples=int(result.dense_samples),
        normalisation=result.cost_settings.normalisation,
    )


# ------------------------------------------------------------------------------ figures


def _pick_sample(result: Result, idx: np.ndarray) -> int:
    """The most presentable run among ``idx``: dense-feasible first, then feasible at S,
    then the least constraint violation, then the shortest path."""
    violation, length = _violation(result), _term(result, "length")
    key = [(not result.dense_feasible[i], not result.feasible[i], float(violation[i]),
            float(length[i])) for i in idx]
    return int(idx[min(range(len(idx)), key=key.__getitem__)])


def _feasibility_word(result: Result, i: int) -> str:
    if result.dense_feasible[i]:
        return "feasible (dense re-check)"
    return "feasible at S samples only" if result.feasible[i] else "infeasible"


def _sweep_figure(sweep: Sweep, title: str):
    """Two panels against ``n_init``: the best path's cost and its length."""
    from jaxpath import plotting  # matplotlib only where a figure is drawn

    fig = plotting._new_figure((11.0, 5.0))
    ax_c, ax_l = fig.subplots(1, 2)
    ns = np.asarray(sweep.n_values)
    markers = ("o", "s", "^", "D")
    for j, s in enumerate(sweep.strategies):
        colour = f"C{j}"
        main = s == "update"
        c, ln, f = sweep.best_costs(s), sweep.best_lengths(s), sweep.feasible(s)
        lw, alpha = (2.0, 1.0) if main else (1.0, 0.7)
        label = STRATEGY_LABELS[s]
        ax_c.plot(ns, np.median(c, axis=1), color=colour, marker=markers[j % 4], lw=lw,
                  alpha=alpha, label=f"{label} (median)")
        if main and c.shape[1] > 1:
            lo, hi = np.percentile(c, [10, 90], axis=1)
            ax_c.fill_between(ns, lo, hi, color=colour, alpha=0.2, lw=0,
                              label=f"{label}: 10-90 %")
        for i, n in enumerate(ns):
            jitter = (j - 1.5) * 0.06
            ax_c.plot(np.full(c.shape[1], n + jitter), c[i], ls="none", marker=".",
                      color=colour, alpha=0.45, ms=4)
            fe = f[i]
            ax_l.plot(np.full(fe.sum(), n + jitter), ln[i][fe], ls="none",
                      marker=markers[j % 4], color=colour, alpha=0.8, ms=5)
            ax_l.plot(np.full((~fe).sum(), n + jitter), ln[i][~fe], ls="none",
                      marker=markers[j % 4], mfc="none", color=colour, alpha=0.8, ms=5)
        ax_l.plot([], [], ls="none", marker=markers[j % 4], color=colour, label=label)
    ax_l.plot([], [], ls="none", marker="o", color="0.3", label="feasible at S")
    ax_l.plot([], [], ls="none", marker="o", mfc="none", color="0.3", label="infeasible")
    for ax in (ax_c, ax_l):
        ax.set_xticks(ns)
        ax.set_xlabel("initial control points n_init")
        ax.grid(True, alpha=0.3)
    ax_c.set_ylabel("best path's normalised cost (population)")
    ax_c.set_title("cost of the best path")
    ax_c.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=2,
                frameon=False)
    ax_l.set_ylabel("length f4 of the best path")
    ax_l.set_title("length of the best path")
    ax_l.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=3,
                frameon=False)
    fig.suptitle(title)
    return fig


def _two_panel(setups, draw, title: str, figsize=(11.0, 4.2)):
    from jaxpath import plotting

    fig = plotting._new_figure(figsize)
    axes = fig.subplots(1, len(setups), squeeze=False)[0]
    for ax, s in zip(axes, setups, strict=True):
        draw(ax, s)
    fig.suptitle(title)
    return fig


# ------------------------------------------------------------------------------ reproduce


def _text_writer(text: str):
    return lambda f: f.write(text.encode())


def _csv_text(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def reproduce(out_dir: str | Path, quick: bool = False, progress: bool = False
              ) -> dict[str, Path]:
    """Run the paper's section-4 experiments and write figures, tables and a summary.

    One :func:`jaxpath.run` call per (terrain, ``n_init``) with all four strategies x all
    seeds (see the module docstring); every file is written atomically.

    Writes into ``out_dir``:
      ``fig2_terrains.png``, ``fig3_mean_cost.png``, ``fig4_best_cost.png``,
      ``fig5_penalties.png``, ``fig6_feasibility.png``, ``fig7_control_points_terrain1.png``,
      ``fig8_control_points_terrain2.png``, ``fig9_path_terrain1.png``,
      ``fig10_path_terrain2.png``, ``fig9b_plan_profile_terrain1.png``,
      ``fig10b_plan_profile_terrain2.png``, ``tables.md``, ``tables.csv``, ``summary.json``.

    Args:
      out_dir: output folder (created).
      quick: :data:`QUICK` instead of :data:`FULL` (same terrains).
      progress: print each batch's progress to stderr.

    Returns:
      ``{key: path}`` of everything written (keys ``fig2`` .. ``fig10b``, ``tables_md``,
      ``tables_csv``, ``summary``).
    """
    from jaxpath import plotting

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scale = QUICK if quick else FULL
    seeds = scale.seed_list()
    terrains = paper_terrains(quick)
    written: dict[str, Path] = {}

    def put(key: str, name: str, writer) -> None:
        path = out / name
        if callable(writer):
            write_atomic(path, writer)
        else:
            plotting.save_figure(writer, path)
        written[key] = path
        print(f"wrote {key:>10}: {path}", flush=True)

    sweeps: dict[str, Sweep] = {}
    tables: dict[str, StrategyTable] = {}
    conv: dict[str, Result] = {}
    batches = []
    for setup in PAPER_SETUPS:
        t = terrains[setup.name]
        gs = setup.ga_settings(scale)
        cs = setup.cost_settings("population")
        sw = control_point_sweep(setup, gs, seeds, n_values=set(scale.sweep) | {setup.n_init},
                                 strategies=STRATEGIES, cost_settings=cs, terrain=t,
                                 progress=progress)
        sweeps[setup.name] = sw
        for n, r in sw.results.items():
            batches.append({"terrain": setup.name, "n_init": n, "runs": int(r.seeds.size),
                            "wall_s": round(float(r.wall_s), 3),
                            "dense_samples": int(r.dense_samples),
                            "program": [repr(r.cost_settings), repr(r.ga_settings),
                                        int(r.seeds.size), list(t.shape)]})
        base = sw.results[setup.n_init]
        tables[setup.name] = strategy_table(setup, seeds, scale.generations, result=base)
        conv[setup.name] = select_runs(base, _strategy_runs(base, "update"))

    t_runs = time.perf_counter() - t_start
    setups = PAPER_SETUPS
    by = {s.name: s for s in setups}

    # Figure 2: the terrains.
    def draw_terrain(ax, s):
        plotting.plot_path_3d(terrains[s.name], [], ax=ax, title=s.title)

    fig = plotting._new_figure((12.0, 5.2))
    for i, s in enumerate(setups):
        ax = fig.add_subplot(1, len(setups), i + 1, projection="3d", computed_zorder=False)
        draw_terrain(ax, s)
    fig.suptitle("The test terrains (paper fig. 2)")
    put("fig2", "fig2_terrains.png", fig)

    n_conv = len(seeds)
    put("fig3", "fig3_mean_cost.png", _two_panel(
        setups, lambda ax, s: plotting.plot_convergence(
            conv[s.name].history, ax=ax, series=("mean",),
            title=f"{s.title}, n_init={s.n_init}"),
        f"Mean cost of the population per generation (paper fig. 3; update mutation, "
        f"{n_conv} seeds; normalised over the current population)"))
    fig = plotting._new_figure((11.0, 7.4))
    axes = fig.subplots(2, len(setups), sharex="col")
    for j, s in enumerate(setups):
        plotting.plot_convergence(conv[s.name].history, ax=axes[0, j], series=("best",),
                                  title=f"{s.title}, n_init={s.n_init}")
        axes[0, j].set_xlabel("")
        plotting.plot_best_length(conv[s.name].history, ax=axes[1, j],
                                  names=conv[s.name].term_names)
    fig.suptitle(f"Best path per generation (paper fig. 4; update mutation, {n_conv} seeds).\n"
                 "Top: its cost, normalised over the current population (relative, so it "
                 "can rise); bottom: its raw length.", fontsize=10)
    put("fig4", "fig4_best_cost.png", fig)
    put("fig5", "fig5_penalties.png", _two_panel(
        setups, lambda ax, s: plotting.plot_penalties(
            conv[s.name].history, ax=ax, run=0,
            title=f"{s.title}, seed {int(conv[s.name].seeds[0])}",
            names=conv[s.name].term_names, constraints=conv[s.name].constraint_names),
        "Hard-constraint penalties of the best path (paper fig. 5; update mutation)"))
    put("fig6", "fig6_feasibility.png", _two_panel(
        setups, lambda ax, s: plotting.plot_feasibility(
            conv[s.name].history, scale.population, ax=ax, title=s.title,
            constraints=conv[s.name].constraint_names),
        f"Individuals satisfying each constraint (paper fig. 6; update mutation, "
        f"median of {n_conv} seeds)"))
    for num, s in zip((7, 8), setups, strict=True):
        put(f"fig{num}", f"fig{num}_control_points_{s.name}.png", _sweep_figure(
            sweeps[s.name], f"{s.title}: best path against the initial control points "
            f"(paper fig. {num}; {len(seeds)} seeds per point)"))
    for num, s in zip((9, 10), setups, strict=True):
        base = sweeps[s.name].results[s.n_init]
        length = _term(base, "length")
        paths, labels = [], []
        for strat in STRATEGIES:
            i = _pick_sample(base, _strategy_runs(base, strat))
            paths.append(base.path(i))
            labels.append(f"{STRATEGY_LABELS[strat]}, seed {int(base.seeds[i])}, "
                          f"L={length[i]:.0f}, {_feasibility_word(base, i)}")
        put(f"fig{num}", f"fig{num}_path_{s.name}.png", plotting.plot_path_3d(
            terrains[s.name], paths, labels=labels,
            title=f"{s.title}: best path of each strategy (paper fig. {num})"))
        best = _pick_sample(base, np.arange(base.seeds.size))
        put(f"fig{num}b", f"fig{num}b_plan_profile_{s.name}.png", plotting.plot_plan_profile(
            terrains[s.name], base.path(best), base.cost_settings,
            title=f"{s.title}: {STRATEGY_LABELS[STRATEGIES[int(base.strategies[best])]]}, "
                  f"seed {int(base.seeds[best])}, length {length[best]:.1f}, "
                  f"{_feasibility_word(base, best)}"))

    # Tables.
    constraints = ", ".join(f"`{c}`" for c in conv[setups[0].name].constraint_names)
    md = ["# Tables 1-2: the four mutation strategies", "",
          "Costs are the GA's `population` normalisation (eq. 14 over the population, which "
          "the paper's exact zeros imply): the cost of a run's best path is relative to that "
          "run's final population, so 0 means best in the population on every term. "
          f"`feasible_at_S`: runs whose best path meets every hard constraint ({constraints}) "
          "at the cost's S samples; `feasible_dense`: on the dense re-check. "
          "`mean_length_feasible`: mean raw `length` (f4) of the best paths feasible at S. "
          "`batch_wall_s`: the whole batch of all four strategies (one compiled program, "
          "compile included).", ""]
    if quick:
        md += [f"**Quick mode** (population {scale.population}, {scale.generations} "
               f"generations, {scale.seeds} seeds): not comparable with the paper's values.",
               ""]
    for num, s in enumerate(setups, start=1):
        md.append(tables[s.name].markdown(num))
    put("tables_md", "tables.md", _text_writer("\n".join(md)))
    csv_rows = [row for s in setups for row in tables[s.name].csv_rows()]
    put("tables_csv", "tables.csv",
        _text_writer(_csv_text(["terrain", *StrategyRow.HEADER], csv_rows)))

    programs = {json.dumps(b["program"]) for b in batches}
    summary = {
        "format": "jaxpath-paper-reproduction",
        "quick": bool(quick),
        "scale": dataclasses.asdict(scale),
        "normalisation": "population",
        "setups": [{**dataclasses.asdict(s), "generator_kwargs": dict(s.generator_kwargs),
                    "ga_overrides": dict(s.ga_overrides),
                    "source": by[s.name].endpoints(terrains[s.name])[0].tolist(),
                    "destination": by[s.name].endpoints(terrains[s.name])[1].tolist()}
                   for s in setups],
        "paper_tables": PAPER_TABLES,
        "tables": {k: v.as_dict() for k, v in tables.items()},
        "sweep": {k: v.summary() for k, v in sweeps.items()},
        "convergence": {
            k: {"final_best_cost_median": float(np.median(r.history.best_cost[:, -1])),
                "final_mean_cost_median": float(np.median(r.history.mean_cost[:, -1])),
                "final_feasible_individuals_median": float(np.median(r.history.feasible[:, -1])),
                "best_feasible_runs": int(r.feasible.sum()), "runs": int(r.seeds.size)}
            for k, r in conv.items()
        },
        "batches": [{k: v for k, v in b.items() if k != "program"} for b in batches],
        "compiled_programs": len(programs),
        "jax_version": jax.__version__,
        "devices": [str(d) for d in jax.devices()],
        "wall_s": None,
        "runs_wall_s": None,
        "files": {},
    }
    summary["wall_s"] = round(time.perf_counter() - t_start, 2)
    summary["runs_wall_s"] = round(t_runs, 2)
    summary["files"] = {k: p.name for k, p in written.items()} | {"summary": "summary.json"}
    put("summary", "summary.json", _text_writer(json.dumps(summary, indent=2) + "\n"))
    print(f"reproduction ({'quick' if quick else 'full'}) done in "
          f"{time.perf_counter() - t_start:.1f} s: {len(written)} files in {out}", flush=True)
    return written
