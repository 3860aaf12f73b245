"""``sulcus-lab solve SCENE``: solve a mechanics scene and write its results.

Scenes: ``biot`` (linearized spectrum of a compressed block: the critical stretch),
``halfspace`` (zero-energy crease strain of the scale-free auxiliary problem) and
``strip`` (the bent strip's bifurcation diagrams for one or more skin stiffnesses B)
and ``dynamics`` (the strip's gradient flow past the loading fold and the unloading
corner, :mod:`sulcus_lab.dynamics_cli`: ``OUT/traj.h5``).
Writes ``OUT/summary.json`` (headline numbers) and ``OUT/states.h5`` (biot, halfspace)
or ``OUT/branches.h5`` (strip), each atomically.

The strip family is a sweep (:mod:`sulcus_lab.strip_sweep`): one job per B, each
writing ``OUT/B=.../branches.h5``, run in this process, a local pool (``--jobs N``) or
on Dask (``--scheduler``, ``--cluster slurm``); a re-run of the same command skips
complete diagrams and continues stopped ones (``--force``: all again).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path
from typing import Any

from sulcus_lab.atomic import atomic_file
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.executor import add_executor_arguments, spec_from_args
from sulcus_lab.h5io import Quantity, write_h5
from sulcus_lab.progress import progress_bar
from sulcus_lab.provenance import provenance

SCENES = ("biot", "halfspace", "strip", "dynamics")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", choices=SCENES, help="which scene to solve")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--refine",
        type=int,
        action="append",
        help="refinement level(s) of the mesh (biot, halfspace); repeat for a ladder",
    )
    parser.add_argument(
        "--B",
        dest="B",
        type=float,
        action="append",
        help="skin stiffness B (strip); repeat for a family, e.g. --B 1e-8 --B 1e-9",
    )
    parser.add_argument(
        "--element",
        default=None,
        help="mixed element pair (default: the solver's default)",
    )
    parser.add_argument("--quick", action="store_true", help="a coarse, fast version")
    parser.add_argument(
        "--ds-max",
        type=float,
        default=None,
        help="strip: largest continuation step (e.g. 0.1 for branches dense enough "
        "to serve as force models for compare/fit-force)",
    )
    parser.add_argument(
        "--max-wall-s",
        type=float,
        default=None,
        help="strip: stop each diagram after this many seconds (a re-run continues it)",
    )
    parser.add_argument(
        "--max-steps",
        type=int,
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
    from sulcus_lab import dynamics_cli

    dynamics_cli.add_arguments(parser)


def _to_tree(arrays: Any) -> Any:
    """Scene ``arrays()`` output (nested dicts of (value, units) tuples) → h5io tree."""
    if isinstance(arrays, dict):
        return {k: _to_tree(v) for k, v in arrays.items()}
    if isinstance(arrays, tuple) and len(arrays) == 2 and isinstance(arrays[1], str):
        return Quantity(arrays[0], arrays[1])
    return arrays


def _params(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Keyword arguments of the scene's ``solve`` (one dict per run of a ladder)."""
    if args.refine and any(r < 0 for r in args.refine):
        raise PipelineInputError(f"--refine {args.refine}: levels must be >= 0")
    if args.B and args.scene != "strip":
        raise PipelineInputError(f"--B is for the strip scene, not {args.scene!r}")
    if args.ds_max is not None and args.scene != "strip":
        raise PipelineInputError(f"--ds-max is for the strip scene, not {args.scene!r}")
    if args.B and any(not b > 0 for b in args.B):
        raise PipelineInputError(f"--B {args.B}: B must be positive, e.g. 1e-9")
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
    Bs = args.B or [1e-7]
    if args.experiment is not None:
        Bs, common["W"] = _slab_of(args.experiment, args.B)
    return [{**common, "B": Bs, "quick": bool(args.quick)}]


#: aspect ratios L_s/W_s the strip scene is made for (mesh rules scale with W)
ASPECT_RANGE = (4.0, 20.0)
PAPER_B = 1e-11


def _slab_of(folder: Path, Bs: list[float] | None) -> tuple[list[float], float]:
    """(B values, W = W_s/L_s) of the lab's sample in ``folder/experiment.toml``."""
    from analysis.config import parse_experiment
    from sulcus_lab.mapping import scene_parameters

    exp, problems = parse_experiment(folder)
    if exp is None:
        raise PipelineInputError(
            f"--experiment {folder}: " + "; ".join(str(p) for p in problems[:3])
        )
    s = exp.sample
    if s.skin_B is not None and s.regularization_length_mm is not None:
        raise PipelineInputError(
            f"{folder}/experiment.toml: [sample] gives both skin_B and "
            "regularization_length_mm; give one"
        )
    if Bs:
        B_list = [float(b) for b in Bs]
    elif s.regularization_length_mm is not None:
        B_list = [
            scene_parameters(
                s.length_mm, s.thickness_mm,
                regularization_length_mm=s.regularization_length_mm,
            ).B
        ]  # fmt: skip
    else:
        B_list = [s.skin_B if s.skin_B is not None else PAPER_B]
    aspect = scene_parameters(s.length_mm, s.thickness_mm, B=B_list[0]).aspect_ratio
    lo, hi = ASPECT_RANGE
    if not lo <= aspect <= hi:
        raise PipelineInputError(
            f"{folder}/experiment.toml: [sample] length_mm/thickness_mm = "
            f"{s.length_mm:g}/{s.thickness_mm:g} = {aspect:.3g}; the strip scene "
            f"takes aspect ratios {lo:g} … {hi:g}"
        )
    return B_list, 1.0 / aspect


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
    from sulcus_lab import strip_sweep

    Bs = [float(b) for b in params["B"]]
    twice = sorted({b for b in Bs if Bs.count(b) > 1})
    if twice:
        raise PipelineInputError(f"--B {twice[0]!r} is given twice; give each B once")
    options = {
        "quick": params["quick"],
        "element": params.get("element"),
        "ds_max": params.get("ds_max"),
    }
    for opt in ("W", "keep_restart"):  # absent: the solver's defaults (W = 1/9)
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
    if args.scene == "dynamics":
        from sulcus_lab import dynamics_cli

        return dynamics_cli.run(args, _slab_of)
    _strip_only(args)
    runs = _params(args)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.scene == "strip":
        return _run_strip(args, runs[0])
    module = importlib.import_module(f"solver.scenes.{args.scene}")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    for k, params in enumerate(runs):
        label = f"solve {args.scene}" + (
            f" ({k + 1}/{len(runs)})" if len(runs) > 1 else ""
        )
        with progress_bar(label, enabled=not args.no_progress) as bar:
            results.append(module.solve(**params, progress=bar))
    wall = time.perf_counter() - t0
    summaries = [dict(r.summary()) for r in results]
    summary = dict(summaries[-1])
    if len(summaries) > 1:
        summary["ladder"] = summaries
    summary.setdefault("wall_time_s", wall)
    summary["scene"] = args.scene
    prov = provenance(parameters={"scene": args.scene, "runs": runs})
    tree = {f"run_{k}": _to_tree(r.arrays()) for k, r in enumerate(results)}
    write_h5(out / "states.h5", tree if len(results) > 1 else tree["run_0"], prov)
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1, default=float)
    print(json.dumps(summary, indent=1, default=float))
    return 0
