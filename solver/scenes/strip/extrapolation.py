"""The limit B -> 0 of a strain from a family of diagrams (observed order)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from solver.extrapolation import power_law_fit


def extrapolate_B(
    B: Sequence[float], values: Sequence[float], B_max: float = math.inf
) -> dict[str, Any]:
    """Limit B -> 0 of a strain, with the order of convergence estimated from the
    data (no assumed exponent), over the values with B <= ``B_max`` (the asymptotic
    range; all of them if fewer than two qualify).

    Model s(B) = s0 + c l^q with l = B^(1/3) the regularization length (L_s units),
    fitted by least squares with q free (:func:`solver.extrapolation.power_law_fit`;
    standard errors from its covariance, scaled by the residual variance) when at
    least four values qualify; with three the model is solved exactly (no error
    known); with two only a plateau is reported. The fit is used (``method`` "power
    law") when the data are monotone in B, it converges with 0.1 <= q <= 10 and its
    limit lies within 3 last changes of the smallest-B value; else ``method`` is
    "plateau" (e.g. data that level off and turn up): the limit is the value at the
    smallest B and its error the last change between the two smallest B (the data
    have not shown a convergence order). ``residuals`` (data - model) are returned
    for the charts.
    """
    Bu, y = _asymptotic_range(B, values, B_max)
    out: dict[str, Any] = {
        "fit": "s0 + c l_r^q, q estimated",
        "n": int(Bu.size),
        "B_used": Bu.tolist(),
        "limit": None,
        "stderr": None,
    }
    if Bu.size < 2:
        out["note"] = "needs at least two B values"
        return out
    l = Bu ** (1.0 / 3.0)
    plateau, last_change = float(y[-1]), float(abs(y[-1] - y[-2]))
    out.update(plateau=plateau, last_change=last_change)
    fit = None
    if Bu.size >= 3:
        try:
            fit = power_law_fit(l, y, p0=(plateau, (y[0] - plateau) / l[0], 1.0))
        except (RuntimeError, ValueError):
            fit = None
    if fit is not None:
        (s0, c, q), err, resid = fit
        out.update(
            power_law={
                "limit": float(s0), "slope": float(c), "exponent_in_l_r": float(q),
                "limit_stderr": None if err is None else float(err[0]),
                "exponent_stderr": None if err is None else float(err[2]),
            },
            residuals=resid.tolist(),
        )  # fmt: skip
        if _converging(y, s0, q, plateau, last_change):
            out.update(
                method="power law", limit=float(s0), slope=float(c),
                exponent_in_l_r=float(q),
                stderr=None if err is None else float(err[0]),
            )  # fmt: skip
            return out
    out.update(method="plateau", limit=plateau, stderr=last_change)
    return out


def _asymptotic_range(
    B: Sequence[float], values: Sequence[float], B_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """The finite values with B <= B_max (all finite ones if fewer than two
    qualify), in descending B."""
    Ba = np.asarray(B, float)
    y_all = np.asarray(values, float)
    ok = np.isfinite(y_all)
    if np.count_nonzero(ok & (Ba <= B_max)) >= 2:
        ok &= Ba <= B_max
    order = np.argsort(Ba[ok])[::-1]
    return Ba[ok][order], y_all[ok][order]


def _converging(
    y: np.ndarray, s0: float, q: float, plateau: float, last_change: float
) -> bool:
    """Whether a fitted power law describes the data: monotone in B, 0.1 <= q <= 10,
    and its limit within 3 last changes of the smallest-B value."""
    steps = np.diff(y)
    monotone = bool(np.all(steps > 0) or np.all(steps < 0))
    return (
        monotone
        and 0.1 <= q <= 10.0
        and abs(s0 - plateau) <= 3.0 * max(last_change, 1e-12)
    )
