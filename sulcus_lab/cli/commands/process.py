"""``sulcus-lab process DIR [DIR ...]``: analyse experiment folders into
``DIR/processed/`` (several folders: independent jobs through
:mod:`sulcus_lab.jobs.executor`, in this process, ``--jobs N`` processes or on Dask;
each folder's output written atomically so a failure loses only that folder; its
messages are in its ``processed/log.txt``). Nothing is written into an experiment
folder but its ``processed/``: a folder that fails leaves no file behind.

Batch mode prints, per folder, its results and one line per skipped analysis. Exit
status: 2 when a folder failed (bad input), else 1 when an analysis was skipped in
some folder (its input is absent), else 0."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs.executor import add_executor_arguments, spec_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "dirs", nargs="+", type=Path, metavar="DIR", help="experiment folder(s)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: DIR/processed; one DIR only); replaced whole "
        "except its compare/ (the outputs of compare and fit-force), and only if it "
        "is a previous output of process; never an input or a folder holding one",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_executor_arguments(parser, what="folders")


def _report(res) -> list[str]:
    lines = []
    for c in res.summary["cycles"]:
        ev = c.get("sulcus_event")
        gap = c.get("min_gap_mm")
        head = (
            f"cycle {c['index']}: min gap {gap:g} mm; "
            if gap is not None
            else (f"cycle {c['index']}: ")
        )
        if ev is None:
            lines.append(head + "no sulcification event")
        else:
            lines.append(
                head + f"sulcus at t = {ev['time_s']:.3f} ± {ev['time_err_s']:.3f} s, "
                f"gap {ev['gap_mm']:g} mm, force jump {ev['force_jump_N']:+.4f} ± "
                f"{ev['force_jump_err_N']:.4f} N"
            )
    lines.append(f"wrote {res.out_dir} in {res.elapsed_s:.1f} s")
    return lines


def _skipped(res) -> list[str]:
    """One line per analysis the run skipped, with why."""
    return [f"{name}: skipped: {why}" for name, why in res.summary["skipped"].items()]


def process_job(folder: Path) -> tuple[list[str], list[str]]:
    """One folder of a batch (runs on a worker): its messages go to the log, with
    the folder's name, and into its ``processed/log.txt`` (the experiment folder
    itself is never written); returns (report lines, skipped lines)."""
    from sulcus_lab.log import logger
    from sulcus_lab.pipeline.process import process_folder

    def say(message: str) -> None:
        logger("process").info("%s: %s", folder, message)

    res = process_folder(folder, progress=False, say=say)
    skipped = _skipped(res)
    return skipped + _report(res), skipped


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.pipeline.process import process_folder
    from sulcus_lab.report.html import write_reports

    spec = spec_from_args(args)
    if len(args.dirs) == 1 and not spec.uses_dask:
        res = process_folder(args.dirs[0], progress=not args.no_progress, out=args.out)
        print("\n".join(_report(res)))
        # processed/report.html, where the output went ("a/missing/../b" is b)
        write_reports([os.path.realpath(res.out_dir)])
        return 0
    if args.out is not None:
        what = (
            f"one output folder cannot hold {len(args.dirs)} experiments"
            if len(args.dirs) > 1
            else "is for a folder processed in this process, not on Dask"
        )
        raise PipelineInputError(
            f"--out {args.out}: {what}; leave --out out (each goes to DIR/processed)"
        )
    from sulcus_lab.jobs.executor import run_jobs

    outcomes = sorted(
        run_jobs(
            process_job,
            list(args.dirs),
            spec,
            desc="folders",
            progress=not args.no_progress,
        ),
        key=lambda o: o.index,
    )
    for o in outcomes:
        print(f"== {o.params}")
        print("\n".join(o.result[0]) if o.ok else f"failed: {o.params}: {o.error}")
    write_reports([o.params for o in outcomes if o.ok])  # and the batch's index.html
    failed = [o for o in outcomes if not o.ok]
    partial = [o for o in outcomes if o.ok and o.result[1]]
    if failed:
        print(f"{len(failed)} of {len(outcomes)} folders failed")
    if partial:
        print(
            f"{len(partial)} of {len(outcomes)} folders had skipped analyses: "
            + ", ".join(str(o.params) for o in partial)
        )
    return 2 if failed else (1 if partial else 0)
