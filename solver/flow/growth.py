"""Growth laws of a sulcus along a gradient flow without a nucleation time t0.

Under l = √(λ (t − t0)) the growth rate

    Λ(l) = d(l²)/dt

is the constant λ, whatever t0; for l ∝ (t − t0)^β it is Λ ∝ l^(2 − 1/β), so the
local exponent

    β_Λ(l) = 1 / (2 − d ln Λ / d ln l)

is β wherever the growth is a power law, and needs no t0 (a fitted t0 trades off
against β on short windows). Energetics of the same steps (l in L_s, E in μ0 L_s²,
time in η L_s²/μ0):

- c_eff(l) = −E′(l) / (2 l), E′ = dE/dl along the flow: the driving coefficient of
  E ≈ E0 − c l² (a scale-free sulcus has c(ε) constant);
- κ(l) = D / (l² l̇²), D = ‖ẋ‖²_M the dissipation rate: the friction of a
  self-similar motion (ẋ ~ l̇ v*(X/l) over an area ~ l² gives a constant κ).

Since −dE/dt = D along the flow, Λ = 2 l l̇ = 4 c_eff / κ; per backward-Euler step
the two sides differ by the ratio (E_n − E_{n+1}) / (‖Δx‖²_M / Δt) (→ 1 as Δt → 0,
≥ ½ by the energy inequality), reported as ``balance``.

Per step n → n+1 (l_m = ½(l_n + l_{n+1}), so Λ = (l_{n+1}² − l_n²)/Δt exactly):
Λ = 2 l_m Δl/Δt, c_eff = −ΔE/(2 l_m Δl), κ = ‖Δx‖²_M /(l_m² Δl²).
d ln Λ / d ln l: least-squares slope of ln Λ on ln l over the steps within
± ``half_width`` decades of each step (the steps are uneven in l).

The √t verdict (:func:`sqrt_verdict`) asks for β_Λ within [0.47, 0.53] over at
least one decade of l inside the window; a window shorter than a decade cannot
decide. Where it fails, :func:`saturation_fit` fits Λ = λ (1 − l/l_f)^p (√t at small
l, stopped by the equilibrium sulcus of size l_f) as the alternative law.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "SQRT_BAND",
    "analyse_growth",
    "beta_lambda",
    "contact_switching",
    "friction_log_fit",
    "growth_rates",
    "saturation_fit",
    "sqrt_verdict",
    "window_stats",
]

#: β_Λ band that counts as √t, and the shortest run (decades of l) that decides
SQRT_BAND = (0.47, 0.53)
MIN_DECADES = 1.0


def growth_rates(
    t: np.ndarray,
    l: np.ndarray,
    energy: np.ndarray | None = None,
    dissipation: np.ndarray | None = None,
    dt: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-step Λ, l̇, c_eff, κ and the energy balance (module docstring).

    ``t, l, energy``: values at the start and after every step (n + 1);
    ``dissipation``: per step ‖Δx‖²_M / Δt (n), ``dt`` per step (default diff(t)).
    Steps with Δl = 0 (stalled) give nan for c_eff and κ; rows are kept
    index-aligned with the steps (a shrinking sulcus: c_eff < 0, κ > 0).
    """
    ta, la = np.asarray(t, float), np.asarray(l, float)
    if ta.shape != la.shape or ta.ndim != 1:
        raise ValueError(
            f"t and l: expected equal 1-D shapes, got {ta.shape}, {la.shape}"
        )
    h = np.diff(ta) if dt is None else np.asarray(dt, float)
    dl = np.diff(la)
    lm = 0.5 * (la[1:] + la[:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        out = {
            "l": lm,
            "t": 0.5 * (ta[1:] + ta[:-1]),
            "Lambda": 2.0 * lm * dl / h,
            "ldot": dl / h,
        }
        grow = dl != 0
        if energy is not None:
            dE = np.diff(np.asarray(energy, float))
            out["c_eff"] = np.where(grow, -dE / (2.0 * lm * dl), np.nan)
        if dissipation is not None:
            d2 = np.asarray(dissipation, float) * h  # ‖Δx‖²_M
            out["friction"] = np.where(grow, d2 / (lm**2 * dl**2), np.nan)
            if energy is not None:
                out["balance"] = -dE / (d2 / h)
    return out


def _local_slope(x: np.ndarray, y: np.ndarray, half_width: float) -> np.ndarray:
    s = np.full(x.size, np.nan)
    for i in range(x.size):
        m = np.abs(x - x[i]) <= half_width
        if np.count_nonzero(m) >= 3 and np.ptp(x[m]) > 0:
            s[i] = np.polyfit(x[m], y[m], 1)[0]
    return s


def beta_lambda(l: np.ndarray, Lam: np.ndarray, half_width: float = 0.1) -> np.ndarray:
    """β_Λ = 1/(2 − d ln Λ/d ln l) at each step (module docstring); nan where
    Λ ≤ 0 or fewer than 3 steps lie within ± ``half_width`` decades."""
    la, L = np.asarray(l, float), np.asarray(Lam, float)
    ok = (la > 0) & (L > 0) & np.isfinite(L)
    beta = np.full(la.size, np.nan)
    if np.count_nonzero(ok) < 3:
        return beta
    x, y = np.log10(la[ok]), np.log(L[ok]) / math.log(10.0)
    s = _local_slope(x, y, half_width)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta[ok] = 1.0 / (2.0 - s)
    return beta


def window_stats(
    l: np.ndarray,
    beta: np.ndarray,
    l_lo: float,
    l_hi: float,
    band: tuple[float, float] = SQRT_BAND,
    n_log: int = 200,
) -> dict[str, Any]:
    """β_Λ on the window l_lo ≤ l ≤ l_hi: its length in decades (of the steps
    there), median, spread (min, max, 10–90 % range) and the longest run of
    consecutive steps inside ``band`` (decades of l).

    The step statistics weigh every step alike, so a stretch where l barely moves
    in many small steps (a seed relaxing, the start of a flow) dominates them;
    ``by_l`` holds the same median and 10–90 % range per decade of l instead
    (β_Λ interpolated, in the order of the steps' l, on ``n_log`` points evenly
    spaced in log l over the steps' range)."""
    la, b = np.asarray(l, float), np.asarray(beta, float)
    m = (la >= l_lo) & (la <= l_hi) & np.isfinite(b)
    out: dict[str, Any] = {
        "l_lo": float(l_lo),
        "l_hi": float(l_hi),
        "n": int(np.count_nonzero(m)),
        "window_decades": (float(math.log10(l_hi / l_lo)) if l_hi > l_lo > 0 else 0.0),
    }
    if out["n"] < 2:
        out["covered_decades"] = 0.0
        out["band_run_decades"] = 0.0
        return out
    lw, bw = la[m], b[m]
    out.update(
        covered_decades=float(math.log10(lw.max() / lw.min())),
        median=float(np.median(bw)),
        min=float(bw.min()),
        max=float(bw.max()),
        p10=float(np.percentile(bw, 10)),
        p90=float(np.percentile(bw, 90)),
    )
    order = np.argsort(lw, kind="stable")
    xl, bl = np.log10(lw[order]), bw[order]
    if xl[-1] > xl[0]:
        grid = np.linspace(xl[0], xl[-1], n_log)
        keep = np.r_[True, np.diff(xl) > 0]  # one value per distinct l
        bg = np.interp(grid, xl[keep], bl[keep])
        out["by_l"] = {
            "median": float(np.median(bg)),
            "p10": float(np.percentile(bg, 10)),
            "p90": float(np.percentile(bg, 90)),
            "in_band_decades": float(
                np.count_nonzero((bg >= band[0]) & (bg <= band[1]))
                / n_log
                * (xl[-1] - xl[0])
            ),
        }
    inside = (bw >= band[0]) & (bw <= band[1])
    best, i = 0.0, 0
    while i < bw.size:
        if inside[i]:
            j = i
            while j + 1 < bw.size and inside[j + 1]:
                j += 1
            best = max(best, abs(math.log10(lw[j] / lw[i])))
            i = j + 1
        else:
            i += 1
    out["band_run_decades"] = float(best)
    return out


def _median_by_l(l: np.ndarray, v: np.ndarray, n_log: int = 200) -> float:
    """Median of v per decade of l (v interpolated in the order of l on ``n_log``
    points evenly spaced in log l; :func:`window_stats`), or the step median
    when l does not vary."""
    order = np.argsort(l, kind="stable")
    xl, vl = np.log10(l[order]), v[order]
    if not xl[-1] > xl[0]:
        return float(np.median(v))
    keep = np.r_[True, np.diff(xl) > 0]
    grid = np.linspace(xl[0], xl[-1], n_log)
    return float(np.median(np.interp(grid, xl[keep], vl[keep])))


def sqrt_verdict(stats: dict[str, Any], min_decades: float = MIN_DECADES) -> str:
    """ "sqrt(t)" (β_Λ in the band over ≥ ``min_decades``), "not sqrt(t)" or
    "undecided (window < N decades)" from :func:`window_stats`."""
    if stats.get("covered_decades", 0.0) < min_decades:
        return (
            f"undecided (window {stats.get('covered_decades', 0.0):.2f} < "
            f"{min_decades:g} decade)"
        )
    if stats.get("band_run_decades", 0.0) >= min_decades:
        return "sqrt(t)"
    return "not sqrt(t)"


def saturation_fit(
    l: np.ndarray, Lam: np.ndarray, l_f: float, l_lo: float, u_max: float = 0.9
) -> dict[str, Any]:
    """Least squares of ln Λ = ln λ + p ln(1 − l/l_f) over l_lo ≤ l ≤ u_max l_f:
    λ, p and the rms residual of ln Λ (the alternative law of the module
    docstring)."""
    la, L = np.asarray(l, float), np.asarray(Lam, float)
    u = la / l_f
    m = (la >= l_lo) & (u <= u_max) & (L > 0) & np.isfinite(L)
    out: dict[str, Any] = {"model": "Lambda = lam (1 - l/l_f)^p", "n": int(m.sum())}
    if out["n"] < 3:
        out["ok"] = False
        return out
    x, y = np.log1p(-u[m]), np.log(L[m])
    A = np.c_[np.ones_like(x), x]
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    out.update(
        ok=True,
        lam=float(math.exp(coef[0])),
        p=float(coef[1]),
        rms_log_residual=float(np.sqrt(np.mean(r**2))),
        u_range=[float(u[m].min()), float(u[m].max())],
    )
    return out


def friction_log_fit(
    l: np.ndarray, kappa: np.ndarray, l_lo: float, l_hi: float
) -> dict[str, Any]:
    """Least squares of κ = k ln(L*/l) (κ = a − k ln l, L* = exp(a/k)) over
    l_lo ≤ l ≤ l_hi: a friction that grows logarithmically with the size, as for a
    far-field velocity ~ Λ/r, whose dissipation ∫ v² dA ~ Λ² ln(L*/l) diverges in
    2D up to the cut-off L* (the block, or the strip's thickness); then
    Λ = 4 c_eff/κ falls as 1/ln(L*/l) and l² ln(L*/l) ~ t instead of l² ~ t.
    Returns k, L*, the rms relative residual, and the same for a constant κ."""
    la, K = np.asarray(l, float), np.asarray(kappa, float)
    m = (la >= l_lo) & (la <= l_hi) & np.isfinite(K) & (K > 0)
    out: dict[str, Any] = {"model": "kappa = k ln(L*/l)", "n": int(m.sum())}
    if out["n"] < 3:
        out["ok"] = False
        return out
    x, y = np.log(la[m]), K[m]
    A = np.c_[np.ones_like(x), x]
    (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    r = (y - (a + b * x)) / y
    k = -b
    out.update(
        ok=True,
        k=float(k),
        L_star=float(math.exp(a / k)) if abs(a) < 700 * abs(k) else math.nan,
        rms_rel_residual=float(np.sqrt(np.mean(r**2))),
        constant_rms_rel_residual=float(np.sqrt(np.mean(((y - np.mean(y)) / y) ** 2))),
    )
    return out


def contact_switching(
    n_active: np.ndarray, l: np.ndarray, contact_length: np.ndarray
) -> dict[str, Any]:
    """How the self-contact grows: per-step changes of the number of active
    self-contact nodes (one at a time = rolling; several at once with a jump of l
    = snapping), and the contact length over the depth."""
    n = np.asarray(n_active, float)
    dn = np.diff(n)
    la, c = np.asarray(l, float), np.asarray(contact_length, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(la > 0, c / la, np.nan)
    changes = dn[dn != 0]
    return {
        "n_switch_steps": int(changes.size),
        "n_single_node": int(np.count_nonzero(np.abs(changes) == 1)),
        "max_nodes_per_step": int(np.max(np.abs(changes))) if changes.size else 0,
        "n_released": int(np.count_nonzero(changes < 0)),
        "contact_over_depth": ratio,
    }


def analyse_growth(
    t: np.ndarray,
    l: np.ndarray,
    *,
    l_lo: float,
    l_hi: float,
    energy: np.ndarray | None = None,
    dissipation: np.ndarray | None = None,
    dt: np.ndarray | None = None,
    l_f: float | None = None,
    half_width: float = 0.1,
    shrinking: bool = False,
) -> dict[str, Any]:
    """Everything of the module docstring for one trajectory on the window
    l_lo ≤ l ≤ l_hi: the per-step series (``series``: l, t, Λ, β_Λ, c_eff, κ,
    balance), β_Λ's statistics and the verdict, Λ's plateau (median on the
    window, by step and per decade of l: ``Lambda_plateau_by_l``) and spread,
    the medians of c_eff and κ there, and, given ``l_f``, the saturation law's
    fit. ``shrinking``: a vanishing sulcus (l ∝ (t0 − t)^β), whose
    Λ is negative: −Λ is analysed."""
    g = growth_rates(t, l, energy, dissipation, dt)
    Lam = -g["Lambda"] if shrinking else g["Lambda"]
    beta = beta_lambda(g["l"], Lam, half_width)
    stats = window_stats(g["l"], beta, l_lo, l_hi)
    m = (g["l"] >= l_lo) & (g["l"] <= l_hi) & (Lam > 0)
    out: dict[str, Any] = {
        "window": stats,
        "verdict": sqrt_verdict(stats),
        "half_width_decades": half_width,
    }
    if np.any(m):
        Lw = Lam[m]
        out["Lambda_plateau"] = float(np.median(Lw))
        out["Lambda_range"] = [float(Lw.min()), float(Lw.max())]
        out["Lambda_plateau_by_l"] = _median_by_l(g["l"][m], Lw)
        for k in ("c_eff", "friction", "balance"):
            if k in g:
                v = g[k][m]
                ok = np.isfinite(v)
                if np.any(ok):
                    out[f"{k}_median"] = float(np.median(v[ok]))
                    out[f"{k}_median_by_l"] = _median_by_l(g["l"][m][ok], v[ok])
                    out[f"{k}_range"] = [float(v[ok].min()), float(v[ok].max())]
    if l_f is not None and l_f > 0:
        out["saturation"] = saturation_fit(g["l"], Lam, l_f, l_lo)
    if "friction" in g:
        out["friction_log"] = friction_log_fit(g["l"], g["friction"], l_lo, l_hi)
    series = {"l": g["l"], "t": g["t"], "Lambda": Lam, "beta_Lambda": beta}
    for k in ("c_eff", "friction", "balance"):
        if k in g:
            series[k] = g[k]
    out["series"] = series
    return out
