"""Small continuation problems with exact answers, shared by the continuation and
corrector tests (importable by name: ``tests`` is on pytest's ``pythonpath``).

* :class:`SCurve`: f(z, lam) = z^3 - z + lam, folds at z = +-1/sqrt(3),
  lam = +-2/(3 sqrt 3) (``Z_FOLD``, ``LAM_FOLD``);
* :class:`TwoDof`: the gradient of V = x^4/4 - x^2/2 + k/2 (y - a x)^2 + lam (x + y),
  equilibria x^3 - x + (1 + a) lam = 0, y = a x - lam/k; as the continuation protocol
  at any lam and as a Lagrangian at ``lam_fixed`` (``gradient``/``hessian``, for the
  KKT and Dirichlet methods of :func:`solver.newton.newton`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

Z_FOLD = 1.0 / math.sqrt(3.0)
LAM_FOLD = 2.0 / (3.0 * math.sqrt(3.0))


class SCurve:
    """f(z, lam) = z^3 - z + lam (gradient of z^4/4 - z^2/2 + lam z): lam = z - z^3,
    the upper branch's fold at (Z_FOLD, LAM_FOLD), the lower one's at (-Z_FOLD,
    -LAM_FOLD)."""

    def residual(self, z, lam, active):
        return z**3 - z + lam

    def jacobian_solve(self, z, lam, active, rhs):
        return rhs / (3 * z[0] ** 2 - 1)

    def dres_dparam(self, z, lam, active):
        return np.ones(1)

    def inner(self, a, b):
        return float(np.dot(a, b))


class TwoDof:
    """Gradient of V = x^4/4 - x^2/2 + k/2 (y - a x)^2 + lam (x + y) (module
    docstring)."""

    def __init__(self, lam_fixed=0.0, k=2.0, a=0.5):
        self.k, self.a, self.lam_fixed = k, a, lam_fixed

    def residual(self, z, lam, active):
        x, y = z
        k, a = self.k, self.a
        return np.array([x**3 - x - k * a * (y - a * x) + lam, k * (y - a * x) + lam])

    def jac(self, z):
        x = z[0]
        k, a = self.k, self.a
        return np.array([[3 * x**2 - 1 + k * a * a, -k * a], [-k * a, k]])

    def jacobian_solve(self, z, lam, active, rhs):
        return np.linalg.solve(self.jac(z), rhs)

    def dres_dparam(self, z, lam, active):
        return np.ones(2)

    def inner(self, a, b):
        return float(np.dot(a, b))

    def gradient(self, z):
        return self.residual(z, self.lam_fixed, None)

    def hessian(self, z):
        return sp.csr_matrix(self.jac(z))


def upper_root(lam: float) -> float:
    """The largest real root of z^3 - z + lam = 0."""
    roots = np.roots([1.0, 0.0, -1.0, lam])
    return float(np.max(roots[np.abs(roots.imag) < 1e-12].real))
