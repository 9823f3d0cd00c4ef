"""Session-wide test settings."""

from __future__ import annotations

import os
import shutil
import tempfile

# The command line turns on JAX's persistent compilation cache (jaxpath.backend.use_cache).
# The tests' cache is a folder of this session's own, private (mkdtemp makes it 0700) and
# unpredictable, never the user's ~/.cache nor a fixed path; commands run in subprocesses
# inherit it.
_CACHE = tempfile.mkdtemp(prefix="jaxpath-test-cache-")
os.environ["JAXPATH_CACHE_DIR"] = _CACHE


def pytest_unconfigure(config):
    shutil.rmtree(_CACHE, ignore_errors=True)
