"""``sulcus-lab fit-force DIR --model curve.csv|branches.h5``.

Fits ``force_N = scale * F_model(gap) + offset_N`` to the measured compression branch of
the experiment folder DIR (see :mod:`sulcus_lab.compare.forcefit`) and writes
``force_fit.json`` and ``force_fit.png`` into ``DIR/processed/compare/`` (which
``process`` leaves alone; other files there are kept; each file is written
atomically).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sulcus_lab.cli.options import add_out_option


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, help="experiment folder (with a force log)")
    parser.add_argument(
        "--model",
        type=Path,
        required=True,
        help="model curve: a CSV with header 'gap_mm,force', or a branches .h5 "
        "(its stable smooth branch, delta scaled by sample.length_mm)",
    )
    parser.add_argument(
        "--errors",
        choices=("scaled", "absolute"),
        default="scaled",
        help="standard errors from the covariance times chi2_red (scaled) or taking "
        "the window std as the true errors (absolute)",
    )
    add_out_option(
        parser,
        "folder for force_fit.json and the figure (default: DIR/processed/compare)",
    )
    parser.add_argument(
        "--unloading-model",
        type=Path,
        default=None,
        help="a curve.csv of the simulated unloading (sulcus) branch, drawn in the "
        "figure with the fitted scale and offset (a branches .h5 model supplies it)",
    )
    parser.add_argument(
        "--pdf", action="store_true", help="also write the figure as PDF"
    )


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.compare.fit_folder import fit_force_folder

    res, json_path, png = fit_force_folder(
        args.dir,
        args.model,
        errors=args.errors,
        out_dir=args.out,
        unloading_model=args.unloading_model,
        pdf=args.pdf,
    )
    print(
        f"scale = {res.scale:.6g} ± {res.scale_err:.3g}, offset_N = "
        f"{res.offset_N:.5g} ± {res.offset_err_N:.3g} N, chi2_red = "
        f"{res.chi2_red:.3g}, n_points = {res.n_points} ({res.errors} errors)"
    )
    print(f"wrote {json_path} and {png}")
    return 0
