"""The one place jaxpath tunes its backend: XLA compile options, JAX's persistent
compilation cache (with the traced programs kept by ``jax.export`` beside it) and the split
of the host CPU into devices.

An option is kept only where a benchmark showed it pays 20% or more on a target; each one
names its figure (2 cores, jaxlib 0.10). Options are passed per program
(``jax.jit(compiler_options=...)``), so they never change a user's other JAX code.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import re
import stat
import sys
import threading
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import jaxlib

__all__ = ["COMPILER_OPTIONS", "ONCE_OPTIONS", "SCAN_OPTIONS", "XLA_DEFAULTS", "jit",
           "use_cache", "use_host_devices"]


def _jaxlib_at_least(major: int, minor: int) -> bool:
    try:
        return tuple(int(v) for v in jaxlib.__version__.split(".")[:2]) >= (major, minor)
    except ValueError:  # an unparseable (development) version: leave XLA's defaults
        return False


# The options below exist from jaxlib 0.10 on, and older XLA rejects unknown options: there
# every program compiles with XLA's defaults.
_NEW_XLA = _jaxlib_at_least(0, 10)

COMPILER_OPTIONS: dict[str, Any] = (
    # YNNPACK off: the cost's masked sums run 3.8x faster (evaluate_population, N = 4096,
    # S = 100: 34 -> 9 ms) and compile in 0.7 s instead of 1.3 s.
    {"xla_cpu_experimental_ynn_fusion_type": ""} if _NEW_XLA else {})
"""The XLA compile options of every jaxpath program (empty: XLA's defaults)."""

SCAN_OPTIONS: dict[str, Any] = (
    # Fusion emitters off for the GA's generation scans: the paper's scan compiles in 1.2 s
    # instead of 1.8 s (and runs 0.74 s instead of 0.80 s).
    {**COMPILER_OPTIONS, "xla_cpu_use_fusion_emitters": False} if _NEW_XLA
    else COMPILER_OPTIONS)
"""Options of the generation scans."""

ONCE_OPTIONS: dict[str, Any] = (
    # LLVM -O1 and no fusion emitters for the initial population, run once per
    # jaxpath.run: the paper grid's (40 runs) compiles in 0.51 s instead of 0.74 s and
    # runs in 0.055 s instead of 0.03 s.
    {**COMPILER_OPTIONS, "xla_backend_optimization_level": 1,
     "xla_cpu_use_fusion_emitters": False} if _NEW_XLA else COMPILER_OPTIONS)
"""Options of the initial population's program."""

XLA_DEFAULTS: dict[str, Any] = {}
"""XLA's own options, YNNPACK on (no override), for the certificate's program
(:mod:`jaxpath.certify`), whose curve, ground and running extremes run 1.7x faster with
YNNPACK than with :data:`COMPILER_OPTIONS` and 2.4x faster than with :data:`ONCE_OPTIONS`
(8 paths x 35 529 samples on the paper's terrain 2: 27.5 ms against 47 and 67 ms; the paper
grid's ``result_of``, mostly certificates, 1.18 -> 0.59 s on terrain 1 and 1.93 -> 0.83 s
on terrain 2), and compile no slower (1.2 s against 1.3-1.4 s; 2-core AMD EPYC, AVX2)."""


def jit(fn: Callable | None = None, *, options: dict[str, Any] | None = None,
        **kwargs: Any) -> Callable:
    """``jax.jit(fn, compiler_options=options, **kwargs)``, ``options`` defaulting to
    :data:`COMPILER_OPTIONS`; usable as a decorator with or without arguments.

    Example:
      >>> double = jit(lambda x: 2 * x)
      >>> float(double(1.5))
      3.0
    """
    if fn is None:
        return functools.partial(jit, options=options, **kwargs)
    options = COMPILER_OPTIONS if options is None else options
    return jax.jit(fn, compiler_options=options or None, **kwargs)


EXPORTS = "jaxpath-exports"
"""The folder, inside JAX's persistent cache folder, of the traced programs (``jax.export``)."""


class Program:
    """``jax.jit(fn, static_argnames=..., donate_argnums=..., compiler_options=options)``
    whose traced program is kept beside JAX's persistent compilation cache.

    JAX's cache skips XLA's compile, but a fresh process still traces and lowers every
    program; with the cache on (:func:`use_cache`), a ``Program`` keeps each traced program
    as a ``jax.export`` serialisation in the cache folder's ``jaxpath-exports`` and a later
    process calls the deserialised program instead of tracing ``fn`` again (the paper
    grid's generation scan: 0.96-1.09 s to trace and lower, 0.24-0.27 s to deserialise and
    lower its call, on 2 loaded cores). Results are those of the plain jit (the same
    StableHLO; checked in tests/test_backend.py).

    A program is kept only where its key says everything that shaped it: this jaxpath's
    source, the versions of JAX, jaxlib, NumPy and Python, JAX's numeric settings, the
    static arguments and every input's structure, shape, dtype and sharding. For a
    function from outside jaxpath, where the inputs hold a pytree node from outside jaxpath
    and JAX (a user's cost term: the key cannot see their code), where a static argument
    has no stable ``repr``, or without the cache (or flatbuffers, which ``jax.export``
    serialises with), it is the plain jit.

    ``lower(*args, **static)`` and ``eval_shape`` work as jit's (``lower(...).compile()``
    fills the cache the next call uses).
    """

    def __init__(self, fn: Callable, *, static_argnames: tuple[str, ...] | str = (),
                 donate_argnums: tuple[int, ...] | int = (),
                 options: dict[str, Any] | None = None) -> None:
        self._fn = fn
        self._name = f"{fn.__module__}.{fn.__qualname__}"
        self._own = fn.__module__.split(".")[0] == "jaxpath"  # its code in the key
        self._donate = ((donate_argnums,) if isinstance(donate_argnums, int)
                        else tuple(donate_argnums))
        self._options = COMPILER_OPTIONS if options is None else options
        self.jitted = jax.jit(fn, static_argnames=static_argnames,
                              donate_argnums=donate_argnums,
                              compiler_options=self._options or None)
        """The plain ``jax.jit`` of ``fn``."""
        self._memo: dict[str, tuple[Callable, Any, Any]] = {}
        self._lock = threading.Lock()
        functools.update_wrapper(self, fn)

    def __call__(self, *args: Any, **static: Any) -> Any:
        entry = self._entry(args, static)
        if entry is None:
            return self.jitted(*args, **static)
        call, out_tree, _ = entry
        return jax.tree.unflatten(out_tree, call(*jax.tree.leaves(args)))

    def lower(self, *args: Any, **static: Any) -> Any:
        entry = self._entry(args, static)
        if entry is None:
            return self.jitted.lower(*args, **static)
        return entry[0].lower(*map(_placed, jax.tree.leaves(args)))

    def eval_shape(self, *args: Any, **static: Any) -> Any:
        entry = self._entry(args, static)
        if entry is None:
            return self.jitted.eval_shape(*args, **static)
        _, out_tree, exp = entry
        return jax.tree.unflatten(out_tree, [
            jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type)
            for a in exp.out_avals])

    def _entry(self, args: tuple, static: dict[str, Any]) -> tuple[Callable, Any, Any] | None:
        """``(jit of the exported call, output tree, Exported)``, or None: the plain jit."""
        folder = _exports_folder() if self._own else None
        if folder is None:
            return None
        leaves, tree = jax.tree.flatten(args)
        key = _program_key(self._name, tree, leaves, static)
        if key is None:
            return None
        with self._lock:
            entry = self._memo.get(key)
            if entry is None:
                entry = self._memo[key] = self._load_or_export(folder, key, tree, leaves,
                                                               static, args)
        return entry

    def _load_or_export(self, folder: Path, key: str, tree: Any, leaves: list,
                        static: dict[str, Any], args: tuple) -> tuple[Callable, Any, Any]:
        path = folder / (hashlib.sha256(key.encode()).hexdigest() + ".pickle")
        try:
            out_tree, blob = pickle.loads(path.read_bytes())
            exp = jax.export.deserialize(blob)
        except (OSError, EOFError, pickle.UnpicklingError, ValueError, TypeError):
            found: dict[str, Any] = {}

            def flat(*xs: Any) -> list:
                out_leaves, found["tree"] = jax.tree.flatten(
                    self._fn(*jax.tree.unflatten(tree, xs), **static))
                return out_leaves

            exp = jax.export.export(jax.jit(flat))(*leaves)
            out_tree = found["tree"]
            part = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.part")
            try:
                part.write_bytes(pickle.dumps((out_tree, exp.serialize())))
                os.replace(part, path)  # whole or not at all, for a process reading it
            except OSError:  # a full disk: this process runs it all the same
                part.unlink(missing_ok=True)
        first = [sum(len(jax.tree.leaves(a)) for a in args[:i]) for i in range(len(args) + 1)]
        donate = tuple(j for i in self._donate for j in range(first[i], first[i + 1]))

        def call(*xs: Any) -> Any:
            return exp.call(*xs)

        # Named after fn, so that JAX's cache entries say which program they hold.
        call.__name__ = call.__qualname__ = self._fn.__name__
        return (jax.jit(call, donate_argnums=donate, compiler_options=self._options or None),
                out_tree, exp)


def _placed(x: Any) -> Any:
    """A spec without a sharding as on the default device: the saved program's call lowers
    differently for an unplaced spec than for the committed arrays it is then called with,
    and would compile twice (the generation scan compiled ahead, planner.evolve)."""
    if isinstance(x, jax.ShapeDtypeStruct) and x.sharding is None:
        device = jax.config.jax_default_device or jax.devices()[0]
        return jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=x.weak_type,
                                    sharding=jax.sharding.SingleDeviceSharding(device))
    return x


@functools.cache
def _source_hash() -> str:
    """A digest of every source file of this jaxpath."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for f in sorted(root.rglob("*.py")):
        digest.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return digest.hexdigest()


_OWN = ("jaxpath", "jax", "jaxlib", "builtins", "collections")
_PLAIN = (bool, int, float, str, bytes, type(None))


def _plain(value: Any) -> bool:
    """A value whose ``repr`` names it fully (primitives, and tuples of them)."""
    if isinstance(value, (tuple, list)):
        return all(_plain(v) for v in value)
    return isinstance(value, _PLAIN)


def _own_tree(tree: Any) -> bool:
    """Every node of ``tree`` is a container or a jaxpath class, with plain static data."""
    data = tree.node_data()
    if data is not None:
        kind, aux = data
        if kind.__module__.split(".")[0] not in _OWN or not _plain(aux):
            return False
    return all(_own_tree(c) for c in tree.children())


def _leaf_key(x: Any) -> str:
    if isinstance(x, (jax.Array, jax.ShapeDtypeStruct)):
        # A mesh's layout is part of the program; one device's (or none given) is not.
        where = x.sharding if isinstance(x.sharding, jax.sharding.NamedSharding) else ""
        return f"{x.dtype}{x.shape}w{int(x.weak_type)}{where}"
    if hasattr(x, "dtype") and hasattr(x, "shape"):  # NumPy arrays and scalars
        return f"{x.dtype}{tuple(x.shape)}np"
    return type(x).__name__  # a Python scalar: weakly typed


def _program_key(name: str, tree: Any, leaves: list, static: dict[str, Any]) -> str | None:
    """Everything that shapes the traced program of ``name`` on these inputs, or None
    where that cannot be told without tracing."""
    if not _own_tree(tree):
        return None
    statics = repr(sorted(static.items()))
    if " at 0x" in statics:  # an object known only by its address
        return None
    settings = tuple(getattr(jax.config, k) for k in (
        "jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_dtype_promotion",
        "jax_default_prng_impl", "jax_threefry_partitionable", "jax_numpy_rank_promotion"))
    import numpy as np

    return "\n".join([
        "jaxpath-export-1", name, _source_hash(), jax.__version__, jaxlib.__version__,
        np.__version__, sys.version, repr(settings), jax.default_backend(),
        str(jax.device_count()), statics, str(tree), *map(_leaf_key, leaves)])


def _exports_folder() -> Path | None:
    """The folder of the traced programs (inside JAX's cache folder, made private), or None:
    no persistent cache, no flatbuffers, or a folder other users could write."""
    cache = jax.config.jax_compilation_cache_dir
    if not cache:
        return None
    return _exports_in(str(cache))


@functools.cache
def _exports_in(cache: str) -> Path | None:
    try:
        import flatbuffers  # noqa: F401  (jax.export's serialisation needs it)
    except ImportError:
        return None
    path = Path(cache).expanduser().resolve() / EXPORTS
    try:
        if _not_private(path) is None:
            _make_private(path)
            if _not_private(path) is None:
                return path
    except OSError:
        pass
    return None


def _make_private(path: Path) -> None:
    """Create ``path`` and its missing parents, each with mode 0700."""
    missing = []
    p = path
    while not p.exists() and p.parent != p:
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        try:
            d.mkdir(mode=0o700)
        except FileExistsError:  # made meanwhile: _not_private judges it
            continue
        os.chmod(d, 0o700)  # whatever the umask
    if not path.is_dir():
        raise NotADirectoryError(f"{path} is not a folder")


def _not_private(path: Path) -> str | None:
    """Why other users could change what the folder ``path`` holds (None: they cannot).

    The folder, if it exists, must be the user's own and writable by no one else; each
    existing folder above it must be owned by the user or root and, unless sticky
    (``/tmp``), writable by no one else (else another user could put a folder of theirs in
    its place).
    """
    if not hasattr(os, "getuid"):  # Windows: no POSIX owners or modes to check
        return None
    uid = os.getuid()
    if path.exists():
        st = path.stat()
        if st.st_uid != uid:
            return f"it is owned by uid {st.st_uid}, not by this user (uid {uid})"
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            return f"other users can write it (mode {stat.S_IMODE(st.st_mode):o})"
    for parent in path.parents:
        if not parent.exists():
            continue
        st = parent.stat()
        if st.st_uid not in (uid, 0):
            return f"the folder above it, {parent}, is owned by uid {st.st_uid}"
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not st.st_mode & stat.S_ISVTX:
            return (f"other users can write the folder above it, {parent} "
                    f"(mode {stat.S_IMODE(st.st_mode):o})")
    return None


def use_cache(path: str | Path | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache, so that a later process with the same
    settings and shapes loads its programs instead of compiling them (the command line
    does this). Call it before the first compile.

    ``path``: the folder; default ``$JAXPATH_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxpath/xla``
    (``~/.cache/jaxpath/xla``). ``JAXPATH_CACHE_DIR=""`` turns the cache off, and a cache
    folder the user already configured in JAX is kept. A missing folder is created private
    to the user (mode 0700, and so are its missing parents). The cache is trusted (a process
    runs what it loads), so a folder that other users could write (writable by group or
    others, owned by another user, or below a folder they could write) is not used: a
    warning, and no cache. Programs that compile in under 0.5 s are not cached, unless
    ``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS`` says otherwise.

    Returns the folder in use (resolved), or None when off.
    """
    current = jax.config.jax_compilation_cache_dir
    if current:
        return Path(current)
    if path is None:
        env = os.environ.get("JAXPATH_CACHE_DIR")
        if env == "":
            return None
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = env or (Path(xdg) if xdg else Path("~/.cache")) / "jaxpath" / "xla"
    try:
        path = Path(path).expanduser().resolve()
        why = _not_private(path)  # before creating anything
        if why is None:
            _make_private(path)
            why = _not_private(path)  # one made meanwhile by someone else
    except (OSError, RuntimeError) as e:  # no home, read-only: plan without the cache
        warnings.warn(f"no compilation cache ({e}); set JAXPATH_CACHE_DIR to a writable "
                      "folder, or to empty to silence this", stacklevel=2)
        return None
    if why is not None:
        warnings.warn(f"no compilation cache: {path} is not private ({why}); set "
                      "JAXPATH_CACHE_DIR to a folder of your own (mode 0700), or to empty to "
                      "silence this", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path


_HOST_DEVICES_FLAG = "--xla_force_host_platform_device_count"


def use_host_devices(count: int | None = None) -> int | None:
    """Split the host CPU into ``count`` XLA devices (default: ``os.cpu_count()``), so that
    :func:`jaxpath.run` shards its runs over them and the cores run runs side by side.

    A GA generation is a chain of small kernels that one core runs no faster with two, so a
    batch of runs on one device leaves the other cores idle: on 2 cores the paper's 40 runs
    of one terrain take 0.65 s instead of 1.4-1.6 s on two devices. Runs make the same
    decisions on any device count (see ``jaxpath.run``). The command line's ``plan`` and
    ``reproduce`` call this; a library user sets ``XLA_FLAGS`` or calls it first.

    It must run before JAX starts its backends (the first array or device query), and it
    leaves a device count already in ``XLA_FLAGS`` alone. Returns the count in effect on
    the CPU platform, or None where it could not act (backends already started).

    Example:
      >>> use_host_devices(2)  # doctest: +SKIP
      2
    """
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                              or count < 1):
        raise ValueError(f"use_host_devices(count={count!r}): count must be an integer >= 1")
    flags = os.environ.get("XLA_FLAGS", "")
    given = re.search(re.escape(_HOST_DEVICES_FLAG) + r"=(\d+)", flags)
    if given:
        return int(given.group(1))
    # jaxpath's one private JAX use: JAX has no public query whether its backends have
    # started (jax.devices() and jax.extend.backend.backends() would start them).
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        return None
    n = count if count is not None else (os.cpu_count() or 1)
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {_HOST_DEVICES_FLAG}={n}".strip()
    return n


def arccos(x: jax.Array) -> jax.Array:
    """``arccos`` of ``x`` clipped to [-1, 1], by Abramowitz & Stegun 4.4.46 (|error| <=
    2e-8 rad, exact in float32 here).

    ``jnp.arccos`` lowers to a slow sequence on XLA:CPU; this is a few fused multiply-adds:
    ``jaxpath.evaluate`` at N = 4096, S = 100 runs in 9.4 ms instead of 12.6 (25%).
    """
    ax = jnp.minimum(jnp.abs(x), 1.0)
    poly = jnp.float32(-0.0012624911)
    for coef in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874,
                 -0.2145988016, 1.5707963050):
        poly = poly * ax + coef
    r = jnp.sqrt(1.0 - ax) * poly
    return jnp.where(x < 0, jnp.pi - r, r)
