"""jaxpath.compiler.Program: compiled once per statics and shapes, in the foreground or the
background."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpath.compiler import Program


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
