"""GA operators on hand-made chromosomes (each result worked out by hand or enumerated)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpath import operators as ops
from jaxpath import spline
from jaxpath.terrain import Terrain

N_MAX, N_MIN, S = 8, 4, 40
FLAT = Terrain.from_array(np.full((11, 11), 3.0), spacing=2.0)  # 0..20 in x and y
LO = jnp.array([0.0, 0.0, 3.0])
HI = jnp.array([20.0, 20.0, 40.0])
D_MIN, D_MAX = 2.0, 9.0


def chromosome(n: int, pad: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.full((N_MAX, 3), pad, np.float32)
    p[:n] = rng.uniform([0, 0, 5], [20, 20, 12], (n, 3))
    return p


_crossover = jax.jit(jax.vmap(ops.crossover, in_axes=(0, None, None, None, None, None)),
                     static_argnums=5)


def uniforms(seed: int, shape) -> jax.Array:
    return jax.random.uniform(jax.random.PRNGKey(seed), shape)


@pytest.mark.parametrize("na,nb", [(4, 4), (4, 8), (8, 8), (5, 7)])
def test_crossover_children_are_a_valid_one_point_recombination(na, nb):
    a, b = chromosome(na, pad=-1e6, seed=1), chromosome(nb, pad=1e6, seed=2)
    keys = uniforms(0, (200,))
    c1, n1, c2, n2 = (np.asarray(x) for x in _crossover(keys, a, na, b, nb, N_MIN))
    cuts = set()
    for k in range(len(keys)):
        assert N_MIN <= n1[k] <= N_MAX and N_MIN <= n2[k] <= N_MAX
        assert n1[k] + n2[k] == na + nb
        np.testing.assert_array_equal(c1[k, 0], a[0])  # source first
        np.testing.assert_array_equal(c2[k, 0], b[0])
        np.testing.assert_array_equal(c1[k, n1[k] - 1], b[nb - 1])  # destination last
        np.testing.assert_array_equal(c2[k, n2[k] - 1], a[na - 1])
        # Some cut (i, j) explains both children: a[:i] + b[j:] and b[:j] + a[i:].
        found = [
            (i, j)
            for i in range(1, na)
            for j in range(1, nb)
            if i + nb - j == n1[k]
            and np.array_equal(c1[k, : n1[k]], np.concatenate([a[:i], b[j:nb]]))
            and np.array_equal(c2[k, : n2[k]], np.concatenate([b[:j], a[i:na]]))
        ]
        assert found, f"draw {k} is no one-point crossover"
        cuts.add(found[0])
        # Padding is never copied into a live row.
        assert np.abs(c1[k, : n1[k]]).max() < 1e5 and np.abs(c2[k, : n2[k]]).max() < 1e5
    assert len(cuts) > 1  # the cut is random


def _segment_rows(n: int) -> np.ndarray:
    return spline.segment_table(N_MIN, N_MAX, S)[n - N_MIN]


def _curve(p: np.ndarray, n: int) -> np.ndarray:
    return spline.basis_matrix(n, S) @ p[:n].astype(np.float64)


def _mutate(seed, p, n, q, op, step=0.5, noise=1.0):
    return ops.mutate(
        uniforms(seed, (ops.MUTATION_UNIFORMS,)), FLAT, jnp.asarray(p), jnp.int32(n),
        jnp.asarray(q, jnp.float32),
        jnp.asarray(_curve(p, n), jnp.float32), jnp.asarray(_segment_rows(n)), jnp.int32(op),
        step=jnp.float32(step), noise=jnp.float32(noise), d_min=D_MIN, d_max=D_MAX,
        lower=LO, upper=HI, min_points=N_MIN,
    )


def test_insertion_adds_one_point_inside_the_worst_segment_at_its_worst_sample():
    n = 6
    p = chromosome(n, pad=7e5)
    seg = _segment_rows(n)
    q = np.zeros(S)
    worst_seg = 2
    idx = np.nonzero(seg == worst_seg)[0]
    q[idx] = 0.1
    s_star = idx[len(idx) // 2]
    q[s_star] = 0.5
    q[np.nonzero(seg == 4)[0][0]] = 0.3  # a single bad sample elsewhere: segment sum lower
    assert q[seg == worst_seg].sum() > q[seg == 4].sum()
    out, m = (np.asarray(x) for x in _mutate(3, p, n, q, ops.OP_INSERT))
    assert m == n + 1
    np.testing.assert_array_equal(out[: worst_seg + 1], p[: worst_seg + 1])
    np.testing.assert_array_equal(out[worst_seg + 2 : m], p[worst_seg + 1 : n])
    new = out[worst_seg + 1]
    np.testing.assert_allclose(new[:2], _curve(p, n)[s_star, :2], rtol=1e-5)
    assert 3.0 + D_MIN <= new[2] <= 3.0 + D_MAX  # z in the band over flat ground at 3


def test_insertion_is_a_no_op_when_full():
    p = chromosome(N_MAX)
    out, m = _mutate(0, p, N_MAX, np.ones(S), ops.OP_INSERT)
    assert int(m) == N_MAX
    np.testing.assert_array_equal(np.asarray(out), p)


def test_deletion_removes_the_worst_interior_point():
    n = 7
    p = chromosome(n, pad=-3e5)
    seg = _segment_rows(n)
    q = np.where((seg == 2) | (seg == 3), 0.2, 0.01)  # point 3 owns segments 2 and 3
    out, m = (np.asarray(x) for x in _mutate(1, p, n, q, ops.OP_DELETE))
    assert m == n - 1
    np.testing.assert_array_equal(out[:m], np.delete(p[:n], 3, axis=0))


def test_deletion_never_goes_below_min_points_and_never_removes_an_end():
    p = chromosome(N_MIN)
    q = np.zeros(S)
    q[0] = q[-1] = 5.0  # the ends' segments are the worst: still an interior point goes
    out, m = _mutate(0, p, N_MIN, q, ops.OP_DELETE)
    assert int(m) == N_MIN
    np.testing.assert_array_equal(np.asarray(out), p)
    p5 = chromosome(5)
    out, m = (np.asarray(x) for x in _mutate(0, p5, 5, q, ops.OP_DELETE))
    assert m == 4
    np.testing.assert_array_equal(out[0], p5[0])
    np.testing.assert_array_equal(out[3], p5[4])


def test_update_moves_only_the_worst_point_by_eqs_15_16_and_puts_z_in_the_band():
    n = 6
    p = chromosome(n, pad=9e5)
    seg = _segment_rows(n)
    q = np.where((seg == 1) | (seg == 2), 0.3, 0.0)  # point 2
    step, noise = 0.25, 0.5
    for k in range(20):
        out, m = (np.asarray(x) for x in _mutate(k, p, n, q,
                                                  ops.OP_UPDATE, step, noise))
        assert m == n
        keep = np.arange(N_MAX) != 2
        np.testing.assert_array_equal(out[keep], p[keep])
        expected = p[2, :2] + step * (p[3, :2] - p[1, :2])
        dev = out[2, :2] - np.clip(expected, 0, 20)
        assert np.all(np.abs(dev) <= noise + 1e-5), (expected, out[2])
        assert 3.0 + D_MIN <= out[2, 2] <= 3.0 + D_MAX


def test_no_op_and_padding_never_read():
    n = 5
    q = np.linspace(0, 1, S)
    for op in (ops.OP_NONE, ops.OP_UPDATE, ops.OP_INSERT, ops.OP_DELETE):
        a = _mutate(7, chromosome(n, pad=0.0), n, q, op)
        b = _mutate(7, chromosome(n, pad=-8e6), n, q, op)
        m = int(a[1])
        assert m == int(b[1])
        np.testing.assert_array_equal(np.asarray(a[0])[:m], np.asarray(b[0])[:m])
    out, m = _mutate(7, chromosome(n), n, q, ops.OP_NONE)
    np.testing.assert_array_equal(np.asarray(out), chromosome(n))


def test_tournament_picks_the_best_entrant():
    cost = jnp.array([5.0, 1.0, 3.0, 0.5, 4.0])
    # Size = population with many draws: nearly always the global best appears and wins.
    w = np.asarray(ops.tournament(uniforms(0, (50, 40)), cost))
    assert (w == 3).all()
    # Size 1 is uniform selection: every index appears.
    w1 = np.asarray(ops.tournament(uniforms(1, (500, 1)), cost))
    assert set(w1.tolist()) == set(range(5))
    # Size 2: the worst individual can never win (it loses to anyone but itself).
    w2 = np.asarray(ops.tournament(uniforms(2, (2000, 2)), cost))
    frac_worst = (w2 == 0).mean()
    assert frac_worst == pytest.approx(1 / 25, abs=0.02)  # only when drawn twice


def test_worst_index_breaks_ties_at_random():
    cost = jnp.array([0.0, 0.0, -jnp.inf, 0.0])
    picks = {int(ops.worst_index(u, cost)) for u in np.linspace(0, 0.999, 40)}
    assert picks == {0, 1, 3}


def test_smoothing_pulls_one_interior_point_towards_its_neighbours_midpoint():
    n = 6
    p = chromosome(n, pad=4e5)
    for seed in range(20):
        u = np.asarray(uniforms(seed, (ops.MUTATION_UNIFORMS,)))
        out, m = ops.mutate(
            jnp.asarray(u), FLAT, jnp.asarray(p), jnp.int32(n), jnp.zeros(S), jnp.zeros((S, 3)),
            jnp.asarray(_segment_rows(n)), jnp.int32(ops.OP_SMOOTH), step=jnp.float32(0.0),
            noise=jnp.float32(0.0), d_min=D_MIN, d_max=D_MAX, lower=LO, upper=HI,
            min_points=N_MIN)
        out = np.asarray(out)
        assert int(m) == n
        moved = np.nonzero((out != p).any(axis=1))[0]
        assert len(moved) <= 1 and all(1 <= i <= n - 2 for i in moved)
        i = 1 + min(int(u[7] * (n - 2)), n - 3)  # the point the uniform picks
        mid = (p[i - 1] + p[i + 1]) / 2
        np.testing.assert_allclose(out[i], p[i] + u[8] * (mid - p[i]), rtol=1e-5, atol=1e-5)
