"""The GA loop and batched runs: elitism, search quality, determinism, io, bad input."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import count_compiles

import jaxpath
from jaxpath import ga, io, planner
from jaxpath.costs import CostSettings
from jaxpath.ga import GASettings

TERRAIN = jaxpath.terrain.hill(size=32, iterations=20, min_radius=3, max_radius=10,
                               height_range=30.0, seed=1)
H = np.asarray(TERRAIN.heights)
SRC = (1.0, 1.0, float(H[1, 1]) + 7.0)  # mid-band: an endpoint must itself be feasible
DST = (30.0, 30.0, float(H[30, 30]) + 7.0)
CS = CostSettings(d_min=2.0, d_max=12.0, samples=32, min_points=4, max_points=8)
GS = GASettings(population=32, generations=80, n_init=5, offspring_pairs=4,
                ranking="feasible_first")
SEEDS = [0, 1, 2, 3]


@pytest.fixture(scope="module")
def batch() -> jaxpath.Result:
    return jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS)


def _problem(cs: CostSettings = CS) -> ga.Problem:
    return ga.Problem(terrain=TERRAIN, mission=cs.mission(SRC, DST), terms=cs.terms())


def _cfg(gs: GASettings, cs: CostSettings = CS) -> ga.Config:
    return ga.Config(cost=cs.config(), ga=gs.config())


def _init(seeds, gs: GASettings, n_init: int | None = None, threshold: int | None = None):
    """The planner's compiled initial populations of ``seeds`` (strategy 0)."""
    n = gs.n_init if n_init is None else n_init
    return planner._init_batch(
        jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds)), _problem(),
        jnp.zeros(len(seeds), jnp.int32), jnp.int32(n),
        jnp.int32(n if threshold is None else threshold), gs.params(), cfg=_cfg(gs),
        batched_terrain=False, batching="map")


def test_elitism_best_cost_never_increases():
    gs = dataclasses.replace(GS, ranking="weighted", generations=40)
    r = jaxpath.run(TERRAIN, SRC, DST, CS, gs, SEEDS)
    best = r.history.best_cost
    assert best.shape == (len(SEEDS), gs.generations)
    assert (np.diff(best, axis=1) <= 0).all()
    assert (best[:, -1] < best[:, 0]).all()
    np.testing.assert_allclose(best[:, -1], r.final.cost.min(axis=1))


def test_feasible_first_never_loses_a_feasible_best(batch):
    h = batch.history
    best_feasible = (h.best_terms[..., :3] == 0).all(axis=-1)
    # Once the best is feasible it stays feasible, and from then on its cost never rises.
    assert (np.diff(best_feasible.astype(int), axis=1) >= 0).all()
    both = best_feasible[:, 1:] & best_feasible[:, :-1]
    assert (np.diff(h.best_cost, axis=1)[both] <= 0).all()


def test_records_are_consistent_with_the_final_population(batch):
    h = batch.history
    flags = batch.final.satisfied
    np.testing.assert_array_equal(h.satisfied[:, -1], flags.sum(axis=1))
    np.testing.assert_array_equal(h.feasible[:, -1], flags.all(axis=2).sum(axis=1))
    assert ((h.best_count >= CS.min_points) & (h.best_count <= CS.max_points)).all()
    # Every live chromosome keeps source first, destination last and a count in range.
    f = batch.final
    assert ((f.counts >= CS.min_points) & (f.counts <= CS.max_points)).all()
    np.testing.assert_allclose(f.points[:, :, 0], np.broadcast_to(SRC, f.points[:, :, 0].shape))
    last = np.take_along_axis(f.points, (f.counts - 1)[..., None, None], axis=2)[:, :, 0]
    np.testing.assert_allclose(last, np.broadcast_to(DST, last.shape), rtol=1e-6)


def test_ga_finds_feasible_paths_and_beats_random_search(batch):
    assert batch.feasible.mean() >= 0.75
    # Eight GA runs (the batch's four and four more of the same shape, so no new compile)
    # against random search with the same number of evaluations: initial populations that
    # large. Per-seed pairs are noisy on this small terrain; medians are not.
    more = jaxpath.run(TERRAIN, SRC, DST, CS, GS, [s + len(SEEDS) for s in SEEDS])
    ga_best = np.concatenate([batch.best_cost, more.best_cost])
    evals = GS.population + 2 * 2 * GS.offspring_pairs * GS.generations
    state = _init(np.arange(100, 100 + ga_best.size), dataclasses.replace(GS, population=evals))
    random_best = np.asarray(state.cost).min(axis=1)
    assert np.median(ga_best) < np.median(random_best)


def test_same_seeds_same_result_and_run_i_alone_equals_run_i_in_batch(batch):
    again = jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS)
    np.testing.assert_array_equal(again.best_points, batch.best_points)
    np.testing.assert_array_equal(again.history.best_cost, batch.history.best_cost)
    alone = jaxpath.run(TERRAIN, SRC, DST, CS, GS, [SEEDS[2]])
    for a, b in zip(jax.tree.leaves(alone.final), jax.tree.leaves(batch.final), strict=True):
        np.testing.assert_array_equal(a[0], b[2])
    for a, b in zip(jax.tree.leaves(alone.history), jax.tree.leaves(batch.history),
                    strict=True):
        np.testing.assert_array_equal(a[0], b[2])
    np.testing.assert_array_equal(alone.best_points[0], batch.best_points[2])


def test_draw_blocks_and_rescore_blocks_do_not_change_a_run(monkeypatch):
    # λ = 12 at rate 0.5 mutates up to 24 children a generation: re-score blocks of 8 (the
    # blocked path) against a block of all 24 (which takes the one-loop-body path of small
    # λ: this is the test that the two agree), and uniforms drawn 3 generations at a time
    # against all 12 at once.
    gs = dataclasses.replace(GS, offspring_pairs=12, mutation_rate=0.5, generations=12)
    key = jax.random.PRNGKey(5)

    def final(rescore: int, draw: int):
        monkeypatch.setattr(ga, "RESCORE_BLOCK", rescore)
        monkeypatch.setattr(ga, "DRAW_BLOCK", draw)
        cfg = _cfg(gs)
        f = jax.jit(lambda k, prob, par: ga.run_scan(
            ga.init(k, prob, cfg, par, 0, gs.n_init, gs.n_init), prob, cfg, par,
            gs.generations))
        return f(key, _problem(), gs.params())

    per_gen = 12 * (2 * gs.tournament + 2) + 24 * (2 + ga.ops.MUTATION_UNIFORMS)
    one = final(1000, 1 << 20)
    blocked = final(8, 3 * per_gen)
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(blocked), strict=True):
        np.testing.assert_array_equal(a, b)


def test_second_run_with_same_shapes_does_not_recompile(batch):
    with count_compiles() as compiled:
        jaxpath.run(TERRAIN, SRC, DST, CS, GS, [10, 11, 12, 13])
    assert compiled == []


def test_changing_weights_band_angle_margin_and_rates_compiles_nothing(batch):
    # Every traced number at once, against the batch's program: nothing compiles again.
    cs = CS.replace(weights=(2.0, 1.0, 0.5, 3.0), d_min=1.5, d_max=14.0, min_angle_deg=100.0,
                    margin=0.5, z_ceiling=80.0)
    gs = GS.replace(crossover_rate=0.6, mutation_rate=0.45, update_step=0.2, update_noise=0.1,
                    smooth_rate=0.3, anneal_final=0.5)
    with count_compiles() as compiled:
        r = jaxpath.run(TERRAIN, SRC, DST, cs, gs, SEEDS)
    assert compiled == []
    assert not np.array_equal(r.final.points, batch.final.points)  # the numbers took effect
    # A new shape does compile (the counter counts).
    with count_compiles() as compiled:
        jaxpath.run(TERRAIN, SRC, DST, CS, GS.replace(population=24, generations=2), SEEDS)
    assert compiled


def test_the_scan_compiled_ahead_is_the_one_the_run_uses():
    with count_compiles() as compiled:  # new shapes: each program compiles exactly once
        jaxpath.run(TERRAIN, SRC, DST, CS, GS.replace(population=20, generations=3), SEEDS)
    assert sum("_scan_runs" in name for name in compiled) == 1, compiled
    assert sum("_init_runs" in name for name in compiled) == 1, compiled
    # The certificate's program, compiled while the scan compiles, is the one certify runs
    # (its shapes do not depend on the population, so an earlier test may have compiled it).
    assert sum("_clearance_range" in name for name in compiled) <= 1, compiled


@pytest.mark.parametrize("ranking", ["weighted", "feasible_first"])
def test_vmapped_runs_equal_mapped_runs(ranking):
    # vmap changes XLA's vectorisation and with it the last bits of float sums; the runs'
    # decisions agree on this problem, and their numbers within float32 rounding.
    gs = GS.replace(generations=30, ranking=ranking)
    mapped = jaxpath.run(TERRAIN, SRC, DST, CS, gs, SEEDS, batching="map")
    vmapped = jaxpath.run(TERRAIN, SRC, DST, CS, gs, SEEDS, batching="vmap")
    np.testing.assert_array_equal(vmapped.final.counts, mapped.final.counts)
    np.testing.assert_allclose(vmapped.final.points, mapped.final.points, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(vmapped.history.best_cost, mapped.history.best_cost,
                               rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(vmapped.dense_feasible, mapped.dense_feasible)


def test_bad_batching_is_refused():
    with pytest.raises(ValueError, match="batching='pmap'"):
        jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS, batching="pmap")


def test_n_init_and_threshold_share_one_program_and_take_effect():
    # No crossover: counts then change only by the threshold's insertions or deletions.
    gs = dataclasses.replace(GS, generations=30, strategy="threshold_insert_delete",
                             crossover_rate=0.0)
    a = jaxpath.run(TERRAIN, SRC, DST, CS, gs.replace(n_init=4), SEEDS)
    with count_compiles() as compiled:
        b = jaxpath.run(TERRAIN, SRC, DST, CS, gs.replace(n_init=7, threshold=8), SEEDS)
        c = jaxpath.run(TERRAIN, SRC, DST, CS, gs.replace(n_init=7, threshold=4), SEEDS)
    assert compiled == []
    # The traced n_init makes the initial population (same compiled init, other values).
    for n in (4, 7):
        init = _init(SEEDS, gs, n_init=n)
        assert (np.asarray(init.counts) == n).all()
        pts = np.asarray(init.points)
        np.testing.assert_allclose(pts[:, :, n - 1:], np.broadcast_to(DST, pts[:, :, n - 1:].shape))
    # Threshold 8 = max_points only ever inserts, threshold 4 = min_points only deletes.
    assert (a.final.threshold == 4).all() and (b.final.threshold == 8).all()
    assert b.final.counts.min() >= 7 and b.final.counts.max() == 8
    assert c.final.counts.max() == 7 and c.final.counts.min() < 7


def test_strategies_share_one_program_and_differ():
    gs = dataclasses.replace(GS, generations=30)
    strategies = list(ga.STRATEGIES)
    r = jaxpath.run(TERRAIN, SRC, DST, CS, gs, [5] * 4, strategies=strategies)
    with count_compiles() as compiled:
        r2 = jaxpath.run(TERRAIN, SRC, DST, CS, gs, [6] * 4, strategies=strategies[::-1])
    assert compiled == []
    # Same seed, different strategies: different searches.
    for i in range(1, 4):
        assert not np.array_equal(r.final.points[0], r.final.points[i])
    # Strategy i in a mixed batch equals it alone.
    alone = jaxpath.run(TERRAIN, SRC, DST, CS, gs, [6], strategies="update")
    np.testing.assert_array_equal(alone.final.points[0], r2.final.points[3])


@pytest.mark.filterwarnings("ignore:.*outside the clearance band")
def test_batched_terrains_run_as_one_program():
    other = jaxpath.terrain.hill(size=32, iterations=20, min_radius=3, max_radius=10,
                                 height_range=30.0, seed=2)
    stack = jax.tree.map(lambda a, b: jnp.stack([a, b]), TERRAIN, other)
    src = (1.0, 1.0, 40.0)
    dst = (30.0, 30.0, 40.0)
    gs = dataclasses.replace(GS, generations=20)
    both = jaxpath.run(stack, src, dst, CS, gs, [0, 0])
    alone = jaxpath.run(other, src, dst, CS, gs, [0])
    np.testing.assert_array_equal(both.final.points[1], alone.final.points[0])
    np.testing.assert_array_equal(both.dense[1], alone.dense[0])


def test_save_load_and_resume_are_identical(batch, tmp_path):
    npz, js = jaxpath.save_result(batch, tmp_path / "run")
    back = jaxpath.load_result(js)
    for f in ("best_points", "best_counts", "best_terms", "dense", "seeds", "strategies"):
        np.testing.assert_array_equal(getattr(back, f), getattr(batch, f))
    for a, b in zip(jax.tree.leaves(back.history), jax.tree.leaves(batch.history), strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(jax.tree.leaves(back.final), jax.tree.leaves(batch.final), strict=True):
        np.testing.assert_array_equal(a, b)
    assert (back.cost_settings, back.ga_settings) == (CS, GS)
    assert not list(tmp_path.glob(".*tmp"))  # no temporary files left behind

    ck = tmp_path / "ck.npz"
    half = dataclasses.replace(GS)  # same settings; stop after the first chunk by hand
    state = _init(SEEDS, half)
    state, rec = planner._scan_batch(state, _problem(), half.params(), cfg=_cfg(half),
                                     length=40, batched_terrain=False, batching="map")
    io.save_checkpoint(ck, jax.device_get(state), [jax.device_get(rec)], np.asarray(SEEDS),
                       np.zeros(4, int), CS, half)
    resumed = jaxpath.run(TERRAIN, SRC, DST, CS, half, SEEDS, chunk=40, resume=ck)
    np.testing.assert_array_equal(resumed.final.points, batch.final.points)
    np.testing.assert_array_equal(resumed.history.best_cost, batch.history.best_cost)
    # Chunked scanning with checkpoints ends identical to one scan.
    ck2 = tmp_path / "ck2.npz"
    chunked = jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS, chunk=40, checkpoint=ck2)
    np.testing.assert_array_equal(chunked.final.points, batch.final.points)
    assert ck2.is_file()


def test_results_and_checkpoints_of_older_versions_are_refused(batch, tmp_path):
    # Version 5 adds the constraint terms' certificates; 4 had none, 3 four fixed columns.
    npz, js = jaxpath.save_result(batch, tmp_path / "old")
    meta = json.loads(js.read_text())
    js.write_text(json.dumps({**meta, "format_version": 4}))
    with pytest.raises(ValueError, match="format version 4; this jaxpath reads version 5"):
        jaxpath.load_result(js)
    ck = tmp_path / "ck.npz"
    jaxpath.run(TERRAIN, SRC, DST, CS, dataclasses.replace(GS, generations=2), SEEDS,
                checkpoint=ck)
    with np.load(ck) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["meta"] = np.asarray(json.dumps({**json.loads(str(arrays["meta"])),
                                            "format_version": 4}))
    np.savez(ck, **arrays)
    with pytest.raises(ValueError, match="checkpoint of version 5 .version 4"):
        jaxpath.run(TERRAIN, SRC, DST, CS, dataclasses.replace(GS, generations=2), SEEDS,
                    resume=ck)


def test_resume_refuses_other_settings(batch, tmp_path):
    ck = tmp_path / "ck.npz"
    jaxpath.run(TERRAIN, SRC, DST, CS, dataclasses.replace(GS, generations=2), SEEDS,
                checkpoint=ck)
    with pytest.raises(ValueError, match="other settings"):
        jaxpath.run(TERRAIN, SRC, DST, CS, GS, SEEDS, resume=ck)


def test_an_endpoint_outside_the_band_warns():
    low = (30.0, 30.0, float(H[30, 30]) + 0.5)
    with pytest.warns(UserWarning, match="destination=.*outside the clearance band"):
        jaxpath.run(TERRAIN, SRC, low, CS, dataclasses.replace(GS, generations=1), [0])


def test_progress_is_printed_per_chunk(capsys):
    gs = dataclasses.replace(GS, generations=20)
    jaxpath.run(TERRAIN, SRC, DST, CS, gs, [0], chunk=10, progress=True)
    err = capsys.readouterr().err
    assert "generation 10/20" in err and "generation 20/20" in err


def test_dense_check_catches_what_the_samples_miss():
    # A spike between two samples of a path flying low over flat ground.
    h = np.zeros((40, 40), np.float32)
    t = jaxpath.Terrain.from_array(h)
    cs = CostSettings(d_min=1.0, d_max=10.0, samples=5, min_points=4, max_points=4)
    p = np.array([[[0, 20, 3], [13, 20, 3], [26, 20, 3], [39, 20, 3]]], np.float32)
    sx = np.asarray(jaxpath.sample_curve(p, np.array([4]), cs))[0, :, 0]
    mid = int(round((sx[1] + sx[2]) / 2))
    h[18:23, mid] = 2.9  # under 3 above ground at no sample's neighbourhood
    t = jaxpath.Terrain.from_array(h)
    coarse = jaxpath.evaluate(t, p, np.array([4]), cs)
    assert bool(coarse.feasible[0])
    raw, satisfied, n = jaxpath.dense_check(t, p, np.array([4]), cs)
    assert n >= 20 * cs.samples
    assert not satisfied[0].all() and raw[0, 1] > 0  # the clearance term


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(population=4, tournament=5), "population=4"),
        (dict(population=1, tournament=1), "population=1"),
        (dict(crossover_rate=1.5), "crossover_rate=1.5"),
        (dict(mutation_rate=-0.1), "mutation_rate=-0.1"),
        (dict(generations=0), "generations=0"),
        (dict(strategy="swap"), "strategy='swap'"),
        (dict(offspring_pairs=32), "offspring_pairs=32"),
        (dict(ranking="best"), "ranking='best'"),
    ],
)
def test_bad_ga_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(GS, **kwargs)


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(gs=dataclasses.replace(GS, n_init=9)), "n_init=9"),
        (dict(gs=dataclasses.replace(GS, threshold=3)), "threshold=3"),
        (dict(source=(-5.0, 1.0, 50.0)), "outside the terrain"),
        (dict(destination=(30.0, 30.0, float(H[30, 30]) - 1)), "not above the ground"),
        (dict(seeds=[]), "non-empty"),
        (dict(strategies="swap"), "unknown strategy 'swap'"),
        (dict(strategies=["update", "update"]), "2 strategies for 4 seeds"),
        (dict(destination=SRC), "coincide"),
    ],
)
def test_bad_run_arguments_fail_before_compiling(change, match):
    args = dict(source=SRC, destination=DST, gs=GS, seeds=SEEDS, strategies=None)
    args.update(change)
    with count_compiles() as compiled, pytest.raises(ValueError, match=match):
        jaxpath.run(TERRAIN, args["source"], args["destination"], CS, args["gs"],
                    args["seeds"], strategies=args["strategies"])
    assert compiled == []


def test_anneal_schedules_shrink_the_update_from_one_to_the_final_factor():
    for kind in ("linear", "cosine", "exponential"):
        def f(g, kind=kind):
            return float(ga.schedule(kind, jnp.float32(0.2), GS.generations, jnp.float32(g)))
        assert f(0) == pytest.approx(1.0)
        assert f(GS.generations) == pytest.approx(0.2, rel=1e-5)
        assert f(GS.generations // 2) < 1.0
    assert float(ga.schedule("none", jnp.float32(0.2), 10, jnp.float32(10))) == 1.0


def test_default_mutation_rates_are_the_papers_per_strategy():
    np.testing.assert_allclose(np.asarray(GS.params().mutation_rates), [0.10, 0.15, 0.15, 0.15])
    np.testing.assert_allclose(np.asarray(GS.replace(mutation_rate=0.3).params()
                                          .mutation_rates), [0.3] * 4)
