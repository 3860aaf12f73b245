"""The self-similar growth law of a sulcus, tested on a computed trajectory.

The paper's form (main text; SI sec. E): after a transient,

    x(X, t) = x_s(X, Δ*) + √(λ t) v*(X / √(λ t)),

so every length of the sulcus grows as t^½ and the profiles collapse when the
displacement from the fold state and the reference abscissa are both divided by
the sulcus size. Here the size is l(t) (the sulcus depth of
:mod:`solver.flow.strip_flow`, L_s) and

- :func:`power_law_fit` fits l = a (t − t0)^β on the intermediate range
  l_lo ≤ l ≤ l_hi (after the transient, before saturation at the equilibrium
  sulcus), t0 the nucleation time, by least squares on log l (β, its standard error
  from the covariance scaled by the residual variance, the residual rms in log l);
- :func:`collapse` rescales the upper-surface profiles of that range,
  ξ = X1/l, v = (x − x_s)/l, onto one ξ grid and measures their spread (rms
  deviation from the mean curve over the max of |mean|), beside the spread of the
  same curves unscaled (divided by their common maximum) for comparison.

Time in η L_s²/μ0 (see :mod:`solver.flow.integrator`); λ = l²/(t − t0) at β = ½.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["collapse", "growth_window", "power_law_fit", "transient_time"]


def growth_window(l: np.ndarray, l_lo: float, l_hi: float) -> np.ndarray:
    """Indices of the growth range: from the first sample with l ≥ ``l_lo`` up to
    (excluding) the first later sample with l > ``l_hi`` (before saturation)."""
    la = np.asarray(l, float)
    above = np.flatnonzero(la >= l_lo)
    if above.size == 0:
        return np.zeros(0, dtype=int)
    i0 = int(above[0])
    over = np.flatnonzero(la[i0:] > l_hi)
    i1 = i0 + int(over[0]) if over.size else la.size
    return np.arange(i0, i1)


def transient_time(t: np.ndarray, l: np.ndarray, l_lo: float) -> float:
    """First time l reaches ``l_lo`` (linear interpolation; nan if never)."""
    ta, la = np.asarray(t, float), np.asarray(l, float)
    k = np.flatnonzero(la >= l_lo)
    if k.size == 0:
        return math.nan
    i = int(k[0])
    if i == 0:
        return float(ta[0])
    f = (l_lo - la[i - 1]) / (la[i] - la[i - 1])
    return float(ta[i - 1] + f * (ta[i] - ta[i - 1]))


def _log_power_model(tt, loga, beta, t0):
    """log l of l = a (t − t0)^β, parameters (log a, β, t0); t − t0 >= 1e-300."""
    return loga + beta * np.log(np.maximum(tt - t0, 1e-300))


def _beta_t0_zero(tw: np.ndarray, y: np.ndarray) -> float:
    """The exponent of the two-parameter fit with t0 = 0 (a line in log t, on the
    window's t > 0: a window may start at t = 0); nan with fewer than 2 such samples."""
    pos = tw > 0
    return (
        float(np.polyfit(np.log(tw[pos]), y[pos], 1)[0])
        if np.count_nonzero(pos) >= 2
        else math.nan
    )


def _best_onset_fit(
    tw: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """Least-squares (log a, β, t0) and covariance of :func:`_log_power_model` on the
    window, best of several onset guesses (the log makes the cost very uneven in
    t0); None when the fit fails from every guess."""
    from scipy.optimize import curve_fit

    span = tw[-1] - tw[0]
    best = None
    for frac in (1.0, 0.3, 0.1, 0.03, 0.01, 1e-3):
        t0g = tw[0] - frac * span
        bg = np.polyfit(np.log(tw - t0g), y, 1)
        p0 = (bg[1], float(np.clip(bg[0], 0.05, 4.9)), t0g)
        try:
            p, cov = curve_fit(
                _log_power_model,
                tw,
                y,
                p0=p0,
                bounds=([-np.inf, 0.0, -np.inf], [np.inf, 5.0, tw[0] - 1e-9 * span]),
                maxfev=20000,
            )
        except (RuntimeError, ValueError):
            continue
        cost = float(np.sum((y - _log_power_model(tw, *p)) ** 2))
        if best is None or cost < best[0]:
            best = (cost, p, cov)
    return None if best is None else (best[1], best[2])


def _fit_summary(
    tw: np.ndarray, lw: np.ndarray, y: np.ndarray, p: np.ndarray, cov: np.ndarray
) -> dict[str, Any]:
    """β, t0 and their standard errors, a, the rms log residual and the median of
    l²/(t − t0) of the fit (p, cov) on the window (tw, lw), y = log lw."""
    resid = y - _log_power_model(tw, *p)
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else [math.nan] * 3
    return dict(
        ok=True,
        beta=float(p[1]),
        beta_stderr=float(err[1]),
        t0=float(p[2]),
        t0_stderr=float(err[2]),
        a=float(math.exp(p[0])),
        rms_log_residual=float(np.sqrt(np.mean(resid**2))),
        lam_at_half=float(np.median(lw**2 / (tw - p[2]))),
    )


def _local_exponent_range(tw: np.ndarray, y: np.ndarray, t0: float) -> dict[str, Any]:
    """Range of the local exponent d log l / d log(t − t0) on the window (central
    differences over two samples each side; empty for a window of <= 4 samples): a
    window that reaches saturation lowers the fitted β below the steepest slope."""
    lt = np.log(tw - t0)
    k = 2
    if tw.size > 2 * k:
        local = (y[2 * k :] - y[: -2 * k]) / (lt[2 * k :] - lt[: -2 * k])
        return dict(
            beta_local_max=float(local.max()), beta_local_min=float(local.min())
        )
    return {}


def power_law_fit(
    t: np.ndarray, l: np.ndarray, l_lo: float, l_hi: float, *, min_points: int = 5
) -> dict[str, Any]:
    """Fit l = a (t − t0)^β on :func:`growth_window` (module docstring).

    Returns β, its standard error, t0 (< the window's first time) and its error, a,
    the residual rms of log l, the window (indices, times, l range) and also the
    two-parameter fit with t0 = 0 (``beta_t0_zero``); ``ok`` False with a ``note``
    when the window has fewer than ``min_points`` samples or the fit fails.
    """
    ta, la = np.asarray(t, float), np.asarray(l, float)
    idx = growth_window(la, l_lo, l_hi)
    out: dict[str, Any] = {
        "model": "l = a (t - t0)^beta, least squares on log l",
        "l_lo": float(l_lo),
        "l_hi": float(l_hi),
        "n": int(idx.size),
        "ok": False,
    }
    if idx.size < min_points:
        out["note"] = f"only {idx.size} samples in [l_lo, l_hi] (need {min_points})"
        return out
    tw, lw = ta[idx], la[idx]
    out.update(
        window=[int(idx[0]), int(idx[-1])], t_range=[float(tw[0]), float(tw[-1])]
    )
    y = np.log(lw)
    out["beta_t0_zero"] = _beta_t0_zero(tw, y)
    fit = _best_onset_fit(tw, y)
    if fit is None:
        out["note"] = "fit failed from every onset guess"
        return out
    p, cov = fit
    out.update(_fit_summary(tw, lw, y, p, cov))
    out.update(_local_exponent_range(tw, y, p[2]))
    return out


def collapse(
    X1: np.ndarray,
    profiles: np.ndarray,
    x_s: np.ndarray,
    l: np.ndarray,
    *,
    xi_max: float = 4.0,
    n_grid: int = 81,
) -> dict[str, Any]:
    """Rescaled profiles v = (x − x_s)/l against ξ = X1/l (module docstring).

    ``profiles``: (k, n, 2) upper-surface positions at k times with sizes ``l``
    (k,); ``X1`` (n,) their reference abscissae (sorted); ``x_s`` (n, 2) the fold
    state's. Returns the grid, the rescaled curves (k, n_grid, 2) and the spread of
    each component, scaled and unscaled.
    """
    X1 = np.asarray(X1, float)
    P = np.asarray(profiles, float)
    la = np.asarray(l, float)
    xi = np.linspace(0.0, xi_max, n_grid)
    if la.size < 2:
        return {
            "xi": xi,
            "v": np.zeros((la.size, n_grid, 2)),
            "spread_scaled": [math.nan, math.nan],
            "spread_unscaled": [math.nan, math.nan],
            "n_profiles": int(la.size),
        }
    V = np.empty((la.size, n_grid, 2))
    U = np.empty((la.size, n_grid, 2))
    for k in range(la.size):
        d = P[k] - x_s
        for c in range(2):
            V[k, :, c] = np.interp(xi, X1 / la[k], d[:, c] / la[k])
            U[k, :, c] = np.interp(xi * la[-1], X1, d[:, c])

    def spread(A: np.ndarray) -> list[float]:
        mean = A.mean(axis=0)
        out = []
        for c in range(2):
            s = float(np.max(np.abs(mean[:, c])))
            dev = np.sqrt(np.mean((A[:, :, c] - mean[:, c]) ** 2))
            out.append(float(dev / s) if s > 0 else math.nan)
        return out

    Un = U / np.max(np.abs(U), axis=(0, 1))
    return {
        "xi": xi,
        "v": V,
        "spread_scaled": spread(V),
        "spread_unscaled": spread(Un),
        "n_profiles": int(la.size),
    }
