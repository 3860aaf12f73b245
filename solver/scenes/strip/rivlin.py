"""Rivlin's exact pure bending of the strip (neo-Hookean, incompressible): the
radii and the (u, p) fields that start the loading path into the horseshoe.

The closed form is :mod:`solver.rivlin` (:func:`~solver.rivlin.rivlin_radii`,
:class:`~solver.rivlin.RivlinBending`); this module places it in the strip's frame.
Lengths in L_s, pressure in mu0.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from solver.rivlin import RivlinBending, rivlin_radii

__all__ = ["rivlin_fields", "rivlin_radii"]


def rivlin_fields(
    alpha: float, W: float
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(u_fun, p_fun) of Rivlin's state of the strip of thickness W bent to curvature
    angle alpha per unit length, X1 along the strip, X2 the depth below the outer
    face: x1 = r sin(alpha X1), x2 = r_o - r cos(alpha X1), r(X2) = sqrt(r_o^2 -
    2 X2/alpha); p = lambda_r^2 - sigma_rr from the radial equilibrium
    d sigma_rr/dr = (sigma_tt - sigma_rr)/r, sigma = F F^T - p I, sigma_rr(r_o) = 0
    (:meth:`RivlinBending.radius_at_depth`, :meth:`RivlinBending.pressure_at_radius`).
    """
    bent = RivlinBending(alpha, W)
    r_o = bent.r_o

    def u_fun(X):
        r = bent.radius_at_depth(X[1])
        th = alpha * X[0]
        return np.array([r * np.sin(th) - X[0], r_o - r * np.cos(th) - X[1]])

    def p_fun(X):
        return bent.pressure_at_radius(bent.radius_at_depth(X[1]))

    return u_fun, p_fun
