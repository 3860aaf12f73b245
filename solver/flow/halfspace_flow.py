"""The gradient-free control: a sulcus in a uniformly compressed block, under the flow.

Block X1 ∈ [0, N], X2 ∈ [0, N] (the right half, mirror symmetric about X1 = 0;
lengths in units of N, so l_r = B^(1/3) with B in μ0 N³), incompressible neo-Hookean
(μ0 = 1) with the skin (B/2)∫Γ|x''|² dS on the upper surface Γ and self-contact
x1 ≥ 0 on Γ, the energy of :mod:`solver.scenes.strip` on another domain. Loading:
the side X1 = N against a frictionless plate at x1 = λ N (the plate-contact rows of
the strip with Δ = 2 λ N: under compression every side node presses on it, so it is
the half-space scene's roller u1 = (λ − 1) N); bottom traction-free with u2 = 0 at
X = (0, 0) (the strip's anchor). The homogeneous state x = (λ X1, X2/λ), p = 1/λ²
is an equilibrium; the compressive strain ε = 1 − λ is the same everywhere: there
is no strain gradient, and the only lengths are l_r and the block. A sulcus at the
tip X = (0, N) then has nothing but the block to stop it.

The problem is :class:`solver.flow.strip_flow.StripFlowProblem` on the block's mesh,
whose sides are named so that the strip's rules fall on the right places
(left "symmetry", top "upper", right "outer" = the plate, bottom "end" with no
spring); the mesh is the strip's full-mesh rule, graded toward the tip with
h ≈ max(l_r / ``h_min_factor``, α r).

Seed (:func:`seed_crease`): the creased equilibrium with the fold imposed
(the half-space scene's Dirichlet fold x1 = 0 on Γ for X1 ≤ ``L0``, ramped closed
from the homogeneous state, skin included), solved by
:class:`solver.newton.KKT` with the plate side, the symmetry line and the
anchor as equalities. The flow then starts from it with the fold released to the
self-contact inequality: above the crease strain (≈ 0.354) and past the nucleus
size the crease grows; below it, it shrinks and vanishes.

Sulcus size: ``depth`` = N/λ − h, the tip's depth below the flat surface (the
homogeneous state's height); ``contact_length`` the largest reference X1 in
self-contact (:func:`solver.flow.strip_flow.sulcus_size`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from solver.contact import LinearEqualities
from solver.errors import SolverInputError
from solver.flow.integrator import FlowResult, gradient_flow, project_admissible
from solver.flow.strip_flow import StripFlowProblem, _observe, upper_profile
from solver.mesh import graded_rect
from solver.newton import KKT, newton
from solver.protocol import StepFailure

__all__ = [
    "BLOCK_FLOW_NAMES",
    "BlockFlow",
    "block_flow_problem",
    "block_mesh",
    "run_block_flow",
    "seed_crease",
]

#: the block's sides named for the strip's rules (module docstring)
BLOCK_FLOW_NAMES = {
    "left": "symmetry",
    "right": "outer",
    "bottom": "end",
    "top": "upper",
}


def block_mesh(
    B: float,
    *,
    block: float = 1.0,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
    seed_mouth: float | None = None,
):
    """The block [0, N]² graded toward the tip X = (0, N): edges ≤ clip(α r,
    l_r/``h_min_factor``, ``h_max`` = N/4), the strip's full-mesh rule; with
    ``seed_mouth`` = L0 graded toward the seeded crease's mouth (L0, N) as well
    (the imposed fold ends there in a singular corner, as in the half-space scene)."""
    if not (B > 0 and math.isfinite(B)):
        raise SolverInputError(f"B: expected a positive skin stiffness, got {B!r}")
    l_r = B ** (1.0 / 3.0)
    h_max = block / 4.0 if h_max is None else float(h_max)
    focus = (
        [(0.0, block)] if seed_mouth is None else [(0.0, block), (seed_mouth, block)]
    )
    return graded_rect(
        block,
        block,
        focus=focus,
        h_min=l_r / h_min_factor,
        alpha=alpha,
        h_max=h_max,
        names=BLOCK_FLOW_NAMES,
    )


def block_flow_problem(
    B: float, *, block: float = 1.0, **mesh: Any
) -> StripFlowProblem:
    """The flow problem on :func:`block_mesh` (``mesh`` keywords pass through)."""
    prob = StripFlowProblem(block_mesh(B, block=block, **mesh), B)
    prob.block = float(block)
    return prob


def plate_delta(stretch: float, block: float = 1.0) -> float:
    """The parameter Δ = 2 λ N of the plate rows for the stretch λ."""
    if not (0.0 < stretch <= 1.0):
        raise SolverInputError(f"stretch: expected 0 < lambda <= 1, got {stretch!r}")
    return 2.0 * stretch * block


class _WithSkin:
    """Bulk Lagrangian + skin of a strip-type problem for :class:`solver.newton.KKT`."""

    def __init__(self, prob: StripFlowProblem):
        self.p = prob

    def gradient(self, z):
        return self.p.mp.gradient(z) + self.p.skin.gradient(z)

    def hessian(self, z):
        return self.p.mp.hessian(z) + self.p._H_skin


def _rows(d: np.ndarray, n: int) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(d.size), (np.arange(d.size), d)), shape=(d.size, n))


def seed_crease(
    prob: StripFlowProblem,
    stretch: float,
    L0: float,
    *,
    ramp_steps: int = 4,
    build_stretch: float = 0.8,
    seed_stretch: float = 0.66,
    stretch_step: float = 0.025,
    tol: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray]:
    """The creased equilibrium with the fold x1 = 0 imposed on Γ for 0 < X1 ≤
    ``L0`` at stretch λ (module docstring): closed at ``build_stretch``, compressed
    in steps of ``stretch_step`` to ``seed_stretch`` (below the crease strain),
    then taken to λ by the homogeneous push-forward (:func:`push_forward`);
    returns the flow state w (multipliers zero) and its active set (the folded
    nodes' self-contact rows and every plate row). Raises StepFailure if a ramp
    step does not converge."""
    N = getattr(prob, "block", 1.0)
    if not (0.0 < L0 < 0.5 * N):
        raise SolverInputError(f"L0: expected 0 < L0 < N/2 = {0.5 * N}, got {L0!r}")
    mp = prob.mp
    n = mp.n
    up = mp.boundary_dofs("upper", 0)
    Xu = mp.node_X(up)[:, 0]
    fold = (Xu > 1e-14) & (Xu <= L0 * (1 + 1e-12))
    if np.count_nonzero(fold) < 2:
        raise SolverInputError(f"L0: {L0} folds fewer than 2 surface nodes")
    sym = mp.boundary_dofs("symmetry", 0)
    side = mp.boundary_dofs("outer", 0)
    anchor = np.setdiff1d(np.arange(mp.n_u), prob.free)
    anchor = anchor[anchor % 2 == 1]
    fd, fX = up[fold], Xu[fold]
    d = np.r_[sym, side, anchor, fd]
    rows = _rows(d, n)
    target = _WithSkin(prob)

    def solve(z, lam, s, what):
        rhs = np.r_[
            np.zeros(sym.size),
            np.full(side.size, (lam - 1.0) * N),
            np.zeros(anchor.size),
            (lam - 1.0) * fX * (1.0 - s) - fX * s,
        ]
        method = KKT(
            eq=LinearEqualities(rows, rhs),
            max_step=0.25 * L0,
            step_dofs=slice(0, mp.n_u),
        )
        res = newton(target, z, method, tol=tol, max_iter=60)
        if not res.success:
            raise StepFailure(f"seed crease, {what} (L0={L0:g}): {res.message}")
        return res.z

    # the fold is closed at a mild strain (far from the Biot point, where the
    # homogeneous state is nearly unstable), then the block is compressed to the
    # target stretch with the homogeneous increment as predictor
    lam_b = max(stretch, build_stretch)
    lam_s = max(stretch, seed_stretch)
    z = mp.homogeneous(lam_b)
    for s in np.linspace(0.0, 1.0, ramp_steps + 1)[1:]:
        z = solve(z, lam_b, s, f"closing the fold at ramp {s:.2f}")
    n_lam = max(int(math.ceil((lam_b - lam_s) / stretch_step)), 0)
    lams = np.linspace(lam_b, lam_s, n_lam + 1)
    for a, b in zip(lams[:-1], lams[1:], strict=True):
        z = z + mp.homogeneous(b) - mp.homogeneous(a)
        z = solve(z, b, 1.0, f"compressing to stretch {b:.4f}")
    # past the crease strain the imposed fold has no equilibrium (measured: lost
    # between stretch 0.65 and 0.64; the surface beyond the mouth folds on through
    # the mirror plane), so the seed is carried to the target stretch by the
    # homogeneous push-forward x -> A x, A = diag(lam/lam_s, lam_s/lam): det A = 1
    # keeps J, x1 = 0 stays on the mirror plane, the plate side goes to lam N and
    # the anchor stays; only the stresses are off equilibrium, at the crease scale
    z = push_forward(mp, z, stretch / lam_s)
    w = prob.state_from_z(z)
    gap, _ = prob.constraint_values(w, plate_delta(stretch, N))
    active = gap <= 1e-12
    active[np.flatnonzero(prob.is_self)[np.isin(prob.self_X1, fX)]] = True  # folded
    return w, active


def push_forward(mp, z: np.ndarray, a: float) -> np.ndarray:
    """The state after the homogeneous deformation x -> diag(a, 1/a) x applied on
    top of z (displacements u -> A (X + u) − X; pressures unchanged: they are
    re-solved as multipliers by the flow's first step)."""
    out = np.array(z, float)
    X = mp.node_X(np.arange(0, mp.n_u, 2))
    u = out[: mp.n_u].reshape(-1, 2)
    x = X + u
    x[:, 0] *= a
    x[:, 1] /= a
    out[: mp.n_u] = (x - X).ravel()
    return out


@dataclass
class BlockFlow:
    """A block trajectory (fields as :class:`solver.flow.strip_flow.StripFlow`):
    ``size`` (depth below the flat surface, contact length and depth, h),
    ``measures`` (plate force, stored energy, active self-contact rows) per step."""

    stretch: float
    L0: float
    flow: FlowResult
    times: np.ndarray
    size: dict[str, np.ndarray]
    measures: dict[str, np.ndarray]
    profile_X1: np.ndarray
    profiles: np.ndarray
    profile_s: np.ndarray
    B: float
    l_r: float
    n_unknowns: int
    block: float
    projection_distance: float


def run_block_flow(
    prob: StripFlowProblem,
    stretch: float,
    w0: np.ndarray,
    active0: np.ndarray,
    *,
    L0: float = math.nan,
    l_stop: float | None = None,
    **flow_options: Any,
) -> BlockFlow:
    """The flow at stretch λ from (w0, active0) (:func:`gradient_flow`; options pass
    through), observed at every step; ``l_stop``: stop once the depth exceeds it
    (the block limits the size) or, for a shrinking crease, once the self-contact
    has vanished (status "stopped")."""
    N = getattr(prob, "block", 1.0)
    delta = plate_delta(stretch, N)
    h_flat = N / stretch
    rows: list[dict[str, float]] = []
    profs: list[np.ndarray] = []

    def observe(w, act):
        rows.append(_observe(prob, w, act, delta, h_flat))
        profs.append(upper_profile(prob, w)[1])

    w, act, proj = project_admissible(prob, w0, delta, active0)
    observe(w, act)
    user_cb = flow_options.pop("callback", None)

    def cb(n, step, w, act):
        observe(w, act)
        msg = user_cb(n, step, w, act) if user_cb is not None else None
        if msg:
            return msg
        if l_stop is not None and rows[-1]["depth"] > l_stop:
            return f"depth {rows[-1]['depth']:.4g} > l_stop={l_stop:g}"
        if rows[0]["n_active_self"] > 0 and rows[-1]["n_active_self"] == 0:
            return "self-contact vanished"
        return None

    res = gradient_flow(prob, w, delta, act, callback=cb, **flow_options)
    table = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    X1, x_s = upper_profile(prob, prob.state_from_z(prob.mp.homogeneous(stretch)))
    return BlockFlow(
        stretch=float(stretch),
        L0=float(L0),
        flow=res,
        times=res.times,
        size={k: table[k] for k in ("h", "depth", "contact_length", "contact_depth")},
        measures={
            k: table[k] for k in ("plate_force", "energy_stored", "n_active_self")
        },
        profile_X1=X1,
        profiles=np.array(profs),
        profile_s=x_s,
        B=prob.B,
        l_r=prob.B ** (1.0 / 3.0),
        n_unknowns=prob.size,
        block=N,
        projection_distance=proj,
    )
