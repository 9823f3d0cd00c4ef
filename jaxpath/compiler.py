"""How jaxpath compiles: ``jax.jit`` with the XLA options its programs run fastest under.

XLA:CPU (jaxlib >= 0.10) hands reductions fused with their elementwise producers to
YNNPACK. For the cost's masked per-sample sums that is 2-4x slower than XLA's own loop
fusions and slower to compile (``evaluate_population`` at N = 4096, S = 100 on 2 cores:
34 ms and 1.3 s to compile with it, 9 ms and 0.7 s without). The option is passed per
program (``jax.jit(compiler_options=...)``), so it never changes a user's other JAX code,
and it only changes the order of float sums (every reference test holds either way).

The GA's programs (initial population, generation scans, dense re-check) compile at LLVM
-O1 (:data:`O1_OPTIONS`): they are many small kernels, and -O2's extra unrolling and
vectorisation buys them nothing. Measured on 2 cores (population 200, 1000 generations):
the paper's λ = 1 scan compiles in 3.0 s instead of 4.2 s at the same 32 µs a generation;
λ = 12 compiles in 3.5 s instead of 5.7 s and runs 250 instead of 370 µs a generation.
The large-batch cost (``jaxpath.evaluate``) stays at -O2, which runs it 25% faster.
"""

from __future__ import annotations

import functools
import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jaxlib

__all__ = ["COMPILER_OPTIONS", "O1_OPTIONS", "jit", "use_cache", "use_host_devices"]


def _has_avx512() -> bool:
    """Whether this host's CPU has AVX-512 (Linux's /proc/cpuinfo; False elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            return any(line.startswith("flags") and " avx512f" in line for line in f)
    except OSError:
        return False


def _options() -> dict[str, Any]:
    # LLVM vectorises for 256-bit registers by default; with AVX-512 the 512-bit ones run
    # the cost's per-sample loops 15% faster (evaluate_population, N = 4096: 8.8 -> 7.3 ms
    # median) and compile no slower. Elsewhere the option would only ask for what the
    # CPU lacks, so it is left out.
    options: dict[str, Any] = {"xla_cpu_prefer_vector_width": 512} if _has_avx512() else {}
    try:
        major, minor = (int(v) for v in jaxlib.__version__.split(".")[:2])
    except ValueError:  # an unparseable (development) version: leave XLA's defaults
        return options
    # The option exists from jaxlib 0.10 on; older XLA rejects unknown options.
    if (major, minor) >= (0, 10):
        options["xla_cpu_experimental_ynn_fusion_type"] = ""
    return options


COMPILER_OPTIONS: dict[str, Any] = _options()
"""The XLA compile options of every jaxpath program (empty: XLA's defaults)."""


O1_OPTIONS: dict[str, Any] = {**COMPILER_OPTIONS, "xla_backend_optimization_level": 1}
"""Options of the GA's programs: LLVM -O1 (see the module docstring)."""


def jit(fn: Callable | None = None, *, o1: bool = False, **kwargs: Any) -> Callable:
    """``jax.jit(fn, compiler_options=COMPILER_OPTIONS, **kwargs)`` (``O1_OPTIONS`` with
    ``o1=True``); usable as a decorator with or without arguments.

    Example:
      >>> double = jit(lambda x: 2 * x)
      >>> float(double(1.5))
      3.0
    """
    if fn is None:
        return functools.partial(jit, o1=o1, **kwargs)
    options = O1_OPTIONS if o1 else COMPILER_OPTIONS
    return jax.jit(fn, compiler_options=options or None, **kwargs)


def use_cache(path: str | Path | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache, so a later process with the same settings
    and shapes loads its programs instead of compiling them (the command line does this).

    ``path``: the folder; default ``$JAXPATH_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxpath/xla``
    (``~/.cache/jaxpath/xla``). ``JAXPATH_CACHE_DIR=""`` turns the cache off, and a cache
    folder the user already configured in JAX is kept. Call it before the first compile.
    Returns the folder in use, or None when off.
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
        path = Path(path).expanduser()
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError) as e:  # no home, read-only: plan without the cache
        warnings.warn(f"no compilation cache ({e}); set JAXPATH_CACHE_DIR to a writable "
                      "folder, or to empty to silence this", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Programs that compile in under half a second are not worth a file.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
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
