"""The strip's entry of the scene registry (:mod:`sulcus_lab.cli.scenes`): the
options of ``sulcus-lab solve strip`` to :func:`solver.scenes.strip.solve`
keywords (:func:`params`) and the family run as a sweep, one job per B
(:func:`run`, :mod:`sulcus_lab.jobs.strip_sweep`); with the checks the other
scenes share (:func:`common_params`, :func:`check_sweep_options`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from sulcus_lab.cli.options import count, positive
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs.executor import spec_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The strip's step and sweep options of ``sulcus-lab solve``."""
    parser.add_argument(
        "--ds-max",
        type=positive("a step"),
        default=None,
        help="strip: largest continuation step (e.g. 0.1 for branches dense enough "
        "to serve as force models for compare/fit-force)",
    )
    parser.add_argument(
        "--max-wall-s",
        type=positive("seconds"),
        default=None,
        help="strip: stop each diagram after this many seconds (a re-run continues it)",
    )
    parser.add_argument(
        "--max-steps",
        type=count(1),
        default=None,
        help="strip: stop each diagram after this many continuation steps (a re-run "
        "continues it)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="strip: compute every diagram again, even complete ones",
    )
    parser.add_argument(
        "--experiment",
        type=Path,
        default=None,
        metavar="DIR",
        help="strip: the lab's slab is the scene: L_s/W_s from DIR/experiment.toml "
        "[sample] length_mm/thickness_mm, B from --B, else [sample] skin_B or "
        "regularization_length_mm, else the paper's B = 1e-11",
    )
    parser.add_argument(
        "--no-restart",
        action="store_true",
        help="strip: do not store the continuation states (a small file, e.g. to "
        "bundle; such a diagram cannot be resumed)",
    )


def common_params(args: argparse.Namespace) -> dict[str, Any]:
    """The checks of the strip-only mesh options for biot, halfspace and strip;
    the keywords they share (``element``)."""
    if args.refine and any(r < 0 for r in args.refine):
        raise PipelineInputError(f"--refine {args.refine}: levels must be >= 0")
    if args.B and args.scene != "strip":
        raise PipelineInputError(f"--B is for the strip scene, not {args.scene!r}")
    if args.ds_max is not None and args.scene != "strip":
        raise PipelineInputError(f"--ds-max is for the strip scene, not {args.scene!r}")
    if args.B and any(not b >= 0 for b in args.B):
        raise PipelineInputError(f"--B {args.B}: B must be >= 0 (0: no skin)")
    if args.h_min is not None and (args.scene != "strip" or not args.h_min > 0):
        raise PipelineInputError(
            f"--h-min {args.h_min}: the strip's smallest element, > 0 (L_s)"
        )
    common: dict[str, Any] = {}
    if args.element:
        common["element"] = args.element
    return common


def params(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Keyword arguments of the strip family (one run: every B)."""
    common = common_params(args)
    if args.refine:
        raise PipelineInputError(
            "--refine is not used by the strip scene: its mesh follows "
            "h_min = l_r/10 (use --quick for the coarse mesh, h_min = l_r/1.5)"
        )
    if args.ds_max is not None:
        if not args.ds_max > 0:
            raise PipelineInputError(f"--ds-max {args.ds_max}: expected a step > 0")
        common["ds_max"] = args.ds_max
    if args.no_restart:
        common["keep_restart"] = False
    if args.h_min is not None:
        common["h_min"] = args.h_min
    Bs = args.B or [1e-7]
    if args.experiment is not None:
        from sulcus_lab.compare.mapping import strip_scene_of

        Bs, common["W"] = strip_scene_of(args.experiment, args.B)
    return [{**common, "B": Bs, "quick": bool(args.quick)}]


def check_sweep_options(args: argparse.Namespace) -> None:
    """The sweep options are for the strip scene only."""
    given = [
        opt
        for opt, val in (
            ("--max-wall-s", args.max_wall_s),
            ("--max-steps", args.max_steps),
            ("--force", args.force or None),
            ("--experiment", args.experiment),
            ("--no-restart", args.no_restart or None),
            ("--jobs", args.jobs),
            ("--scheduler", args.scheduler),
            ("--cluster", args.cluster),
        )
        if val is not None
    ]
    if given and args.scene != "strip":
        raise PipelineInputError(
            f"{given[0]} is for the strip scene (a sweep over B), not {args.scene!r}"
        )


def _controls(args: argparse.Namespace) -> dict[str, Any]:
    """The caps of this run (``follow_strip``'s max_wall_s, max_steps)."""
    out: dict[str, Any] = {}
    if args.max_wall_s is not None:
        if not args.max_wall_s > 0:
            raise PipelineInputError(
                f"--max-wall-s {args.max_wall_s}: expected seconds > 0"
            )
        out["max_wall_s"] = args.max_wall_s
    if args.max_steps is not None:
        if args.max_steps < 1:
            raise PipelineInputError(f"--max-steps {args.max_steps}: expected >= 1")
        out["max_steps"] = args.max_steps
    return out


def run(args: argparse.Namespace, runs: list[dict[str, Any]]) -> int:
    """The strip family as a sweep of one job per B (:mod:`sulcus_lab.jobs.
    strip_sweep`: complete diagrams skipped, stopped ones continued)."""
    from sulcus_lab.jobs import strip_sweep

    params = runs[0]
    args.out.mkdir(parents=True, exist_ok=True)
    Bs = [float(b) for b in params["B"]]
    twice = sorted({b for b in Bs if Bs.count(b) > 1})
    if twice:
        raise PipelineInputError(f"--B {twice[0]!r} is given twice; give each B once")
    options = {
        "quick": params["quick"],
        "element": params.get("element"),
        "ds_max": params.get("ds_max"),
    }
    # absent: the solver's defaults (W = 1/9)
    for opt in ("W", "keep_restart", "h_min"):
        if opt in params:
            options[opt] = params[opt]
    spec = spec_from_args(args)
    planned = strip_sweep.plan_sweep(
        Bs, args.out, options, _controls(args), force=args.force
    )
    report = strip_sweep.run_sweep(planned, spec, progress=not args.no_progress)
    summary = strip_sweep.write_index(args.out, report, params)
    for e in report.entries:
        print(
            f"{e['dir']}: {e['action']} ({e['reason']})"
            + (f"; {e['status']}: {e['message']}" if "status" in e else "")
        )
    if summary is not None:
        print(json.dumps(summary, indent=1, default=float))
    lines = strip_sweep.failure_lines(report)
    for line in lines:
        print(line, file=sys.stderr)
    if lines:
        print(
            f"{len(lines)} of {len(report.entries)} diagrams failed; re-run the same "
            "command to retry them",
            file=sys.stderr,
        )
    return 1 if lines else 0
