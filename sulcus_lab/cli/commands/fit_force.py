"""``sulcus-lab fit-force DIR --model curve.csv|branches.h5``.

Fits ``force_N = scale * F_model(gap) + offset_N`` to the measured compression branch of
the experiment folder DIR (see :mod:`sulcus_lab.compare.forcefit`) and writes
``force_fit.json`` and ``force_fit.png`` into ``DIR/processed/compare/`` (which
``process`` leaves alone; other files there are kept; each file is written
atomically).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sulcus_lab.cli.options import add_out_option
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file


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
    from analysis.config import load_experiment
    from sulcus_lab.compare.diagram import check_slab, model_from_h5, slopes_from_h5
    from sulcus_lab.compare.forcefit import fit_force, read_model_curve_csv
    from sulcus_lab.compare.measured import measured_force

    exp_dir: Path = args.dir
    exp = load_experiment(exp_dir)  # names the file and key of any problem
    model: Path = args.model
    if not model.is_file():
        raise PipelineInputError(f"--model {str(model)!r}: no such file.")
    unload_g = unload_f = slopes = None
    if model.suffix.lower() in (".h5", ".hdf5"):
        check_slab(model, exp.sample.length_mm, exp.sample.thickness_mm)
        mg, mf, unload_g, unload_f = model_from_h5(model, exp.sample.length_mm)
        slopes = slopes_from_h5(model, exp.sample.length_mm)
    elif model.suffix.lower() == ".csv":
        mg, mf = read_model_curve_csv(model)
    else:
        raise PipelineInputError(
            f"--model {str(model)!r}: expected a .csv (gap_mm,force) or a .h5 branches "
            "file."
        )

    if args.unloading_model is not None:
        unload_g, unload_f = read_model_curve_csv(args.unloading_model)
    measured = measured_force(exp_dir)
    gap, force, std = measured.compression_branch()
    if gap.size == 0:
        raise PipelineInputError(
            f"{exp_dir}: the force log has no equilibrated loading step before a "
            "sulcification."
        )
    res = fit_force(
        gap, force, std, mg, mf, errors=args.errors, model_slope_per_mm=slopes
    )
    force_files = [exp_dir / "experiment.toml"]
    if exp.force is not None and (exp_dir / exp.force.file).is_file():
        force_files.append(exp_dir / exp.force.file)

    from sulcus_lab.compare.comparison import default_out

    out_dir: Path = args.out or default_out(exp_dir)
    from sulcus_lab.io.provenance import provenance

    doc = {
        "format": "sulcus-lab-force-fit/1",
        "experiment": str(exp_dir),
        "model": str(model),
        "force_fit": res.as_dict(),
        "measured": {
            "gap_mm": gap.tolist(),
            "force_N": force.tolist(),
            "std_N": std.tolist(),
            "source": "analysis.curves (equilibrated loading dwells before the "
            "first sulcification event of each cycle)",
        },
        "provenance": provenance(
            {"errors": args.errors},
            [model, *force_files],
        ),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_file(out_dir / "force_fit.json") as fh:
        json.dump(doc, fh, indent=1, default=str)

    from sulcus_lab.compare.force_model import force_model
    from sulcus_lab.figures.compare import plot_force_fit

    loops = measured.loops()
    dense_g, dense_f = force_model(mg, mf, slopes).dense()
    plot_force_fit(
        out_dir / "force_fit.png",
        loops,
        res.scale,
        res.offset_N,
        dense_g,
        dense_f,
        fitted_gap_mm=gap,
        unloading_gap_mm=unload_g,
        unloading_f=unload_f,
        pdf=args.pdf,
    )
    print(
        f"scale = {res.scale:.6g} ± {res.scale_err:.3g}, offset_N = "
        f"{res.offset_N:.5g} ± {res.offset_err_N:.3g} N, chi2_red = "
        f"{res.chi2_red:.3g}, n_points = {res.n_points} ({res.errors} errors)"
    )
    print(f"wrote {out_dir / 'force_fit.json'} and {out_dir / 'force_fit.png'}")
    return 0
