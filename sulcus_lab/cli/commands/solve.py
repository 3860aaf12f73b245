"""``sulcus-lab solve SCENE``: solve a mechanics scene and write its results.

Scenes: ``biot`` (linearized spectrum of a compressed block: the critical stretch),
``halfspace`` (zero-energy crease strain of the scale-free auxiliary problem) and
``strip`` (the bent strip's bifurcation diagrams for one or more skin stiffnesses B),
``beam`` (the compressed free beam, ``--aspect``, one ``--B``;
:mod:`sulcus_lab.pipeline.beam`) and ``dynamics`` (the strip's gradient flow past the
loading fold and the unloading corner, :mod:`sulcus_lab.pipeline.dynamics`:
``OUT/traj.h5``).
Writes ``OUT/summary.json`` (headline numbers) and ``OUT/states.h5`` (biot, halfspace)
or ``OUT/branches.h5`` (strip), each atomically.

The strip family is a sweep (:mod:`sulcus_lab.jobs.strip_sweep`): one job per B, each
writing ``OUT/B=.../branches.h5``, run in this process, a local pool (``--jobs N``) or
on Dask (``--scheduler``, ``--cluster slurm``); a re-run of the same command skips
complete diagrams and continues stopped ones (``--force``: all again).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from sulcus_lab.cli.options import B_MAX, count, positive, strip_B
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs.executor import add_executor_arguments, spec_from_args

SCENES = ("biot", "halfspace", "strip", "beam", "dynamics")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", choices=SCENES, help="which scene to solve")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--refine",
        type=count(0, "a level"),
        action="append",
        help="refinement level(s) of the mesh (biot, halfspace); repeat for a ladder",
    )
    parser.add_argument(
        "--B",
        dest="B",
        type=strip_B,
        action="append",
        help="skin stiffness B in (0, 1e-2) (strip: [0, 1e-2), 0 = the skinless strip: "
        "no skin term, mesh from --h-min); repeat for a family, e.g. --B 1e-8 --B 1e-9",
    )
    parser.add_argument(
        "--h-min",
        dest="h_min",
        type=positive("h_min"),
        default=None,
        help="strip: the smallest element (L_s) instead of l_r/10 (default for "
        "--B 0: 1e-5)",
    )
    parser.add_argument(
        "--element",
        default=None,
        help="mixed element pair (default: the solver's default)",
    )
    parser.add_argument("--quick", action="store_true", help="a coarse, fast version")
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
    parser.add_argument(
        "--no-progress", action="store_true", help="do not draw progress bars"
    )
    add_executor_arguments(parser, what="strip diagrams (one per B)")
    from sulcus_lab.cli.commands import dynamics as dynamics_command
    from sulcus_lab.pipeline.beam import add_arguments as add_beam_arguments

    dynamics_command.add_arguments(parser)

    add_beam_arguments(parser)


def check_arguments(args: argparse.Namespace) -> str | None:
    """Ranges checked at parse time that ``type=`` cannot check: B = 0 (skinless)
    is for the strip scene only; the beam's ``--aspect`` (its option is the beam
    module's) lies in the beam scene's ``ASPECT_RANGE``."""
    if args.B and args.scene != "strip" and any(b == 0 for b in args.B):
        return (
            f"argument --B: 0 is for the strip scene (skinless); the {args.scene} "
            f"scene expects B in (0, {B_MAX:g})"
        )
    aspect = getattr(args, "aspect", None)
    if aspect is not None:
        from solver.scenes.beam.problem import ASPECT_RANGE

        lo, hi = ASPECT_RANGE
        if not lo <= aspect <= hi:
            return f"argument --aspect: {aspect!r}: expected L/H in [{lo:g}, {hi:g}]"
    return None


def _params(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Keyword arguments of the scene's ``solve`` (one dict per run of a ladder)."""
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
    if args.scene == "biot":
        levels = args.refine or [1 if args.quick else 3]
        return [{**common, "refine": r} for r in levels]
    if args.scene == "halfspace":
        if args.refine:
            raise PipelineInputError(
                "--refine is not used by the halfspace scene: it runs its own "
                "ladder of block sizes and meshes (use --quick for a coarse one)"
            )
        if args.quick:
            from solver.scenes.halfspace import QUICK

            common.update(QUICK)
        return [common]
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


def _strip_only(args: argparse.Namespace) -> None:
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
    """The caps of this run (``trace_strip``'s max_wall_s, max_steps)."""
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


def _run_strip(args: argparse.Namespace, params: dict[str, Any]) -> int:
    """The strip family as a sweep of one job per B (see the module docstring)."""
    from sulcus_lab.jobs import strip_sweep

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


def run(args: argparse.Namespace) -> int:
    if args.scene == "beam":
        from sulcus_lab.pipeline.beam import run as run_beam

        return run_beam(args)
    if args.scene == "dynamics":
        from sulcus_lab.cli.commands import dynamics as dynamics_command
        from sulcus_lab.compare.mapping import strip_scene_of

        return dynamics_command.run(args, strip_scene_of)
    _strip_only(args)
    runs = _params(args)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.scene == "strip":
        return _run_strip(args, runs[0])
    from sulcus_lab.pipeline.solve import solve_scene

    summary = solve_scene(args.scene, runs, args.out, progress=not args.no_progress)
    print(json.dumps(summary, indent=1, default=float))
    return 0
