"""Session-wide test settings."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

# The command line turns on JAX's persistent compilation cache (jaxpath.compiler.use_cache);
# keep the tests' cache out of the user's ~/.cache, in one reused folder.
os.environ.setdefault("JAXPATH_CACHE_DIR",
                      str(Path(tempfile.gettempdir()) / "jaxpath-test-cache"))
