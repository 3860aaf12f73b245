"""The half-space crease with the bending skin, followed to its end at contact opening.

The block of :mod:`solver.scenes.halfspace` (right half X1 ∈ [0, N], X2 ∈ [0, N] of
an incompressible neo-Hookean material, mu0 = 1, mirror symmetric about X1 = 0,
roller u2 = 0 on the bottom) with the skin of the strip on its free upper surface Γ,

    E = ½ ∫ (|F|² − 2) dA + (B/2) ∫_Γ |∂²x/∂X1²|² dX1     under J = 1,

(:mod:`solver.skin`, mirrored at X1 = 0), and the crease length FREE: the upper
surface meets its mirror image through the self-contact inequality x1 ≥ 0 on Γ
(X1 > 0), as on the strip. The only length besides the block is
l_r = B^(1/3); lengths are in units of the block N = 1 unless a mesh says
otherwise, energies in mu0 N² per unit depth.

The compression is applied by a frictionless rigid wall on the side X1 = N at
x1 = Δ/2 (the inequality u1 ≤ Δ/2 − X1, active wherever the block pushes on it,
i.e. everywhere under compression): the far-field stretch is λ = Δ/(2N), the
compressive strain ε = 1 − λ, and the problem is the strip's continuation problem
(:class:`solver.scenes.strip.StripProblem`: state w = [z_free, π], residual,
symmetric KKT factorization, stability index) with the side wall in the place of
the strip's plates and the bottom roller in the place of its anchor.

A crease of reference length L (contact on 0 < X1 ≤ L) is in equilibrium at a
strain ε(L) that rises with L in a finite block (a larger crease feels the block:
the imposed-length roots of :mod:`solver.scenes.halfspace` are ε = 0.3646, 0.3564,
0.3538, 0.3530 for N/L = 8, 16, 32, 64, → 0.35247): this is the stable crease
branch, the analogue of the strip's bottom branch. Traced toward smaller strain
(larger Δ) it shrinks; where L is a few l_r the skin takes over, and the branch
ends where continuing it needs the contact to open: the largest Δ along the followed
path, Δ_end (a contact-opening corner, located one contact node at a time by
:func:`solver.continuation.pseudo_arclength`), with end strain ε_end = 1 − Δ_end/(2N).
The scale-free limit is l_r/N → 0.

Start (:func:`build_crease`): a crease of imposed length L0 (the self-contact rows
with X1 ≤ L0 held active as equalities) closed from the homogeneous state at a mild
strain in ``ramp`` steps of their right-hand side, marched at fixed contact to the
starting strain (:func:`close_crease`), then the active-set Newton solve at fixed Δ
that frees the crease's length.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from solver.contact import LinearInequalities
from solver.continuation import (
    ArclengthSettings,
    ContinuationPoint,
    FixedParameter,
    pseudo_arclength,
)
from solver.errors import SolverInputError
from solver.mesh import BLOCK_NAMES, graded_rect
from solver.newton import newton
from solver.scenes.strip.problem import StripProblem

__all__ = [
    "CreaseEnd",
    "SkinnedBlock",
    "block_mesh",
    "build_crease",
    "close_crease",
    "follow_crease_end",
]

Progress = Callable[[int, "int | None", str], None]


def block_mesh(
    l_r: float,
    *,
    block: float = 1.0,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
):
    """The block [0, N]² graded toward the crease tip X = (0, N) by the strip's rule
    (:func:`solver.scenes.strip.strip_mesh`): h_min = l_r / h_min_factor at the tip,
    element size alpha · r at the distance r, at most h_max (default N/4)."""
    if not (np.isfinite(l_r) and 0 < l_r < block):
        raise SolverInputError(
            f"l_r: expected 0 < l_r < block = {block}, got {l_r} (l_r = B^(1/3))."
        )
    h_max = block / 4.0 if h_max is None else float(h_max)
    return graded_rect(
        block,
        block,
        focus=(0.0, block),
        h_min=l_r / h_min_factor,
        alpha=alpha,
        h_max=h_max,
        names=BLOCK_NAMES,
    )


class SkinnedBlock(StripProblem):
    """The block with skin and self-contact as a continuation problem in Δ.

    Everything but the boundary conditions is the strip's
    (:class:`solver.scenes.strip.StripProblem` on the contact-scene base
    :class:`solver.scenes.contact_scene.ContactScene`); here the eliminated dofs are
    u1 on the symmetry line and u2 on the bottom (``bottom="roller"``) or at its
    node X = (0, 0) only (``bottom="anchor"``: the strip's anchor, a traction-free
    bottom, as :mod:`solver.flow.halfspace_flow` loads the block), the inequalities
    the self-contact x1 ≥ 0 on Γ (X1 > 0) and the side wall x1 ≤ Δ/2 (the strip's
    "plate" rows, on the side X1 = N), and there are no end springs.

    Parameters
    ----------
    mesh : block mesh with the boundaries of :data:`solver.mesh.BLOCK_NAMES`.
    B : skin stiffness (mu0 N³); B = 0 is the skinless block.
    element, kappa, linear_solver : as for the strip.
    bottom : "roller" (u2 = 0 on the bottom) or "anchor" (u2 = 0 at X = (0, 0)).
    """

    BOTTOMS = ("roller", "anchor")

    def __init__(
        self,
        mesh,
        B: float,
        element: str = "p2p1-aug",
        kappa: float = 10.0,
        linear_solver: str | None = None,
        bottom: str = "roller",
    ):
        if bottom not in self.BOTTOMS:
            raise SolverInputError(
                f"bottom: expected one of {self.BOTTOMS}, got {bottom!r}"
            )
        self.bottom = bottom
        self.block = float(mesh.p[0].max())
        super().__init__(mesh, B, element, kappa, linear_solver)

    def fixed_dofs(self) -> np.ndarray:
        mp = self.mp
        d2b = mp.boundary_dofs("bottom", 1)
        if self.bottom == "anchor":
            d2b = d2b[np.argmin(mp.node_X(d2b)[:, 0])]
        return np.union1d(mp.boundary_dofs("symmetry", 0), d2b)

    def build_contact(self) -> LinearInequalities:
        return self.surface_contact("upper", "side", plate_off_mirror=False)

    def spring_dofs(self) -> np.ndarray:
        return np.zeros(0, dtype=np.int64)

    # ------------------------------------------------------------ parameter maps
    def delta(self, strain: float) -> float:
        """Δ = 2 N (1 − ε): the wall position for the far-field strain ε."""
        return 2.0 * self.block * (1.0 - float(strain))

    def strain(self, delta: float) -> float:
        """ε = 1 − Δ/(2N)."""
        return 1.0 - float(delta) / (2.0 * self.block)

    def flat_energy(self, delta: float) -> float:
        """Exact energy of the flat (homogeneous) half block, N² · ½(λ² + λ⁻² − 2);
        its skin energy is zero (a straight surface)."""
        lam = float(delta) / (2.0 * self.block)
        return self.block**2 * 0.5 * (lam**2 + lam**-2 - 2.0)

    def homogeneous_state(self, delta: float) -> np.ndarray:
        """w of the flat state at Δ (multipliers zero: set by the first solve)."""
        return self.state_from_z(self.mp.homogeneous(float(delta) / (2 * self.block)))

    def energy_half(self, w: np.ndarray) -> float:
        """Bulk Lagrangian + skin energy of the computed half (mu0 N²)."""
        z = self.full_z(w)
        return self.mp.energy(z) + self.skin.energy(z)

    def delta_energy(self, w: np.ndarray, delta: float) -> float:
        """ΔE = E_creased − E_flat of the half at equal Δ (mu0 N²)."""
        return self.energy_half(w) - self.flat_energy(delta)

    def contact_extent(self, active: np.ndarray) -> tuple[float, float]:
        """(X1 of the last active self-contact node, X1 of the next node): the
        crease's reference length lies between them (0, first node: none)."""
        act = np.asarray(active, dtype=bool)[self.is_self]
        X = self.self_X1
        if not np.any(act):
            return 0.0, float(X.min())
        last = float(X[act].max())
        beyond = X[X > last]
        return last, float(beyond.min()) if beyond.size else math.inf

    def initial_active(self, L0: float) -> np.ndarray:
        """Every wall row and the self-contact rows with X1 ≤ L0."""
        act = self.is_plate.copy()
        act[np.flatnonzero(self.is_self)[self.self_X1 <= L0 * (1 + 1e-12)]] = True
        return act

    def measures(self, w, lam, active) -> dict[str, Any]:
        """The strip's observables plus the strain, ΔE of the half and the contact
        extent."""
        m = super().measures(w, lam, active)
        lo, hi = self.contact_extent(active)
        m.update(
            strain=self.strain(lam),
            delta_energy_half=self.delta_energy(w, lam),
            contact_last_X1=lo,
            contact_next_X1=hi,
        )
        return m


def _ramped(ineq: LinearInequalities, is_self: np.ndarray, lam: float, s: float):
    """The inequalities with the self rows' right-hand side X1 → X1 (1 − (1 − s) λ):
    gap zero at the homogeneous x1 = λ X1 for s = 0, at x1 = 0 for s = 1."""
    rhs = ineq.rhs.copy()
    rhs[is_self] = ineq.rhs[is_self] * (1.0 - (1.0 - s) * lam)
    return replace(ineq, rhs=rhs)


def close_crease(
    prob: SkinnedBlock,
    strain: float,
    L0: float,
    *,
    ramp: int = 6,
    close_strain: float = 0.25,
    march: float = 0.01,
    tol: float | None = None,
    max_iter: int = 30,
) -> tuple[np.ndarray, float, np.ndarray]:
    """(w, Δ, active): the crease of imposed length L0 at ``strain`` (every wall row
    and the self rows with X1 ≤ L0 held active, i.e. x1 = 0 there).

    Closed from the homogeneous state at the milder ``close_strain`` (at most
    ``strain``) in ``ramp`` steps of the self rows' right-hand side (squeezing a
    fold shut near the crease strain trips a wrinkle beyond the mouth, see
    :mod:`solver.scenes.halfspace`), then marched to ``strain`` at fixed active set
    in steps of at most ``march``, each from the last state plus the homogeneous
    increment. Raises RuntimeError naming the step that did not converge.
    """
    tol = prob.newton_tol() if tol is None else tol
    e0 = min(float(close_strain), float(strain))
    delta = prob.delta(e0)
    lam = delta / (2 * prob.block)
    act = prob.initial_active(L0)
    w = prob.homogeneous_state(delta)
    full = prob.ineq
    try:
        for s in np.linspace(0.0, 1.0, ramp + 1)[1:]:
            prob.ineq = _ramped(full, prob.is_self, lam, float(s))
            r = newton(prob, w, FixedParameter(delta, act, update_active=False),
                       tol=tol, max_iter=max_iter)  # fmt: skip
            if not r.success:
                raise RuntimeError(
                    f"closing the crease L0 = {L0:g} at strain {e0:g}: ramp "
                    f"{s:.3f} did not converge ({r.message})"
                )
            w = r.z
    finally:
        prob.ineq = full
    n_march = max(1, math.ceil((float(strain) - e0) / march - 1e-9))
    for e in np.linspace(e0, float(strain), n_march + 1)[1:]:
        d = prob.delta(float(e))
        guess = w + prob.homogeneous_state(d) - prob.homogeneous_state(delta)
        guess[prob.n_free :] = w[prob.n_free :]
        r = newton(prob, guess, FixedParameter(d, act, update_active=False),
                   tol=tol, max_iter=max_iter)  # fmt: skip
        if not r.success:
            raise RuntimeError(
                f"the imposed crease L0 = {L0:g} at strain {e:g}: {r.message}"
            )
        w, delta = r.z, d
    return w, delta, act


def build_crease(
    prob: SkinnedBlock,
    strain: float,
    L0: float,
    *,
    ramp: int = 6,
    tol: float | None = None,
    max_iter: int = 30,
) -> tuple[np.ndarray, float, np.ndarray, str]:
    """(w, Δ, active, message): :func:`close_crease`, then the crease's length freed
    (active-set Newton at fixed Δ, :class:`solver.continuation.FixedParameter`).

    Raises RuntimeError naming the step that did not converge.
    """
    tol = prob.newton_tol() if tol is None else tol
    w, delta, act = close_crease(
        prob, strain, L0, ramp=ramp, tol=tol, max_iter=max_iter
    )
    n_imposed = int(np.count_nonzero(act & prob.is_self))
    r = newton(prob, w, FixedParameter(delta, act), tol=tol, max_iter=4 * max_iter)
    if not r.success:
        raise RuntimeError(
            f"freeing the crease length at strain {strain:g} from L0 = {L0:g}: "
            f"{r.message}"
        )
    n_free = int(np.count_nonzero(r.active & prob.is_self))
    msg = (
        f"closed {n_imposed} contact nodes (L0 = {L0:g}) at strain {strain:g}; "
        f"free length: {n_free} nodes after {r.active_changes} active-set changes"
    )
    return r.z, delta, r.active, msg


@dataclass
class CreaseEnd:
    """The followed crease branch and its end (largest Δ of the path).

    ``points``: per continuation point the observables of
    :meth:`SkinnedBlock.measures` (less the field arrays), its label and index.
    ``end``: the point of largest Δ (its ``label`` says whether it is a located
    corner), with ``opens_after``: whether the next point has fewer contact nodes.
    """

    l_r: float
    block: float
    h_min_factor: float
    alpha: float
    n_unknowns: int
    status: str
    message: str
    start_message: str = ""
    points: list[dict] = field(default_factory=list)
    end_index: int = -1
    wall_s: float = 0.0

    @property
    def end(self) -> dict:
        return self.points[self.end_index] if self.points else {}

    @property
    def end_strain(self) -> float:
        return float(self.end.get("strain", math.nan))

    def summary(self) -> dict:
        """JSON-serialisable: the end point and the branch's table."""
        e = self.end
        nxt = (
            self.points[self.end_index + 1]
            if 0 <= self.end_index < len(self.points) - 1
            else {}
        )
        opens = bool(nxt) and nxt["n_active_self"] < e.get("n_active_self", 0)
        return {
            "l_r": self.l_r,
            "block": self.block,
            "l_r_over_block": self.l_r / self.block,
            "h_min_factor": self.h_min_factor,
            "alpha": self.alpha,
            "unknowns": self.n_unknowns,
            "status": self.status,
            "message": self.message,
            "start": self.start_message,
            "end_strain": self.end_strain,
            "end_delta": float(e.get("delta", math.nan)),
            "end_label": e.get("label", ""),
            "end_index": e.get("index", -1),
            "end_contact_last_over_l_r": e.get("contact_last_X1", math.nan) / self.l_r,
            "end_contact_next_over_l_r": e.get("contact_next_X1", math.nan) / self.l_r,
            "end_contact_nodes": e.get("n_active_self", -1),
            "end_delta_energy_half": e.get("delta_energy_half", math.nan),
            "contact_opens_after_end": opens,
            "is_last_point": self.end_index == len(self.points) - 1,
            "wall_s": self.wall_s,
            "branch": [
                {
                    k: p[k]
                    for k in (
                        "strain",
                        "delta_energy_half",
                        "contact_last_X1",
                        "n_active_self",
                        "label",
                        "index",
                    )
                }
                for p in self.points
            ],
        }


_SCALARS = (
    "delta",
    "strain",
    "energy",
    "delta_energy_half",
    "contact_last_X1",
    "contact_next_X1",
    "n_active_self",
    "n_active_plate",
    "plate_force",
)


def follow_crease_end(
    l_r: float,
    start_strain: float,
    *,
    block: float = 1.0,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    L0_over_l_r: float = 4.0,
    past_end: float = 2e-3,
    ds: float = 1e-3,
    ds_max: float = 0.05,
    max_steps: int = 400,
    max_wall_s: float = 1800.0,
    progress: Progress | None = None,
    linear_solver: str | None = None,
) -> CreaseEnd:
    """Trace the skinned crease from a crease of length L0 = ``L0_over_l_r`` · l_r
    toward smaller strain to the end of the branch.

    ``start_strain``: where the crease is closed and its length freed; it must lie
    on the branch, above its end (e.g. a little above a coarser rung's end strain).
    The run stops once the strain has risen ``past_end`` above the smallest strain
    met (Δ past its largest value: the end has been passed), on ``max_steps`` or
    ``max_wall_s``. B = l_r³ (units of the block).
    """
    t0 = time.perf_counter()
    mesh = block_mesh(l_r, block=block, h_min_factor=h_min_factor, alpha=alpha)
    prob = SkinnedBlock(mesh, l_r**3, linear_solver=linear_solver)
    L0 = L0_over_l_r * l_r
    strain0 = float(start_strain)
    out = CreaseEnd(l_r, block, h_min_factor, alpha, prob.size, "failed", "")
    try:
        w, delta, act, out.start_message = build_crease(prob, strain0, L0)
    except RuntimeError as exc:
        out.message = str(exc)
        out.wall_s = time.perf_counter() - t0
        return out
    best = {"delta": -math.inf}

    def on_point(p: ContinuationPoint) -> str | None:
        m = prob.measures(p.z, p.lam, p.active)
        row = {k: m[k] for k in _SCALARS}
        row["label"] = p.label
        row["index"] = int(prob.stability_index(p.z, p.lam, p.active))
        out.points.append(row)
        if p.lam > best["delta"]:
            best["delta"] = p.lam
            out.end_index = len(out.points) - 1
        if progress is not None:
            progress(
                len(out.points),
                None,
                f"l_r={l_r:g} strain={row['strain']:.6f} contact "
                f"{row['contact_last_X1'] / l_r:.3f} l_r ({row['n_active_self']} "
                f"nodes) {p.label}",
            )
        if time.perf_counter() - t0 > max_wall_s:
            return f"max_wall_s={max_wall_s:g} reached"
        if prob.strain(p.lam) > prob.strain(best["delta"]) + past_end:
            return "past the end"
        if row["n_active_self"] == 0:
            return "contact open"
        return None

    settings = ArclengthSettings(
        ds=ds, ds_min=1e-9, ds_max=ds_max, max_steps=max_steps,
        tol=prob.newton_tol(), max_iter=15, corners="locate",
    )  # fmt: skip
    res = pseudo_arclength(
        prob, w, delta, settings, active0=act, direction=+1.0, callback=on_point
    )
    out.status = res.status
    out.message = res.message
    out.wall_s = time.perf_counter() - t0
    return out
