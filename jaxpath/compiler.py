"""How jaxpath compiles: ``jax.jit`` with the XLA options its programs run fastest under.

XLA:CPU (jaxlib >= 0.10) hands reductions fused with their elementwise producers to
YNNPACK. For the cost's masked per-sample sums that is 2-4x slower than XLA's own loop
fusions and slower to compile (``evaluate_population`` at N = 4096, S = 100 on 2 cores:
34 ms and 1.3 s to compile with it, 9 ms and 0.7 s without). The option is passed per
program (``jax.jit(compiler_options=...)``), so it never changes a user's other JAX code,
and it only changes the order of float sums (every reference test holds either way).

The GA's generation scans (:data:`SCAN_OPTIONS`) leave XLA's fusion emitters off and keep
LLVM's default -O2. They are about 160 small kernels, and with the emitters on each kernel
is its own LLVM module with a fixed cost of 5-10 ms to compile; without them the kernels
share a few modules. Measured on 2 cores (population 200): the paper's λ = 1 scan (40 runs x
1000 generations) compiles in 1.2 s instead of 1.8 s (emitters on, -O1) and runs 0.74
instead of 0.80 s; λ = 12 and λ = 100 compile 0.6 s faster and run as fast or faster
(175 and 760 µs a generation instead of 178 and 895). Without the emitters -O1 runs the
paper scan in 1.11-1.19 s: LLVM's loop vectorizer only runs from -O2.
The initial population, which runs once per :func:`jaxpath.run`, is compiled at -O1
without the emitters (:data:`ONCE_OPTIONS`): paper grid, 40 runs, compile 0.74 -> 0.51 s
for a run of 0.03 -> 0.055 s. The dense re-check keeps the emitters at -O1
(:data:`O1_OPTIONS`): 0.1 s more to compile, 0.06 s less to run (1280 paths x 2000
samples: 0.15 -> 0.09 s), which pays from the second run of a process or a warm
compilation cache.
The large-batch cost (``jaxpath.evaluate``) stays at -O2, which runs it 25% faster.

:class:`Program` keeps the planner's compiled programs in memory and, where the program
store is on (:func:`use_store`, turned on by :func:`use_cache`), on disk, so that a later
process loads them without tracing or lowering.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import gc
import hashlib
import os
import pickle
import re
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np

__all__ = ["COMPILER_OPTIONS", "O1_OPTIONS", "ONCE_OPTIONS", "SCAN_OPTIONS", "Program", "jit",
           "reduce_together", "use_cache", "use_host_devices", "use_store"]


def _has_avx512() -> bool:
    """Whether this host's CPU has AVX-512 (Linux's /proc/cpuinfo; False elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            return any(line.startswith("flags") and " avx512f" in line for line in f)
    except OSError:
        return False


def _jaxlib_at_least(major: int, minor: int) -> bool:
    try:
        return tuple(int(v) for v in jaxlib.__version__.split(".")[:2]) >= (major, minor)
    except ValueError:  # an unparseable (development) version: leave XLA's defaults
        return False


def _options() -> dict[str, Any]:
    # LLVM vectorises for 256-bit registers by default; with AVX-512 the 512-bit ones run
    # the cost's per-sample loops 15% faster (evaluate_population, N = 4096: 8.8 -> 7.3 ms
    # median) and compile no slower. Elsewhere the option would only ask for what the
    # CPU lacks, so it is left out.
    options: dict[str, Any] = {"xla_cpu_prefer_vector_width": 512} if _has_avx512() else {}
    # The option exists from jaxlib 0.10 on; older XLA rejects unknown options.
    if _jaxlib_at_least(0, 10):
        options["xla_cpu_experimental_ynn_fusion_type"] = ""
    return options


COMPILER_OPTIONS: dict[str, Any] = _options()
"""The XLA compile options of every jaxpath program (empty: XLA's defaults)."""


O1_OPTIONS: dict[str, Any] = {**COMPILER_OPTIONS, "xla_backend_optimization_level": 1}
"""Options of the dense re-check: LLVM -O1 (see the module docstring)."""


ONCE_OPTIONS: dict[str, Any] = (
    {**O1_OPTIONS, "xla_cpu_use_fusion_emitters": False} if _jaxlib_at_least(0, 10)
    else O1_OPTIONS)
"""Options of the initial population's program (see the module docstring)."""


SCAN_OPTIONS: dict[str, Any] = (
    {**COMPILER_OPTIONS, "xla_cpu_use_fusion_emitters": False} if _jaxlib_at_least(0, 10)
    else O1_OPTIONS)
"""Options of the generation scans (see the module docstring)."""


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


_REDUCERS: dict[str, tuple[Callable, float]] = {
    "sum": (jax.lax.add, 0), "min": (jax.lax.min, np.inf), "max": (jax.lax.max, -np.inf)}


def reduce_together(xs: Sequence[jax.Array], ops: Sequence[str], axis: int
                    ) -> tuple[jax.Array, ...]:
    """Reduce every array of ``xs`` (one shape) over ``axis`` by its op in ``ops``
    (``"sum"``, ``"min"`` or ``"max"``) as one variadic XLA reduce.

    One kernel instead of one per reduction: XLA:CPU's tree-reduction rewrite splits every
    plain reduce over more than 32 elements into a reduce-window kernel and a reduce, and
    leaves variadic reduces alone. Fewer kernels compile faster and run faster where the
    arrays are small (the GA's generations); on large arrays XLA vectorises separate
    reduces better (the cost's per-sample sums at N = 4096, S = 100: 6.4 ms variadic
    against 5.6 ms separate), so large batches should reduce separately. Booleans are
    reduced as int32 (a sum counts them; integer sums are exact); float sums run in order,
    so they round differently from ``jnp.sum``'s tree of partial sums, and over long rows
    less well (40000 float32 values: 2e-6 relative, against 1e-7).

    Example:
      >>> x = jnp.arange(6.0).reshape(2, 3)
      >>> [v.tolist() for v in reduce_together((x, -x), ("sum", "max"), axis=1)]
      [[3.0, 12.0], [0.0, -3.0]]
    """
    if len(xs) != len(ops) or not xs:
        raise ValueError(f"{len(xs)} arrays for {len(ops)} ops {tuple(ops)}")
    # Booleans reduce as int32 (a sum counts them).
    xs = tuple(jnp.asarray(x, jnp.int32) if jnp.asarray(x).dtype == bool else jnp.asarray(x)
               for x in xs)

    def identity(op: str, dtype) -> jax.Array:
        if op == "sum" or jnp.issubdtype(dtype, jnp.floating):
            return jnp.asarray(_REDUCERS[op][1], dtype)
        return jnp.asarray(jnp.iinfo(dtype).max if op == "min" else jnp.iinfo(dtype).min, dtype)

    axis = axis % xs[0].ndim
    fns = tuple(_REDUCERS[op][0] for op in ops)
    init = tuple(identity(op, x.dtype) for op, x in zip(ops, xs, strict=True))
    return tuple(jax.lax.reduce(xs, init, lambda a, b: tuple(
        f(u, v) for f, u, v in zip(fns, a, b, strict=True)), (axis,)))


def use_cache(path: str | Path | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache, so a later process with the same settings
    and shapes loads its programs instead of compiling them (the command line does this),
    and the store of :class:`Program` executables in its ``jaxpath-programs`` subfolder
    (:func:`use_store`).

    ``path``: the folder; default ``$JAXPATH_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxpath/xla``
    (``~/.cache/jaxpath/xla``). ``JAXPATH_CACHE_DIR=""`` turns the cache off, and a cache
    folder the user already configured in JAX is kept. Call it before the first compile.
    Returns the folder in use, or None when off.
    """
    current = jax.config.jax_compilation_cache_dir
    if current:
        if "://" not in current:  # a remote cache (gs://...) has no local store
            use_store(Path(current) / STORE_FOLDER)
        return Path(current)
    if path is None:
        env = os.environ.get("JAXPATH_CACHE_DIR")
        if env == "":
            return None
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = env or (Path(xdg) if xdg else Path("~/.cache")) / "jaxpath" / "xla"
    try:
        path = Path(path).expanduser()
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError) as e:  # no home, read-only: plan without the cache
        warnings.warn(f"no compilation cache ({e}); set JAXPATH_CACHE_DIR to a writable "
                      "folder, or to empty to silence this", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Programs that compile in under half a second are not worth a file (a threshold set in
    # JAX's environment variable is kept).
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    use_store(path / STORE_FOLDER)
    return path


HOST_DEVICES_FLAG = "--xla_force_host_platform_device_count"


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
    given = re.search(re.escape(HOST_DEVICES_FLAG) + r"=(\d+)", flags)
    if given:
        return int(given.group(1))
    from jax._src import xla_bridge  # no public query: jax.devices() would start them

    if xla_bridge.backends_are_initialized():
        return None
    n = count if count is not None else (os.cpu_count() or 1)
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {HOST_DEVICES_FLAG}={n}".strip()
    return n


class Program:
    """A jitted function compiled once per (static settings, argument shapes) and kept.

    A second call with the same statics and argument shapes neither traces nor compiles
    again (:attr:`traces` counts the traces), and :meth:`prepare` compiles a program in a
    background thread ahead of its first call, so that two programs compile side by side.
    Statics are passed by keyword, everything else positionally; ``options`` are the XLA
    compile options (default :data:`COMPILER_OPTIONS`). ``store``: keep the executables in
    the program store when it is on (:func:`use_store`); default True for jaxpath's own
    module-level functions (the store's key covers jaxpath's source and the function's own
    file, not other modules it calls).

    Example:
      >>> double = Program(lambda x, k: k * x, static_argnames=("k",))
      >>> float(double(jnp.float32(1.5), k=2))  # doctest: +SKIP
      3.0
    """

    def __init__(self, fn: Callable, *, options: dict[str, Any] | None = None,
                 static_argnames: tuple[str, ...] = (),
                 donate_argnums: int | tuple[int, ...] = (), store: bool | None = None) -> None:
        self.name = f"{fn.__module__}.{fn.__qualname__}"
        self.static_argnames = tuple(static_argnames)

        @functools.wraps(fn)
        def counted(*args: Any, **kwargs: Any) -> Any:
            self.traces += 1  # runs only while JAX traces
            return fn(*args, **kwargs)

        self.jitted = jit(counted, options=options, static_argnames=static_argnames,
                          donate_argnums=donate_argnums)
        self.traces = 0
        # The store's key names a program by its source: only a module-level function
        # without a closure is known by it (a lambda or a closure may differ by what it
        # captures). By default only jaxpath's own functions, whose code the digest covers.
        storable = ("<" not in fn.__qualname__ and not getattr(fn, "__closure__", None)
                    and _source_file(fn) is not None)
        if store and not storable:
            raise ValueError(f"Program({self.name}, store=True): only a module-level function "
                             "without a closure, defined in a source file, can be stored")
        self._identity = None
        if storable and (store or (store is None and fn.__module__.startswith("jaxpath."))):
            self._identity = (self.name, _source_digest(fn), repr(sorted(
                (COMPILER_OPTIONS if options is None else options).items())), repr(donate_argnums))
        self._compiled: dict[tuple, jax.stages.Compiled] = {}
        self._pending: dict[tuple, concurrent.futures.Future] = {}

    def __call__(self, *args: Any, **static: Any) -> Any:
        return self.compiled(*args, **static)(*args)

    def __len__(self) -> int:
        """Programs compiled in this process."""
        return len(self._compiled)

    def lower(self, *args: Any, **static: Any) -> jax.stages.Lowered:
        """Trace and lower for these arguments (what a compile starts with)."""
        with _collector_paused():
            return self.jitted.lower(*args, **static)

    def eval_shape(self, *args: Any, **static: Any) -> Any:
        """The outputs' shapes and dtypes (a trace that a later compile reuses)."""
        with _collector_paused():
            return self.jitted.eval_shape(*args, **static)

    def compiled(self, *args: Any, **static: Any) -> jax.stages.Compiled:
        """The compiled program for these statics and arguments: kept, loaded from the
        store (:func:`use_store`) or compiled (and stored)."""
        key = self._key(args, static)
        compiled = self._compiled.get(key)
        if compiled is None:
            pending = self._pending.pop(key, None)  # under way in the background (prepare)
            path = self._stored(key)
            if pending is not None:
                compiled = pending.result()  # None: a stored file that did not load
            elif path is not None:
                compiled = _load(path, args)
            if compiled is None:
                compiled = self._compile(self.lower(*args, **static), path)
            self._compiled[key] = compiled
        return compiled

    def kept(self, *args: Any, **static: Any) -> jax.stages.Compiled | None:
        """The program if this process holds it or the store has it (then loaded), else None
        (nothing is traced or compiled)."""
        key = self._key(args, static)
        compiled = self._compiled.get(key)
        if compiled is None and key not in self._pending:
            path = self._stored(key)
            compiled = _load(path, args) if path is not None and path.exists() else None
            if compiled is not None:
                self._compiled[key] = compiled
        return compiled

    def prepare(self, *args: Any, **static: Any) -> None:
        """Start compiling the program for these statics and arguments (arrays, or
        ``jax.ShapeDtypeStruct`` with the shardings the arrays will have), so that a later
        call finds it: loaded from the store, or lowered here and compiled, both in a
        background thread while this one goes on (XLA compiles without holding Python's
        lock)."""
        key = self._key(args, static)
        if key in self._pending or key in self._compiled:
            return
        path = self._stored(key)
        if path is not None and path.exists():  # None if it fails: compiled() compiles
            self._pending[key] = _COMPILERS.submit(_load, path, args)
        else:
            self._pending[key] = _COMPILERS.submit(self._compile,
                                                   self.lower(*args, **static), path)

    def _compile(self, lowered: jax.stages.Lowered, path: Path | None) -> jax.stages.Compiled:
        _HITS.count = 0
        compiled = lowered.compile()
        # An executable JAX's persistent cache loaded serialises incompletely on XLA:CPU
        # (another process loads it, and its dispatch fails: "Function ... not found"), so
        # only one compiled here is stored.
        if path is not None and not _HITS.count:
            _save(path, compiled)
        return compiled

    def _stored(self, key: tuple) -> Path | None:
        """The store's file for this program and key (None: the store is off, or the key
        is not stable across processes)."""
        if _STORE is None or self._identity is None:
            return None
        digest = _store_digest((self._identity, key))
        return None if digest is None else _STORE / f"{self.name}-{digest}.pkl"

    def _key(self, args: tuple, static: dict[str, Any]) -> tuple:
        if set(static) != set(self.static_argnames):
            raise TypeError(f"{self.name}: give exactly the statics {self.static_argnames} "
                            f"by keyword, got {sorted(static)}")
        return (tuple((k, _static_key(static[k])) for k in self.static_argnames),
                _args_key(args), _trace_context())


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused (and restored) around a trace: tracing a GA
    scan allocates some 400k short-lived objects, and the collector's passes over them
    cost about 5% of its trace and lower. The switch is process-wide: jaxpath traces in
    the calling thread only (:meth:`Program.prepare` compiles, not traces, in the
    background)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


_COMPILERS = concurrent.futures.ThreadPoolExecutor(max_workers=2,
                                                   thread_name_prefix="jaxpath-compile")
"""Background compiles of :meth:`Program.prepare`."""


def _static_key(value: Any) -> Any:
    if isinstance(value, jax.sharding.Mesh):  # its repr omits which devices
        return ("mesh", value.axis_names, value.devices.shape,
                tuple(d.id for d in value.devices.flat), repr(value.axis_types))
    return repr(value)


def _args_key(args: tuple) -> tuple:
    leaves, tree = jax.tree.flatten(args)

    def leaf(x: Any) -> tuple:
        sharding = getattr(x, "sharding", None)
        where = None
        if sharding is not None:
            spec = getattr(sharding, "spec", None)
            if spec is not None:  # P("runs") and P("runs", None) are the same layout
                spec = list(spec)
                while spec and spec[-1] is None:
                    spec.pop()
            mesh = getattr(sharding, "mesh", None)
            devices = getattr(mesh, "devices", None)
            if devices is not None:  # a mesh: its devices in order, its shape and axes
                layout = (tuple(d.id for d in devices.flat), devices.shape, mesh.axis_names)
            else:
                layout = tuple(sorted(d.id for d in sharding.device_set))
            where = (layout, None if spec is None else repr(spec),
                     getattr(sharding, "memory_kind", None))
        shape = x.shape if isinstance(x, jax.ShapeDtypeStruct) else np.shape(x)
        return (tuple(shape), str(getattr(x, "dtype", type(x).__name__)),
                bool(getattr(x, "weak_type", False)), where)

    return (str(tree), tuple(leaf(x) for x in leaves))


def _trace_context() -> tuple:
    """The thread-local JAX settings that ``jax.jit`` keys its cache on (x64, matmul
    precision, ...)."""
    try:
        from jax._src.config import trace_context
    except ImportError:  # another jax: the statics and shapes alone
        return ()
    return trace_context()


# ---------------------------------------------------------------------------- the store

_HITS = threading.local()
"""Hits of JAX's persistent cache in this thread (``count``), from JAX's monitoring events."""


def _count_hits(event: str, **_: Any) -> None:
    if event == "/jax/compilation_cache/cache_hits":
        _HITS.count = getattr(_HITS, "count", 0) + 1


jax.monitoring.register_event_listener(_count_hits)

STORE_FOLDER = "jaxpath-programs"
"""The subfolder of JAX's compilation cache that :func:`use_cache` keeps the store in."""

_STORE: Path | None = None


def use_store(path: str | Path | None) -> Path | None:
    """Keep the compiled executables of jaxpath's :class:`Program` s in the folder ``path``
    (None: off, the default; :func:`use_cache` turns it on in the cache's
    ``jaxpath-programs`` subfolder), so that a later process loads them without tracing,
    lowering or compiling.

    JAX's persistent cache is keyed on the lowered program, so a warm process still traces
    and lowers each program before it finds the cached executable (the paper's grid: about
    1 s of its 3 s). The store is keyed on what a program is made from instead: jaxpath's
    source (every ``.py`` file of the package and its subpackages) and the function's own
    file, its name, options, statics and argument shapes, dtypes and shardings, JAX's
    settings (``jax.config``, less its cache settings) and thread-local ones, the versions
    of jax, jaxlib, numpy and optax, ``XLA_FLAGS``, the devices and the CPU (read from
    ``/proc/cpuinfo``; without it the store stays off).

    - Only programs compiled in this process are stored: one that JAX's cache loaded
      serialises incompletely on XLA:CPU (a later process would load it and fail at
      dispatch, "Function ... not found"), so a program already in JAX's cache stays there.
    - A file that does not load is compiled again and replaced; one that cannot be written
      warns once and is compiled again by later processes.
    - Files are written whole, then renamed; at most :data:`STORE_FILES` programs are kept,
      the most recently used.
    - They hold pickled executables: like JAX's cache, share the folder only with users you
      trust.
    - Off under ``jax.distributed`` (several processes).

    Returns the folder in use, or None.
    """
    global _STORE
    if path is None:
        _STORE = None
        return None
    try:
        path = Path(path).expanduser()
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError) as e:
        warnings.warn(f"no program store ({e}); programs compile in every process",
                      stacklevel=2)
        path = None
    _STORE = path
    return path


def _source_digest(fn: Callable) -> str:
    """sha256 of :func:`_source_files` for ``fn`` (their paths and contents)."""
    h = hashlib.sha256()
    for f in _source_files(fn):
        h.update(f.as_posix().encode())
        h.update(_file_digest(f))
    return h.hexdigest()


_PACKAGE = Path(__file__).resolve().parent


def _source_file(fn: Callable) -> Path | None:
    import inspect

    try:
        own = Path(inspect.getsourcefile(fn) or "").resolve()
    except TypeError:
        return None
    return own if own.is_file() else None


def _source_files(fn: Callable) -> list[Path]:
    """jaxpath's source files (the package and its subpackages) and ``fn``'s own file (when
    outside jaxpath)."""
    files = sorted(_PACKAGE.rglob("*.py"))
    own = _source_file(fn)
    if own is not None and own not in files:
        files.append(own)
    return files


@functools.cache
def _file_digest(path: Path) -> bytes:
    return hashlib.sha256(path.read_bytes()).digest()


_CPU_KEYS = ("flags", "features", "model name", "vendor_id", "cpu implementer",
             "cpu architecture", "cpu variant", "cpu part", "isa", "uarch")


@functools.cache
def _machine() -> tuple | None:
    """What a compiled executable depends on beyond its program: versions of the libraries
    a trace runs, flags, devices, CPU (None where the CPU is not known: the store is off)."""
    import platform
    from importlib import metadata

    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            cpu = sorted({line.strip() for line in f
                          if line.split(":")[0].strip().lower() in _CPU_KEYS})
    except OSError:
        cpu = []
    if not cpu:  # no /proc/cpuinfo: executables built for another CPU could load
        return None
    versions = []
    for dist in ("jax", "jaxlib", "numpy", "optax"):
        try:
            versions.append((dist, metadata.version(dist)))
        except metadata.PackageNotFoundError:
            versions.append((dist, None))
    return (jax.__version__, jaxlib.__version__, tuple(versions),
            os.environ.get("XLA_FLAGS", ""), os.environ.get("JAX_PLATFORMS", ""),
            jax.process_count(), tuple((d.id, d.platform, d.device_kind) for d in jax.devices()),
            platform.machine(), hashlib.sha256("\n".join(cpu).encode()).hexdigest())


def _store_digest(key: Any) -> str | None:
    """A digest of ``key`` and this machine that is the same in every process, or None
    where some part of it would print an address (it would differ every time)."""
    if jax.process_count() > 1:
        return None
    # JAX's settings that change a compile but not a trace (jax_disable_most_optimizations,
    # ...) are not in the trace context: take them all, less the caches' own.
    settings = sorted((k, v) for k, v in jax.config.values.items() if "cache" not in k)
    machine = _machine()
    if machine is None:
        return None
    text = repr((_stable(key), machine, settings))
    return None if " at 0x" in text else hashlib.sha256(text.encode()).hexdigest()[:32]


def _stable(x: Any) -> Any:
    """``x`` with JAX's axis environment (a weak reference in the trace context) replaced
    by what it holds."""
    if isinstance(x, tuple):
        return tuple(_stable(v) for v in x)
    if type(x).__name__ == "AxisEnv" and hasattr(x, "__slots__"):
        return ("AxisEnv", *(repr(getattr(x, s, None)) for s in x.__slots__
                             if not s.startswith("__")))
    return x


STORE_FILES = 256
"""The store keeps at most this many programs, the most recently used (others are removed
when a program is stored)."""

_SAVE_WARNED = False


def _save(path: Path, compiled: jax.stages.Compiled) -> None:
    """Write ``compiled`` to ``path`` atomically (0644); a program that cannot be serialised
    or written is not stored (a failed write warns once)."""
    global _SAVE_WARNED
    from jax.experimental import serialize_executable

    try:
        payload, in_tree, out_tree = serialize_executable.serialize(compiled)
        devices = [d.id for d in compiled._executable.xla_executable.local_devices()]
        blob = pickle.dumps((payload, in_tree, out_tree, devices))
    except Exception:  # not serialisable here (a backend or an executable without it)
        return
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".part")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
        tmp = None
        _prune(path.parent)
    except OSError as e:
        if not _SAVE_WARNED:
            _SAVE_WARNED = True
            warnings.warn(f"jaxpath could not store a compiled program in {path.parent} ({e});"
                          " later processes will compile it again", stacklevel=2)
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _prune(folder: Path) -> None:
    """Keep the :data:`STORE_FILES` most recently used programs (loads touch their files)
    and no write left over by a killed process (an hour old)."""
    import time

    now = time.time()
    for f in folder.glob(".tmp-*"):
        with contextlib.suppress(OSError):
            if now - f.stat().st_mtime > 3600:
                f.unlink()
    files = list(folder.glob("*.pkl"))
    if len(files) <= STORE_FILES:
        return
    stamped = []
    for f in files:
        with contextlib.suppress(OSError):
            stamped.append((f.stat().st_mtime, f))
    for _, f in sorted(stamped)[: len(stamped) - STORE_FILES]:
        with contextlib.suppress(OSError):
            f.unlink()


def _load(path: Path, args: tuple) -> jax.stages.Compiled | None:
    """The stored executable at ``path`` if it loads and takes ``args``, else None."""
    from jax.experimental import serialize_executable

    try:
        with open(path, "rb") as f:
            payload, in_tree, out_tree, devices = pickle.load(f)
        if in_tree != jax.tree.structure((args, {})):
            return None
        by_id = {d.id: d for d in jax.devices()}
        compiled = serialize_executable.deserialize_and_load(
            payload, in_tree, out_tree, execution_devices=[by_id[i] for i in devices])
    except Exception:  # missing, truncated, from another version: compile instead
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # recently used: kept by _prune
    return compiled
