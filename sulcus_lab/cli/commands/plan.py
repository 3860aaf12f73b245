"""``sulcus-lab plan DIR --sim branches.h5``: the caustic camera against the model.

How wide the predicted light and shadow get at this slab, screen distance and B,
against the camera's field, and what screen distance keeps the whole pattern in
view (:func:`sulcus_lab.compare.planning.plan_camera`). Prints the answer; with
``--out FILE`` also writes it as JSON (atomically).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, help="experiment folder (experiment.toml)")
    parser.add_argument(
        "--sim", type=Path, required=True, help="branches .h5 of the slab's diagram"
    )
    parser.add_argument(
        "--B", type=float, default=None, help="skin stiffness (default: the smallest)"
    )
    parser.add_argument(
        "--min-gap-mm",
        type=float,
        default=None,
        help="lowest plate gap of the protocol (default: the processed steps', else "
        "the loading fold's)",
    )
    parser.add_argument(
        "--n-rays", type=int, default=1024, help="rays per traced state (default 1024)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="also write the answer to this JSON"
    )


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.compare.planning import plan_camera, plan_lines
    from sulcus_lab.errors import PipelineInputError
    from sulcus_lab.io.atomic import atomic_file
    from sulcus_lab.io.jsonable import jsonable

    if not args.sim.is_file():
        raise PipelineInputError(f"--sim {str(args.sim)!r}: no such file.")
    if args.n_rays < 16:
        raise PipelineInputError(f"--n-rays {args.n_rays}: expected >= 16")
    plan = plan_camera(
        args.dir, args.sim, min_gap_mm=args.min_gap_mm, B=args.B, n_rays=args.n_rays
    )
    for line in plan_lines(plan):
        print(line)
    if args.out is not None:
        with atomic_file(args.out) as fh:
            json.dump(jsonable(plan), fh, indent=1)
    return 0
