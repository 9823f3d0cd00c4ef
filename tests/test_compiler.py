"""jaxpath.compiler.Program: compiled once per statics and shapes, kept in memory and on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpath import compiler
from jaxpath.compiler import PROGRAMS_FOLDER, Program


def _affine(x, scale, shift):
    return jnp.sin(x) * scale + shift


def _cache_dir(path):
    """Set JAX's persistent cache folder for one test (restored after)."""
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", path)
    try:
        yield
    finally:
        jax.config.update("jax_compilation_cache_dir", old)


@pytest.fixture
def cache(tmp_path):
    for _ in _cache_dir(str(tmp_path)):
        yield tmp_path / PROGRAMS_FOLDER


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


def test_the_executable_is_kept_on_disk_and_loaded_without_tracing(cache):
    x = jnp.arange(5.0)
    first = Program(_affine, static_argnames=("scale", "shift"))
    want = first(x, scale=0.5, shift=-2.0)
    files = list(cache.glob("*.pkl"))
    assert len(files) == 1 and not list(cache.glob("*.tmp"))
    # A new Program of the same function stands for a new process: it loads, never traces.
    second = Program(_affine, static_argnames=("scale", "shift"))
    np.testing.assert_array_equal(second(x, scale=0.5, shift=-2.0), want)
    assert (second.traces, len(second)) == (0, 1)
    # Other statics are other files; a damaged file is compiled again and replaced.
    Program(_affine, static_argnames=("scale", "shift"))(x, scale=0.5, shift=2.0)
    assert len(list(cache.glob("*.pkl"))) == 2
    files[0].write_bytes(b"not a program")
    third = Program(_affine, static_argnames=("scale", "shift"))
    with pytest.warns(UserWarning, match="could not load the kept program"):
        np.testing.assert_array_equal(third(x, scale=0.5, shift=-2.0), want)
    assert third.traces == 1
    fourth = Program(_affine, static_argnames=("scale", "shift"))
    fourth(x, scale=0.5, shift=-2.0)
    assert fourth.traces == 0  # the rewritten file loads


def test_other_options_or_an_anonymous_function_never_share_a_file(cache):
    x = jnp.arange(3.0)
    Program(_affine, static_argnames=("scale", "shift"))(x, scale=1.0, shift=0.0)
    o1 = Program(_affine, options=compiler.O1_OPTIONS, static_argnames=("scale", "shift"))
    o1(x, scale=1.0, shift=0.0)
    assert o1.traces == 1 and len(list(cache.glob("*.pkl"))) == 2
    for scale in (2.0, 3.0):  # two lambdas of one qualified name: memory only
        lam = Program(lambda v, s=scale: v * s)
        np.testing.assert_allclose(lam(x), np.arange(3.0) * scale)
    assert len(list(cache.glob("*.pkl"))) == 2


def test_no_cache_folder_means_nothing_on_disk():
    for _ in _cache_dir(None):
        p = Program(_affine, static_argnames=("scale", "shift"))
        p(jnp.ones(2), scale=1.0, shift=0.0)
        assert compiler._programs_folder() is None and p.traces == 1


_RUN = r"""
import json, sys
import jax
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
import numpy as np
import jaxpath
from jaxpath import planner
from jaxpath.terrain import hill
t = hill(size=24, seed=3)
h = np.asarray(t.heights)
cs = jaxpath.CostSettings(d_min=2.0, d_max=12.0, samples=20, min_points=4, max_points=8)
r = jaxpath.run(t, (1.0, 1.0, float(h[1, 1]) + 7), (22.0, 22.0, float(h[22, 22]) + 7), cs,
                jaxpath.GASettings(population=12, generations=15), seeds=[3, 4])
traces = sum(p.traces for p in (planner._init_batch, planner._scan_batch,
                                planner._evaluate_each))
print(json.dumps({"traces": traces, "points": r.final.points.tolist(),
                  "dense": r.dense.tolist()}))
"""


def test_a_later_process_runs_the_kept_programs_and_gets_the_same_result(tmp_path):
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": ""}

    def run() -> dict:
        p = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path)], capture_output=True,
                           text=True, timeout=300, env=env)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.splitlines()[-1])

    first, second = run(), run()
    assert first["traces"] == 3 and second["traces"] == 0
    assert first["points"] == second["points"] and first["dense"] == second["dense"]
