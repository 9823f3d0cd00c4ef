#!/usr/bin/env python3
"""Reproduce the paper's section-4 experiments: figures 3-10, tables 1-2, a summary.

    python scripts/reproduce_paper.py [--quick] [--out docs/results] [--progress]

Thin wrapper around :func:`jaxpath.experiments.reproduce`; see that module for what is run
and written. ``--quick`` shrinks the runs (same terrains) to well under a minute on 2 CPU
cores; the full reproduction is the paper's scale (population 200, 1000 generations,
10 seeds, control points 5..11).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one clear line, exit status 2
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(
        prog="reproduce_paper.py", allow_abbrev=False,
        description="Reproduce the paper's section-4 figures and tables with jaxpath.",
    )
    parser.add_argument("--quick", action="store_true",
                        help="small, fast runs on the same terrains (not the paper's scale)")
    parser.add_argument("--out", type=Path, default=Path("docs/results"),
                        help="output folder (default: docs/results)")
    parser.add_argument("--progress", action="store_true",
                        help="print each batch's progress to stderr")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} exists and is not a folder")

    try:  # after parsing, so that --help and bad arguments stay fast
        from jaxpath.experiments import reproduce
    except ModuleNotFoundError as e:
        if e.name != "jaxpath":
            raise
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a source checkout
        from jaxpath.experiments import reproduce
    from jaxpath.backend import use_host_devices

    use_host_devices()  # the runs side by side on every core, as `jaxpath reproduce` does
    reproduce(args.out, quick=args.quick, progress=args.progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
