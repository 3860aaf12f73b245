"""The Newton method of :func:`solver.newton.newton` for mixed problems with
Dirichlet conditions only.

Solves grad L(z) - f = 0 on the free dofs with z fixed on ``fixed`` (the exact-solution
checks: patch tests, manufactured solutions, Rivlin bending). The contact scenes use
other methods of the same solver: the bare half-space, the FE bending block and the
half-space flow :class:`solver.newton.KKT` (active-set KKT Newton), the strip, the
beam, the skinned half-space and the strip's gradient flow
:class:`solver.continuation.FixedParameter` (the continuation protocol). The line
search backtracks on the max-norm of the residual (the Lagrangian is a saddle in p,
so its value is no merit function).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.sparse.linalg as sla

from .errors import SolverInputError
from .newton import NewtonResult

__all__ = ["Dirichlet"]


@dataclass(frozen=True)
class Dirichlet:
    """Damped Newton for ``problem.gradient(z) - load = 0`` on the free dofs (a
    method of :func:`solver.newton.newton`; ``tol`` there is the absolute tolerance
    on the max-norm of the free residual; statuses "converged", "failed").

    Attributes
    ----------
    fixed : indices of prescribed dofs; ``values`` their values (default: z0[fixed]).
    load : external load vector f (n,) (e.g. ``MixedProblem.load_vector``).
    line_search : backtrack on the residual's max-norm (False: full steps).

    The problem has ``gradient(z)`` and ``hessian(z)`` (e.g. MixedProblem). A
    converged state with det F <= 0 somewhere (if ``problem`` has
    ``jacobian_det``) is reported as failed.
    """

    default_max_iter: ClassVar[int] = 30

    fixed: np.ndarray
    values: np.ndarray | None = None
    load: np.ndarray | None = None
    line_search: bool = True

    def run(self, problem, z0: np.ndarray, tol: float, max_iter: int) -> NewtonResult:
        """The damped Newton solve from z0 (see :func:`solver.newton.newton`)."""
        z = np.array(z0, dtype=float)
        n = z.size
        fixed = np.unique(np.asarray(self.fixed, dtype=int))
        if fixed.size and (fixed[0] < 0 or fixed[-1] >= n):
            raise SolverInputError(f"fixed: expected dof indices in [0, {n})")
        if self.values is not None:
            z[fixed] = self.values
        f = np.zeros(n) if self.load is None else np.asarray(self.load, dtype=float)
        free = np.setdiff1d(np.arange(n), fixed)
        return _DirichletNewton(problem, free, f, self.line_search).run(
            z, tol, max_iter
        )


class _DirichletNewton:
    """One :class:`Dirichlet` solve on the free dofs ``free`` with load ``f``."""

    def __init__(self, problem, free: np.ndarray, f: np.ndarray, line_search: bool):
        self.problem, self.free, self.f = problem, free, f
        self.line_search = line_search
        self.hist: list[float] = []

    def res(self, zz: np.ndarray) -> np.ndarray:
        return (self.problem.gradient(zz) - self.f)[self.free]

    def failed(self, z: np.ndarray, message: str, its: int) -> NewtonResult:
        return NewtonResult(z, "failed", message, its, self.hist)

    def done(self, zz: np.ndarray, its: int) -> NewtonResult:
        # a polynomial Lagrangian also has stationary points with inverted elements
        if hasattr(self.problem, "jacobian_det"):
            jmin = float(np.min(self.problem.jacobian_det(zz)))
            if jmin <= 0:
                return self.failed(
                    zz,
                    f"converged to a state with inverted elements (min det F = "
                    f"{jmin:.3g}): not a physical solution; use smaller load steps",
                    its,
                )
        return NewtonResult(zz, "converged", "residual below tol", its, self.hist)

    def run(self, z: np.ndarray, tol: float, maxit: int) -> NewtonResult:
        free, hist = self.free, self.hist
        r = self.res(z)
        hist.append(float(np.max(np.abs(r))))
        for it in range(1, maxit + 1):
            if hist[-1] <= tol:
                return self.done(z, it - 1)
            H = self.problem.hessian(z)[free][:, free].tocsc()
            try:
                with warnings.catch_warnings():
                    # an exactly singular factor is a failure to report, not a warning
                    warnings.simplefilter("error", sla.MatrixRankWarning)
                    dz = sla.spsolve(H, -r)
            except (RuntimeError, sla.MatrixRankWarning) as exc:
                return self.failed(z, f"singular Newton matrix ({exc})", it)
            if not np.all(np.isfinite(dz)):
                return self.failed(z, "singular Newton matrix", it)
            z, r, nt = self.line_searched(z, dz)
            hist.append(nt)
            if not np.isfinite(nt):
                return self.failed(z, "residual is not finite", it)
        if hist[-1] <= tol:
            return self.done(z, maxit)
        return self.failed(
            z, f"no convergence in {maxit} iterations (|r| = {hist[-1]:.3g})", maxit
        )

    def line_searched(self, z: np.ndarray, dz: np.ndarray):
        """The step t dz on the free dofs, t halved from 1 until the residual's
        max-norm decreases by 1e-4 t (or t < 1e-4): (z, residual, its max-norm)."""
        t = 1.0
        while True:
            zt = z.copy()
            zt[self.free] += t * dz
            rt = self.res(zt)
            nt = float(np.max(np.abs(rt)))
            if not self.line_search or nt < (1 - 1e-4 * t) * self.hist[-1] or t < 1e-4:
                return zt, rt, nt
            t *= 0.5
