"""jaxpath.backend: the compile options reach XLA, and JAX's persistent compilation cache is
used only in a folder private to the user."""

from __future__ import annotations

import itertools
import os
import stat
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental.compilation_cache import compilation_cache

from jaxpath import backend

_CACHE_SETTINGS = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")


@pytest.fixture(autouse=True)
def _cache_settings(tmp_path, monkeypatch):
    """Every test starts with JAX's cache off and no cache variables in the environment
    (HOME in the test's own folder), and leaves JAX's cache settings as it found them."""
    before = {name: jax.config.values[name] for name in _CACHE_SETTINGS}
    for var in ("JAXPATH_CACHE_DIR", "XDG_CACHE_HOME",
                "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    jax.config.update("jax_compilation_cache_dir", None)
    compilation_cache.reset_cache()
    yield
    for name, value in before.items():
        jax.config.update(name, value)
    compilation_cache.reset_cache()


_FRESH = itertools.count(1)


def _compile_something() -> None:
    """Compile (and run) a program that no earlier test compiled, with every compile cached
    (threshold 0) where the cache is on."""
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    k = float(next(_FRESH)) + 0.25
    jax.block_until_ready(jax.jit(lambda x: jnp.sin(x) * k + k)(jnp.arange(7.0)))


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_a_missing_folder_is_created_private_and_used(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    umask = os.umask(0)  # a permissive umask: the folders are 0700 anyway
    try:
        got = backend.use_cache()
    finally:
        os.umask(umask)
    want = tmp_path / "xdg" / "jaxpath" / "xla"
    assert got == want.resolve()
    for folder in (tmp_path / "xdg", tmp_path / "xdg" / "jaxpath", want):
        assert _mode(folder) == 0o700, folder
    assert jax.config.jax_compilation_cache_dir == str(got)
    assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.5
    _compile_something()
    assert list(want.iterdir())  # the cache holds the program


def test_jaxpath_cache_dir_and_a_private_existing_folder(tmp_path, monkeypatch):
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o700)
    monkeypatch.setenv("JAXPATH_CACHE_DIR", str(mine))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert backend.use_cache() == mine.resolve()
    _compile_something()
    assert list(mine.iterdir())
    assert _mode(mine) == 0o700


def test_the_home_default(tmp_path):
    assert backend.use_cache() == (tmp_path / "home" / ".cache" / "jaxpath" / "xla").resolve()
    assert _mode(tmp_path / "home") == 0o700  # missing parents: private too


@pytest.mark.parametrize("mode", [0o777, 0o1777, 0o770, 0o720, 0o702], ids=oct)
def test_a_folder_others_can_write_is_refused(tmp_path, mode):
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, mode)
    with pytest.warns(UserWarning, match="no compilation cache") as record:
        assert backend.use_cache(shared) is None
    message = str(record[0].message)
    assert str(shared.resolve()) in message and "other users can write it" in message
    assert jax.config.jax_compilation_cache_dir is None
    _compile_something()
    assert not list(shared.iterdir())  # nothing written into it
    assert _mode(shared) == mode  # nor its mode changed


def test_a_folder_owned_by_another_user_is_refused(tmp_path, monkeypatch):
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o700)
    me = theirs.stat().st_uid
    monkeypatch.setattr(os, "getuid", lambda: me + 1)  # as another user sees it
    with pytest.warns(UserWarning, match=r"owned by uid \d+, not by this user"):
        assert backend.use_cache(theirs) is None
    monkeypatch.undo()
    _compile_something()
    assert not list(theirs.iterdir())


def test_nothing_is_made_below_a_folder_others_can_write(tmp_path):
    open_folder = tmp_path / "open"
    open_folder.mkdir()
    os.chmod(open_folder, 0o777)  # not sticky: another user could swap what is in it
    with pytest.warns(UserWarning, match="other users can write the folder above it"):
        assert backend.use_cache(open_folder / "cache") is None
    assert not list(open_folder.iterdir())
    assert jax.config.jax_compilation_cache_dir is None


def test_an_empty_jaxpath_cache_dir_turns_it_off(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXPATH_CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert backend.use_cache() is None
    assert jax.config.jax_compilation_cache_dir is None
    assert not (tmp_path / "xdg").exists()


def test_an_unusable_folder_warns(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(UserWarning, match="no compilation cache"):
        assert backend.use_cache(blocker / "cache") is None
    assert jax.config.jax_compilation_cache_dir is None


def test_the_users_own_settings_are_kept(tmp_path, monkeypatch):
    jax_dir = tmp_path / "jax"
    jax.config.update("jax_compilation_cache_dir", str(jax_dir))
    assert backend.use_cache(tmp_path / "other") == jax_dir
    assert not (tmp_path / "other").exists()
    jax.config.update("jax_compilation_cache_dir", None)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 7.0)
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "7")
    assert backend.use_cache(tmp_path / "cache") == (tmp_path / "cache").resolve()
    assert jax.config.jax_persistent_cache_min_compile_time_secs == 7.0


def test_jit_with_and_without_arguments():
    @backend.jit
    def double(x):
        return 2 * x

    @backend.jit(static_argnames=("k",))
    def scale(x, k):
        return k * x

    assert float(double(1.5)) == 3.0
    assert float(scale(1.5, k=3)) == 4.5
    assert float(backend.jit(lambda x: x + 1, options={})(1.0)) == 2.0


def test_jit_passes_its_options(monkeypatch):
    with pytest.raises(Exception, match="xla_no_such_option"):
        backend.jit(lambda x: x + 1, options={"xla_no_such_option": 1})(1.0)
    seen = []
    real = jax.jit
    monkeypatch.setattr(jax, "jit", lambda fn, **kw: seen.append(kw) or real(fn, **kw))
    backend.jit(lambda x: x)
    backend.jit(options=backend.SCAN_OPTIONS, donate_argnums=0)(lambda x: x)
    backend.jit(lambda x: x, options={})
    assert seen == [{"compiler_options": backend.COMPILER_OPTIONS or None},
                    {"compiler_options": backend.SCAN_OPTIONS or None, "donate_argnums": 0},
                    {"compiler_options": None}]


def test_the_options_compile():
    for options in (backend.COMPILER_OPTIONS, backend.SCAN_OPTIONS, backend.ONCE_OPTIONS,
                    backend.XLA_DEFAULTS):
        f = backend.jit(lambda x: jnp.cumsum(jnp.sin(x)).sum(), options=options)
        assert abs(float(f(jnp.zeros(5)))) < 1e-6


def _dense_inputs():
    """A dense re-check's inputs (planner._evaluate_each) on a small terrain."""
    import numpy as np

    from jaxpath import presets, terrain

    t = terrain.hill(size=16, height_range=20.0, seed=3)
    cs = presets.PAPER_COST.replace(samples=40)
    src, dst = (1.0, 1.0, float(t.height(1.0, 1.0)) + 10.0), (14.0, 14.0, 30.0)
    m = cs.mission(np.asarray(src, np.float32), np.asarray(dst, np.float32))
    pts = np.repeat(np.linspace(src, dst, cs.max_points, dtype=np.float32)[None], 3, 0)
    return cs, (t, m, cs.terms(), jnp.asarray(pts), jnp.asarray(np.full(3, 6, np.int32)))


def test_a_traced_program_is_kept_and_loaded_untraced(tmp_path):
    from jaxpath import planner

    cs, args = _dense_inputs()
    static = {"config": cs.config(), "batched_terrain": False}
    plain = jax.device_get(planner._evaluate_each.jitted(*args, **static))
    assert backend.use_cache(tmp_path / "cache") is not None
    kept = jax.device_get(planner._evaluate_each(*args, **static))
    files = list((tmp_path / "cache" / backend.EXPORTS).iterdir())
    assert len(files) == 1 and _mode(tmp_path / "cache" / backend.EXPORTS) == 0o700
    # As a later process would: a new Program whose function must not be traced again.
    fresh = backend.Program(planner._evaluate_runs, static_argnames=("config",
                                                                      "batched_terrain"))
    fresh._fn = lambda *a, **k: pytest.fail("traced again")
    loaded = jax.device_get(fresh(*args, **static))
    shapes = fresh.eval_shape(*args, **static)
    for a, b, c, s in zip(plain, kept, loaded, shapes, strict=True):
        assert a.dtype == b.dtype == c.dtype and a.shape == s.shape
        assert (a == b).all() and (a == c).all()  # bit-identical to the plain jit


def test_a_term_from_outside_jaxpath_is_not_kept(tmp_path):
    from jaxpath import costs, planner

    @costs.term(name="ceiling", constraint=True)
    class Ceiling:
        z_max: float
        weight: float = 1.0

        def penalty(self, s):
            return jnp.maximum(0.0, s.z - self.z_max)

        def bound(self, s):
            return s.samples * jnp.maximum(s.upper[2] - self.z_max, 1e-6)

    cs, args = _dense_inputs()
    cs = cs.replace(extra_terms=(Ceiling(z_max=25.0),))
    args = (*args[:2], cs.terms(), *args[3:])
    assert backend.use_cache(tmp_path / "cache") is not None
    planner._evaluate_each(*args, config=cs.config(), batched_terrain=False)
    assert not list((tmp_path / "cache" / backend.EXPORTS).iterdir())  # its code is unseen


def test_a_kept_program_compiled_ahead_is_the_one_its_call_uses(tmp_path):
    # planner.evolve compiles the first scan ahead from a spec without a sharding; the
    # saved program's call must then find it, not compile a second time.
    from compiles import count_compiles

    import jaxpath
    from jaxpath import presets, terrain

    assert backend.use_cache(tmp_path / "cache") is not None
    t = terrain.hill(size=24, height_range=20.0, seed=5)
    src, dst = (1.0, 1.0, float(t.height(1.0, 1.0)) + 10.0), (22.0, 22.0, 30.0)
    gs = presets.PAPER_GA.replace(population=20, generations=3, n_init=5)
    # A capacity no other test uses: the certificate's program is new to this process too.
    cs = presets.PAPER_COST.replace(samples=40, max_points=13)
    with count_compiles() as compiled:
        jaxpath.run(t, src, dst, cs, gs, range(2))
    assert list((tmp_path / "cache" / backend.EXPORTS).iterdir())  # the programs were kept
    assert sum("_scan_runs" in name for name in compiled) == 1, compiled
    assert sum("_init_runs" in name for name in compiled) == 1, compiled
    # The certificate's and the dense re-check's programs, compiled while the scan
    # compiles, are the ones the run then calls (the paper mode has no polish, which would
    # evaluate other shapes).
    assert sum("_clearance_range" in name for name in compiled) == 1, compiled
    assert sum("_evaluate_runs" in name for name in compiled) == 1, compiled


def test_a_batch_of_terrains_compiles_the_post_ga_programs_once(tmp_path):
    # As above with a batch of terrains given as NumPy leaves (as distributed.py's shares
    # are): the certificate's blocks and the candidates' terrains compiled ahead must key
    # the same kept programs as the calls.
    from compiles import count_compiles

    import jaxpath
    from jaxpath import presets, terrain

    assert backend.use_cache(tmp_path / "cache") is not None
    ts = [terrain.hill(size=24, height_range=20.0, seed=s) for s in (5, 6)]
    batch = jax.tree.map(lambda *x: np.stack([np.asarray(v) for v in x]), *ts)
    z = max(float(t.height(1.0, 1.0)) for t in ts) + 10.0
    src, dst = (1.0, 1.0, z), (22.0, 22.0, 30.0)
    gs = presets.PAPER_GA.replace(population=20, generations=3, n_init=5)
    cs = presets.PAPER_COST.replace(samples=40, max_points=11)  # a capacity of its own
    with count_compiles() as compiled:
        jaxpath.run(batch, src, dst, cs, gs, range(2))
    assert sum("_clearance_range" in name for name in compiled) == 1, compiled
    assert sum("_evaluate_runs" in name for name in compiled) == 1, compiled
