"""Limits of a sequence of approximations with an observed (not assumed) order.

A quantity computed at a resolution x (block size N, inverse mesh size 1/h, inverse
regularization length 1/l_r, ...) converges as

    v(x) = v_inf + a x^(-q),    x -> infinity,

with v_inf, a and q unknown (generalized Richardson extrapolation). Three values
determine the model exactly (:func:`three_point_limit`: q from the ratio of
successive differences, Aitken's delta-squared for geometric x); more are fitted
by least squares (:func:`power_law_fit`, in the small parameter h = 1/x, as
v_inf + c h^q). The scenes decide which values enter and what error bar to quote
(:func:`solver.scenes.halfspace.extrapolate_block`,
:func:`solver.scenes.strip.extrapolate_B`). Units are those of v.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq, curve_fit

__all__ = ["power_law", "power_law_fit", "three_point_limit"]


def three_point_limit(x: ArrayLike, v: ArrayLike) -> tuple[float, float]:
    """v_inf and q of v = v_inf + a x^(-q) through three points (x ascending).

    q solves (x0^-q - x1^-q) / (x1^-q - x2^-q) = (v0 - v1) / (v1 - v2) in
    [0.05, 8] (Brent); raises ValueError if the differences are zero or change sign
    (no asymptotic range) or no such q exists.
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    d1, d2 = v[0] - v[1], v[1] - v[2]
    if d1 == 0 or d2 == 0 or np.sign(d1) != np.sign(d2):
        raise ValueError("non-monotone")

    def ratio(q: float) -> float:
        t = x ** (-q)
        return (t[0] - t[1]) / (t[1] - t[2]) - d1 / d2

    q = brentq(ratio, 0.05, 8.0)
    t = x ** (-q)
    a = d2 / (t[1] - t[2])
    return float(v[2] - a * t[2]), float(q)


def power_law(h: np.ndarray, v_inf: float, c: float, q: float) -> np.ndarray:
    """The model v_inf + c h^q in the small parameter h = 1/x."""
    return v_inf + c * h**q


def power_law_fit(
    h: ArrayLike, v: ArrayLike, p0: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Least-squares (v_inf, c, q) of :func:`power_law` from the start ``p0``
    (``scipy.optimize.curve_fit``), with the standard errors from its covariance
    (scaled by the residual variance; None with fewer than four values, where the
    fit is exact and no error is known) and the residuals v - model. Raises
    RuntimeError or ValueError if the fit does not converge."""
    h = np.asarray(h, dtype=float)
    v = np.asarray(v, dtype=float)
    p, cov = curve_fit(power_law, h, v, p0=p0, maxfev=20000)
    err: Any = None
    if h.size >= 4 and np.all(np.isfinite(cov)):
        err = np.sqrt(np.diag(cov))
    return p, err, v - power_law(h, *p)
