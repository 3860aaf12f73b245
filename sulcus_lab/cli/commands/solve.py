"""``sulcus-lab solve SCENE``: solve a mechanics scene and write its results.

The scenes are the entries of the registry :data:`sulcus_lab.cli.scenes.SCENES`
(each: its options to ``solve`` keywords, and the run that writes ``OUT``):
``biot`` (linearized spectrum of a compressed block: the critical stretch),
``halfspace`` (zero-energy crease strain of the scale-free auxiliary problem),
``strip`` (the bent strip's bifurcation diagrams for one or more skin stiffnesses B;
:mod:`sulcus_lab.cli.strip_scene`), ``beam`` (the compressed free beam,
``--aspect``, one ``--B``; :mod:`sulcus_lab.pipeline.beam`) and ``dynamics`` (the
strip's gradient flow past the loading fold and the unloading corner,
:mod:`sulcus_lab.pipeline.dynamics`: ``OUT/traj.h5``).
Writes ``OUT/summary.json`` (headline numbers) and ``OUT/states.h5`` (biot, halfspace)
or ``OUT/branches.h5`` (strip, beam), each atomically.

The strip family is a sweep (:mod:`sulcus_lab.jobs.strip_sweep`): one job per B, each
writing ``OUT/B=.../branches.h5``, run in this process, a local pool (``--jobs N``) or
on Dask (``--scheduler``, ``--cluster slurm``); a re-run of the same command skips
complete diagrams and continues stopped ones (``--force``: all again).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sulcus_lab.cli import strip_scene
from sulcus_lab.cli.options import B_MAX, count, positive, strip_B
from sulcus_lab.cli.scenes import SCENES, scene
from sulcus_lab.jobs.executor import add_executor_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene",
        choices=tuple(SCENES),
        help="which scene to solve: "
        + "; ".join(f"{k}: {v.help}" for k, v in SCENES.items()),
    )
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
    strip_scene.add_arguments(parser)
    parser.add_argument(
        "--no-progress", action="store_true", help="do not draw progress bars"
    )
    add_executor_arguments(parser, what="strip diagrams (one per B)")
    for entry in SCENES.values():  # each scene's own options
        if entry.add_arguments is not None:
            entry.add_arguments(parser)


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


def run(args: argparse.Namespace) -> int:
    """Solve the scene through its registry entry (:mod:`sulcus_lab.cli.scenes`)."""
    entry = scene(args.scene)
    return entry.run(args, entry.params(args))
