"""Steps 1-2 of the loading path (:mod:`solver.scenes.strip`): Rivlin's bent
state, then the end springs released to zero."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from solver.continuation import FixedParameter
from solver.newton import newton
from solver.protocol import StepFailure

from .problem import StripProblem
from .rivlin import rivlin_fields


def bend_into_horseshoe(
    prob: StripProblem,
    *,
    theta_end: float = 0.45 * math.pi,
    k0: float = 100.0,
    decades: float = 10.0,
    tol: float | None = None,
) -> tuple[np.ndarray, float, np.ndarray, list[dict[str, Any]]]:
    """Steps 1-2 of the loading path (:mod:`solver.scenes.strip`): Rivlin's bent
    state with half angle ``theta_end``, plates touching the outer surface's largest
    x1, end springs released from k0 over ``decades`` decades (two steps per decade)
    to 0; Newton to ``tol`` (default :meth:`StripProblem.newton_tol`).

    Returns (w, Delta_0, active, log) with log one dict per spring step.
    """
    tol = prob.newton_tol() if tol is None else tol
    W = float(np.ptp(prob.mp.mesh.p[1]))
    alpha = 2.0 * theta_end
    u_fun, p_fun = rivlin_fields(alpha, W)
    z = prob.mp.state(u_fun, p_fun)
    delta0 = 2.0 * float(prob.mp.positions(z, "outer")[:, 0].max())
    prob.spring_target = z[prob.end_dofs].copy()
    w = prob.state_from_z(z)
    act = np.zeros(prob.m, dtype=bool)
    ks = [k0 * 10.0 ** (-j / 2.0) for j in range(int(2 * decades) + 1)] + [0.0]
    log = []
    for k in ks:
        prob.spring_k = k
        # chord steps on the last spring step's factorization, Anderson-mixed
        # (measured, full-mesh B = 1e-11: 10 factorizations for the 22 steps, 15
        # with plain chord steps)
        c = newton(prob, w, FixedParameter(delta0, act, chord=True, anderson=2),
                   tol=tol, max_iter=30)  # fmt: skip
        log.append(
            {
                "k": k,
                "converged": c.success,
                "iterations": c.iterations,
                "message": c.message,
            }
        )
        if not c.success:
            prob.spring_k = 0.0
            raise StepFailure(f"spring release failed at k={k:g}: {c.message}")
        w, act = c.z, c.active
    prob.spring_k = 0.0
    return w, delta0, act, log
