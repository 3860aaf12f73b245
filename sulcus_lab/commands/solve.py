"""``sulcus-lab solve SCENE``: solve a mechanics scene and write its results.

Scenes: ``biot`` (linearized spectrum of a compressed block: the critical stretch),
``halfspace`` (zero-energy crease strain of the scale-free auxiliary problem) and
``strip`` (the bent strip's bifurcation diagrams for one or more skin stiffnesses B).
Writes ``OUT/summary.json`` (headline numbers) and ``OUT/states.h5`` (biot, halfspace)
or ``OUT/branches.h5`` (strip), each atomically.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from pathlib import Path
from typing import Any

from sulcus_lab.atomic import atomic_file
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.h5io import Quantity, write_h5
from sulcus_lab.progress import progress_bar
from sulcus_lab.provenance import provenance

SCENES = ("biot", "halfspace", "strip")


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
        "--no-progress", action="store_true", help="do not draw progress bars"
    )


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
    return [{**common, "B": args.B or [1e-7], "quick": bool(args.quick)}]


def run(args: argparse.Namespace) -> int:
    runs = _params(args)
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
    if args.scene == "strip":
        from sulcus_lab.branch_io import write_branches

        write_branches(out / "branches.h5", results[-1].branches, provenance=prov)
    else:
        tree = {f"run_{k}": _to_tree(r.arrays()) for k, r in enumerate(results)}
        write_h5(out / "states.h5", tree if len(results) > 1 else tree["run_0"], prov)
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1, default=float)
    print(json.dumps(summary, indent=1, default=float))
    return 0
