"""Pointwise plane-strain incompressible neo-Hookean densities and exact derivatives.

Dimensionless (shear modulus mu0 = 1). At each quadrature point, with the deformation
gradient F = I + grad u (2x2), J = det F and the pressure p, the augmented Lagrangian
density is

    w(F, p) = 1/2 (|F|^2 - 2) - p (J - 1) + (kappa/2) (J - 1)^2,

where the consistent augmentation (kappa/2)(J - 1)^2 vanishes, with its first
variation, on incompressible fields (kappa >= 0). Its derivatives are

    dw/dF   = F + (kappa (J - 1) - p) cof F,             cof F = [[F22, -F21],
                                                                   [-F12, F11]]
    d2w/dF2 = I (x) I + (kappa (J - 1) - p) d2J + kappa cof F (x) cof F,
    dw/dp   = -(J - 1),   d2w/dF dp = -cof F,   d2w/dp2 = 0,

with the constant second derivative of the 2x2 determinant d2J (d2J/dF11 dF22 = 1,
d2J/dF12 dF21 = -1). F is flattened row-major, (F11, F12, F21, F22). Every function is
vectorized over leading axes (elements, quadrature points).
"""

from __future__ import annotations

import numpy as np

#: d2J/dF_a dF_b for the row-major flattening (F11, F12, F21, F22).
D2J = np.array(
    [
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
    ]
)


def det(F: np.ndarray) -> np.ndarray:
    """J = det F for F of shape (..., 2, 2)."""
    return F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]


def cofactor(F: np.ndarray) -> np.ndarray:
    """cof F = dJ/dF = J F^{-T} for F of shape (..., 2, 2)."""
    C = np.empty_like(F)
    C[..., 0, 0] = F[..., 1, 1]
    C[..., 0, 1] = -F[..., 1, 0]
    C[..., 1, 0] = -F[..., 0, 1]
    C[..., 1, 1] = F[..., 0, 0]
    return C


def stored_density(F: np.ndarray) -> np.ndarray:
    """Neo-Hookean plane-strain stored energy density 1/2 (|F|^2 - 2) (units mu0)."""
    return 0.5 * (np.sum(F * F, axis=(-2, -1)) - 2.0)


def density(F: np.ndarray, p: np.ndarray, kappa: float = 0.0) -> np.ndarray:
    """Augmented Lagrangian density w(F, p) (see the module docstring)."""
    g = det(F) - 1.0
    return stored_density(F) - p * g + 0.5 * kappa * g * g


def first_derivatives(
    F: np.ndarray, p: np.ndarray, kappa: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(dw/dF, dw/dp): the first Piola stress P = F + (kappa (J-1) - p) cof F, shape
    (..., 2, 2), and -(J - 1), shape (...)."""
    g = det(F) - 1.0
    P = F + (kappa * g - p)[..., None, None] * cofactor(F)
    return P, -g


def second_derivative_terms(
    F: np.ndarray, p: np.ndarray, kappa: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(s, cof F) with d2w/dF2 = I + s D2J + kappa cof (x) cof and d2w/dF dp =
    -cof F: s = kappa (J - 1) - p, shape (...), and cof F, shape (..., 2, 2) — the
    terms an assembly that knows D2J's structure needs (:mod:`solver.mixed`)."""
    return kappa * (det(F) - 1.0) - p, cofactor(F)


def second_derivatives(
    F: np.ndarray, p: np.ndarray, kappa: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(d2w/dF2, d2w/dF dp) flattened row-major: shapes (..., 4, 4) and (..., 4).

    d2w/dF2 = I + (kappa (J-1) - p) D2J + kappa cof (x) cof; d2w/dF dp = -cof F;
    d2w/dp2 = 0.
    """
    s, C = second_derivative_terms(F, p, kappa)
    c = C.reshape(F.shape[:-2] + (4,))
    A = s[..., None, None] * D2J + kappa * c[..., :, None] * c[..., None, :]
    A = A + np.eye(4)
    return A, -c
