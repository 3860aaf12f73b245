"""``sulcus-lab fit-force DIR --model curve.csv|branches.h5``.

Fits ``force_N = scale * F_model(gap) + offset_N`` to the measured compression branch of
the experiment folder DIR (see :mod:`sulcus_lab.forcefit`) and writes
``DIR/processed/force_fit.json`` and ``DIR/processed/force_fit.png`` (other files in
``processed/`` are left alone; each file is written atomically).
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np

from sulcus_lab.atomic import atomic_file
from sulcus_lab.errors import PipelineInputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, help="experiment folder")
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
        help="standard errors from the covariance times chi2_red (default) or taking "
        "the window std as the true errors",
    )
    parser.add_argument(
        "--out-dir",
        type=Path,
        default=None,
        help="where to write force_fit.json and the figure (default DIR/processed)",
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


def _branch_groups(tree: dict, prefix: str = "") -> list[tuple[str, dict]]:
    out = []
    if "delta" in tree and "plate_force" in tree:
        out.append((prefix or "/", tree))
    for key, val in tree.items():
        if isinstance(val, dict) and key != "attrs":
            out.extend(_branch_groups(val, f"{prefix}/{key}"))
    return out


def model_from_h5(
    path: Path, length_mm: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Smooth (and, when labelled, sulcus) stable branches of a branches .h5 file.

    Looks for groups holding ``delta`` and ``plate_force`` datasets (with ``index`` and
    ``branch`` labels when present; a group whose name contains "smooth" or "sulcus"
    labels all its points). Returns ``(gap_mm, f, sulcus_gap_mm, sulcus_f)``.
    """
    from sulcus_lab.forcefit import model_curve_from_branch_arrays
    from sulcus_lab.h5io import read_h5
    from sulcus_lab.mapping import BranchData, delta_to_gap_mm

    try:
        tree = read_h5(path)
    except OSError as exc:
        raise PipelineInputError(f"{path}: cannot be read as HDF5 ({exc}).") from exc
    groups = _branch_groups(tree)
    if not groups:
        raise PipelineInputError(
            f"{path}: no group with 'delta' and 'plate_force' datasets; expected a "
            "branches file of `sulcus-lab solve` (or give a curve.csv)."
        )
    cols: dict[str, list] = {"delta": [], "index": [], "h": [], "f": [], "branch": []}
    for name, grp in groups:
        n = np.asarray(grp["delta"]).size
        cols["delta"].append(np.asarray(grp["delta"], float))
        cols["f"].append(np.asarray(grp["plate_force"], float))
        cols["index"].append(np.asarray(grp.get("index", np.zeros(n, int))))
        cols["h"].append(np.asarray(grp.get("h", np.zeros(n)), float))
        if "branch" in grp:
            cols["branch"].append(np.asarray(grp["branch"]).astype(str))
        else:
            low = name.lower()
            lab = "smooth" if "smooth" in low else "sulcus" if "sulcus" in low else ""
            cols["branch"].append(np.full(n, lab))
    labels = np.concatenate(cols["branch"])
    if np.any(labels == "smooth") and np.any(labels == "sulcus"):
        br = BranchData.from_arrays(
            np.concatenate(cols["delta"]),
            np.concatenate(cols["index"]),
            np.concatenate(cols["h"]),
            np.concatenate(cols["f"]),
            labels,
        )
        d, _, f, _ = br.curve("smooth")
        ds, _, fs, _ = br.curve("sulcus")
        return (
            delta_to_gap_mm(d, length_mm),
            f,
            delta_to_gap_mm(ds, length_mm),
            fs,
        )
    if len(groups) > 1:
        raise PipelineInputError(
            f"{path}: {len(groups)} branch groups ({', '.join(n for n, _ in groups)}) "
            "without 'smooth'/'sulcus' labels: cannot tell which is the compression "
            "branch; export it as a curve.csv (gap_mm,force)."
        )
    g, f = model_curve_from_branch_arrays(
        cols["delta"][0], cols["f"][0], length_mm, index=cols["index"][0]
    )
    return g, f, None, None


def _force_files(exp_dir: Path, meta: dict) -> list[Path]:
    files = [exp_dir / "experiment.toml"]
    name = meta.get("force", {}).get("file")
    if isinstance(name, str) and (exp_dir / name).is_file():
        files.append(exp_dir / name)
    return files


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.forcefit import (
        find_dwells,
        fit_force,
        measured_loading_curve,
        read_model_curve_csv,
    )

    exp_dir: Path = args.dir
    toml_path = exp_dir / "experiment.toml"
    if not toml_path.is_file():
        raise PipelineInputError(
            f"{exp_dir}: no experiment.toml; expected an experiment folder."
        )
    with open(toml_path, "rb") as fh:
        meta = tomllib.load(fh)
    model: Path = args.model
    if not model.is_file():
        raise PipelineInputError(f"--model {str(model)!r}: no such file.")
    unload_g = unload_f = None
    if model.suffix.lower() in (".h5", ".hdf5"):
        length = meta.get("sample", {}).get("length_mm")
        if not isinstance(length, (int, float)) or length <= 0:
            raise PipelineInputError(
                f"{toml_path}: [sample] length_mm = {length!r}; a positive length is "
                "needed to map the simulated delta to mm."
            )
        mg, mf, unload_g, unload_f = model_from_h5(model, float(length))
    elif model.suffix.lower() == ".csv":
        mg, mf = read_model_curve_csv(model)
    else:
        raise PipelineInputError(
            f"--model {str(model)!r}: expected a .csv (gap_mm,force) or a .h5 branches "
            "file."
        )

    if args.unloading_model is not None:
        unload_g, unload_f = read_model_curve_csv(args.unloading_model)
    gap, force, std = measured_loading_curve(exp_dir)
    res = fit_force(gap, force, std, mg, mf, errors=args.errors)

    out_dir: Path = args.out_dir or exp_dir / "processed"
    from sulcus_lab.provenance import provenance

    doc = {
        "format": "sulcus-lab-force-fit/1",
        "experiment": str(exp_dir),
        "model": str(model),
        "force_fit": res.as_dict(),
        "measured": {
            "gap_mm": gap.tolist(),
            "force_N": force.tolist(),
            "std_N": std.tolist(),
            "source": "sulcus_lab.forcefit.measured_loading_curve (temporary)",
        },
        "provenance": provenance(
            {"errors": args.errors},
            [model, *_force_files(exp_dir, meta)],
        ),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_file(out_dir / "force_fit.json") as fh:
        json.dump(doc, fh, indent=1, default=str)

    from sulcus_lab.figures_compare import plot_force_fit

    dwells = find_dwells(exp_dir)
    loops = []
    for c in sorted({d.cycle for d in dwells}):
        ds = [d for d in dwells if d.cycle == c]
        loops.append(
            {
                "gap_mm": np.array([d.gap_mm for d in ds]),
                "force_N": np.array([d.force_N for d in ds]),
                "std_N": np.array([d.std_N for d in ds]),
                "loading": np.array([d.loading for d in ds]),
            }
        )
    plot_force_fit(
        out_dir / "force_fit.png",
        loops,
        res.scale,
        res.offset_N,
        mg,
        mf,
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
