"""``sulcus-lab figures DIR``: draw Fig. 2 (a)-(c) and the plate-force curves of a
``sulcus-lab solve strip --out DIR`` folder into DIR (PNG, written atomically)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "folder", type=Path, help="output folder of `sulcus-lab solve strip`"
    )


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.figures.strip import figures

    for path in figures(args.folder):
        print(path)
    return 0
