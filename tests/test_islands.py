"""Islands (``GASettings.islands``): sub-populations that breed apart, each run keeping its
best island's polished path."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxpath
from jaxpath import ga, planner
from jaxpath import operators as ops
from jaxpath.certify import Certificate, certify
from jaxpath.costs import CostSettings
from jaxpath.ga import GASettings
from jaxpath.presets import SAFE_COST, SAFE_GA

TERRAIN = jaxpath.terrain.hill(size=32, iterations=20, min_radius=3, max_radius=10,
                               height_range=30.0, seed=1)
H = np.asarray(TERRAIN.heights)
SRC = (1.0, 1.0, float(H[1, 1]) + 7.0)
DST = (30.0, 30.0, float(H[30, 30]) + 7.0)
CS = CostSettings(d_min=2.0, d_max=12.0, samples=32, min_points=4, max_points=8)
GS = GASettings(population=32, generations=60, n_init=5, offspring_pairs=6, islands=4,
                ranking="feasible_first")


def test_tournament_draws_each_row_from_its_own_island():
    rng = np.random.default_rng(0)
    cost = jnp.asarray(rng.random(40), jnp.float32)
    u = jnp.asarray(rng.random((6, 5)), jnp.float32)
    start = jnp.asarray([0, 10, 20, 30, 0, 10])
    got = np.asarray(ops.tournament(u, cost, start, 10))
    for j in range(6):  # a plain loop: entrants floor(u * 10) from the island's start
        entrants = int(start[j]) + np.minimum((np.asarray(u[j]) * 10).astype(int), 9)
        assert got[j] == entrants[np.argmin(np.asarray(cost)[entrants])]


def test_a_generation_breeds_and_replaces_inside_each_island():
    problem = ga.Problem(terrain=TERRAIN, mission=CS.mission(SRC, DST), terms=CS.terms())
    cfg = ga.Config(cost=CS.config(), ga=GS.config())
    state = ga.init(jax.random.PRNGKey(3), problem, cfg, GS.params(), 0, 5, 5)
    rank = np.asarray(state.rank)
    size, lam = GS.population // GS.islands, GS.offspring_pairs
    u_pair, u_child = ga.uniforms(state.key, state.generation, cfg.ga)
    new, _ = jax.jit(ga.step, static_argnums=2)(state, problem, cfg, GS.params(),
                                                 (u_pair, u_child))
    changed = np.flatnonzero((np.asarray(new.points) != np.asarray(state.points)).any(axis=(1, 2))
                             | (np.asarray(new.counts) != np.asarray(state.counts)))
    # Pair j breeds in island j mod 4; island i's pairs replace its worst ranks (NumPy).
    k = GS.tournament
    expect = set()
    for i in range(GS.islands):
        pairs = [j for j in range(lam) if j % GS.islands == i]
        block = rank[i * size:(i + 1) * size]
        expect |= {i * size + w for w in np.argsort(-block, kind="stable")[:len(pairs)]}
        for j in pairs:  # both parents' entrants lie in island i
            for u in (u_pair[j, :k], u_pair[j, k:2 * k]):
                e = np.minimum((np.asarray(u) * size).astype(int), size - 1)
                assert (0 <= e).all() and (e < size).all()
    assert set(changed.tolist()) <= expect
    assert changed.size > 0


def test_initial_paths_start_every_island():
    seed = np.array([SRC, (15.0, 15.0, float(H[15, 15]) + 7.0), (20.0, 22.0, 20.0), DST])
    r = jaxpath.run(TERRAIN, SRC, DST, CS, GS.replace(generations=1), [0], initial_paths=[seed])
    size = GS.population // GS.islands
    first = planner.check_inputs(TERRAIN, SRC, DST, CS, GS, [0], initial_paths=[seed]).initial
    init = ga.init(jax.random.PRNGKey(0), ga.Problem(TERRAIN, CS.mission(SRC, DST), CS.terms()),
                   ga.Config(cost=CS.config(), ga=GS.config()), GS.params(), 0, 5, 5,
                   initial=(jnp.asarray(first[0]), jnp.asarray(first[1])))
    for i in range(GS.islands):
        np.testing.assert_array_equal(np.asarray(init.points[i * size]), first[0][0])
        assert int(init.counts[i * size]) == 4
    assert int(init.counts[1]) == 5  # the others are drawn
    assert r.best_points.shape[0] == 1


def test_initial_paths_take_turns_at_starting_the_islands():
    # Three paths, four islands of 8: paths 0, 1, 2 start islands 0, 1, 2 (so that the
    # islands start on different ways), island 3 starts from path 3 mod 3 = 0; with two
    # islands, island 0 takes paths 0 and 2, island 1 path 1.
    mid = [(15.0, 15.0, float(H[15, 15]) + 7.0), (8.0, 22.0, float(H[22, 8]) + 7.0),
           (22.0, 8.0, float(H[8, 22]) + 7.0)]
    seeds = [np.array([SRC, m, 0.5 * (np.array(m) + DST), DST]) for m in mid]
    problem = ga.Problem(TERRAIN, CS.mission(SRC, DST), CS.terms())

    def start(gs):
        given = planner.check_inputs(TERRAIN, SRC, DST, CS, gs, [0],
                                     initial_paths=seeds).initial
        init = ga.init(jax.random.PRNGKey(0), problem,
                       ga.Config(cost=CS.config(), ga=gs.config()), gs.params(), 0, 5, 5,
                       initial=(jnp.asarray(given[0]), jnp.asarray(given[1])))
        return np.asarray(init.points[:, 1]), np.asarray(init.counts)

    for gs, rows in ((GS, {0: 0, 8: 1, 16: 2, 24: 0}),
                     (GS.replace(islands=2), {0: 0, 1: 2, 16: 1}),
                     (GS.replace(islands=1), {0: 0, 1: 1, 2: 2})):
        second, counts = start(gs)
        for row, path in rows.items():
            np.testing.assert_allclose(second[row], mid[path], rtol=0, atol=1e-5)
            assert counts[row] == 4
        assert (counts[[r for r in range(gs.population) if r not in rows]] == 5).all()


def test_islands_run_alone_equals_run_in_batch_and_keep_a_safe_island():
    cs = SAFE_COST.replace(d_min=2.0, d_max=12.0, samples=32, min_points=4, max_points=8)
    gs = SAFE_GA.replace(population=32, generations=60, n_init=5, offspring_pairs=4,
                         islands=2, polish_steps=20)
    batch = jaxpath.run(TERRAIN, SRC, DST, cs, gs, [0, 1, 2])
    alone = jaxpath.run(TERRAIN, SRC, DST, cs, gs, [1])
    np.testing.assert_array_equal(batch.best_points[1], alone.best_points[0])
    np.testing.assert_array_equal(batch.certificate.certified[1], alone.certificate.certified[0])
    assert batch.best_points.shape[0] == 3 and batch.final.points.shape[1] == 32
    # The kept path is one of the final population's islands' (or its polish), and the
    # reported verdict is its own: certifying it again agrees.
    again = certify(TERRAIN, batch.best_points, batch.best_counts, d_min=cs.d_min,
                    d_max=cs.d_max, samples=batch.certificate.samples, terms=cs.terms())
    np.testing.assert_array_equal(again.certified, batch.certificate.certified)


def test_each_run_keeps_its_safe_island_with_the_best_objectives():
    # 3 runs x 2 islands, run-major. Run 0: both safe, island 1 shorter. Run 1: island 0
    # safe but longer than unsafe island 1. Run 2: neither safe; island 1 dense-feasible.
    terms = CS.terms()
    length = [t.name for t in terms].index("length")
    scaled = np.zeros((6, len(terms)))
    scaled[:, length] = [0.5, 0.4, 0.9, 0.1, 0.2, 0.3]
    dense_sat = np.ones((6, 2), bool)
    dense_sat[4, 0] = False
    certified = np.array([True, True, True, False, False, False])
    cert = Certificate(samples=9, clearance_min=np.arange(6.0), clearance_max=np.arange(6.0),
                       at_min=np.zeros(6), at_max=np.zeros(6), bound=np.zeros(6),
                       checks=np.ones(6, bool), certified=certified)
    cur = {"scaled": scaled, "dense_sat": dense_sat, "rank": np.array([0, 0, 0, 0, 1.0, 2.0]),
           "points": np.arange(6)}
    kept, kept_cert = planner._best_islands(cur, cert, 2, terms)
    assert kept["points"].tolist() == [1, 2, 5]
    assert kept_cert.clearance_min.tolist() == [1.0, 2.0, 5.0] and kept_cert.samples == 9


@pytest.mark.parametrize("kwargs,match", [
    (dict(population=30, islands=4), "islands=4"),
    (dict(population=32, islands=0), "islands=0"),
    (dict(population=32, offspring_pairs=25, islands=8), "islands=8.*4 individuals"),
])
def test_bad_islands(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(GS, **kwargs)


def test_more_initial_paths_than_an_island_holds_are_refused():
    seed = np.array([SRC, (15.0, 15.0, float(H[15, 15]) + 7.0), (20.0, 22.0, 20.0), DST])
    # Path i goes to island i mod 4: four islands of 8 hold 32.
    with pytest.raises(ValueError, match="1 to 32 paths.*islands=4.*got 33"):
        planner.check_inputs(TERRAIN, SRC, DST, CS, GS, [0], initial_paths=[seed] * 33)
    planner.check_inputs(TERRAIN, SRC, DST, CS, GS, [0], initial_paths=[seed] * 32)


def test_a_batch_of_terrains_keeps_each_runs_own_islands():
    # Run i of a batch of terrains picks, polishes and keeps its islands on terrain i.
    other = jaxpath.terrain.hill(size=32, iterations=20, min_radius=3, max_radius=10,
                                 height_range=30.0, seed=2)
    stack = jax.tree.map(lambda a, b: jnp.stack([a, b]), TERRAIN, other)
    src, dst = (1.0, 1.0, 40.0), (30.0, 30.0, 40.0)
    cs = SAFE_COST.replace(d_min=2.0, d_max=40.0, samples=32, min_points=4, max_points=8)
    gs = SAFE_GA.replace(population=32, generations=30, n_init=5, offspring_pairs=4,
                         polish_steps=10)
    both = jaxpath.run(stack, src, dst, cs, gs, [0, 0])
    for i, t in enumerate((TERRAIN, other)):
        alone = jaxpath.run(t, src, dst, cs, gs, [0])
        np.testing.assert_array_equal(both.best_points[i], alone.best_points[0])
        np.testing.assert_array_equal(both.dense[i], alone.dense[0])
        np.testing.assert_array_equal(both.certificate.certified[i],
                                      alone.certificate.certified[0])


def test_a_checkpoint_from_before_islands_resumes_as_one_island(tmp_path):
    # A checkpoint whose settings have no `islands` (written before they existed) ran one
    # island: it resumes with islands=1 and is refused, naming the field, with 2.
    gs = GS.replace(islands=1, generations=4)
    ck = tmp_path / "ck.npz"
    full = jaxpath.run(TERRAIN, SRC, DST, CS, gs, [0, 1], chunk=2, checkpoint=ck)
    with np.load(ck) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    del meta["settings"]["ga"]["islands"]
    arrays["meta"] = np.asarray(json.dumps(meta))
    np.savez(ck, **arrays)
    resumed = jaxpath.run(TERRAIN, SRC, DST, CS, gs, [0, 1], chunk=2, resume=ck)
    np.testing.assert_array_equal(resumed.final.points, full.final.points)
    with pytest.raises(ValueError, match=r"ga\.islands differ"):
        jaxpath.run(TERRAIN, SRC, DST, CS, gs.replace(islands=2), [0, 1], chunk=2, resume=ck)


def test_init_refuses_more_initial_paths_than_an_island_holds():
    problem = ga.Problem(terrain=TERRAIN, mission=CS.mission(SRC, DST), terms=CS.terms())
    given = jnp.zeros((33, CS.max_points, 3)), jnp.full(33, 4, jnp.int32)
    with pytest.raises(ValueError, match="33 initial paths in 4 island.*an island of 8"):
        ga.init(jax.random.PRNGKey(0), problem, ga.Config(cost=CS.config(), ga=GS.config()),
                GS.params(), 0, 5, 5, initial=given)
