"""Session-wide test settings."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import jax
import pytest

# The command line turns on JAX's persistent compilation cache (jaxpath.compiler.use_cache);
# keep the tests' cache out of the user's ~/.cache, in one reused folder.
os.environ.setdefault("JAXPATH_CACHE_DIR",
                      str(Path(tempfile.gettempdir()) / "jaxpath-test-cache"))


@pytest.fixture(autouse=True)
def _restore_the_cache_folder():
    """A test that plans in-process turns the caches on (``use_cache``); later tests must
    not find its kept programs (they count traces)."""
    before = jax.config.jax_compilation_cache_dir
    yield
    jax.config.update("jax_compilation_cache_dir", before)
