"""Session-wide test settings."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from jaxpath import compiler

# The command line turns on JAX's persistent compilation cache (jaxpath.compiler.use_cache);
# keep the tests' cache out of the user's ~/.cache, in one reused folder.
os.environ.setdefault("JAXPATH_CACHE_DIR",
                      str(Path(tempfile.gettempdir()) / "jaxpath-test-cache"))


@pytest.fixture(autouse=True)
def _no_program_store():
    """Every test starts with jaxpath's program store off (tests count traces, and a
    stored program is loaded untraced); a test, or a command it runs, may turn it on."""
    compiler.use_store(None)
    yield
    compiler.use_store(None)
