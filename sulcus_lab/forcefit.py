"""Fit a model force curve to a measured compression branch: a scale and an offset.

Model (the paper's SI force figure: "we fitted the vertical scale and offset")::

    force_N(gap) = scale * F_model(gap) + offset_N

``F_model`` is any model curve sampled on a gap grid (mm), linearly interpolated. With a
simulated plate force ``f`` per unit depth in units of mu0 L_s, the physical force is
``mu0 * L_s * width * f`` (mu0 in Pa, lengths in m), so the fitted ``scale`` of a
dimensionless curve estimates ``mu0 L_s width`` in N.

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

import dataclasses
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sulcus_lab.errors import PipelineInputError

N_PARAMETERS = 2
_GAP_TOL_MM = 1e-9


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
        }


def _as_1d(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1:
        raise PipelineInputError(
            f"`{name}` must be one-dimensional: expected shape (n,), "
            f"actual {arr.shape}."
        )
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise PipelineInputError(
            f"`{name}` has a non-finite value at index {i}: {arr[i]!r}; expected "
            "finite numbers."
        )
    return arr


def validate_model_curve(
    model_gap_mm: object, model_f: object, source: str = "model curve"
) -> tuple[np.ndarray, np.ndarray]:
    """Check a model curve and return it sorted by gap.

    Raises :class:`PipelineInputError` for fewer than two points, mismatched lengths,
    non-finite values or repeated gaps (an interpolation would be ambiguous).
    """
    g = _as_1d(f"{source}: gap_mm", model_gap_mm)
    f = _as_1d(f"{source}: force", model_f)
    if g.shape != f.shape:
        raise PipelineInputError(
            f"{source}: gap_mm and force differ in length: {g.size} and {f.size}."
        )
    if g.size < 2:
        raise PipelineInputError(
            f"{source}: needs at least 2 points to interpolate, found {g.size}."
        )
    order = np.argsort(g, kind="stable")
    g, f = g[order], f[order]
    dup = np.flatnonzero(np.diff(g) <= 0)
    if dup.size:
        raise PipelineInputError(
            f"{source}: gap_mm = {g[dup[0]]!r} appears more than once; expected one "
            "force per gap (a single branch)."
        )
    return g, f


def interpolate_model(
    gap_mm: np.ndarray, model_gap_mm: np.ndarray, model_f: np.ndarray
) -> np.ndarray:
    """Linear interpolation of the model curve at ``gap_mm``; refuses extrapolation.

    ``model_gap_mm`` must be sorted increasing (see :func:`validate_model_curve`).
    """
    lo, hi = model_gap_mm[0], model_gap_mm[-1]
    bad = (gap_mm < lo - _GAP_TOL_MM) | (gap_mm > hi + _GAP_TOL_MM)
    if np.any(bad):
        out = gap_mm[bad]
        raise PipelineInputError(
            f"{out.size} measured gap(s) lie outside the model curve's range "
            f"[{lo:g}, {hi:g}] mm (first: {out[0]:g} mm); the model is never "
            "extrapolated: supply a model curve that covers the measured gaps."
        )
    return np.interp(np.clip(gap_mm, lo, hi), model_gap_mm, model_f)


def fit_force(
    gap_mm: object,
    force_N: object,
    force_std_N: object,
    model_gap_mm: object,
    model_f: object,
    errors: str = "scaled",
) -> ForceFitResult:
    """Weighted linear least-squares fit ``force_N = scale * F_model(gap) + offset_N``.

    Parameters
    ----------
    gap_mm, force_N, force_std_N : measured points (mm, N, N), one per equilibrated
        loading step; ``force_std_N`` > 0 gives the weights ``1 / std**2``.
    model_gap_mm, model_f : the model curve (mm, any force unit), interpolated
        linearly in gap; measured gaps outside its range are refused.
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
    g = _as_1d("gap_mm", gap_mm)
    y = _as_1d("force_N", force_N)
    s = _as_1d("force_std_N", force_std_N)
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
    mg, mf = validate_model_curve(model_gap_mm, model_f)
    fm = interpolate_model(g, mg, mf)

    n = g.size
    sw = 1.0 / s  # sqrt of the weights
    a = np.column_stack([fm, np.ones(n)]) * sw[:, None]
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
    cov = rinv @ rinv.T
    residuals = y - (p[0] * fm + p[1])
    dof = n - N_PARAMETERS
    chi2 = float(np.sum((residuals * sw) ** 2))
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
    )


def read_model_curve_csv(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a model curve ``curve.csv`` with the header ``gap_mm,force``.

    Returns ``(gap_mm, force)`` sorted by gap. The force may be in any unit (the fit's
    scale absorbs it).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise PipelineInputError(f"model curve file {str(path)!r} does not exist.")
    try:
        df = pd.read_csv(path, skip_blank_lines=True)
    except (ValueError, pd.errors.ParserError) as exc:
        raise PipelineInputError(f"{path}: cannot be read as CSV ({exc}).") from exc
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
    d = _as_1d("delta", delta)
    f = _as_1d("plate_force", plate_force)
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
        keep = idx == 0
        d, f = d[keep], f[keep]
    return validate_model_curve(d * length_mm, f, source="branch model curve")


# --------------------------------------------------------------------------------------
# Measured loading branch (temporary, minimal; to be replaced by analysis.curves).
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dwell:
    """One plate dwell: constant gap between two plate moves (times in s)."""

    gap_mm: float
    t_start_s: float
    t_end_s: float
    cycle: int
    loading: bool
    force_N: float
    std_N: float
    sulcified: bool
    n_last: int = 0


def _read_force_log(exp_dir: Path) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
    import pandas as pd

    toml_path = exp_dir / "experiment.toml"
    if not toml_path.is_file():
        raise PipelineInputError(
            f"{exp_dir}: no experiment.toml; expected an experiment folder."
        )
    with open(toml_path, "rb") as fh:
        try:
            meta = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise PipelineInputError(f"{toml_path}: invalid TOML ({exc}).") from exc
    force_sec = meta.get("force")
    if not isinstance(force_sec, dict) or "file" not in force_sec:
        raise PipelineInputError(
            f"{toml_path}: [force] file is required to fit a force curve."
        )
    path = exp_dir / str(force_sec["file"])
    if not path.is_file():
        raise PipelineInputError(
            f"{toml_path}: [force] file = {force_sec['file']!r} does not exist in "
            f"{exp_dir}."
        )
    df = pd.read_csv(path, skip_blank_lines=True)
    need = ["time_s", "force_N", "gap_mm"]
    if [c.strip() for c in df.columns][:3] != need:
        raise PipelineInputError(
            f"{path}: header {','.join(df.columns)!r}; expected "
            "'time_s,force_N,gap_mm'."
        )
    df.columns = [c.strip() for c in df.columns]
    num = df[need].apply(pd.to_numeric, errors="coerce").dropna()
    t = num["time_s"].to_numpy(float)
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise PipelineInputError(
            f"{path}: time_s does not increase at data row {i + 2} ({t[i + 1]!r})."
        )
    return meta, t, num["force_N"].to_numpy(float), num["gap_mm"].to_numpy(float)


def find_dwells(
    exp_dir: str | os.PathLike[str], jump_factor: float = 8.0
) -> list[Dwell]:
    """Split a force log into dwells and tag loading steps and sulcification.

    Minimal stand-in for ``analysis.curves`` (to be replaced by it): a dwell is a run
    of constant ``gap_mm`` lasting at least two ``window_s``; its force is the mean ±
    std of the last ``window_s`` before the next move. A dwell is *loading* when the
    move into it decreased the gap (the first rest counts as loading: it is where the
    compression starts); cycle k starts at its run of decreasing gap. A dwell is
    *sulcified* (at most one per cycle) when its equilibrated force falls below the
    linear extrapolation in gap from the cycle's two previous loading dwells by more
    than a quarter of the last increment plus 6 standard errors of the means (on the
    sulcus branch the compressive force is smaller than on the smooth branch at the
    same gap; the smooth curve's curvature over one step is far smaller). For the
    first two loading dwells of a cycle, where no extrapolation exists, it is
    sulcified when two successive ``window_s`` means inside it drop by more than
    ``jump_factor`` times the median window std (a sudden drop; relaxation after a
    step is slow and the step itself lies outside the dwell).
    """
    exp_dir = Path(exp_dir)
    meta, t, f, g = _read_force_log(exp_dir)
    window = float(meta.get("force", {}).get("window_s", 1.0))
    brk = np.flatnonzero(np.abs(np.diff(g)) > 1e-9) + 1
    starts = np.r_[0, brk]
    ends = np.r_[brk, g.size]
    dwells: list[Dwell] = []
    cycle = 0
    prev_gap = None
    prev_loading = None
    for a, b in zip(starts, ends, strict=True):
        if t[b - 1] - t[a] < 2 * window:
            continue  # a plate move, sampled while the motor runs
        gap = float(g[a])
        loading = prev_gap is None or gap < prev_gap - 1e-9
        if loading and prev_loading is False:
            cycle += 1
        tt, ff = t[a:b], f[a:b]
        last = tt >= tt[-1] - window
        nwin = int((tt[-1] - tt[0]) // window)
        edges = tt[0] + window * np.arange(nwin + 1)
        which = np.searchsorted(edges, tt, side="right") - 1
        means, stds = [], []
        for k in range(nwin):
            m = which == k
            if m.sum() >= 2:
                means.append(ff[m].mean())
                stds.append(ff[m].std(ddof=1))
        means_a = np.asarray(means)
        jump = False
        if means_a.size >= 2 and stds:
            drop = means_a[:-1] - means_a[1:]
            jump = bool(drop.max() > jump_factor * float(np.median(stds)))
        dwells.append(
            Dwell(
                gap_mm=gap,
                t_start_s=float(tt[0]),
                t_end_s=float(tt[-1]),
                cycle=cycle,
                loading=bool(loading),
                force_N=float(ff[last].mean()),
                std_N=float(ff[last].std(ddof=1)),
                sulcified=jump,
                n_last=int(last.sum()),
            )
        )
        prev_gap, prev_loading = gap, loading
    return _tag_sulcification(dwells)


def _tag_sulcification(dwells: list[Dwell]) -> list[Dwell]:
    """Apply the extrapolation rule of :func:`find_dwells` (one event per cycle)."""
    out: list[Dwell] = []
    history: dict[int, list[Dwell]] = {}
    found: set[int] = set()
    for d in dwells:
        if not d.loading or d.cycle in found:
            out.append(dataclasses.replace(d, sulcified=False))
            continue
        prev = history.setdefault(d.cycle, [])
        flag = d.sulcified
        if len(prev) >= 2:
            d1, d2 = prev[-1], prev[-2]
            pred = d1.force_N + (d1.force_N - d2.force_N) * (d.gap_mm - d1.gap_mm) / (
                d1.gap_mm - d2.gap_mm
            )
            se = sum(x.std_N / np.sqrt(max(x.n_last, 1)) for x in (d, d1, d2))
            flag = d.force_N - pred < -(0.25 * abs(d1.force_N - d2.force_N) + 6 * se)
        if flag:
            found.add(d.cycle)
        prev.append(d)
        out.append(dataclasses.replace(d, sulcified=bool(flag)))
    return out


def measured_loading_curve(
    exp_dir: str | os.PathLike[str],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured compression branch of a folder: ``(gap_mm, force_N, std_N)``.

    TEMPORARY, MINIMAL: to be replaced by ``analysis.curves`` (the force-log engineer's
    module) when it lands; :func:`find_dwells` documents the rules. Returns the
    equilibrated force (mean ± std over the last ``window_s`` of each dwell) of every
    loading step of every cycle *before* that cycle's sulcification, i.e. the smooth
    (compression) branch the model's loading curve describes; steps on the sulcus
    branch are left out.
    """
    keep = []
    done_cycles: set[int] = set()
    for d in find_dwells(exp_dir):
        if not d.loading or d.cycle in done_cycles:
            continue
        if d.sulcified:
            done_cycles.add(d.cycle)
            continue
        keep.append(d)
    if not keep:
        raise PipelineInputError(
            f"{exp_dir}: the force log has no equilibrated loading step before a "
            "sulcification."
        )
    return (
        np.array([d.gap_mm for d in keep]),
        np.array([d.force_N for d in keep]),
        np.array([d.std_N for d in keep]),
    )
