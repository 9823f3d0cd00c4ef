"""Session-wide test settings."""

from __future__ import annotations

import os
import tempfile

# The command line turns on JAX's persistent compilation cache (jaxpath.compiler.use_cache);
# keep the tests' cache out of the user's ~/.cache.
os.environ.setdefault("JAXPATH_CACHE_DIR", tempfile.mkdtemp(prefix="jaxpath-test-cache-"))
