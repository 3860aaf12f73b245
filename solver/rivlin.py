"""Rivlin's pure bending of an incompressible neo-Hookean block (closed form) and its
finite-element check (plane strain, mu0 = 1).

The block 0 <= X <= a (thickness), |Y| <= b (length) bends into a circular sector,

    r = sqrt(r_i^2 + 2 X / alpha),   theta = alpha Y,

(incompressible: r r' alpha = 1), stretches lambda_theta = alpha r, lambda_r =
1/(alpha r). Radial equilibrium d sigma_rr / dr = (sigma_tt - sigma_rr) / r with the
neo-Hookean Cauchy stress sigma = F F^T - q I gives

    sigma_rr(r) = (alpha^2 r^2 + 1 / (alpha^2 r^2)) / 2 - C,

and traction-free faces r_i, r_o require alpha^2 r_i r_o = 1; with r_o^2 - r_i^2 =
2 a / alpha, rho_o^2 = (alpha r_o)^2 = a alpha + sqrt(a^2 alpha^2 + 1). The bending
moment per unit depth about the centre is

    M = int sigma_tt r dr = - int_{r_i}^{r_o} sigma_rr r dr

(the net force int sigma_tt dr vanishes). The FE pressure p equals q = lambda_r^2 -
sigma_rr. Positions are shifted by -r_i in x1 so that alpha -> 0 is the identity.

The FE check solves the half block 0 <= Y <= b with u2 = 0 on Y = 0 (symmetry) and
the exact positions prescribed on the end Y = b; the faces X = 0 and X = a are free.
The moment is the moment of the end reactions (the gradient at the end dofs) about
the centre. The converged state's constrained index is checked: a converged but
unstable state (e.g. a spurious mesh-scale wrinkle of the compressed inner face) is
reported with status "unstable", not as a solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem

from .dirichlet import Dirichlet
from .errors import SolverInputError
from .mesh import tag_rect
from .mixed import MixedProblem
from .newton import newton
from .stability import constrained_index

RIVLIN_NAMES = {"left": "inner", "right": "outer", "bottom": "symmetry", "top": "end"}


def rivlin_radii(alpha: float, a: float) -> tuple[float, float]:
    """Outer and inner radii (r_o, r_i) (L) of Rivlin's pure bending of a block of
    thickness ``a`` (L) to curvature angle ``alpha`` (1/L) per unit reference length:

        r_o^2 = a / alpha + sqrt(a^2 / alpha^2 + 1 / alpha^4),   r_i = 1 / (alpha^2 r_o)

    (incompressibility r_o^2 - r_i^2 = 2 a / alpha; traction-free curved faces
    lambda_o lambda_i = 1 with lambda = alpha r the hoop stretch).
    """
    r_o = math.sqrt(a / alpha + math.sqrt((a / alpha) ** 2 + 1.0 / alpha**4))
    return r_o, 1.0 / (alpha**2 * r_o)


@dataclass(frozen=True)
class RivlinBending:
    """Closed-form pure bending for curvature parameter ``alpha`` (1/L) and block
    thickness ``a`` (L)."""

    alpha: float
    a: float

    def __post_init__(self):
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise SolverInputError(f"alpha: expected a value > 0, got {self.alpha}")
        if not (np.isfinite(self.a) and self.a > 0):
            raise SolverInputError(f"a: expected a thickness > 0, got {self.a}")

    @property
    def r_o(self) -> float:
        """Outer (convex) radius (L), :func:`rivlin_radii`."""
        return rivlin_radii(self.alpha, self.a)[0]

    @property
    def r_i(self) -> float:
        """Inner (concave) radius (L), :func:`rivlin_radii`."""
        return rivlin_radii(self.alpha, self.a)[1]

    def radius(self, X: np.ndarray) -> np.ndarray:
        """r(X) (L) of the material line at X (L) from the inner face,
        :meth:`radius_at_depth` of ``a - X``."""
        return self.radius_at_depth(self.a - np.asarray(X))

    def radius_at_depth(self, d: np.ndarray) -> np.ndarray:
        """r = sqrt(r_o^2 - 2 d / alpha) (L) of the material line at depth d (L)
        below the outer face (incompressibility, r r' alpha = 1)."""
        return np.sqrt(self.r_o**2 - 2.0 * np.asarray(d) / self.alpha)

    def positions(self, X: np.ndarray) -> np.ndarray:
        """Deformed positions (2, ...) of reference points X = (X, Y) (2, ...)."""
        r = self.radius(X[0])
        th = self.alpha * X[1]
        return np.array([r * np.cos(th) - self.r_i, r * np.sin(th)])

    @property
    def centre(self) -> np.ndarray:
        return np.array([-self.r_i, 0.0])

    def _C(self) -> float:
        """C = (lambda_o^2 + lambda_o^-2) / 2, lambda_o = alpha r_o (sigma_rr(r_o) =
        0; equal to its value at r_i since lambda_i = 1 / lambda_o)."""
        lam_o = self.alpha * self.r_o
        return 0.5 * (lam_o**2 + lam_o**-2)

    def sigma_rr(self, r: np.ndarray) -> np.ndarray:
        """sigma_rr = (lambda^2 + lambda^-2) / 2 - C (mu0), lambda = alpha r the hoop
        stretch at radius r (L)."""
        lam = self.alpha * np.asarray(r)
        return 0.5 * (lam**2 + lam**-2) - self._C()

    def pressure_at_radius(self, r: np.ndarray) -> np.ndarray:
        """The FE pressure p = lambda_r^2 - sigma_rr (mu0) at radius r (L), with
        lambda_r = 1 / (alpha r)."""
        return (self.alpha * np.asarray(r)) ** -2 - self.sigma_rr(r)

    def pressure(self, X: np.ndarray) -> np.ndarray:
        """The FE pressure p = lambda_r^2 - sigma_rr at reference points (2, ...)."""
        return self.pressure_at_radius(self.radius(X[0]))

    @property
    def moment(self) -> float:
        """M = -int sigma_rr r dr (mu0 L^2 per unit depth), counter-clockwise."""
        al, C = self.alpha, self._C()

        def prim(r: float) -> float:
            return al**2 * r**4 / 8 + np.log(r) / (2 * al**2) - C * r**2 / 2

        return float(-(prim(self.r_o) - prim(self.r_i)))


@dataclass
class RivlinResult:
    """FE pure bending against the closed form."""

    element: str
    n: int
    h: float
    n_unknowns: int
    moment: float
    moment_exact: float
    moment_error: float
    shape_error: float  # max nodal |x_h - x| on the free faces
    shape_error_l2: float  # L2 over the domain of x_h - x
    pressure_error_l2: float
    status: str  # "converged", "unstable" (index > 0) or "failed"
    message: str
    iterations: int
    index: int = -1  # constrained index of the converged state


def solve(
    alpha: float = 0.6,
    a: float = 1.0,
    b: float = 1.0,
    n: int = 4,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    steps: int = 6,
) -> RivlinResult:
    """FE pure bending of the half block [0, a] x [0, b] on an n x n(b/a) mesh,
    loading the end in ``steps`` increments of alpha (Newton from the previous one)."""
    exact = RivlinBending(alpha, a)
    if int(n) < 1:
        raise SolverInputError(f"n: expected an integer >= 1, got {n}")
    ny = max(1, int(round(n * b / a)))
    mesh = skfem.MeshTri.init_tensor(
        np.linspace(0, a, n + 1), np.linspace(0, b, ny + 1)
    )
    mesh = tag_rect(mesh, a, b, RIVLIN_NAMES)
    P = MixedProblem(mesh, element, kappa=kappa)
    end = np.concatenate([P.boundary_dofs("end", 0), P.boundary_dofs("end", 1)])
    sym = P.boundary_dofs("symmetry", 1)
    fixed = np.unique(np.concatenate([end, sym]))
    z = np.zeros(P.n)
    z_prev = None
    its = 0
    for k in range(1, steps + 1):
        ex = RivlinBending(alpha * k / steps, a)
        target = P.state(lambda X, ex=ex: ex.positions(X) - X, lambda X: 0 * X[0])
        # secant predictor from the last two load steps (the end rotates rigidly)
        guess = z if z_prev is None else 2 * z - z_prev
        guess[fixed] = target[fixed]
        z_prev = z
        res = newton(P, guess, Dirichlet(fixed), tol=1e-10, max_iter=40)
        its += res.iterations
        if not res.success:
            return RivlinResult(
                element, n, a / n, P.n, np.nan, exact.moment, np.nan, np.nan,
                np.nan, np.nan, "failed", f"step {k}/{steps}: {res.message}", its,
            )  # fmt: skip
        z = res.z
    g = P.gradient(z)
    ed = P.boundary_dofs("end", 0)
    x = P.positions(z, "end") - exact.centre
    f = np.stack([g[ed], g[ed + 1]], axis=1)
    moment = float(np.sum(x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]))
    errs = []
    for face in ("inner", "outer"):
        Xf = P.node_X(P.boundary_dofs(face, 0)).T
        errs.append(
            np.max(np.linalg.norm(P.positions(z, face) - exact.positions(Xf).T, axis=1))
        )
    q = P.quadrature_fields(z)
    Xq = q["X"]
    C = sp.csr_matrix(
        (np.ones(fixed.size), (np.arange(fixed.size), fixed)), shape=(fixed.size, P.n)
    )
    stab = constrained_index(P.hessian(z), C)
    el2 = np.sqrt(np.sum(q["dx"] * np.sum((q["u"] + Xq - exact.positions(Xq)) ** 2, 0)))
    pl2 = np.sqrt(np.sum(q["dx"] * (q["p"] - exact.pressure(Xq)) ** 2))
    return RivlinResult(
        element=element,
        n=int(n),
        h=a / n,
        n_unknowns=P.n,
        moment=moment,
        moment_exact=exact.moment,
        moment_error=moment - exact.moment,
        shape_error=float(max(errs)),
        shape_error_l2=float(el2),
        pressure_error_l2=float(pl2),
        status="converged" if stab.stable else "unstable",
        message=f"Newton converged in {its} iterations over {steps} load steps; "
        f"constrained index {stab.index} ({stab.status})",
        iterations=its,
        index=stab.index,
    )
