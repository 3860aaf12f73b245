"""``fit-force`` on an experiment folder: a model curve (a ``curve.csv`` or a
branches file) fitted to the folder's measured compression branch
(:func:`sulcus_lab.compare.forcefit.fit_force`), written as ``force_fit.json`` and
``force_fit.png`` into ``processed/compare/`` (or another folder)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.config import load_experiment
from sulcus_lab.compare.comparison import default_out
from sulcus_lab.compare.diagram import check_slab, model_from_h5, slopes_from_h5
from sulcus_lab.compare.force_model import force_model
from sulcus_lab.compare.forcefit import ForceFitResult, fit_force, read_model_curve_csv
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.provenance import provenance
from sulcus_lab.measured.force import compression_points, measured_force

FORCE_FIT_FORMAT = "sulcus-lab-force-fit/1"


@dataclass(frozen=True)
class ModelCurve:
    """A compression model ``f(gap_mm)`` with its end slopes (None: linear
    interpolation) and, when known, the unloading (sulcus) curve to draw."""

    gap_mm: np.ndarray
    f: np.ndarray
    slopes: np.ndarray | None = None
    unloading_gap_mm: np.ndarray | None = None
    unloading_f: np.ndarray | None = None


def read_model(path: Path, length_mm: float, thickness_mm: float) -> ModelCurve:
    """A ``curve.csv`` (gap_mm,force) or the stable smooth branch of a branches file
    made for this slab (delta scaled by ``length_mm``)."""
    if not path.is_file():
        raise PipelineInputError(f"--model {str(path)!r}: no such file.")
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        check_slab(path, length_mm, thickness_mm)
        g, f, unload_g, unload_f = model_from_h5(path, length_mm)
        return ModelCurve(g, f, slopes_from_h5(path, length_mm), unload_g, unload_f)
    if suffix == ".csv":
        return ModelCurve(*read_model_curve_csv(path))
    raise PipelineInputError(
        f"--model {str(path)!r}: expected a .csv (gap_mm,force) or a .h5 branches file."
    )


def fit_force_folder(
    exp_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    *,
    errors: str = "scaled",
    out_dir: str | os.PathLike[str] | None = None,
    unloading_model: str | os.PathLike[str] | None = None,
    pdf: bool = False,
) -> tuple[ForceFitResult, Path, Path]:
    """Fit the model to the folder's measured compression branch and write
    ``force_fit.json`` and ``force_fit.png`` (default into ``DIR/processed/compare``);
    returns the fit and the two paths."""
    exp_dir, model_path = Path(exp_dir), Path(model_path)
    exp = load_experiment(exp_dir)  # names the file and key of any problem
    model = read_model(model_path, exp.sample.length_mm, exp.sample.thickness_mm)
    if unloading_model is not None:
        ug, uf = read_model_curve_csv(Path(unloading_model))
        model = ModelCurve(model.gap_mm, model.f, model.slopes, ug, uf)
    measured = measured_force(exp_dir)  # processed/results.h5, else the processing
    gap, force, std = compression_points(measured, exp_dir)
    res = fit_force(
        gap, force, std, model.gap_mm, model.f, errors=errors,
        model_slope_per_mm=model.slopes,
    )  # fmt: skip
    out = Path(out_dir) if out_dir is not None else default_out(exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    inputs = [model_path, exp_dir / "experiment.toml"]
    if exp.force is not None and (exp_dir / exp.force.file).is_file():
        inputs.append(exp_dir / exp.force.file)
    json_path = _write_force_fit_json(
        out / "force_fit.json",
        exp_dir,
        model_path,
        res,
        gap,
        force,
        std,
        errors,
        inputs,
    )
    png = _draw_force_fit(out / "force_fit.png", measured.loops(), res, model, gap, pdf)
    return res, json_path, png


def _write_force_fit_json(
    path: Path,
    exp_dir: Path,
    model_path: Path,
    res: ForceFitResult,
    gap: np.ndarray,
    force: np.ndarray,
    std: np.ndarray,
    errors: str,
    inputs: list[Path],
) -> Path:
    """``force_fit.json``: the fit, the measured points it used, the provenance."""
    doc = {
        "format": FORCE_FIT_FORMAT,
        "experiment": str(exp_dir),
        "model": str(model_path),
        "force_fit": res.as_dict(),
        "measured": {
            "gap_mm": gap.tolist(),
            "force_N": force.tolist(),
            "std_N": std.tolist(),
            "source": "analysis.curves (equilibrated loading dwells before the "
            "first sulcification event of each cycle)",
        },
        "provenance": provenance({"errors": errors}, inputs),
    }
    with atomic_file(path) as fh:
        json.dump(doc, fh, indent=1, default=str)
    return path


def _draw_force_fit(
    path: Path,
    loops: list[dict],
    res: ForceFitResult,
    model: ModelCurve,
    fitted_gap_mm: np.ndarray,
    pdf: bool,
) -> Path:
    """``force_fit.png``: the measured loops with the fitted model drawn on them."""
    from sulcus_lab.figures.compare import (
        plot_force_fit,  # matplotlib only when drawing
    )

    dense_g, dense_f = force_model(model.gap_mm, model.f, model.slopes).dense()
    plot_force_fit(
        path,
        loops,
        res.scale,
        res.offset_N,
        dense_g,
        dense_f,
        fitted_gap_mm=fitted_gap_mm,
        unloading_gap_mm=model.unloading_gap_mm,
        unloading_f=model.unloading_f,
        pdf=pdf,
    )
    return path
