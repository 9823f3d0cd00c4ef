"""Benchmark jaxpath: ``python3 scripts/bench.py [--quick] [--json] [--only cost|ga]``.

See :mod:`jaxpath.bench` (``--help``) for what is measured.
"""

import sys

import jaxpath.bench

if __name__ == "__main__":
    sys.exit(jaxpath.bench.main())
