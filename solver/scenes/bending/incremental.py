"""Incremental bifurcation of Rivlin's pure bending of an incompressible neo-Hookean
block: the 1D eigenproblem across the thickness (plane strain, mu0 = 1).

Base state (:class:`solver.rivlin.RivlinBending`): the block 0 <= X <= a (thickness),
|Y| <= L/2 (length) bends into the sector r_i <= r <= r_o, |theta| <= omega =
alpha L / 2, with hoop stretch lam = alpha r, radial stretch 1/lam, left
Cauchy-Green tensor b = diag(lam^-2, lam^2) in the polar basis (e_r, e_theta),
Cauchy stress sigma = b - p I and p(r) = lam^-2 - sigma_rr(r)
(:meth:`~solver.rivlin.RivlinBending.pressure_at_radius`). The whole state is fixed,
up to the length scale r_i, by the inner-face stretch lam_i = alpha r_i:
r_o / r_i = lam_i^-2 and alpha a = (lam_i^-2 - lam_i^2) / 2.

Increment (current configuration): displacement u(x), L = grad u
(L_ij = du_i/dx_j), pressure increment p'. From the neo-Hookean nominal stress
P = F - p F^-T, with dF = L F,

    Sigma = dP F^T = L b + p L^T - p' I,     div Sigma = 0,     tr L = 0,

(div on the second index: Piola's identity with J = 1), and the incremental traction
on a face of current normal n is Sigma n. In polar components
L_rr = u_r,r, L_rt = (u_r,t - u_t)/r, L_tr = u_t,r, L_tt = (u_t,t + u_r)/r.

Modes u_r = U(r) cos(n theta), u_t = V(r) sin(n theta), p' = Q(r) cos(n theta),
Sigma_rr = S(r) cos(n theta), Sigma_tr = T(r) sin(n theta). Eliminating Q with the
incompressibility U' = -(U + n V)/r, the Stroh form y' = A(r) y, y = (U, V, S, T), is

    U' = -(U + n V) / r
    V' = (T + p (n U + V) / r) / b_r
    S' = -(n / r) S_rt + c (U + n V) / r^2
    T' = (n / r) S_tt - (S_rt + T) / r

with S_rt = -b_t (n U + V) / r + p V' and S_tt = c (U + n V) / r + S the amplitudes
of Sigma_rt and Sigma_tt, c = b_r + b_t + 2 p, b_r = lam^-2, b_t = lam^2 (from the
polar divergence (div Sigma)_r = S_rr,r + S_rt,t / r + (S_rr - S_tt)/r,
(div Sigma)_t = S_tr,r + S_tt,t / r + (S_rt + S_tr)/r). The other family (u_r ~ sin,
u_t ~ cos) is the same system with V -> -V.

Faces r_i, r_o traction-free: S = T = 0. Ends theta = +-omega sliding (u_t = 0 and
no incremental shear traction Sigma_rt) are met exactly by u_t ~ sin(n (theta +
omega)), n 2 omega = k pi, k = 1, 2, ...: both families, mode number

    n_k(lam_i) = k pi / (alpha L) = 2 k pi eta / (lam_i^-2 - lam_i^2),  eta = a / L.

Bifurcation (the dispersion relation D(lam_i, n) = 0): the two solutions leaving
r_i traction-free, y(r_i) = e_U and e_V, give at r_o the 2 x 2 traction minor
D = S_1 T_2 - S_2 T_1. It is computed by the compound-matrix method: the bivector
Phi = y_1 y_2^T - y_2 y_1^T obeys Phi' = A Phi + Phi A^T, integrated with its norm
projected out (a positive rescaling, so the zero and the sign of Phi_34 are kept and
the exponential growth e^(n log(r_o/r_i)) of the two columns cannot swamp the minor;
the direct shooting determinant is kept as a check for moderate n). Lengths in r_i.

Checks (tests): n = 1 is a root for every lam_i (the rigid translation u = e_x);
for n -> infinity the mode lives in a layer r_i / n thick at the inner face, where
the state is a homogeneous compression lam_i with a free surface, so the neutral
stretch tends to Biot's lam_B = 0.5436890; the FE's constrained-Hessian inertia
(:mod:`solver.scenes.bending.fe`) gives the same lam_cr.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate as si
import scipy.optimize as so

from solver.errors import SolverInputError
from solver.rivlin import RivlinBending

__all__ = [
    "BlockCritical",
    "block_critical_stretch",
    "dispersion",
    "mode_number",
    "neutral_stretch",
    "stroh_matrix",
    "unit_inner_radius_state",
]

_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def _check_stretch(lam_i: float) -> float:
    if not (np.isfinite(lam_i) and 0.0 < lam_i < 1.0):
        raise SolverInputError(
            f"lam_i: expected an inner-face stretch in (0, 1), got {lam_i}"
        )
    return float(lam_i)


def unit_inner_radius_state(lam_i: float) -> RivlinBending:
    """Rivlin's state with inner-face stretch ``lam_i`` scaled to r_i = 1:
    alpha = lam_i, a = lam_i (lam_i^-4 - 1) / 2 (so r_o = lam_i^-2)."""
    lam_i = _check_stretch(lam_i)
    return RivlinBending(alpha=lam_i, a=0.5 * lam_i * (lam_i**-4 - 1.0))


def mode_number(lam_i: float, eta: float, k: int) -> float:
    """n_k = 2 k pi eta / (lam_i^-2 - lam_i^2): the angular mode number of the k-th
    sliding-end mode of a block of thickness / length ``eta`` bent to ``lam_i``."""
    lam_i = _check_stretch(lam_i)
    return 2.0 * k * math.pi * eta / (lam_i**-2 - lam_i**2)


def _coefficients(lam_i: float):
    """(alpha, C) of the unit-inner-radius state: lam = alpha r, p = (lam^-2 -
    lam^2) / 2 + C (= lam^-2 - sigma_rr, :meth:`RivlinBending.pressure_at_radius`
    written out for vectorized evaluation; a test checks they agree)."""
    state = unit_inner_radius_state(lam_i)
    return state, state.alpha, state._C()


def stroh_matrix(r, n: float, lam_i: float) -> np.ndarray:
    """A(r) of y' = A y, y = (U, V, S, T) (see the module docstring), for r (k,)
    (or a scalar) in units of r_i: shape (k, 4, 4) (or (4, 4))."""
    _, alpha, C = _coefficients(lam_i)
    r = np.asarray(r, dtype=float)
    lam = alpha * r
    br, bt = lam**-2, lam**2
    p = 0.5 * (br - bt) + C
    c = br + bt + 2.0 * p
    z = np.zeros_like(r)
    one = np.ones_like(r)
    # rows as linear forms in (U, V, S, T)
    dU = np.stack([-one / r, -n / r, z, z], -1)
    dV = np.stack([p * n / r, p / r, z, one], -1) / br[..., None]
    s_rt = -(bt / r)[..., None] * np.stack([n * one, one, z, z], -1) + p[..., None] * dV
    w = np.stack([one, n * one, z, z], -1)
    s_tt = (c / r)[..., None] * w + np.stack([z, z, one, z], -1)
    dS = -(n / r)[..., None] * s_rt + (c / r**2)[..., None] * w
    dT = (n / r)[..., None] * s_tt - (s_rt + np.stack([z, z, z, one], -1)) / r[
        ..., None
    ]
    return np.stack([dU, dV, dS, dT], -2)


def _compound_map() -> np.ndarray:
    """G (6, 6, 4, 4) with M = G : A the second compound of A: for the bivector
    Phi = y1 y2^T - y2 y1^T, Phi' = A Phi + Phi A^T is phi' = M phi on the pairs
    (i < j) of ``_PAIRS``."""
    idx = {p: m for m, p in enumerate(_PAIRS)}
    G = np.zeros((6, 6, 4, 4))

    def add(i, j, col, k, l, sign=1.0):
        # A[k, l] contributes to the component (i, j) of e_col's image
        if i == j:
            return
        if i > j:
            i, j, sign = j, i, -sign
        G[idx[(i, j)], col, k, l] += sign

    for col, (i, j) in enumerate(_PAIRS):
        for k in range(4):
            add(k, j, col, k, i)  # A_ki e_k ^ e_j
            add(i, k, col, k, j)  # A_kj e_i ^ e_k
    return G


_G = _compound_map()


def _compound_rhs(r: float, phi: np.ndarray, n: float, lam_i: float):
    M = np.einsum("abkl,kl->ab", _G, stroh_matrix(r, n, lam_i))
    d = M @ phi
    return d - (phi @ d) / (phi @ phi) * phi


@dataclass(frozen=True)
class Dispersion:
    """D(lam_i, n): the normalized traction minor Phi_34(r_o) (|Phi| = 1 at r_o,
    sign continuous in lam_i and n), the integrator's work and status."""

    value: float
    n_evaluations: int
    success: bool
    message: str


def _expm_stack(A: np.ndarray, order: int = 12) -> np.ndarray:
    """exp of a stack of small matrices (k, m, m): scaling (to norm <= 1/4), Taylor
    to ``order`` (truncation < 4^-13 / 13! ~ 1e-18 relative), squaring."""
    nrm = np.max(np.sum(np.abs(A), axis=-2), axis=-1).max()
    s = max(0, math.ceil(math.log2(max(nrm, 1e-300) / 0.25)))
    X = A / 2.0**s
    E = np.broadcast_to(np.eye(A.shape[-1]), A.shape).copy()
    term = E.copy()
    for j in range(1, order + 1):
        term = term @ X / j
        E += term
    for _ in range(s):
        E = E @ E
    return E


def _magnus(lam_i: float, n: float, steps: int) -> float:
    """Phi_34(r_o) / |Phi| by the fourth-order (two-point Gauss) Magnus integrator
    on ``steps`` equal steps in t = ln r: phi_(j+1) = expm(Omega_j) phi_j,
    Omega = h/2 (M1 + M2) + (sqrt(3) h^2 / 12) [M2, M1], M = r G : A(r)."""
    r_o = lam_i**-2
    t = np.linspace(0.0, math.log(r_o), steps + 1)
    h = t[1] - t[0]
    g = np.array([0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6])
    tq = t[:-1, None] + h * g[None, :]
    rq = np.exp(tq).ravel()
    A = stroh_matrix(rq, n, lam_i).reshape(-1, 16) * rq[:, None]
    M = (A @ _G.reshape(36, 16).T).reshape(steps, 2, 6, 6)
    M1, M2 = M[:, 0], M[:, 1]
    Om = 0.5 * h * (M1 + M2) + (math.sqrt(3) * h**2 / 12) * (M2 @ M1 - M1 @ M2)
    E = _expm_stack(Om)
    phi = np.zeros(6)
    phi[0] = 1.0
    for Ej in E:
        phi = Ej @ phi
        phi /= np.linalg.norm(phi)
    return float(phi[5])


def dispersion(
    lam_i: float,
    n: float,
    *,
    method: str = "magnus",
    steps: int = 400,
    rtol: float = 1e-11,
    atol: float = 1e-13,
) -> Dispersion:
    """The dispersion function of mode number ``n`` at inner-face stretch ``lam_i``.

    ``method``: "magnus" (default: the bivector by :func:`_magnus` on ``steps``
    steps, a smooth function of lam_i and n, error O(steps^-4)); "compound" (the
    same bivector with its norm projected out, adaptive DOP853 at ``rtol``: the
    reference for the Magnus steps, slow); "shooting" (the raw 2 x 2 determinant
    S_1 T_2 - S_2 T_1 of the two integrated columns divided by their norms; loses
    digits like e^(-2 n log(r_o / r_i)) for large n, a check for moderate n).
    """
    lam_i = _check_stretch(lam_i)
    if not (np.isfinite(n) and n > 0):
        raise SolverInputError(f"n: expected a mode number > 0, got {n}")
    r0, r1 = 1.0, lam_i**-2
    if method == "magnus":
        if int(steps) != steps or steps < 1:
            raise SolverInputError(f"steps: expected an integer >= 1, got {steps}")
        return Dispersion(_magnus(lam_i, n, int(steps)), 2 * int(steps), True, "")
    if method == "compound":
        phi0 = np.zeros(6)
        phi0[0] = 1.0  # e_U ^ e_V
        sol = si.solve_ivp(
            _compound_rhs, (r0, r1), phi0, method="DOP853", rtol=rtol, atol=atol,
            args=(n, lam_i),
        )  # fmt: skip
        phi = sol.y[:, -1]
        val = float(phi[5] / np.linalg.norm(phi))
    elif method == "shooting":

        def rhs(r, y):
            return (stroh_matrix(r, n, lam_i) @ y.reshape(4, 2)).ravel()

        y0 = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]).ravel()
        sol = si.solve_ivp(rhs, (r0, r1), y0, method="DOP853", rtol=rtol, atol=atol)
        Y = sol.y[:, -1].reshape(4, 2)
        Y = Y / np.linalg.norm(Y, axis=0)
        val = float(Y[2, 0] * Y[3, 1] - Y[2, 1] * Y[3, 0])
    else:
        raise SolverInputError(
            f"method: expected 'magnus', 'compound' or 'shooting', got {method!r}"
        )
    return Dispersion(val, int(sol.nfev), bool(sol.success), str(sol.message))


def _scan_grid(lam_hi: float, lam_lo: float, dlam: float) -> np.ndarray:
    """Descending stretches: steps of 0.05 from lam_hi down to 0.65 (the sector is
    far from any root there), then ``dlam`` down to lam_lo (included)."""
    coarse = np.arange(lam_hi, 0.6499, -0.05)
    top = min(float(coarse[-1]) - dlam if coarse.size else lam_hi, lam_hi)
    fine = np.arange(top, lam_lo, -dlam)
    grid = np.concatenate([coarse, fine])
    return np.append(grid[grid > lam_lo + 1e-12], lam_lo)


def _first_root(f, lam_hi: float, lam_lo: float, dlam: float, xtol: float):
    """First sign change of f from lam_hi downward on :func:`_scan_grid`, refined
    by Brent; (root, evaluations) or (nan, evaluations) if none."""
    lams = _scan_grid(lam_hi, lam_lo, dlam)
    calls = 0
    f_prev = f(lams[0])
    calls += 1
    for lo, hi in zip(lams[1:], lams[:-1], strict=True):
        f_lo = f(lo)
        calls += 1
        if f_lo == 0.0:
            return float(lo), calls
        if np.sign(f_lo) != np.sign(f_prev):
            root, info = so.brentq(f, lo, hi, xtol=xtol, full_output=True)
            return float(root), calls + info.function_calls
        f_prev = f_lo
    return math.nan, calls


def neutral_stretch(
    n: float,
    *,
    lam_hi: float = 0.95,
    lam_lo: float = 0.3,
    dlam: float = 0.01,
    xtol: float = 1e-12,
    steps: int = 400,
) -> float:
    """The largest lam_i < lam_hi with D(lam_i, n) = 0 (n > 1 fixed): the neutral
    curve of the sector (nan if none above ``lam_lo``), on ``steps`` Magnus steps."""
    if not n > 1.0:
        raise SolverInputError(f"n: expected n > 1 (n = 1 is a rigid mode), got {n}")
    root, _ = _first_root(
        lambda lam: dispersion(lam, n, steps=steps).value, lam_hi, lam_lo, dlam, xtol
    )
    return root


def half_turn_stretch(eta: float, k: int = 1) -> float:
    """The lam_i at which n_k = 1 (lam_i^-2 - lam_i^2 = 2 k pi eta): for k = 1 the
    sector's half angle omega reaches pi/2 and the end planes are collinear."""
    c = 2.0 * k * math.pi * eta
    return math.sqrt(0.5 * (math.sqrt(c * c + 4.0) - c))


@dataclass
class BlockCritical:
    """First bifurcation of a block of thickness / length ``eta`` along Rivlin's
    path (inner-face stretch decreasing from ``lam_hi``).

    ``critical_stretch`` is the largest root over k of D(lam_i, n_k(lam_i)) = 0;
    ``k`` its mode (half-wavelengths along the block), ``n`` its angular mode
    number there, ``per_k`` every k's first root, ``evaluations`` the dispersion
    evaluations (the cost), ``sector_angle`` = 2 omega at the critical stretch.
    """

    eta: float
    critical_stretch: float
    k: int
    n: float
    sector_angle: float
    per_k: dict[int, float] = field(default_factory=dict)
    evaluations: int = 0

    @property
    def critical_strain(self) -> float:
        return 1.0 - self.critical_stretch

    def summary(self) -> dict:
        """JSON-serialisable headline numbers (a k without a root above the
        critical one is None)."""
        return {
            "scene": "bending",
            "method": "incremental",
            "eta": float(self.eta),
            "critical_stretch": float(self.critical_stretch),
            "critical_strain": float(self.critical_strain),
            "k": int(self.k),
            "n": float(self.n),
            "sector_angle_rad": float(self.sector_angle),
            "per_k": {
                str(k): (float(v) if np.isfinite(v) else None)
                for k, v in self.per_k.items()
            },
            "evaluations": int(self.evaluations),
        }


def block_critical_stretch(
    eta: float,
    *,
    k_max: int = 12,
    lam_hi: float = 0.95,
    lam_lo: float = 0.45,
    dlam: float = 0.01,
    xtol: float = 1e-12,
    steps: int = 400,
) -> BlockCritical:
    """The first bifurcation of the sliding-end block (see :class:`BlockCritical`).

    Each k is scanned only down to where n_k = 1 (:func:`half_turn_stretch`; at
    n = 1 with k = 1 the end planes are collinear and the rigid translation along
    them is a zero mode); a block that opens past a half turn before any
    bifurcation is refused.
    """
    if not (np.isfinite(eta) and eta > 0):
        raise SolverInputError(f"eta: expected thickness / length > 0, got {eta}")
    per_k: dict[int, float] = {}
    calls = 0
    best = lam_lo
    for k in range(1, k_max + 1):

        def f(lam, k=k):
            return dispersion(lam, mode_number(lam, eta, k), steps=steps).value

        # only a root above the best so far can be the first bifurcation, and the
        # scan stops where this mode's n reaches 1 (nan: no root there)
        stop = max(best, half_turn_stretch(eta, k) + 1e-9)
        root, c = _first_root(f, lam_hi, stop, dlam, xtol)
        per_k[k] = root
        calls += c
        if np.isfinite(root):
            best = max(best, root)
    finite = {k: v for k, v in per_k.items() if np.isfinite(v)}
    if not finite or max(finite.values()) <= half_turn_stretch(eta, 1):
        raise SolverInputError(
            f"eta: {eta} opens the block past a half turn (lam_i = "
            f"{half_turn_stretch(eta, 1):.4f}, n_1 = 1: the rigid translation along "
            f"collinear end planes) before any bifurcation above lam_lo = {lam_lo}; "
            "expected a larger eta"
        )
    kc = max(finite, key=finite.get)
    lam = finite[kc]
    if kc == k_max:
        raise SolverInputError(
            f"k_max: the highest mode k = {k_max} is the critical one for eta = "
            f"{eta}; expected a larger k_max"
        )
    angle = (lam**-2 - lam**2) / (2.0 * eta)
    return BlockCritical(eta, lam, kc, mode_number(lam, eta, kc), angle, per_k, calls)
