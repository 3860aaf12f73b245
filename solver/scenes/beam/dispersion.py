"""Exact incremental (Biot) dispersion relation of a homogeneously compressed
incompressible neo-Hookean layer in plane strain with both faces traction-free.

Reference layer X1 in [0, L], X2 in [0, H] (lengths in H, mu0 = 1), compressed
homogeneously, x1 = lam X1, x2 = X2 / lam, pressure p0 = 1 / lam^2, strain
eps = 1 - lam = Delta / L. Derivation (reference configuration, so k and h below
are REFERENCE wavenumber and half-thickness):

Second variation of L = int 1/2 (|F|^2 - 2) - p (J - 1) at (F0, p0), F0 =
diag(lam, 1/lam), in (v, q):

    Q = int |grad v|^2 - p0 2 det(grad v) - 2 q (v1,1 / lam + lam v2,2),

linearized incompressibility v1,1 / lam + lam v2,2 = 0, solved by a stream
function: v1 = lam phi,2, v2 = -phi,1 / lam. The bulk equations
-lap v1 + q,1 / lam = 0, -lap v2 + lam q,2 = 0 give, eliminating q,

    lap (lam^2 phi,22 + lam^-2 phi,11) = 0.

The frictionless end plates (v1 = 0 and zero incremental shear traction
Pdot21 = v2,1 + p0 v1,2 on X1 = 0, L) are met EXACTLY by phi = f(Y) sin(k X1),
k = n pi / L, n = 1, 2, ... (then v1 ~ sin, v2 ~ cos, and Pdot21 ~ sin vanishes at
both ends). The ODE (D^2 - k^2)(lam^2 D^2 - lam^-2 k^2) f = 0 has the exponents
+-k and +-b k, b = 1 / lam^2, so with Y = X2 - H/2, h = H/2,

    flexural (antisymmetric, u2 even in Y):  f = A cosh(k Y) + C cosh(b k Y),
    necking  (symmetric,     u2 odd in Y):   f = A sinh(k Y) + C sinh(b k Y).

Incremental Piola traction Pdot = grad v - p0 dcof[grad v] - q cof F0 on the faces
(normal e2), with the skin (B/2) int |d^2 x / dS^2|^2 dS on each face adding
B d^4 v / dX1^4 = B k^4 v:

    shear   Pdot12 + B k^4 v1 = 0:  f'' + k^2 b^2 f + B k^4 f' = 0,
    normal  Pdot22 + B k^4 v2 = 0:  f''' - k^2 (1 + 2 b^2) f' - B k^6 b^2 f = 0,

(q = -(lam^2 / k)(f''' - k^2 f') cos(k X1) from the first bulk equation) at Y = h;
the face Y = -h follows by parity. For B = 0 the 2 x 2 determinants are

    flexural:  (1 + b^2)^2 tanh(b k h) = 4 b^3 tanh(k h),
    necking:   (1 + b^2)^2 tanh(k h)   = 4 b^3 tanh(b k h).

Limits (tested): k h -> inf gives (1 + b^2)^2 = 4 b^3, i.e. (lam - 1)(lam^3 + lam^2 +
lam - 1) = 0, Biot's surface instability lam_B = 0.5436890 (strain 0.4563110), for
both families; k h -> 0 in the flexural family gives the plane-strain Euler strain
eps = (k H)^2 / 12 (E' = 4 mu, I = H^3 / 12, load lam^2 - lam^-2 ~ -4 eps), for
these ends the guided-guided column (end rotation prevented, lateral sliding free):
effective length L for n = 1, mode u2 ~ cos(pi X1 / L). The finite-thickness
correction follows from the series of the flexural relation in x = k h with
b = 1 + a1 x^2 + a2 x^4: the x^5 coefficient 4 a1 (3 a1 - 2) / 3 gives a1 = 2/3, the
x^7 one a2 = 16/45 (series by sympy), so

    eps = 1 - b^(-1/2) = (k H)^2 / 12 * [1 + (k H)^2 / 120 + O((k H)^4)]

(tested against the roots). The flexural critical
strains increase with k H toward the Biot strain from below (the accumulation of
the sub-critical buckling modes, SI sec. E), the necking ones decrease toward it
from above. b = 1 is a trivial root of both relations (the two exponents merge);
it is divided out.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize as so

from solver.errors import SolverInputError

BIOT_STRETCH = 0.5436890126920764  # real root of lam^3 + lam^2 + lam - 1
BIOT_STRAIN = 1.0 - BIOT_STRETCH
FAMILIES = ("flexural", "necking")
LAM_MIN = 0.05  # stretches searched: (LAM_MIN, 1)


def _matrix(lam: float, kh: float, family: str, Bk3: float) -> np.ndarray:
    """2 x 2 boundary matrix (rows: shear, normal; columns: A, C), divided by the
    powers of k, for k h = ``kh`` and Bk3 = B k^3 (the skin in units of k)."""
    b = 1.0 / lam**2
    # each column divided by cosh(s k h) (no overflow): cosh -> 1, sinh -> tanh
    if family == "flexural":
        ev, od = (lambda x: 1.0), math.tanh  # f even, f' odd
    elif family == "necking":
        ev, od = math.tanh, (lambda x: 1.0)
    else:
        raise SolverInputError(f"family: expected one of {FAMILIES}, got {family!r}")
    out = np.empty((2, 2))
    for j, s in enumerate((1.0, b)):
        f, f1 = ev(s * kh), s * od(s * kh)
        f2, f3 = s**2 * f, s**3 * od(s * kh)
        out[0, j] = f2 + b**2 * f + Bk3 * f1
        out[1, j] = f3 - (1.0 + 2.0 * b**2) * f1 - Bk3 * b**2 * f
    return out


def dispersion(
    lam: float, kH: float, family: str = "flexural", B: float = 0.0, H: float = 1.0
) -> float:
    """Determinant of the boundary matrix (columns scaled by 1 / cosh) divided by
    (b - 1): zero at a critical stretch ``lam`` of wavenumber k
    (``kH`` = k H). ``B`` in mu0 H^3 (with ``H`` the thickness in the same unit)."""
    kh = 0.5 * kH
    k = kH / H
    b = 1.0 / lam**2
    if abs(b - 1.0) < 1e-12:
        raise SolverInputError("lam: the relation is degenerate at lam = 1")
    M = _matrix(lam, kh, family, B * k**3)
    return float(np.linalg.det(M) / (b - 1.0))


def critical_stretches(
    kH: float,
    family: str = "flexural",
    B: float = 0.0,
    H: float = 1.0,
    n_scan: int = 400,
) -> list[float]:
    """All critical stretches in (LAM_MIN, 1) of wavenumber k H, descending (from
    lam = 1 down): sign changes of :func:`dispersion` on a scan of n_scan points
    (geometric in 1 - lam, so that the Euler root near lam = 1 is bracketed), refined
    by Brent's method to 1e-14."""
    if not (np.isfinite(kH) and kH > 0):
        raise SolverInputError(f"kH: expected a wavenumber > 0, got {kH}")
    eps = np.geomspace(1e-7, 1.0 - LAM_MIN, n_scan)
    lams = 1.0 - eps
    vals = np.array([dispersion(x, kH, family, B, H) for x in lams])
    roots = []
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        roots.append(
            so.brentq(
                lambda x: dispersion(x, kH, family, B, H),
                lams[i + 1],
                lams[i],
                xtol=1e-14,
                rtol=1e-14,
            )
        )
    return roots


def critical_strain(
    kH: float, family: str = "flexural", B: float = 0.0, H: float = 1.0
) -> float:
    """Smallest critical strain 1 - lam of wavenumber k H (nan if none in the
    scanned range)."""
    r = critical_stretches(kH, family, B, H)
    return 1.0 - r[0] if r else math.nan


def euler_strain(kH: float, corrected: bool = False) -> float:
    """Plane-strain incompressible Euler strain (k H)^2 / 12 of the slender limit
    (E' = 4 mu0; k = n pi / L for these guided ends); ``corrected``: times the
    finite-thickness factor 1 + (k H)^2 / 120 (module docstring)."""
    e = kH**2 / 12.0
    return e * (1.0 + kH**2 / 120.0) if corrected else e


def beam_thresholds(
    aspect: float, n_modes: int, B: float = 0.0, strain_max: float = 1.0 - LAM_MIN
) -> list[dict]:
    """Critical strains of the straight beam of aspect L/H = ``aspect`` (H = 1):
    every root of both families for mode numbers n = 1 .. n_modes (k = n pi / L),
    sorted by strain, below ``strain_max``. Each entry: strain, n, family."""
    if not (np.isfinite(aspect) and aspect > 0):
        raise SolverInputError(f"aspect: expected L/H > 0, got {aspect}")
    out = []
    for n in range(1, int(n_modes) + 1):
        kH = n * math.pi / aspect
        for fam in FAMILIES:
            for lam in critical_stretches(kH, fam, B):
                if 1.0 - lam <= strain_max:
                    out.append({"strain": 1.0 - lam, "n": n, "family": fam})
    return sorted(out, key=lambda e: e["strain"])
