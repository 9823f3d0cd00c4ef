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
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jaxlib

__all__ = ["COMPILER_OPTIONS", "O1_OPTIONS", "jit", "use_cache"]


def _options() -> dict[str, str]:
    try:
        major, minor = (int(v) for v in jaxlib.__version__.split(".")[:2])
    except ValueError:  # an unparseable (development) version: leave XLA's defaults
        return {}
    # The option exists from jaxlib 0.10 on; older XLA rejects unknown options.
    return {"xla_cpu_experimental_ynn_fusion_type": ""} if (major, minor) >= (0, 10) else {}


COMPILER_OPTIONS: dict[str, str] = _options()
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
