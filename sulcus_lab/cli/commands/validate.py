"""``sulcus-lab validate DIR``: report every problem of an experiment folder at once.

Every frame of each record is decoded and counted, against the container's count and
the frames file (``--quick``: the first frame only). Every problem of every kind is
listed, each once (the kinds: :data:`analysis.folder.PROBLEMS`). Exit status 0 when
the folder can be processed (notes allowed), 2 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, help="experiment folder (experiment.toml)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="decode only the first frame of each record (default: decode and count "
        "every frame, as process does)",
    )


def run(args: argparse.Namespace) -> int:
    from analysis.folder import validate_folder

    report = validate_folder(args.dir, quick=args.quick)
    for p in report.problems:
        print(
            f"{p.severity}: {p.message}",
            file=sys.stderr if p.severity == "error" else sys.stdout,
        )
    present = ", ".join(sorted(report.inventory.present()))
    if report.ok:
        print(f"{args.dir}: ok ({present or 'no input files'})")
        return 0
    n = len(report.errors)
    print(f"{args.dir}: {n} problem(s) found", file=sys.stderr)
    return 2
