"""``sulcus-lab bench``: run the speed-vs-accuracy benchmarks and collect their charts
(:mod:`sulcus_lab.jobs.bench`).

Each ``benchmarks/<name>.py`` writes ``benchmarks/results/<name>.json`` and
``<name>.png`` (error of its headline quantity against wall time, one point per
resolution, with machine and versions). This command runs the chosen ones one after
another in subprocesses and writes ``report.md`` linking every chart. ``--quick``
passes ``--quick`` to each and keeps the recorded full results: the quick outputs go to
``benchmarks/results/quick/`` and the files they replaced are put back.
"""

from __future__ import annotations

import argparse

from sulcus_lab.jobs.bench import BENCHMARKS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help=f"benchmarks to run (default: all of {', '.join(BENCHMARKS)})",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="small ladders only; outputs go to benchmarks/results/quick/ and the "
        "recorded results are kept",
    )


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.jobs.bench import run_benchmarks

    report, failed = run_benchmarks(args.names, quick=args.quick)
    print(f"wrote {report}")
    return 1 if failed else 0
