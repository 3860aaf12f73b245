"""Fit a model force curve to a measured compression branch: a scale and an offset.

Model (the paper's SI force figure: "we fitted the vertical scale and offset")::

    force_N(gap) = scale * F_model(gap) + offset_N

``F_model`` is any model curve sampled on a gap grid (mm), interpolated by cubic Hermite
where its slopes dF/dgap are given, linearly where not
(:mod:`sulcus_lab.compare.force_model`; a simulated branch carries its slopes, a
``curve.csv`` does not). With a simulated plate force ``f`` per unit depth in units of
mu0 L_s, the physical force is ``mu0 * L_s * width * f`` (mu0 in Pa, lengths in m), so
the fitted ``scale`` of a dimensionless curve estimates ``mu0 L_s width`` in N.

The model is linear in (scale, offset_N), so weighted linear least squares is exact:
with the design matrix ``A = [F_model(gap_i), 1]``, weights ``w_i = 1 / std_i**2`` and
``W = diag(w)``, the estimate is ``p = (A^T W A)^-1 A^T W y``. Its covariance is
``C = (A^T W A)^-1`` when the given std are the true standard errors of the points
(``errors="absolute"``) and ``C * chi2_red`` when they are only relative weights
(``errors="scaled"``, the default, like ``scipy.optimize.curve_fit`` with
``absolute_sigma=False``). The default is "scaled" because a window std is the scatter
of the 100 Hz samples inside one averaging window, not the standard error of that
window's mean, and equilibration, drift and model error add scatter between windows
that no window std sees; scaling by ``chi2_red = sum w r^2 / (n - 2)`` makes the
reported errors follow the scatter actually found. Coverage of ``±2`` reported standard
errors is then ``P(|t_{n-2}| < 2)`` (0.939 for n = 20), and 0.954 with "absolute" when
the std are correct; ``tests/pipeline/test_forcefit.py`` checks both on thousands of
seeded synthetic data sets.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from solver.stability import is_stable
from sulcus_lab.compare.force_model import finite_1d, force_model, validate_model_curve
from sulcus_lab.errors import PipelineInputError

N_PARAMETERS = 2


@dataclass(frozen=True)
class ForceFitResult:
    """Result of :func:`fit_force`.

    Attributes
    ----------
    scale : fitted factor on the model curve (N per model force unit).
    scale_err : its standard error (see ``errors``).
    offset_N, offset_err_N : fitted offset and its standard error (N).
    chi2_red : reduced chi-square ``sum(((y - model) / std)**2) / (n - 2)``.
    n_points : number of measured points used.
    residuals_N : ``force_N - (scale * F_model(gap) + offset_N)`` per point (N).
    status : 0 on success, 1 when the fit is exact (n = 2: no residual degrees of
        freedom, chi2_red is nan and the errors are the unscaled ones).
    message : one sentence on what was done.
    model_method, model_note : how the model curve was interpolated ("hermite",
        "mixed" or "linear", see :class:`sulcus_lab.compare.force_model.ForceModel`).
    errors : "scaled" (covariance times chi2_red) or "absolute".
    correlation : correlation coefficient of the scale and offset estimates.
    """

    scale: float
    scale_err: float
    offset_N: float
    offset_err_N: float
    chi2_red: float
    n_points: int
    residuals_N: np.ndarray
    status: int
    message: str
    errors: str = "scaled"
    correlation: float = float("nan")
    gap_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    model_method: str = "linear"
    model_note: str = ""

    @property
    def success(self) -> bool:
        return self.status in (0, 1)

    def as_dict(self) -> dict:
        """The ``force_fit`` fields of ``force_fit.json`` / ``comparison.json``."""
        return {
            "scale": float(self.scale),
            "scale_err": float(self.scale_err),
            "offset_N": float(self.offset_N),
            "offset_err_N": float(self.offset_err_N),
            "chi2_red": None
            if not np.isfinite(self.chi2_red)
            else float(self.chi2_red),
            "n_points": int(self.n_points),
            "errors": self.errors,
            "correlation": float(self.correlation),
            "residuals_N": [float(r) for r in self.residuals_N],
            "gap_mm": [float(g) for g in self.gap_mm],
            "status": int(self.status),
            "message": self.message,
            "model_method": self.model_method,
            "model_note": self.model_note,
        }


def fit_force(
    gap_mm: object,
    force_N: object,
    force_std_N: object,
    model_gap_mm: object,
    model_f: object,
    errors: str = "scaled",
    model_slope_per_mm: object | None = None,
) -> ForceFitResult:
    """Weighted linear least-squares fit ``force_N = scale * F_model(gap) + offset_N``.

    Parameters
    ----------
    gap_mm, force_N, force_std_N : measured points (mm, N, N), one per equilibrated
        loading step; ``force_std_N`` > 0 gives the weights ``1 / std**2``.
    model_gap_mm, model_f : the model curve (mm, any force unit); measured gaps
        outside its range are refused.
    model_slope_per_mm : its slopes dF/dgap, per node ``(n,)`` or per interval end
        ``(n - 1, 2)`` (see :func:`sulcus_lab.compare.force_model.force_model`): cubic
        Hermite interpolation where known, linear where NaN or not given.
    errors : "scaled" (default) multiplies the covariance ``(A^T W A)^-1`` by
        ``chi2_red``; "absolute" takes the std as the true standard errors.

    Returns
    -------
    ForceFitResult

    Raises
    ------
    PipelineInputError
        Mismatched lengths, fewer points than the 2 parameters, zero or negative std,
        gaps outside the model's range, a model curve that is constant over the
        measured gaps (scale and offset then cannot be told apart).
    """
    if errors not in ("scaled", "absolute"):
        raise PipelineInputError(
            f"`errors` must be 'scaled' or 'absolute', got {errors!r}."
        )
    g, y, s = _measured_points(gap_mm, force_N, force_std_N)
    model = force_model(model_gap_mm, model_f, model_slope_per_mm)
    fm = model(g)
    p, cov, residuals, chi2 = _weighted_least_squares(fm, y, s, g)
    n = g.size
    dof = n - N_PARAMETERS
    status = 0
    if dof > 0:
        chi2_red = chi2 / dof
        if errors == "scaled":
            cov = cov * chi2_red
        message = (
            f"weighted linear least squares on {n} points, chi2_red = {chi2_red:.3g}, "
            f"errors {errors}"
            + (" (covariance times chi2_red)" if errors == "scaled" else "")
            + "."
        )
    else:
        chi2_red = float("nan")
        status = 1
        message = (
            "exact fit through 2 points: no residual degrees of freedom; the errors "
            "are the unscaled ones from the given std."
        )
    err = np.sqrt(np.diag(cov))
    corr = float(cov[0, 1] / (err[0] * err[1]))
    return ForceFitResult(
        scale=float(p[0]),
        scale_err=float(err[0]),
        offset_N=float(p[1]),
        offset_err_N=float(err[1]),
        chi2_red=float(chi2_red),
        n_points=n,
        residuals_N=residuals,
        status=status,
        message=message,
        errors=errors if dof > 0 else "absolute",
        correlation=corr,
        gap_mm=g,
        model_method=model.method,
        model_note=model.note,
    )


def _measured_points(
    gap_mm: object, force_N: object, force_std_N: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The measured points as finite 1-D arrays of equal length, at least
    ``N_PARAMETERS`` of them, every std > 0."""
    g = finite_1d("gap_mm", gap_mm)
    y = finite_1d("force_N", force_N)
    s = finite_1d("force_std_N", force_std_N)
    if not (g.size == y.size == s.size):
        raise PipelineInputError(
            "gap_mm, force_N and force_std_N must have equal lengths, got "
            f"{g.size}, {y.size} and {s.size}."
        )
    if g.size < N_PARAMETERS:
        raise PipelineInputError(
            f"the measured compression branch has {g.size} point(s), fewer than the "
            f"{N_PARAMETERS} fitted parameters (scale, offset): record more loading "
            "steps."
        )
    if np.any(s <= 0):
        i = int(np.flatnonzero(s <= 0)[0])
        raise PipelineInputError(
            f"force_std_N[{i}] = {s[i]!r} at gap {g[i]:g} mm: a standard deviation "
            "must be > 0 to weight the fit (a constant force window usually means a "
            "clipped or quantized sensor)."
        )
    return g, y, s


def _weighted_least_squares(
    fm: np.ndarray, y: np.ndarray, s: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``p = (scale, offset)`` minimising ``sum(((y - scale fm - offset) / s)**2)``
    by QR of the weighted design matrix, its unscaled covariance ``(A^T W A)^-1``,
    the residuals (N) and chi2; refuses a model (nearly) constant over the gaps."""
    sw = 1.0 / s  # sqrt of the weights
    a = np.column_stack([fm, np.ones(g.size)]) * sw[:, None]
    b = y * sw
    # QR-based solve: the normal matrix of a nearly constant model is ill-conditioned.
    q, r = np.linalg.qr(a)
    cond = np.linalg.cond(r)
    if not np.isfinite(cond) or cond > 1e12:
        raise PipelineInputError(
            "the model curve is (nearly) constant over the measured gaps "
            f"[{g.min():g}, {g.max():g}] mm (condition number {cond:.3g}): scale and "
            "offset cannot be separated."
        )
    p = np.linalg.solve(r, q.T @ b)
    rinv = np.linalg.inv(r)
    residuals = y - (p[0] * fm + p[1])
    return p, rinv @ rinv.T, residuals, float(np.sum((residuals * sw) ** 2))


def read_model_curve_csv(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a model curve ``curve.csv`` with the header ``gap_mm,force``.

    Returns ``(gap_mm, force)`` sorted by gap. The force may be in any unit (the fit's
    scale absorbs it).
    """

    path = Path(path)
    if not path.is_file():
        raise PipelineInputError(f"model curve file {str(path)!r} does not exist.")
    try:
        df = pd.read_csv(path, skip_blank_lines=True)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise PipelineInputError(
            f"{path}: cannot be read as CSV ({exc}); expected a model curve with the "
            "header 'gap_mm,force'."
        ) from exc
    cols = [c.strip() for c in df.columns]
    if cols != ["gap_mm", "force"]:
        raise PipelineInputError(
            f"{path}: header is {','.join(cols)!r}; expected 'gap_mm,force'."
        )
    df.columns = cols
    for c in cols:
        vals = pd.to_numeric(df[c], errors="coerce")
        if vals.isna().any():
            i = int(np.flatnonzero(vals.isna().to_numpy())[0])
            raise PipelineInputError(
                f"{path}: line {i + 2}, column {c!r}: {df[c].iloc[i]!r} is not "
                "a number."
            )
        df[c] = vals
    return validate_model_curve(
        df["gap_mm"].to_numpy(float), df["force"].to_numpy(float), source=str(path)
    )


def model_curve_from_branch_arrays(
    delta: object,
    plate_force: object,
    length_mm: float,
    index: object | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A model curve ``(gap_mm, f)`` from one computed branch given as plain arrays.

    ``gap_mm = delta * length_mm`` (delta in units of L_s); ``f`` is the simulated plate
    force per unit depth in units of mu0 L_s, left dimensionless so that the fitted
    scale estimates ``mu0 * L_s * width`` in N. With ``index`` given, only its stable
    points (index 0) are kept, so a curve through a fold keeps its stable part only.
    """
    d = finite_1d("delta", delta)
    f = finite_1d("plate_force", plate_force)
    if d.shape != f.shape:
        raise PipelineInputError(
            f"delta and plate_force differ in length: {d.size} and {f.size}."
        )
    if not (np.isfinite(length_mm) and length_mm > 0):
        raise PipelineInputError(f"length_mm must be > 0, got {length_mm!r}.")
    if index is not None:
        idx = np.asarray(index)
        if idx.shape != d.shape:
            raise PipelineInputError(
                f"index and delta differ in length: {idx.size} and {d.size}."
            )
        keep = is_stable(idx)
        d, f = d[keep], f[keep]
    return validate_model_curve(d * length_mm, f, source="branch model curve")


# --------------------------------------------------------------------------------------
# Measured force–gap points (from the force-log analysis, analysis.curves / .events).
# --------------------------------------------------------------------------------------
