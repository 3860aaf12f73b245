"""Rayleigh surface waves on a homogeneously pre-strained incompressible half-space
(plane strain): Dowaikh & Ogden's secular equation, and its neo-Hookean closed form.

Base state (principal axes): x1 = lam X1 along the free surface, x2 = X2 / lam
normal to it, x3 = X3; the surface x2 = 0 is traction free (sigma_2 = 0), the
half-space is x2 < 0. Small motions u(x1, x2, t) superposed on it are governed by the
instantaneous moduli (Dowaikh & Ogden 1990, IMA J. Appl. Math. 45, 75)

    alpha = A_1212,   gamma = A_2121,   2 beta = A_1111 + A_2222 - 2 A_1122 - 2 A_1221.

With the stream function psi (u1 = psi_,2, u2 = -psi_,1) the bulk equation is

    alpha psi_,1111 + 2 beta psi_,1122 + gamma psi_,2222 = rho (psi_,11 + psi_,22)_,tt,

a wave psi = exp(k s x2) exp(i k (x1 - v t)) needs
gamma s^4 - (2 beta - X) s^2 + (alpha - X) = 0 with X = rho v^2, and the two decaying
roots s1, s2 (Re s > 0) with the traction-free conditions give the secular equation

    gamma (alpha - X) + (2 beta + 2 gamma - 2 sigma_2 - X) sqrt(gamma (alpha - X))
        = (gamma - sigma_2)^2,                       0 <= X < alpha,     (D&O)

whose root X_R is the squared Rayleigh speed: the wave is non-dispersive (no length
scale), every wavenumber travels at v_R = sqrt(X_R / rho).

Neo-Hookean, W = (mu/2)(|F|^2 - 3): alpha = mu lam^2, gamma = mu / lam^2,
2 beta = alpha + gamma, and the base pressure p = gamma makes sigma_2 = 0. Then
s1 = 1 and s2 = sqrt((alpha - X)/gamma), and (D&O) becomes, in s = s2,

    s^3 + s^2 + 3 s - 1 = 0,   s_* = 0.2955977...   (independent of lam),

so that (derived here from the incremental energy (mu/2) sum_ij lam_j^2 H_ij^2 -
p det H, H = grad_x u, and checked against (D&O) in the tests)

    rho v_R^2 = mu (lam^2 - s_*^2 / lam^2).                                (NH)

At lam = 1, rho v_R^2 / mu = 1 - s_*^2 = 0.9126..., the root of the classical
incompressible Rayleigh cubic eta^3 - 8 eta^2 + 24 eta - 16 = 0 (v_R = 0.9553 of the
shear speed sqrt(mu/rho)); v_R = 0 at lam^2 = s_*, lam_B = sqrt(s_*) = 0.5436890
(Biot's critical stretch, :data:`solver.scenes.biot.LAMBDA_BIOT`), and for
lam < lam_B, X_R < 0: omega = +-i k sqrt(-X_R/rho), a growth rate proportional to the
wavenumber (unbounded: the complementing condition fails).

Units: moduli in mu, speeds in sqrt(mu/rho); the wavenumber k is that of the CURRENT
configuration (k_X = lam k along the reference surface).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize as so

from .errors import SolverInputError


def _cubic_root() -> float:
    """s_*: the real root of s^3 + s^2 + 3 s - 1 = 0 (the only one)."""
    r = np.roots([1.0, 1.0, 3.0, -1.0])
    return float(np.real(r[np.argmin(np.abs(np.imag(r)))]))


#: the neo-Hookean decay exponent of the second partial wave (independent of lam)
S_STAR = _cubic_root()
#: rho v_R^2 / mu of the unstrained incompressible half-space (classical Rayleigh)
ETA_RAYLEIGH = 1.0 - S_STAR**2
#: Biot's critical stretch of the neo-Hookean half-space: v_R(lam_B) = 0
LAMBDA_BIOT = math.sqrt(S_STAR)


def secular(X: float, alpha: float, beta: float, gamma: float, sigma2: float = 0.0):
    """Left minus right side of Dowaikh & Ogden's secular equation at X = rho v^2
    (module docstring); zero at the Rayleigh wave. Defined for X <= alpha."""
    root = math.sqrt(gamma * (alpha - X))
    return (
        gamma * (alpha - X)
        + (2.0 * beta + 2.0 * gamma - 2.0 * sigma2 - X) * root
        - (gamma - sigma2) ** 2
    )


def neohookean_moduli(lam: float, mu: float = 1.0) -> tuple[float, float, float]:
    """(alpha, beta, gamma) of the incompressible neo-Hookean solid at stretch lam
    along the surface and 1/lam normal to it (plane strain)."""
    _check_stretch(lam)
    alpha, gamma = mu * lam**2, mu / lam**2
    return alpha, 0.5 * (alpha + gamma), gamma


def squared_speed(
    alpha: float, beta: float, gamma: float, sigma2: float = 0.0, X_min: float = -1e6
) -> float:
    """X_R = rho v_R^2: the root of the secular equation in [X_min, alpha) (Brent).

    Raises :class:`SolverInputError` when the moduli are not positive or the
    equation has no sign change on the interval (no surface wave there)."""
    if not (alpha > 0 and gamma > 0):
        raise SolverInputError(
            f"alpha, gamma: expected positive moduli, got {alpha!r}, {gamma!r}"
        )
    f_hi = secular(alpha, alpha, beta, gamma, sigma2)  # = -(gamma - sigma2)^2 <= 0
    lo = min(0.0, alpha) - 1e-3 * abs(alpha)
    while secular(lo, alpha, beta, gamma, sigma2) <= 0.0 and lo > X_min:
        lo = alpha - 4.0 * (alpha - lo)
    f_lo = secular(lo, alpha, beta, gamma, sigma2)
    if not (f_lo > 0.0 >= f_hi):
        raise SolverInputError(
            "secular equation: no root in "
            f"[{lo:.3g}, {alpha:.3g}] (alpha={alpha}, beta={beta}, gamma={gamma})"
        )
    if f_hi == 0.0:
        return float(alpha)
    return float(so.brentq(secular, lo, alpha, args=(alpha, beta, gamma, sigma2),
                           xtol=1e-15, rtol=4 * np.finfo(float).eps))  # fmt: skip


def neohookean_squared_speed(lam: float, mu: float = 1.0, rho: float = 1.0) -> float:
    """v_R^2 = (mu/rho)(lam^2 - s_*^2/lam^2) (the closed form (NH)); negative below
    Biot's stretch."""
    _check_stretch(lam)
    return mu / rho * (lam**2 - S_STAR**2 / lam**2)


def neohookean_speed(lam: float, mu: float = 1.0, rho: float = 1.0) -> float:
    """The Rayleigh speed v_R (sqrt(mu/rho) units by default) at stretch lam; 0 at
    and below Biot's stretch (the wave does not propagate: it grows)."""
    return math.sqrt(max(neohookean_squared_speed(lam, mu, rho), 0.0))


def neohookean_speed_from_strain(strain: float) -> float:
    """v_R / sqrt(mu/rho) at the compressive surface strain 1 - lam."""
    return neohookean_speed(1.0 - float(strain))


def _check_stretch(lam: float) -> None:
    if not (np.isfinite(lam) and lam > 0):
        raise SolverInputError(f"lam: expected a positive stretch, got {lam!r}")
