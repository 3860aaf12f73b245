"""A small Newton solver for mixed problems with Dirichlet conditions only.

Solves grad L(z) - f = 0 on the free dofs with z fixed on ``fixed`` (the exact-solution
checks: patch tests, manufactured solutions, Rivlin bending). The contact scenes use
:mod:`solver.newton` (active-set KKT Newton) instead. The line search backtracks on the
residual norm (the Lagrangian is a saddle in p, so its value is no merit function).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as sla

from .errors import SolverInputError


@dataclass
class DirichletResult:
    """Outcome of :func:`solve_dirichlet` (status "converged" or "failed")."""

    z: np.ndarray
    status: str
    message: str
    iterations: int
    residual_history: list[float] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "converged"


def solve_dirichlet(
    problem,
    z0: np.ndarray,
    fixed: np.ndarray,
    values: np.ndarray | None = None,
    *,
    load: np.ndarray | None = None,
    tol: float = 1e-10,
    maxit: int = 30,
    line_search: bool = True,
) -> DirichletResult:
    """Damped Newton for ``problem.gradient(z) - load = 0`` on the free dofs.

    Parameters
    ----------
    problem : object with ``gradient(z)`` and ``hessian(z)`` (e.g. MixedProblem).
    z0 : initial state (n,); its free part is the initial guess.
    fixed : indices of prescribed dofs; ``values`` their values (default: z0[fixed]).
    load : external load vector f (n,) (e.g. ``MixedProblem.load_vector``).
    tol : absolute tolerance on the max-norm of the free residual.

    A converged state with det F <= 0 somewhere (if ``problem`` has
    ``jacobian_det``) is reported as failed.
    """
    z = np.array(z0, dtype=float)
    n = z.size
    fixed = np.unique(np.asarray(fixed, dtype=int))
    if fixed.size and (fixed[0] < 0 or fixed[-1] >= n):
        raise SolverInputError(f"fixed: expected dof indices in [0, {n})")
    if values is not None:
        z[fixed] = values
    f = np.zeros(n) if load is None else np.asarray(load, dtype=float)
    free = np.setdiff1d(np.arange(n), fixed)

    def res(zz: np.ndarray) -> np.ndarray:
        return (problem.gradient(zz) - f)[free]

    def done(zz: np.ndarray, its: int) -> DirichletResult:
        # a polynomial Lagrangian also has stationary points with inverted elements
        if hasattr(problem, "jacobian_det"):
            jmin = float(np.min(problem.jacobian_det(zz)))
            if jmin <= 0:
                return DirichletResult(
                    zz, "failed",
                    f"converged to a state with inverted elements (min det F = "
                    f"{jmin:.3g}): not a physical solution; use smaller load steps",
                    its, hist,
                )  # fmt: skip
        return DirichletResult(zz, "converged", "residual below tol", its, hist)

    r = res(z)
    hist = [float(np.max(np.abs(r)))]
    for it in range(1, maxit + 1):
        if hist[-1] <= tol:
            return done(z, it - 1)
        H = problem.hessian(z)[free][:, free].tocsc()
        try:
            with warnings.catch_warnings():
                # an exactly singular factor is a failure to report, not a warning
                warnings.simplefilter("error", sla.MatrixRankWarning)
                dz = sla.spsolve(H, -r)
        except (RuntimeError, sla.MatrixRankWarning) as exc:
            return DirichletResult(
                z, "failed", f"singular Newton matrix ({exc})", it, hist
            )
        if not np.all(np.isfinite(dz)):
            return DirichletResult(z, "failed", "singular Newton matrix", it, hist)
        t = 1.0
        while True:
            zt = z.copy()
            zt[free] += t * dz
            rt = res(zt)
            nt = float(np.max(np.abs(rt)))
            if not line_search or nt < (1 - 1e-4 * t) * hist[-1] or t < 1e-4:
                break
            t *= 0.5
        z, r = zt, rt
        hist.append(nt)
        if not np.isfinite(nt):
            return DirichletResult(z, "failed", "residual is not finite", it, hist)
    if hist[-1] <= tol:
        return done(z, maxit)
    return DirichletResult(
        z,
        "failed",
        f"no convergence in {maxit} iterations (|r| = {hist[-1]:.3g})",
        maxit,
        hist,
    )
