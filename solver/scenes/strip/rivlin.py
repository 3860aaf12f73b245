"""Rivlin's exact pure bending of the strip (neo-Hookean, incompressible): the
radii and the (u, p) fields that start the loading path into the horseshoe.

Lengths in L_s, pressure in mu0.
"""

from __future__ import annotations

import math

import numpy as np


def rivlin_radii(alpha: float, W: float) -> tuple[float, float]:
    """Outer and inner radii of Rivlin's pure bending of a neo-Hookean strip of
    thickness W to curvature angle alpha per unit reference length.

    Incompressibility: r^2 = r_o^2 - 2 X2/alpha; traction-free curved surfaces:
    lambda_o lambda_i = 1 with lambda = alpha r (hoop stretch).
    """
    a = W / alpha + math.sqrt((W / alpha) ** 2 + 1.0 / alpha**4)
    r_o = math.sqrt(a)
    r_i = math.sqrt(a - 2.0 * W / alpha)
    return r_o, r_i


def rivlin_fields(alpha: float, W: float):
    """(u_fun, p_fun) of Rivlin's state: x1 = r sin(alpha X1), x2 = r_o - r cos(alpha
    X1), r(X2) = sqrt(r_o^2 - 2 X2/alpha); p from the radial equilibrium
    d sigma_rr/dr = (sigma_tt - sigma_rr)/r, sigma = F F^T - p I, sigma_rr(r_o) = 0."""
    r_o, _ = rivlin_radii(alpha, W)

    def radius(X2):
        return np.sqrt(r_o**2 - 2.0 * X2 / alpha)

    def u_fun(X):
        r = radius(X[1])
        th = alpha * X[0]
        return np.array([r * np.sin(th) - X[0], r_o - r * np.cos(th) - X[1]])

    def p_fun(X):
        lam = alpha * radius(X[1])
        lam_o = alpha * r_o
        srr = 0.5 * (lam**2 + lam**-2) - 0.5 * (lam_o**2 + lam_o**-2)
        return lam**-2 - srr

    return u_fun, p_fun
