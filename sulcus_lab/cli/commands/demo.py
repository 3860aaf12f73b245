"""``sulcus-lab demo``: the whole pipeline on the bundled default (see
:mod:`sulcus_lab.pipeline.demo`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=Path("demo-out"), help="output folder"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="load the bundled strip diagram instead of solving it; skip the "
        "half-space check (for CI)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.pipeline.demo import run_demo

    run_demo(args.out, quick=args.quick, progress=not args.no_progress)
    return 0
