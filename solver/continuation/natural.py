"""Natural-parameter continuation: Newton at each fixed lam from the previous
solution (kept for comparison with :func:`~solver.continuation.pseudo_arclength`,
which passes folds: this one fails at the first fold, where the branch turns back in
lam and Newton either diverges or jumps to another branch).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from solver.errors import SolverInputError
from solver.newton import newton
from solver.protocol import ContinuationProblem

from .arclength import checked_start, initial_active
from .corrector import FixedParameter
from .records import ContinuationPoint, ContinuationResult

__all__ = ["natural_parameter"]


def natural_parameter(
    problem: ContinuationProblem,
    z0: np.ndarray,
    lam_values: Sequence[float],
    *,
    active0: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 25,
    max_jump: float = math.inf,
    ctol: float = 1e-12,
) -> ContinuationResult:
    """Natural-parameter continuation: Newton at each fixed lam from the previous
    solution. Fails (status "failed") at the first lam where Newton does not converge
    or where the solution jumps by more than ``max_jump`` (another branch) — which is
    what happens at a fold."""
    t0 = time.perf_counter()
    z = checked_start(problem, z0)
    lam_values = [float(v) for v in lam_values]
    if not lam_values:
        raise SolverInputError("lam_values is empty; give at least one parameter value")
    act = initial_active(problem, z, lam_values[0], active0)
    res = ContinuationResult()
    zero = np.zeros_like(z)  # the parameter direction, for the stored tangent
    for lam in lam_values:
        c = newton(problem, z, FixedParameter(lam, act, ctol=ctol), tol=tol,
                   max_iter=max_iter)  # fmt: skip
        if not c.success:
            res.status = "failed"
            res.message = f"Newton failed at lam={lam:.10g}: {c.message}"
            break
        jump = math.sqrt(max(problem.inner(c.z - z, c.z - z), 0.0))
        if res.points and jump > max_jump:
            res.status = "failed"
            res.message = (
                f"solution jumped by {jump:.3g} > max_jump={max_jump:g} at "
                f"lam={lam:.10g} (another branch: a fold was passed)"
            )
            break
        z, act = c.z, c.active
        pt = ContinuationPoint(z, lam, zero, 0.0, act, "regular", 0.0,
                               c.iterations, c.residual_history[-1])  # fmt: skip
        res.points.append(pt)
    res.wall_time_s = time.perf_counter() - t0
    return res
