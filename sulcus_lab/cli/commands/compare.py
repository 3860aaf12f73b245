"""``sulcus-lab compare DIR --sim branches.h5``: simulated against measured caustics
and forces (see :mod:`sulcus_lab.compare.comparison`), written into
``DIR/processed/compare/`` (which ``process`` leaves alone)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sulcus_lab.cli.options import add_out_option
from sulcus_lab.progress import progress_bar


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "dir", type=Path, help="an experiment folder processed by `sulcus-lab process`"
    )
    parser.add_argument(
        "--sim",
        type=Path,
        default=None,
        help="branches.h5 of `sulcus-lab solve strip` (required unless --dynamics)",
    )
    parser.add_argument(
        "--dynamics",
        type=Path,
        default=None,
        metavar="TRAJ",
        help="instead: traj.h5 of `sulcus-lab solve dynamics`, compared with the "
        "high-speed record (sulcus_lab.compare.dynamics.compare_dynamics)",
    )
    parser.add_argument(
        "--B", type=float, default=None, help="which branch (default: smallest B)"
    )
    parser.add_argument("--n-rays", type=int, default=2048, help="rays per state")
    parser.add_argument(
        "--blur-mm",
        type=float,
        default=None,
        help="camera blur, standard deviation in mm (default: one camera pixel)",
    )
    add_out_option(
        parser,
        "folder for comparison.h5, comparison.json and the figures "
        "(default: DIR/processed/compare)",
    )
    parser.add_argument("--pdf", action="store_true", help="also write PDF figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.compare.comparison import compare_folder
    from sulcus_lab.errors import PipelineInputError

    if args.n_rays < 16:
        raise PipelineInputError(f"--n-rays {args.n_rays}: expected at least 16")
    if args.dynamics is not None:
        return run_dynamics(args)
    if args.sim is None:
        raise PipelineInputError("compare: give --sim branches.h5 (or --dynamics)")
    result = traced_comparison(
        args, "ray-tracing states", compare_folder, args.sim, B=args.B
    )
    s = result.summary
    print(
        json.dumps(
            {
                "force_fit": s["force_fit"],
                **{
                    k: s["caustic_match"][k]
                    for k in (
                        "ncc_mean",
                        "formation_gap_diff_mm",
                        "vanishing_gap_diff_mm",
                    )
                },
                "ncc_mean_by_phase": s["caustic_history"]["ncc_mean_by_phase"],
                "events_gap_mm": [
                    {
                        "cycle": c["cycle"],
                        **{
                            f"{side}_{ev}": (c[side] or {}).get(f"{ev}_gap_mm")
                            for side in ("measured", "simulated_mapping")
                            for ev in ("formation", "vanishing")
                        },
                    }
                    for c in s["caustic_history"]["cycles"]
                ],
            },
            indent=1,
            default=float,
        )
    )
    print_written(args, "comparison.json", result.elapsed_s)
    if args.out is None:  # the folder's report.html shows the comparison too
        from sulcus_lab.report.html import write_reports

        write_reports([args.dir])
    return 0


def traced_comparison(
    args: argparse.Namespace,
    label: str,
    compare: Callable[..., Any],
    source: Path,
    **options: Any,
) -> Any:
    """``compare(DIR, source, ...)`` with the options both comparisons take
    (``--n-rays``, ``--blur-mm`` in mm, ``--out``, ``--pdf``) and ``options``, under a
    progress bar named ``label`` (none with ``--no-progress``)."""
    with progress_bar(label, enabled=not args.no_progress) as bar:
        return compare(
            args.dir,
            source,
            n_rays=args.n_rays,
            blur_mm=args.blur_mm,
            out_dir=args.out,
            pdf=args.pdf,
            progress=lambda i, n: bar(i, n, ""),
            **options,
        )


def print_written(args: argparse.Namespace, name: str, elapsed_s: float) -> None:
    """The last line of a comparison: the file ``name`` written in its output folder
    (``--out``, else ``DIR/processed/compare``) and the wall time (s)."""
    from sulcus_lab.compare.comparison import default_out

    out = args.out or default_out(args.dir)
    print(f"wrote {out / name} in {elapsed_s:.1f} s")


def run_dynamics(args: argparse.Namespace) -> int:
    """``compare DIR --dynamics traj.h5``
    (:func:`sulcus_lab.compare.dynamics.compare_dynamics`): prints the fitted time
    scale, λ and the residual."""
    from sulcus_lab.compare.dynamics import compare_dynamics
    from sulcus_lab.errors import PipelineInputError

    if args.sim is not None:
        raise PipelineInputError("compare: give --sim or --dynamics, not both")
    s = traced_comparison(args, "ray-tracing the flow", compare_dynamics, args.dynamics)
    f = s["time_scale_fit"]
    head = {
        "tau_s": f.get("tau_s"),
        "tau_stderr_s": f.get("tau_stderr_s"),
        "rms_residual_mm": f.get("rms_residual_mm"),
        "n_frames": f.get("n"),
        "lambda": s["lambda"],
        "beta_depth": s["beta_depth"],
        "beta_depth_stderr": s["beta_depth_stderr"],
    }
    print(json.dumps(head, indent=1, default=float))
    print_written(args, "dynamics_comparison.json", s["elapsed_s"])
    return 0
