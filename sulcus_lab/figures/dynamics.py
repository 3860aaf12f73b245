"""Figures of the sulcus dynamics (leaf module: matplotlib lives here).

- :func:`plot_growth`: the sulcus depth l(t − t0) on log–log axes with the fitted
  power law over its window and a √t line through the window's middle, the
  transient marked; a second panel the energy above its final value and the
  dissipated work (the energy inequality at every step).
- :func:`plot_collapse`: the rescaled upper-surface profiles (x − x_s)/l against
  X1/l over the growth window (the self-similar form's v*), unscaled beside them.
- :func:`plot_growth_family`: l against t − t0 for several B, each scaled by l_r,
  with the transient time against B.
- :func:`plot_dynamics_comparison`: simulated against measured shadow width in time
  after the fitted time scale, and the residuals.
- :func:`plot_speed_accuracy`: a trajectory's error against its wall time per
  step-control tolerance.

Each writes PNG (and PDF when asked) atomically and returns the paths written.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sulcus_lab.figures.save import save_figure  # noqa: E402


def _growth_axes(ax, t, l, fit, l_r, label, colour="k"):
    t0 = fit["t0"] if fit.get("ok") else 0.0
    tau = np.asarray(t, float) - t0
    m = (tau > 0) & (np.asarray(l) > 0)
    ax.loglog(tau[m], np.asarray(l)[m], ".-", color=colour, ms=3, lw=0.8, label=label)
    if fit.get("ok"):
        a, b = fit["window"]
        tw = tau[a : b + 1]
        ax.loglog(
            tw, fit["a"] * tw ** fit["beta"], "-", color="tab:red", lw=2, alpha=0.7,
            label=f"fit: β = {fit['beta']:.3f} ± {fit['beta_stderr']:.3f}",
        )  # fmt: skip
        mid = tw[len(tw) // 2]
        lm = fit["a"] * mid ** fit["beta"]
        tl = np.geomspace(tau[m].min(), tau[m].max(), 20)
        ax.loglog(tl, lm * np.sqrt(tl / mid), "--", color="tab:blue", lw=1,
                  label="√t line")  # fmt: skip
    ax.axhline(l_r, color="0.6", ls=":", lw=0.8, label="l_r = B^(1/3)")


def plot_growth(
    path: str | os.PathLike[str],
    t: np.ndarray,
    depth: np.ndarray,
    energy: np.ndarray,
    dissipation_cum: np.ndarray,
    fit: dict[str, Any],
    l_r: float,
    title: str,
    pdf: bool = False,
) -> list[Path]:
    """Depth against t − t0 (log–log) and the energy budget (module docstring)."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.0))
    _growth_axes(ax, t, depth, fit, l_r, "sulcus depth")
    ax.set_xlabel("t − t0 (η L_s²/μ0)")
    ax.set_ylabel("depth l (L_s)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    e = np.asarray(energy, float)
    de = e - e[-1]
    tt = np.asarray(t, float)
    m = (tt > 0) & (de > 0)
    ax2.loglog(tt[m], de[m], "k-", lw=1, label="E(t) − E(end)")
    dc = np.asarray(dissipation_cum, float)
    rem = dc[-1] - dc
    m2 = (tt > 0) & (rem > 0)
    ax2.loglog(tt[m2], rem[m2], "--", color="tab:green", lw=1,
               label="dissipation still to come")  # fmt: skip
    ax2.set_xlabel("t (η L_s²/μ0)")
    ax2.set_ylabel("energy (μ0 L_s²)")
    ax2.set_title("energy decreases at every step", fontsize=9)
    ax2.legend(fontsize=7)
    return save_figure(fig, Path(path), pdf)


def plot_collapse(
    path: str | os.PathLike[str],
    xi: np.ndarray,
    v: np.ndarray,
    X1: np.ndarray,
    profiles: np.ndarray,
    x_s: np.ndarray,
    l: np.ndarray,
    spread: dict[str, list[float]],
    title: str,
    pdf: bool = False,
) -> list[Path]:
    """Rescaled profiles (the collapse) beside the unscaled ones (module docstring)."""
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.0))
    cmap = plt.get_cmap("viridis")
    k = len(l)
    for i in range(k):
        c = cmap(i / max(k - 1, 1))
        d = profiles[i] - x_s
        ax0.plot(X1, d[:, 1], color=c, lw=0.8)
        ax1.plot(xi, v[i, :, 1], color=c, lw=0.8)
        ax1.plot(xi, v[i, :, 0], color=c, lw=0.8, ls="--")
    ax0.set_xlim(0, min(float(X1.max()), 4 * float(np.max(l)) if k else 0.5))
    ax0.set_xlabel("X1 (L_s)")
    ax0.set_ylabel("x2 − x_s,2 (L_s)")
    ax0.set_title(f"upper surface, {k} times in the growth window", fontsize=9)
    s_sc, s_un = spread["scaled"], spread["unscaled"]
    ax1.set_xlabel("ξ = X1 / l")
    ax1.set_ylabel("(x − x_s) / l   (solid: x2, dashed: x1)")
    ax1.set_title(
        f"{title}\nspread scaled {s_sc[1]:.3f} (x2), {s_sc[0]:.3f} (x1); "
        f"unscaled {s_un[1]:.3f}, {s_un[0]:.3f}",
        fontsize=8,
    )
    return save_figure(fig, Path(path), pdf)


def plot_growth_family(
    path: str | os.PathLike[str], runs: list[dict[str, Any]], pdf: bool = False
) -> list[Path]:
    """``runs``: dicts with B, t, depth, fit, l_r, transient_time (module
    docstring)."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.0))
    cmap = plt.get_cmap("plasma")
    for i, r in enumerate(runs):
        c = cmap(i / max(len(runs) - 1, 1))
        fit = r["fit"]
        t0 = fit["t0"] if fit.get("ok") else 0.0
        tau = np.asarray(r["t"]) - t0
        l = np.asarray(r["depth"]) / r["l_r"]
        m = (tau > 0) & (l > 0)
        beta = (
            f", β = {fit['beta']:.3f}±{fit['beta_stderr']:.3f}" if fit.get("ok") else ""
        )
        ax.loglog(tau[m], l[m], "-", color=c, lw=1, label=f"B = {r['B']:.0e}{beta}")
        if fit.get("ok"):
            a, b = fit["window"]
            ax.loglog(tau[a : b + 1], l[a : b + 1], "-", color=c, lw=3, alpha=0.5)
    ax.set_xlabel("t − t0 (η L_s²/μ0)")
    ax.set_ylabel("depth / l_r")
    ax.set_title("sulcus depth (thick: fit window)", fontsize=9)
    ax.legend(fontsize=7)
    B = np.array([r["B"] for r in runs])
    tt = np.array([r["transient_time"] for r in runs], dtype=float)
    ax2.loglog(B, tt, "o-k")
    ax2.set_xlabel("B (μ0 L_s³)")
    ax2.set_ylabel("transient: time to depth 3 l_r (η L_s²/μ0)")
    ax2.set_title("transient against B (same dΔ, ε)", fontsize=9)
    return save_figure(fig, Path(path), pdf)


def plot_dynamics_comparison(
    path: str | os.PathLike[str], summary: dict[str, Any], pdf: bool = False
) -> list[Path]:
    """Measured shadow width against time after onset, the simulated width at the
    fitted time scale, residuals below (module docstring)."""
    f = summary["time_scale_fit"]
    meas = summary["measured"]
    sim = summary["simulated"]
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(6.0, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    pl = summary["plateau_widths"]
    t = np.asarray(meas["time_s"], float) - meas["onset_s"]
    w = np.array([np.nan if v is None else v for v in meas["width_mm"]], float)
    p_w, p_m, p_s = (
        pl["measured_width_mm"],
        pl["measured_mean_width_mm"],
        pl["simulated_mm"],
    )
    ax.plot(t, w / p_w, "ko", ms=4,
            label=f"measured (high-speed), extent along x / {p_w:.3g} mm")  # fmt: skip
    wm = np.array([np.nan if v is None else v for v in meas["mean_width_mm"]], float)
    ax.plot(t, wm / p_m, "s", color="0.6", ms=3,
            label=f"measured, area / length / {p_m:.3g} mm")  # fmt: skip
    if f.get("ok"):
        tau = f["tau_s"]
        ts = (np.asarray(sim["t_model"], float) - sim["t_model_nucleation"]) * tau
        ws = np.array([np.nan if v is None else v for v in sim["width_mm"]], float)
        keep = (ts >= 0) & np.isfinite(ws)
        lab = (
            f"simulated (2D) / {p_s:.3g} mm, τ = {tau:.3g} ± {f['tau_stderr_s']:.2g} s"
        )
        ax.plot(ts[keep], ws[keep] / p_s, "-", color="tab:red", lw=1.5, label=lab)
        ax2.plot(f["t_s"], f["residual_mm"], "ko", ms=3)
        ax2.axhline(0, color="0.5", lw=0.8)
        ax2.set_title(f"residual rms {f['rms_residual_mm']:.3g} mm", fontsize=8)
    ax.set_xlim(-0.05, max(float(np.nanmax(t)), 0.1))
    ax.set_ylabel("shadow width / its plateau")
    ax.set_title(
        f"{summary['experiment']}: shadow growth against the gradient flow "
        f"(B = {summary['trajectory']['B']:.0e})",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    ax2.set_xlabel("t − measured onset (s)")
    ax2.set_ylabel("residual (mm)")
    return save_figure(fig, Path(path), pdf)


def plot_shrink(
    path: str | os.PathLike[str],
    t: np.ndarray,
    depth_above_end: np.ndarray,
    n_active_self: np.ndarray,
    title: str,
    pdf: bool = False,
) -> list[Path]:
    """The unloading flow: the sulcus depth above the final smooth state against t
    and the number of self-contact nodes (the sulcus vanishes in finite time)."""
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    tt = np.asarray(t, float)
    d = np.asarray(depth_above_end, float)
    m = tt > 0
    ax.semilogx(tt[m], d[m], "k.-", ms=3, lw=0.8, label="depth above the end state")
    ax.set_xlabel("t (η L_s²/μ0)")
    ax.set_ylabel("h(end) − h(t) (L_s)")
    ax2 = ax.twinx()
    ax2.semilogx(tt[m], np.asarray(n_active_self)[m], "-", color="tab:red", lw=1)
    ax2.set_ylabel("self-contact nodes", color="tab:red")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, Path(path), pdf)


def plot_speed_accuracy(
    path: str | os.PathLike[str], rec: dict[str, Any], pdf: bool = False
) -> list[Path]:
    """Error of a trajectory against the reference run versus its cost, one point per
    step-control tolerance (``benchmarks/dynamics.py --part speed``). The cost axis
    is the number of Newton iterations (each one KKT factorization, the bulk of the
    time); the wall times, which the shared machine's load blurs, are annotated."""
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    p = rec["points"]
    w = [q["n_newton"] for q in p]
    ax.loglog(w, [q["depth_error_rel"] for q in p], "o-k",
              label="max |l − l_ref| / l_final")  # fmt: skip
    for q in p:
        ax.annotate(
            f"rate_tol {q['rate_tol']:g}: {q['n_steps']} steps, "
            f"{q['wall_time_s']:.0f} s",
            (q["n_newton"], q["depth_error_rel"]), fontsize=6,
        )  # fmt: skip
    if all("aligned_depth_error_rel" in q for q in p):
        ax.loglog(w, [q["aligned_depth_error_rel"] for q in p], "^-", color="tab:blue",
                  label="same, aligned at each run's nucleation")  # fmt: skip
        ax.loglog(w, [q["nucleation_time_error_rel"] for q in p], "v:",
                  color="tab:green", label="nucleation time, relative")  # fmt: skip
    be = [q["beta_error"] for q in p]
    if all(b is not None for b in be):
        ax.loglog(w, be, "s--", color="tab:red", label="|β − β_ref|")
    ax.set_xlabel("Newton iterations (KKT factorizations) per trajectory")
    ax.set_ylabel("error against the reference run")
    ax.set_title(
        f"backward Euler, adaptive Δt: B = {rec['B']:.0e}, reference rate_tol "
        f"{rec['reference']['rate_tol']:g} ({rec['reference']['n_steps']} steps)",
        fontsize=8,
    )
    ax.legend(fontsize=7)
    return save_figure(fig, Path(path), pdf)


def plot_growth_rates(
    path: str | os.PathLike[str], runs: list[dict[str, Any]], pdf: bool = False
) -> list[Path]:
    """The growth-rate chart of the √t test (:mod:`solver.flow.growth`): per run
    Λ/Λ_plateau against l/l_r and against l/l_f, β_Λ against l/l_r with the
    0.47–0.53 band, c_eff and the friction D/(l² l̇²) against l. ``runs``: dicts
    with label, l_r, l_f (None for a control without saturation), Lambda_plateau,
    l_lo, l_hi and the series l, Lambda, beta_Lambda, c_eff, friction."""
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    (a1, a2, a3), (a4, a5, a6) = axes
    cmap = plt.get_cmap("viridis")
    for i, r in enumerate(runs):
        c = cmap(i / max(len(runs) - 1, 1))
        ls = "--" if r.get("control") else "-"
        s = r["series"]
        l = np.asarray(s["l"], float)
        L = np.asarray(s["Lambda"], float)
        m = (l > 0) & (L > 0)
        plateau = r.get("Lambda_plateau") or np.nan
        lab = r["label"]
        a1.loglog(l[m] / r["l_r"], L[m] / plateau, ls, color=c, lw=1.2, label=lab)
        if r.get("l_f"):
            a2.semilogx(l[m] / r["l_f"], L[m] / plateau, ls, color=c, lw=1.2, label=lab)
        b = np.asarray(s["beta_Lambda"], float)
        mb = m & np.isfinite(b)
        a3.semilogx(l[mb] / r["l_r"], b[mb], ls, color=c, lw=1.2, label=lab)
        for ax, key in ((a4, "c_eff"), (a5, "friction")):
            v = np.asarray(s.get(key, np.full(l.size, np.nan)), float)
            mv = m & np.isfinite(v) & (v > 0)
            ax.loglog(l[mv], v[mv], ls, color=c, lw=1.2, label=lab)
        lo, hi = r.get("l_lo"), r.get("l_hi")
        if lo and hi and hi > lo:
            a3.axvspan(lo / r["l_r"], hi / r["l_r"], color=c, alpha=0.06)
        a6.semilogx(l / r["l_r"], np.asarray(s.get("contact_over_depth", l * np.nan)),
                    ls, color=c, lw=1.0, label=lab)  # fmt: skip
    a3.axhspan(0.47, 0.53, color="0.8", alpha=0.5, label="0.47–0.53")
    a3.axhline(0.5, color="k", lw=0.6)
    a3.set_ylim(0.0, 1.0)
    labels = (
        (a1, "l / l_r", "Λ / Λ_plateau   (Λ = d(l²)/dt)",
         "growth rate against the skin length (√t: flat)"),
        (a2, "l / l_f", "Λ / Λ_plateau", "against the equilibrium sulcus (strip only)"),
        (a3, "l / l_r", "β_Λ = 1/(2 − dlnΛ/dln l)",
         "local exponent, no t0 (shaded: windows)"),
        (a4, "l", "c_eff = −E′(l)/2l (μ0)", "driving"),
        (a5, "l", "D / (l² l̇²)", "friction of the motion"),
        (a6, "l / l_r", "contact length / depth", "self-contact against depth"),
    )  # fmt: skip
    for ax, xlabel, ylabel, title in labels:
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9)
    for ax in axes.ravel():
        ax.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, Path(path), pdf)


def plot_collapse_across_B(
    path: str | os.PathLike[str],
    xi: np.ndarray,
    curves: list[dict[str, Any]],
    spread: list[float],
    pdf: bool = False,
) -> list[Path]:
    """Each B's window-mean collapsed profile v = (x − x_s)/l against ξ = X1/l
    (solid: v2, dashed: v1), with the spread across B (``spread``: x1, x2) in the
    title; ``curves``: dicts with "label" and "v" (n_grid, 2)."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    cmap = plt.get_cmap("viridis")
    for i, c in enumerate(curves):
        col = cmap(i / max(len(curves) - 1, 1))
        v = np.asarray(c["v"], float)
        ax.plot(xi, v[:, 1], color=col, lw=1.2, label=c["label"])
        ax.plot(xi, v[:, 0], color=col, lw=1.0, ls="--")
    ax.set_xlabel("ξ = X1 / l")
    ax.set_ylabel("(x − x_s) / l   (solid: x2, dashed: x1)")
    ax.set_title(
        "the growth window's mean collapsed profile per B\n"
        f"spread across B: {spread[1]:.3f} (x2), {spread[0]:.3f} (x1)",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    return save_figure(fig, Path(path), pdf)
