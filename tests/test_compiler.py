"""jaxpath.compiler.Program: compiled once per statics and shapes, in the foreground or the
background, and kept across processes by the program store."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpath import compiler
from jaxpath.compiler import O1_OPTIONS, Program, reduce_together


def _affine(x, scale, shift):
    return jnp.sin(x) * scale + shift


def test_a_second_call_neither_traces_nor_compiles():
    p = Program(_affine, static_argnames=("scale", "shift"))
    x = jnp.linspace(0.0, 1.0, 7)
    a = p(x, scale=2.0, shift=1.0)
    b = p(x + 1, scale=2.0, shift=1.0)
    assert (p.traces, len(p)) == (1, 1)
    np.testing.assert_allclose(a, np.sin(np.linspace(0, 1, 7)) * 2 + 1, rtol=1e-6)
    np.testing.assert_allclose(b, np.sin(np.linspace(0, 1, 7) + 1) * 2 + 1, rtol=1e-6)
    p(x, scale=3.0, shift=1.0)  # another static: another program
    p(jnp.ones(3), scale=2.0, shift=1.0)  # another shape: another program
    assert (p.traces, len(p)) == (3, 3)
    with pytest.raises(TypeError, match=r"statics \('scale', 'shift'\) by keyword"):
        p(x, scale=2.0)


def test_a_prepared_program_is_the_one_a_call_finds():
    p = Program(_affine, static_argnames=("scale", "shift"))
    x = jnp.arange(4.0)
    spec = jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding)
    p.prepare(spec, scale=0.5, shift=-2.0)
    p.prepare(spec, scale=0.5, shift=-2.0)  # already under way: nothing new
    assert p.traces == 1 and p.kept(x, scale=0.5, shift=-2.0) is None
    np.testing.assert_allclose(p(x, scale=0.5, shift=-2.0), np.sin(np.arange(4.0)) * 0.5 - 2,
                               rtol=1e-6)
    assert (p.traces, len(p)) == (1, 1) and not p._pending
    assert p.kept(x, scale=0.5, shift=-2.0) is not None


def test_thread_local_settings_are_part_of_the_key():
    p = Program(_affine, static_argnames=("scale", "shift"))
    x = jnp.arange(3.0)
    p(x, scale=1.0, shift=0.0)
    with jax.default_matmul_precision("highest"):
        p(x, scale=1.0, shift=0.0)
    assert p.traces == 2


# The program store: a Program made again (as in a later process) loads what an earlier one
# compiled, without tracing; a bad file is compiled again.

def _affine_program(**kw) -> Program:
    return Program(_affine, static_argnames=("scale", "shift"), store=True, **kw)


def _affine_pair(xs, scale, shift):
    return _affine(xs[0], scale, shift) + xs[1]


def _want(x, scale, shift):
    return np.sin(np.asarray(x, np.float64)) * scale + shift


def test_the_store_hands_a_new_program_the_stored_executable_untraced(tmp_path):
    compiler.use_store(tmp_path)
    x = jnp.linspace(0.0, 1.0, 5)
    first = _affine_program()
    a = first(x, scale=2.0, shift=1.0)
    stored = sorted(tmp_path.iterdir())
    assert first.traces == 1 and len(stored) == 1 and stored[0].suffix == ".pkl"
    again = _affine_program()
    b = again(x + 1, scale=2.0, shift=1.0)
    assert (again.traces, len(again)) == (0, 1)
    np.testing.assert_allclose(a, _want(x, 2.0, 1.0), rtol=1e-6)
    np.testing.assert_allclose(b, _want(x + 1, 2.0, 1.0), rtol=1e-6)
    np.testing.assert_array_equal(again(x, scale=2.0, shift=1.0), a)  # as compiled, bit for bit
    # Other statics, shapes or options are other programs: traced, compiled and stored.
    again(x, scale=3.0, shift=1.0)
    again(jnp.ones(3), scale=2.0, shift=1.0)
    _affine_program(options=O1_OPTIONS)(x, scale=2.0, shift=1.0)
    with jax.default_matmul_precision("highest"):  # a thread-local setting
        _affine_program()(x, scale=2.0, shift=1.0)
    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", True)  # a compile setting
    try:
        _affine_program()(x, scale=2.0, shift=1.0)
    finally:
        jax.config.update("jax_disable_most_optimizations", before)
    assert again.traces == 2 and len(list(tmp_path.iterdir())) == 6
    compiler.use_store(None)  # off: a new program compiles
    off = _affine_program()
    off(x, scale=2.0, shift=1.0)
    assert off.traces == 1


def test_the_store_key_covers_every_source_file_of_the_package():
    files = {str(f.relative_to(Path(compiler.__file__).parents[1]))
             for f in compiler._source_files(_affine)}
    assert {"jaxpath/compiler.py", "jaxpath/ga.py", "jaxpath/terrain/grid.py",
            "tests/test_compiler.py"} <= files


def test_prepare_and_kept_load_from_the_store(tmp_path):
    compiler.use_store(tmp_path)
    x = jnp.arange(4.0)
    _affine_program()(x, scale=0.5, shift=-2.0)
    p = _affine_program()
    p.prepare(jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding), scale=0.5,
              shift=-2.0)
    np.testing.assert_allclose(p(x, scale=0.5, shift=-2.0), _want(x, 0.5, -2.0), rtol=1e-6)
    q = _affine_program()
    assert q.kept(x, scale=0.5, shift=-2.0) is not None
    assert q.kept(x, scale=0.5, shift=-3.0) is None  # not stored: nothing is compiled
    assert (p.traces, q.traces, len(q)) == (0, 0, 1)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "another_tree"])
def test_a_stored_file_that_does_not_load_is_compiled_again_and_replaced(tmp_path, damage):
    compiler.use_store(tmp_path)
    x = jnp.linspace(-1.0, 1.0, 6)
    _affine_program()(x, scale=2.0, shift=0.5)
    (path,) = tmp_path.iterdir()
    blob = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(blob[: len(blob) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a pickle")
    else:  # a file whose argument tree is not this call's
        other = tmp_path / "other"
        compiler.use_store(other)
        Program(_affine_pair, static_argnames=("scale", "shift"), store=True)(
            (x, x), scale=2.0, shift=0.5)
        path.write_bytes(next(other.iterdir()).read_bytes())
        compiler.use_store(tmp_path)
    p = _affine_program()
    np.testing.assert_allclose(p(x, scale=2.0, shift=0.5), _want(x, 2.0, 0.5), rtol=1e-6)
    assert p.traces == 1
    q = _affine_program()  # the replaced file loads
    q(x, scale=2.0, shift=0.5)
    assert q.traces == 0


def test_only_module_level_functions_without_a_closure_are_stored(tmp_path):
    compiler.use_store(tmp_path)
    scale = 3.0
    with pytest.raises(ValueError, match="only a module-level function"):
        Program(lambda x: x * scale, store=True)
    with pytest.raises(ValueError, match="only a module-level function"):
        Program(_make_scaled(2.0), store=True)
    # By default: a closure, a lambda and a function outside jaxpath run, but are not stored.
    for fn in (_make_scaled(2.0), lambda x: x * scale, _twice):
        np.testing.assert_allclose(Program(fn)(jnp.ones(2)), fn(np.ones(2)))
    assert not list(tmp_path.iterdir())
    # The closure's executable is not handed to another closure of the same code.
    np.testing.assert_allclose(Program(_make_scaled(5.0))(jnp.ones(2)), [5.0, 5.0])


def _make_scaled(c):
    def scaled(x):
        return x * c
    return scaled


def _twice(x):
    return 2 * x


def test_a_store_that_cannot_be_written_warns_once_and_the_call_still_runs(tmp_path,
                                                                          monkeypatch):
    store = tmp_path / "store"
    compiler.use_store(store)
    store.rmdir()  # gone: every write fails
    monkeypatch.setattr(compiler, "_SAVE_WARNED", False)
    x = jnp.arange(3.0)
    with pytest.warns(UserWarning, match="could not store a compiled program"):
        got = _affine_program()(x, scale=2.0, shift=0.0)
    np.testing.assert_allclose(got, _want(x, 2.0, 0.0), rtol=1e-6)
    p = _affine_program()  # prepared, then called: no second warning, the same result
    p.prepare(jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding), scale=2.0,
              shift=0.0)
    np.testing.assert_allclose(p(x, scale=2.0, shift=0.0), _want(x, 2.0, 0.0), rtol=1e-6)


def test_the_store_keeps_the_most_recently_used_programs(tmp_path, monkeypatch):
    compiler.use_store(tmp_path)
    monkeypatch.setattr(compiler, "STORE_FILES", 2)
    leftover = tmp_path / ".tmp-killed.part"  # a write a killed process left
    leftover.write_bytes(b"partial")
    os.utime(leftover, (0, 0))
    x = jnp.arange(2.0)
    for shift in (1.0, 2.0):
        _affine_program()(x, scale=1.0, shift=shift)
    first = {p.name for p in tmp_path.iterdir()}
    assert len(first) == 2 and not leftover.exists()
    for p in tmp_path.iterdir():  # both older than any later write...
        os.utime(p, (1, 1))
    _affine_program().kept(x, scale=1.0, shift=1.0)  # ... but a load marks shift=1 used
    _affine_program()(x, scale=1.0, shift=3.0)
    assert len(list(tmp_path.iterdir())) == 2
    assert _affine_program().kept(x, scale=1.0, shift=1.0) is not None
    assert _affine_program().kept(x, scale=1.0, shift=2.0) is None


def test_a_bad_file_found_by_prepare_or_kept_is_compiled_again(tmp_path):
    compiler.use_store(tmp_path)
    x = jnp.linspace(0.0, 2.0, 4)
    _affine_program()(x, scale=1.5, shift=0.0)
    (path,) = tmp_path.iterdir()
    path.write_bytes(b"garbage")
    p = _affine_program()
    assert p.kept(x, scale=1.5, shift=0.0) is None
    p.prepare(jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding), scale=1.5,
              shift=0.0)
    np.testing.assert_allclose(p(x, scale=1.5, shift=0.0), _want(x, 1.5, 0.0), rtol=1e-6)
    assert p.traces == 1 and _affine_program().kept(x, scale=1.5, shift=0.0) is not None


def test_use_cache_keeps_the_store_in_the_cache_folder(tmp_path, monkeypatch):
    before = jax.config.jax_compilation_cache_dir
    try:
        jax.config.update("jax_compilation_cache_dir", str(tmp_path / "xla"))
        assert compiler.use_cache() == tmp_path / "xla"  # the folder JAX was given
        assert compiler._STORE == tmp_path / "xla" / compiler.STORE_FOLDER
        compiler.use_store(None)
        jax.config.update("jax_compilation_cache_dir", "gs://bucket/xla")  # remote: no store
        assert compiler.use_cache() is not None and compiler._STORE is None
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


_RUN = r"""
import json, sys
import jax
from jaxpath.compiler import use_cache, use_host_devices, use_store
use_host_devices(2)
use_cache(sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
if "--no-store" in sys.argv:
    use_store(None)
import numpy as np
import jaxpath
from jaxpath import planner
t = jaxpath.terrain.hill(size=24, iterations=10, min_radius=3, max_radius=8,
                         height_range=20.0, seed=3)
h = np.asarray(t.heights)
cs = jaxpath.CostSettings(d_min=2.0, d_max=12.0, samples=24, min_points=4, max_points=8)
gs = jaxpath.GASettings(population=16, generations=30, n_init=5, offspring_pairs=2)
r = jaxpath.run(t, (1, 1, h[1, 1] + 7), (22, 22, h[22, 22] + 7), cs, gs, seeds=[0, 1, 2])
traces = {p.name.rsplit(".", 1)[-1]: p.traces for p in (
    planner._init_sharded, planner._scan_sharded, planner._evaluate_each)}
print(json.dumps({"traces": traces, "points": r.final.points.tolist(),
                  "cost": r.final.cost.tolist(), "dense": r.dense.tolist(),
                  "best_cost": r.history.best_cost.tolist()}))
"""


def test_a_later_process_loads_every_program_and_gets_the_same_run(tmp_path):
    # The run that compiles is the reference: it runs what a process without the store
    # runs, and JAX's cache alone (below) gives the same results.
    # Two host devices: the sharded programs, as `jaxpath plan` and `reproduce` run them.
    env = {**os.environ, "JAX_PLATFORMS": "cpu",
           "PYTHONPATH": os.pathsep.join([str(Path(compiler.__file__).parents[1]),
                                          os.environ.get("PYTHONPATH", "")])}
    env.pop("XLA_FLAGS", None)

    def run(cache: str, *flags: str) -> dict:
        p = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path / cache), *flags],
                           capture_output=True, text=True, timeout=600, env=env)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.strip().splitlines()[-1])

    compiled = {"_init_sharded_runs": 1, "_scan_sharded_runs": 1, "_evaluate_runs": 1}
    loaded = dict.fromkeys(compiled, 0)
    first, second = run("cache"), run("cache")
    assert (first["traces"], second["traces"]) == (compiled, loaded)
    assert len(list((tmp_path / "cache" / compiler.STORE_FOLDER).iterdir())) == 3
    # JAX's cache alone first: its executables are not stored (on XLA:CPU they serialise
    # incompletely, and a later process failed to run them), so every process traces.
    jax_only, after = run("jax_cache", "--no-store"), run("jax_cache")
    assert (jax_only["traces"], after["traces"], run("jax_cache")["traces"]) == (compiled,) * 3
    assert not list((tmp_path / "jax_cache" / compiler.STORE_FOLDER).iterdir())
    for other in (second, jax_only, after):
        for k in ("points", "cost", "dense", "best_cost"):  # bit for bit
            assert other[k] == first[k], k


# jaxpath.compiler.reduce_together: checked against plain NumPy.

_NP_OPS = {"sum": np.sum, "min": np.min, "max": np.max}


def _reference(xs, ops, axis):
    """NumPy's reductions; booleans count as int32 (a sum counts the Trues)."""
    out = []
    for x, op in zip(xs, ops, strict=True):
        x = np.asarray(x)
        r = _NP_OPS[op](x.astype(np.int32) if x.dtype == bool else x, axis=axis)
        if not np.issubdtype(x.dtype, np.floating):  # NumPy sums int32 as int64
            assert np.abs(r).max() < 2**31
            r = r.astype(np.int32)
        out.append(r)
    return out


def _check(got, want, rtol=1e-6):
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        g = np.asarray(g)
        assert g.shape == w.shape and g.dtype == w.dtype, (g.shape, g.dtype, w.shape, w.dtype)
        if np.issubdtype(w.dtype, np.floating):
            np.testing.assert_allclose(g, w, rtol=rtol)
        else:
            np.testing.assert_array_equal(g, w)


def _inputs(shape, seed=0):
    """float32, int32 and bool arrays of one shape."""
    rng = np.random.default_rng(seed)
    # Positive floats: a float sum has no cancellation, so rtol=1e-6 is a fair bound.
    return (rng.uniform(0.25, 4.0, shape).astype(np.float32),
            rng.integers(-1000, 1000, shape).astype(np.int32),
            rng.random(shape) < 0.3)


@pytest.mark.parametrize("shape, axis", [
    ((3, 50), 0), ((3, 50), 1), ((3, 50), -1), ((3, 50), -2),
    ((4, 5, 6), 0), ((4, 5, 6), 1), ((4, 5, 6), 2), ((4, 5, 6), -1), ((4, 5, 6), -3)])
@pytest.mark.parametrize("dtype", ["float32", "int32", "bool"])
def test_reduce_together_matches_numpy_for_every_op(shape, axis, dtype):
    x = dict(zip(("float32", "int32", "bool"), _inputs(shape), strict=True))[dtype]
    neg = (lambda a: a) if dtype == "bool" else np.negative  # min and max see negatives
    xs = (jnp.asarray(x), jnp.asarray(neg(x[::-1].copy())), jnp.asarray(neg(x)))
    ops = ("sum", "min", "max")
    _check(reduce_together(xs, ops, axis), _reference(xs, ops, axis))


@pytest.mark.parametrize("axis", [0, 1, -1])
def test_reduce_together_mixes_dtypes_and_ops(axis):
    f, i, b = _inputs((6, 40), seed=1)
    xs, ops = (f, i, b, -f, i, b), ("sum", "max", "sum", "min", "min", "max")
    _check(reduce_together(tuple(map(jnp.asarray, xs)), ops, axis), _reference(xs, ops, axis))


def test_reduce_together_bool_sums_count_trues_as_int32():
    b = np.array([[True, False, True, True], [False, False, False, False]])
    s, mn, mx = reduce_together((jnp.asarray(b),) * 3, ("sum", "min", "max"), 1)
    assert s.dtype == jnp.int32
    assert s.tolist() == [3, 0] and mn.tolist() == [0, 0] and mx.tolist() == [1, 0]


def test_reduce_together_identities_do_not_leak():
    # Extreme values: the reduce's init must be the identity of each op and dtype.
    i = np.array([[np.iinfo(np.int32).max, np.iinfo(np.int32).max],
                  [np.iinfo(np.int32).min, np.iinfo(np.int32).min]], np.int32)
    f = np.array([[np.inf, np.inf], [-np.inf, -np.inf]], np.float32)
    ops = ("min", "max", "min", "max")
    xs = (i, i, f, f)
    _check(reduce_together(tuple(map(jnp.asarray, xs)), ops, 1), _reference(xs, ops, 1))


def test_reduce_together_on_a_large_array():
    # A variadic reduce sums in order: over 40000 float32 values its relative error reaches
    # 2e-6, where a tree of partial sums keeps 1e-7 (exact integer sums either way).
    f, i, b = _inputs((2, 40000), seed=2)
    xs, ops = (f, -f, -f, i, i, b), ("sum", "min", "max", "sum", "max", "sum")
    _check(reduce_together(tuple(map(jnp.asarray, xs)), ops, -1), _reference(xs, ops, -1),
           rtol=1e-5)


def test_reduce_together_under_jit():
    f, i, b = _inputs((5, 4, 30), seed=4)
    ops = ("sum", "max", "min", "sum")
    for axis in (0, 1, -1):
        fn = jax.jit(lambda f, i, b, axis=axis: reduce_together((f, i, f, b), ops, axis))
        _check(fn(f, i, b), _reference((f, i, f, b), ops, axis))


def test_reduce_together_rejects_mismatched_counts():
    x = jnp.ones((2, 3))
    with pytest.raises(ValueError, match=r"2 arrays for 1 ops \('sum',\)"):
        reduce_together((x, x), ("sum",), 1)
    with pytest.raises(ValueError, match=r"1 arrays for 3 ops"):
        reduce_together((x,), ("sum", "min", "max"), 0)
    with pytest.raises(ValueError, match=r"0 arrays for 0 ops"):
        reduce_together((), (), 0)


def test_reduce_together_compiles_without_reduce_window():
    x = jnp.asarray(np.random.default_rng(5).standard_normal((2, 100)), jnp.float32)
    together = jax.jit(lambda x: reduce_together((x, x * 2), ("sum", "max"), 1))
    assert "reduce-window" not in together.lower(x).compile().as_text()
    s, m = together(x)
    np.testing.assert_allclose(s, np.sum(np.asarray(x), 1), rtol=1e-6)
    np.testing.assert_array_equal(m, np.max(np.asarray(x) * 2, 1))
