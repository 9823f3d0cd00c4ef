"""``python -m jaxpath``: the command line (see :mod:`jaxpath.cli`)."""

import sys

from jaxpath.cli import main

sys.exit(main())
