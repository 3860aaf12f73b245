"""The simulated sulcus growth against the high-speed record
(``sulcus-lab compare DIR --dynamics traj.h5``, :func:`compare_dynamics`).

The stored states of the loading flow of ``traj.h5``
(:mod:`sulcus_lab.io.trajectory`) ray-traced with the folder's laser, refractive index
and screen (:func:`sulcus_lab.compare.comparison.render_states`, whole screen), the
shadow width per state, and the one time scale τ (seconds per model time unit,
τ = η L_s²/μ0) fitted so that the simulated width at model time
t0_sim + (t − t_onset)/τ matches the measured shadow width (its extent along the
raster line in each high-speed frame) after the measured onset, each width divided by
its own plateau (the fit is of the growth's time course; the two plateau widths are
reported beside it, their ratio is not fitted). 2D against 3D: the model is the
mid-length cross-section of a sulcus infinitely long in z; the record's sulcus
nucleates at a point and spreads along its length, so the measured width at a section
grows while the sulcus is still lengthening — only the width (not the length or area)
has a counterpart, and its early frames mix both.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from analysis.config import load_experiment
from optics.horseshoe import close_tip_cavity
from sulcus_lab.compare.caustics import shadow_history
from sulcus_lab.compare.comparison import (
    default_out,
    full_screen_edges,
    measured_history,
    pixel_edges,
    render_states,
    trace_settings,
)
from sulcus_lab.compare.mapping import check_aspect_ratio
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.io.provenance import provenance
from sulcus_lab.io.trajectory import TIME_UNIT, read_trajectory
from sulcus_lab.measured.layout import PROCESSED_DIR, RESULTS_NAME


def measured_widths(results: dict[str, Any], source: str) -> dict[str, Any]:
    """Per high-speed frame: time (s), whether a shadow is there, its extent along
    the raster line (mm; outline extent + one pixel, as the length is counted) and
    its mean width area/length (mm); the onset time the analysis fitted."""
    try:
        hs = results["highspeed"]
        fr = hs["frames"]
        t = np.asarray(fr["time_s"], float)
        has = np.asarray(fr["has_shadow"], bool)
        area = np.asarray(fr["area_mm2"], float)
        length = np.asarray(fr["length_mm"], float)
        onset = float(hs["nucleation_time_s"])
        px = float(hs["attrs"]["mm_per_px"])
    except KeyError as exc:
        raise PipelineInputError(
            f"{source}: no high-speed analysis (highspeed/{exc.args[0]}); the folder "
            "needs a [highspeed] record, see processed/summary.json"
        ) from None
    width = np.full(t.size, np.nan)
    outlines = hs.get("outlines", {})
    for k in range(t.size):
        o = outlines.get(f"frame_{k:05d}")
        if has[k] and o is not None:
            width[k] = float(np.ptp(np.asarray(o["outline_mm"])[:, 0])) + px
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_w = np.where(has & (length > 0), area / length, np.nan)
    return {
        "time_s": t,
        "has_shadow": has,
        "width_mm": width,
        "mean_width_mm": mean_w,
        "onset_s": onset,
        "mm_per_px": px,
    }


def fit_time_scale(
    t_meas: np.ndarray,
    w_meas: np.ndarray,
    t_model: np.ndarray,
    w_model: np.ndarray,
) -> dict[str, Any]:
    """The time scale τ (s per model time unit) minimising
    S(τ) = Σ (w_meas,i − w_model(t_i / τ))² (widths in any one unit; compare_dynamics
    passes each over its plateau), t_i the measured times after the onset
    and t_model the model times after its nucleation (w_model linear in between,
    0 before its first shadow, its last value after its end). A 1-D fit: a log grid
    over τ then a bounded Brent refinement; the standard error from the curvature,
    σ_τ² = 2 s² / S''(τ), s² = S/(n − 1). Returns τ, its error, the rms residual and
    the residuals."""
    tm = np.asarray(t_meas, float)
    wm = np.asarray(w_meas, float)
    ok = np.isfinite(tm) & np.isfinite(wm) & (tm >= 0)
    tm, wm = tm[ok], wm[ok]
    tmod = np.asarray(t_model, float)
    wmod = np.nan_to_num(np.asarray(w_model, float), nan=0.0)
    o = np.argsort(tmod)
    tmod, wmod = tmod[o], wmod[o]
    out: dict[str, Any] = {"n": int(tm.size), "ok": False}
    if tm.size < 3 or tmod.size < 2 or not np.any(wmod > 0):
        out["note"] = "needs >= 3 measured frames after the onset and a model shadow"
        return out

    def S(log_tau: float) -> float:
        pred = np.interp(tm / math.exp(log_tau), tmod, wmod, left=0.0)
        return float(np.sum((wm - pred) ** 2))

    span_m = max(float(tm.max()), 1e-12)
    lo = math.log(span_m / max(tmod.max(), 1e-300)) - 8.0
    hi = math.log(span_m / max(tmod[tmod > 0].min(), 1e-300)) + 2.0
    grid = np.linspace(lo, hi, 400)
    vals = np.array([S(g) for g in grid])
    j = int(np.argmin(vals))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
    res = minimize_scalar(S, bounds=(a, b), method="bounded",
                          options={"xatol": 1e-10})  # fmt: skip
    lt = float(res.x)
    tau = math.exp(lt)
    s_min = S(lt)
    n = tm.size
    s2 = s_min / max(n - 1, 1)
    # curvature in tau (not log tau), central difference
    h = 1e-3 * tau

    def S_tau(x: float) -> float:
        return S(math.log(x))

    d2 = (S_tau(tau + h) - 2 * s_min + S_tau(tau - h)) / h**2
    err = math.sqrt(2 * s2 / d2) if d2 > 0 else math.nan
    pred = np.interp(tm / tau, tmod, wmod, left=0.0)
    out.update(
        ok=True,
        tau_s=tau,
        tau_stderr_s=err,
        rms_residual_mm=float(np.sqrt(s_min / n)),
        t_s=tm.tolist(),
        measured_mm=wm.tolist(),
        fitted_mm=pred.tolist(),
        residual_mm=(wm - pred).tolist(),
        grid_log_tau=grid.tolist(),
        grid_S=vals.tolist(),
    )
    return out


def compare_dynamics(
    exp_dir: str | os.PathLike[str],
    traj: str | os.PathLike[str],
    *,
    n_rays: int = 1024,
    blur_mm: float | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    pdf: bool = False,
    progress: Callable[[int, int], None] | None = None,
    full_screen_factor: float = 4.0,
) -> dict[str, Any]:
    """Simulated shadow width along the loading flow against the high-speed record
    (module docstring). Writes ``dynamics_comparison.json`` and
    ``dynamics_comparison.png`` into ``out_dir`` (default ``DIR/processed/compare``)
    atomically and returns the summary."""
    from sulcus_lab.figures.dynamics import (
        plot_dynamics_comparison,  # matplotlib only when drawing
    )

    t_start = time.perf_counter()
    exp_dir, traj = Path(exp_dir), Path(traj)
    data = read_trajectory(traj)
    if "loading" not in data:
        raise PipelineInputError(f"{traj}: no loading flow (group 'loading')")
    exp = load_experiment(exp_dir)
    check_aspect_ratio(
        float(data["attrs"]["aspect_ratio"]),
        exp.sample.length_mm,
        exp.sample.thickness_mm,
        str(traj),
    )
    if exp.laser is None or exp.camera is None:
        raise PipelineInputError(
            f"{exp_dir / 'experiment.toml'}: [laser] and [camera] are needed to "
            "ray-trace the simulated shadow"
        )
    results_h5 = exp_dir / PROCESSED_DIR / RESULTS_NAME
    meas = measured_widths(read_h5(results_h5), str(results_h5))
    sim = _simulated_widths(
        data["loading"], exp, exp_dir, measured_history(results_h5),
        n_rays, blur_mm, full_screen_factor, progress,
    )  # fmt: skip
    fits, plateaus = _plateau_fits(meas, sim)
    summary = _summary(exp, traj, data, sim, meas, fits, plateaus)
    out = Path(out_dir) if out_dir is not None else default_out(exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = plot_dynamics_comparison(out / "dynamics_comparison.png", summary, pdf=pdf)
    summary["figures"] = [str(p) for p in figs]
    summary["elapsed_s"] = time.perf_counter() - t_start
    prov = provenance(
        parameters={"n_rays": n_rays, "blur_mm": blur_mm},
        inputs=[traj, results_h5],
    )
    with atomic_file(out / "dynamics_comparison.json") as fh:
        json.dump(jsonable({"summary": summary, "provenance": prov}), fh, indent=1)
    return summary


def _simulated_widths(
    g: dict[str, Any],
    exp: Any,
    exp_dir: Path,
    hist: dict[str, np.ndarray],
    n_rays: int,
    blur_mm: float | None,
    full_screen_factor: float,
    progress: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    """The loading flow's stored states ray-traced on the whole screen: model times
    ``t`` and shadow widths ``w`` (mm) per state, the times and widths after the
    nucleation (``t_rel``, ``w_rel``, starting at (0, 0)), the nucleation time
    ``t0``, the screen ``edges`` (mm) and ``n_rays``."""
    L = exp.sample.length_mm
    st, an = g["states"], g["analysis"]
    outlines = [
        np.asarray(o[:n], float) * L
        for o, n in zip(st["outline"], st["outline_n"], strict=True)
    ]
    geoms = [close_tip_cavity(o)[0] for o in outlines]
    edges, dx = pixel_edges(np.asarray(hist["x_mm"], float))
    full_edges = full_screen_edges(edges, exp.laser.center_mm, full_screen_factor)
    trace = trace_settings(exp, exp_dir, n_rays, dx if blur_mm is None else blur_mm)
    order = list(range(len(geoms)))
    rasters, x_full, _ = render_states(
        geoms, order, np.arange(len(geoms)), full_edges, trace, progress
    )
    gap = np.full(len(geoms), float(g["attrs"]["delta"]) * L)
    w_sim = np.asarray(shadow_history(x_full, rasters, gap).width_mm, float)
    t_sim = np.asarray(st["t"], float)
    fit_depth = an["fits"]["depth"]
    t0_sim = (
        float(fit_depth["t0"]) if fit_depth.get("ok") else float(an["nucleation_time"])
    )
    # after the nucleation; a state where the detector misses the shadow between
    # two that show it is dropped (not read as width 0)
    seen = np.isfinite(w_sim)
    first = int(np.argmax(seen)) if seen.any() else w_sim.size
    keep = (t_sim >= t0_sim) & (seen | (np.arange(w_sim.size) < first))
    return {
        "t": t_sim,
        "w": w_sim,
        "t0": t0_sim,
        "t_rel": np.r_[0.0, t_sim[keep] - t0_sim],
        "w_rel": np.r_[0.0, np.nan_to_num(w_sim[keep], nan=0.0)],
        "edges": full_edges,
        "n_rays": n_rays,
        "depth": np.asarray(st["depth"], float),
        "analysis": an,
        "L": L,
    }


def _plateau_fits(
    meas: dict[str, Any], sim: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, float]]:
    """:func:`fit_time_scale` of the measured width and mean width, each over its
    plateau, against the simulated width over its own; and the plateaus (mm)."""
    t_rel_meas = meas["time_s"] - meas["onset_s"]
    w_rel_sim = sim["w_rel"]
    # the growth's time course, not its amplitude: each width over its plateau (the
    # 2D section and the 3D record's widths need not agree, see "limits"; the
    # plateaus are reported). Measured plateau: median over the last third of the
    # frames with a shadow; simulated: the last stored state's width.
    sim_plateau = float(w_rel_sim[-1]) if w_rel_sim[-1] > 0 else math.nan
    fits, plateaus = {}, {"simulated_mm": sim_plateau}
    for name in ("width_mm", "mean_width_mm"):
        wm = np.asarray(meas[name], float)
        seen = np.flatnonzero(np.isfinite(wm))
        plateau = (
            float(np.median(wm[seen[-max(len(seen) // 3, 1) :]]))
            if seen.size
            else math.nan
        )
        plateaus[f"measured_{name}"] = plateau
        f_n = fit_time_scale(
            t_rel_meas, wm / plateau, sim["t_rel"], w_rel_sim / sim_plateau
        )
        if f_n.get("ok"):
            f_n["rms_residual_mm"] = f_n.pop("rms_residual_mm") * plateau
            f_n["rms_residual_relative"] = f_n["rms_residual_mm"] / plateau
            for key in ("measured_mm", "fitted_mm", "residual_mm"):
                f_n[key] = (np.asarray(f_n[key]) * plateau).tolist()
        f_n["normalized_by_plateaus"] = True
        f_n["n_growth_frames"] = int(
            np.count_nonzero((t_rel_meas >= 0) & (wm > 0) & (wm < 0.9 * plateau))
        )
        fits[name] = f_n
    return fits, plateaus


def _growth_constant(
    f: dict[str, Any], an: dict[str, Any], L: float
) -> dict[str, Any] | None:
    """λ (mm²/s) of l² = λ t from the model's Λ plateau and the fitted τ, or None."""
    fit_depth, growth = an["fits"]["depth"], an.get("growth", {})
    lam_model = growth.get("Lambda_plateau", fit_depth.get("lam_at_half"))
    if not (f.get("ok") and lam_model is not None):
        return None
    # l^2 = lambda_model (t - t0) in L_s^2 per model time unit; tau s per unit
    return {
        "lambda_mm2_per_s": lam_model * L**2 / f["tau_s"],
        "lambda_stderr_mm2_per_s": lam_model * L**2 * f["tau_stderr_s"]
        / f["tau_s"] ** 2,
        "lambda_model": lam_model,
        "note": "lambda = the median of Lambda = d(l^2)/dt on the growth window "
        "(the sqrt(lambda t) law's constant only where the verdict is sqrt(t))",
    }  # fmt: skip


def _finite_or_none(values: Any) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in values]


def _summary(
    exp: Any,
    traj: Path,
    data: dict[str, Any],
    sim: dict[str, Any],
    meas: dict[str, Any],
    fits: dict[str, Any],
    plateaus: dict[str, float],
) -> dict[str, Any]:
    """The summary of ``dynamics_comparison.json`` (without figures and time)."""
    an = sim["analysis"]
    fit_depth = an["fits"]["depth"]
    f = fits["width_mm"]
    return {
        "format": "sulcus-lab-dynamics-comparison/1",
        "experiment": exp.name,
        "trajectory": {"file": str(traj), "B": float(data["attrs"]["B"])},
        "model_time_unit": TIME_UNIT,
        "time_scale_fit": {k: v for k, v in f.items() if not k.startswith("grid")},
        "time_scale_fit_mean_width": {
            k: v for k, v in fits["mean_width_mm"].items() if not k.startswith("grid")
        },
        "lambda": _growth_constant(f, an, sim["L"]),
        "plateau_widths": plateaus,
        "beta_depth": fit_depth.get("beta"),
        "beta_depth_stderr": fit_depth.get("beta_stderr"),
        "verdict": an.get("growth", {}).get("verdict"),
        "simulated": {
            "t_model": sim["t"].tolist(),
            "t_model_nucleation": sim["t0"],
            "width_mm": _finite_or_none(sim["w"]),
            "depth_L_s": sim["depth"].tolist(),
            "n_rays": sim["n_rays"],
            "screen_mm": [float(sim["edges"][0]), float(sim["edges"][-1])],
        },
        "measured": {
            "time_s": meas["time_s"].tolist(),
            "onset_s": meas["onset_s"],
            "width_mm": _finite_or_none(meas["width_mm"]),
            "mean_width_mm": _finite_or_none(meas["mean_width_mm"]),
            "mm_per_px": meas["mm_per_px"],
        },
        "limits": (
            "2D plane-strain cross-section against a 3D record: the model's sulcus is "
            "infinitely long and grows in depth only; the recorded one nucleates at a "
            "point and spreads along its length, so its width at a section mixes "
            "depth growth and lengthening; the shadow width saturates at a few "
            "pixels, so few frames constrain tau"
        ),
    }
