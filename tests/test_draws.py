"""jaxpath.ga.draws and uniforms: generation g's uniforms come from ``fold_in(key, g)``, checked
for their layout, independence of the block they are drawn in, range and distribution."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpath import operators
from jaxpath.ga import GASettings, draws, uniforms

# Jitted once per settings and shape: op-by-op dispatch would compile each primitive.
_draws_jit = jax.jit(draws, static_argnums=2)
_uniforms_jit = jax.jit(uniforms, static_argnums=2)


def _draws(key, generations, gs):
    return _draws_jit(key, generations, gs.config())


def _uniforms(key, generation, gs):
    return _uniforms_jit(key, generation, gs.config())

SETTINGS = [GASettings(), GASettings(offspring_pairs=3, tournament=2),
            GASettings(offspring_pairs=3, tournament=5), GASettings(tournament=2)]


def _n_uniforms(gs):
    """``(pair, child)``: uniforms per generation for selection/crossover and the children."""
    return (gs.offspring_pairs * (2 * gs.tournament + 2),
            2 * gs.offspring_pairs * (2 + operators.MUTATION_UNIFORMS))


def _flat(u_pair, u_child):
    """One generation's (or B generations') uniforms in the order ``draws`` numbers them."""
    u_pair, u_child = np.asarray(u_pair), np.asarray(u_child)
    lead = u_pair.shape[:-2]
    return np.concatenate([u_pair.reshape(*lead, -1), u_child.reshape(*lead, -1)], axis=-1)


def _reference(seed, generation, n):
    """The first ``n`` uniforms of ``generation``: the documented stream, one eager call."""
    key = jax.random.fold_in(jax.random.PRNGKey(seed), generation)
    return np.asarray(jax.random.uniform(key, (n,)))


@pytest.mark.parametrize("gs", SETTINGS, ids=lambda g: f"pairs{g.offspring_pairs}k{g.tournament}")
def test_shapes_dtypes_and_range(gs):
    lam, k = gs.offspring_pairs, gs.tournament
    u_pair, u_child = _draws(jax.random.PRNGKey(0), jnp.arange(3, 8), gs)
    assert u_pair.shape == (5, lam, 2 * k + 2)
    assert u_child.shape == (5, 2 * lam, 2 + operators.MUTATION_UNIFORMS)
    assert u_pair.dtype == u_child.dtype == jnp.float32
    one_pair, one_child = _uniforms(jax.random.PRNGKey(0), jnp.int32(3), gs)
    assert one_pair.shape == (lam, 2 * k + 2)
    assert one_child.shape == (2 * lam, 2 + operators.MUTATION_UNIFORMS)
    u = _flat(u_pair, u_child)
    assert u.min() >= 0.0 and u.max() < 1.0


def test_a_generation_depends_only_on_key_and_index():
    gs = GASettings(offspring_pairs=3, tournament=2)
    key = jax.random.PRNGKey(11)
    many = draws(key, jnp.array([4, 7, 9]), gs.config())  # eager
    alone = draws(key, jnp.array([7]), gs.config())
    single = uniforms(key, jnp.int32(7), gs.config())
    jitted = _draws(key, jnp.array([9, 7]), gs)
    single_jitted = _uniforms(key, 7, gs)
    for m, a, s, j, sj in zip(many, alone, single, jitted, single_jitted, strict=True):
        np.testing.assert_array_equal(np.asarray(m[1]), np.asarray(a[0]))
        np.testing.assert_array_equal(np.asarray(m[1]), np.asarray(s))
        np.testing.assert_array_equal(np.asarray(m[1]), np.asarray(j[1]))
        np.testing.assert_array_equal(np.asarray(m[1]), np.asarray(sj))
        np.testing.assert_array_equal(np.asarray(m[2]), np.asarray(j[0]))
    # A longer block of generations, or one in another order, changes none of them.
    block = _draws(key, jnp.arange(12)[::-1], gs)
    for m, b in zip(many, block, strict=True):
        np.testing.assert_array_equal(np.asarray(m), np.asarray(b)[[11 - 4, 11 - 7, 11 - 9]])


def test_keys_and_generations_give_different_numbers():
    gs = GASettings()
    gens = jnp.arange(50)
    a = _flat(*_draws(jax.random.PRNGKey(0), gens, gs))
    b = _flat(*_draws(jax.random.PRNGKey(1), gens, gs))
    c = _flat(*_draws(jax.random.PRNGKey(0), gens + 50, gs))
    assert np.mean(a == b) < 0.01 and np.mean(a == c) < 0.01
    # Every generation's numbers differ from every other's.
    assert len({row.tobytes() for row in a}) == len(a)
    assert np.mean(a[1:] == a[:-1]) < 0.01
    # A key's two words both count.
    d = _flat(*_draws(jnp.array([1, 0], jnp.uint32), gens, gs))  # PRNGKey(1) is [0, 1]
    assert np.mean(a == d) < 0.01 and np.mean(b == d) < 0.01


@pytest.mark.parametrize("seed, generations", [(0, (0, 1, 5)), (123, (2, 100_000))])
def test_draws_are_the_documented_stream(seed, generations):
    gs = GASettings(offspring_pairs=1, tournament=2)  # 6 + 28 = 34 uniforms: 17 blocks
    n = sum(_n_uniforms(gs))
    got = _flat(*_draws(jax.random.PRNGKey(seed), jnp.array(generations), gs))
    assert got.shape == (len(generations), n)
    for row, g in zip(got, generations, strict=True):
        np.testing.assert_array_equal(row, _reference(seed, g, n))


def test_the_stream_is_laid_out_pair_by_pair_then_child_by_child():
    gs = GASettings(offspring_pairs=3, tournament=5)
    pair, child = _n_uniforms(gs)
    u_pair, u_child = _uniforms(jax.random.PRNGKey(42), jnp.int32(3), gs)
    want = _reference(42, 3, pair + child)
    # Pair p's tournament and crossover uniforms are consecutive, then the children's.
    np.testing.assert_array_equal(np.asarray(u_pair), want[:pair].reshape(3, 12))
    np.testing.assert_array_equal(np.asarray(u_child),
                                  want[pair:].reshape(6, 2 + operators.MUTATION_UNIFORMS))


def test_uniforms_look_uniform_over_many_generations():
    gs = GASettings()  # 12 + 28 = 40 uniforms a generation
    u = _flat(*_draws(jax.random.PRNGKey(7), jnp.arange(2000), gs))
    assert u.shape == (2000, 40)
    assert abs(u.mean() - 0.5) < 0.01
    counts, _ = np.histogram(u, bins=10, range=(0.0, 1.0))
    expected = u.size / 10
    assert np.all(np.abs(counts - expected) < 0.1 * expected), counts
    # Every position of a generation is uniform on its own (mean's sd: 0.0065) ...
    assert np.all(np.abs(u.mean(axis=0) - 0.5) < 0.04), u.mean(axis=0)
    # ... and neighbouring positions, the two words of one block included, are uncorrelated
    # (sd of a correlation over 2000 generations: about 0.022).
    corr = np.corrcoef(u, rowvar=False)
    assert np.all(np.abs(np.diag(corr, 1)) < 0.12), np.diag(corr, 1)
    # Consecutive generations are uncorrelated too.
    assert abs(np.corrcoef(u[1:].ravel(), u[:-1].ravel())[0, 1]) < 0.02


def test_seed_keys_are_jax_prng_keys_and_large_seeds_are_refused():
    """The planner builds each run's key on the host; it must be jax.random.PRNGKey's."""
    from jaxpath import planner

    seeds = np.array([0, 1, 5, 12345, -1, -7, 2**31 - 1, -(2**31)])
    keys = planner._seed_keys(planner._as_seeds(seeds))
    expected = np.stack([np.asarray(jax.random.PRNGKey(int(s))) for s in seeds])
    assert keys.dtype == np.uint32
    np.testing.assert_array_equal(keys, expected)
    for bad in (2**31, -(2**31) - 1, 2**40):
        with pytest.raises(ValueError, match=f"seeds\\[1\\]={bad} is outside the 32-bit range"):
            planner._as_seeds([0, bad])
