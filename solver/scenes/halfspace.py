"""Half-space scene: the zero-energy crease strain of the scale-free auxiliary problem.

A block X1 ∈ [0, N L], X2 ∈ [0, N L] (the right half, mirror symmetric about X1 = 0)
of incompressible neo-Hookean material (mu0 = 1) is compressed homogeneously to the
stretch λ along its free upper surface: u1 = (λ − 1) N L on the side X1 = N L (roller,
x2 free), u2 = 0 on the bottom (roller), u1 = 0 on the symmetry line X1 = 0. A crease
of imposed reference length L is a Dirichlet fold: the upper-surface nodes with
X1 ≤ L are put on the mirror plane, x1 = 0 (frictionless: x2 free); the rest of the
upper surface is free (optionally with the self-contact inequality x1 ≥ 0, see
``CreasedBlock``; the reported roots check that it is not violated). The crease tip
is the material point X = (0, N L), where the 90° corner of the half block is
flattened to 180° (its pressure is log-singular, hence the mesh grading toward the
tip and the mouth X = (L, N L)).

The energy difference at equal imposed strain,

    ΔE(λ, L) = E_creased − E_flat,    E_flat = N² L² · ½(λ² + λ⁻² − 2),

scales as L² c(λ) for L ≪ block (scale-free problem), and c changes sign at the
zero-energy crease stretch λ_c (strain ε_c = 1 − λ_c; Hong, Zhao & Suo 2009:
ε_c = 0.354). The finite block shifts the root by O((L/block)^q) (observed q ≈ 1.7–1.8);
we compute λ_c for a ladder of block sizes N and meshes and extrapolate. Energies
are discrete Lagrangian values (stationary, so their error is of second order in the
state's).

Lengths in units of L (the problem has no other scale), energies in mu0 L² per unit
depth, stretches dimensionless.

Procedure per (N, mesh), see ``crease_root``: close the fold at a mild strain by
ramping the fold nodes' x1 from the homogeneous value to 0, then lower λ toward the
root from the side ΔE > 0 by a damped Newton iteration on ΔE(λ) with the exact
slope from the multipliers (envelope theorem), each state restarted from the last
converged one plus the homogeneous increment.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import brentq

from solver.contact import LinearEqualities, LinearInequalities, self_contact
from solver.errors import SolverInputError
from solver.extrapolation import three_point_limit
from solver.linsolve import make_factorization
from solver.mesh import BLOCK_NAMES, graded_rect
from solver.mixed import MixedProblem
from solver.newton import KKT, NewtonResult, newton

__all__ = [
    "CreasedBlock",
    "CreaseRoot",
    "HalfspaceResult",
    "crease_root",
    "extrapolate_block",
    "solve",
]

Progress = Callable[[int, "int | None", str], None]


class CreasedBlock:
    """The discrete creased-block problem for one block size and mesh.

    Parameters
    ----------
    block : block size N in units of the crease length L (block = N × N).
    h_tip : smallest element size at the crease tip and mouth (units of L).
    alpha : grading rate, h ≈ alpha · distance to the tip or the mouth.
    element, kappa : CORE's mixed element pair and augmentation.
    h_max : largest element size (default block / 4).
    contact_beyond_fold : add the self-contact inequality x1 ≥ 0 on the upper
        surface beyond the fold (active set). Off by default: above the critical
        strain the crease wants to grow, the contact zone beyond the mouth then
        zips on toward the block size and Newton stalls on large blocks; without
        it the surface beyond the mouth may penetrate the mirror plane slightly
        on the ΔE < 0 side of the bracket, which leaves the root unchanged as long
        as the state AT the root does not penetrate (``CreaseRoot.min_gap``
        reports it: the root is exact for the contact problem when min_gap ≥ 0).
    """

    def __init__(
        self,
        block: float,
        h_tip: float,
        alpha: float,
        *,
        element: str = "p2p1-aug",
        kappa: float = 10.0,
        h_max: float | None = None,
        contact_beyond_fold: bool = False,
    ) -> None:
        if not (np.isfinite(block) and block >= 2):
            raise SolverInputError(
                f"block: the block must be at least twice the crease length, got "
                f"block/L = {block}."
            )
        self.block = float(block)
        self.h_tip, self.alpha = float(h_tip), float(alpha)
        h_max = self.block / 4 if h_max is None else float(h_max)
        foci = np.array([[0.0, self.block], [1.0, self.block]])
        self.mesh = graded_rect(
            self.block,
            self.block,
            focus=foci,
            h_min=self.h_tip,
            alpha=alpha,
            h_max=h_max,
            names=BLOCK_NAMES,
            distance="centroid",
        )
        self.problem = MixedProblem(self.mesh, element=element, kappa=kappa)
        self._fact = None  # the KKT factorization kept across solves
        P = self.problem
        n = P.n
        up0 = P.boundary_dofs("upper", 0)
        upX = P.node_X(up0)[:, 0]
        fold = upX <= 1.0 + 1e-12
        self.fold_dofs, self.fold_X1 = up0[fold], upX[fold]
        sym = P.boundary_dofs("symmetry", 0)
        sym = np.setdiff1d(sym, self.fold_dofs)
        side = P.boundary_dofs("side", 0)
        bottom = P.boundary_dofs("bottom", 1)
        self.sym_dofs, self.side_dofs, self.bottom_dofs = sym, side, bottom
        self.contact_beyond_fold = bool(contact_beyond_fold)
        self.free_dofs, self.free_X1 = up0[~fold], upX[~fold]
        self.ineq: LinearInequalities = (
            self_contact(up0[~fold], upX[~fold], n)
            if self.contact_beyond_fold
            else LinearInequalities.empty(n)
        )
        self.upper_dofs = up0
        self.n = n

    @property
    def n_unknowns(self) -> int:
        return self.n

    @property
    def n_elements(self) -> int:
        return self.mesh.t.shape[1]

    def equalities(self, fold: float = 1.0) -> LinearEqualities:
        """Dirichlet rows with the side value linear in the parameter λ.

        fold ∈ [0, 1] ramps the fold nodes from the homogeneous x1 = λ X1 (0) to the
        mirror plane x1 = 0 (1): u1 = (λ − 1) X1 (1 − fold) − X1 fold.
        """
        d = np.r_[self.sym_dofs, self.side_dofs, self.bottom_dofs, self.fold_dofs]
        k = d.size
        rows = _unit_rows(d, self.n)
        X1s = np.full(self.side_dofs.size, self.block)
        Xf = self.fold_X1
        rhs = np.r_[
            np.zeros(self.sym_dofs.size),
            -X1s,
            np.zeros(self.bottom_dofs.size),
            -Xf * (1 - fold) - Xf * fold,
        ]
        drhs = np.r_[
            np.zeros(self.sym_dofs.size),
            X1s,
            np.zeros(self.bottom_dofs.size),
            Xf * (1 - fold),
        ]
        assert rhs.size == k
        return LinearEqualities(rows, rhs, drhs)

    def flat_energy(self, lam: float) -> float:
        """Exact energy of the homogeneous state, N² · ½(λ² + λ⁻² − 2) (mu0 L²)."""
        return self.block**2 * 0.5 * (lam**2 + lam**-2 - 2.0)

    def solve_state(
        self, lam: float, z0: np.ndarray, fold: float = 1.0, **kw
    ) -> NewtonResult:
        """Creased (fold = 1) equilibrium at stretch λ from the guess z0 (``kw``:
        ``tol``, ``max_iter`` and the options of :class:`solver.newton.KKT`)."""
        tol = kw.pop("tol", 1e-9)
        max_iter = kw.pop("max_iter", 60)
        # A displacement step cap (L units) keeps far-from-solution steps from
        # inverting the tip elements; pressure steps are not capped.
        kw.setdefault("max_step", 0.25)
        kw.setdefault("step_dofs", slice(0, self.problem.n_u))
        # one factorization object per block: its symbolic analysis is kept across
        # the many solves of a root search (same pattern per working set)
        if self._fact is None:
            self._fact = make_factorization()
        kw.setdefault("linear_solver", self._fact)
        method = KKT(eq=self.equalities(fold), ineq=self.ineq, param=lam, **kw)
        return newton(self.problem, z0, method, tol=tol, max_iter=max_iter)

    def predict(self, z: np.ndarray, lam_from: float, lam_to: float) -> np.ndarray:
        """Guess at λ_to from a state at λ_from: add the homogeneous increment (the
        far field is homogeneous, so this carries most of the change)."""
        P = self.problem
        return z + P.homogeneous(lam_to) - P.homogeneous(lam_from)

    def build_fold(self, lam: float, steps: int = 4) -> tuple[np.ndarray, int]:
        """Ramp the fold closed at stretch λ; returns (state, Newton iterations)."""
        z = self.problem.homogeneous(lam)
        its = 0
        for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
            res = self.solve_state(lam, z, fold=float(s))
            its += res.iterations
            if not res.success:
                raise RuntimeError(
                    f"building the fold failed at ramp {s:.3f} (block {self.block}, "
                    f"h_tip {self.h_tip}): {res.message}"
                )
            z = res.z
        return z, its

    def min_gap(self, z: np.ndarray) -> float:
        """min x1 on the upper surface beyond the fold (< 0: penetration), L."""
        return float(np.min(self.free_X1 + z[self.free_dofs]))

    def delta_energy(self, lam: float, z: np.ndarray) -> float:
        """ΔE = L(z) − E_flat(λ) (mu0 L²)."""
        return self.problem.energy(z) - self.flat_energy(lam)


def _unit_rows(d: np.ndarray, n: int) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(d.size), (np.arange(d.size), d)), shape=(d.size, n))


@dataclass
class CreaseRoot:
    """Zero-energy crease stretch for one (block, mesh)."""

    block: float
    h_tip: float
    alpha: float
    n_unknowns: int
    n_elements: int
    lam_c: float
    samples: list[tuple[float, float]]  # (λ, ΔE) evaluated
    newton_iterations: int
    wall_s: float
    status: str
    message: str
    min_fold_multiplier: float = float("nan")
    min_gap: float = float("nan")

    @property
    def strain_c(self) -> float:
        return 1.0 - self.lam_c


class _Failed(Exception):
    """A root search that cannot go on, with the CreaseRoot status and message."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


@dataclass
class _Search:
    """The evaluations of ΔE(λ) of one root search: every converged creased state
    by λ (the restart points), the (λ, ΔE) samples and the Newton iterations."""

    cb: CreasedBlock
    states: dict[float, np.ndarray] = field(default_factory=dict)
    results: dict[float, NewtonResult] = field(default_factory=dict)
    samples: list[tuple[float, float]] = field(default_factory=list)
    its: int = 0

    def record(self, lam: float, res: NewtonResult) -> float:
        """Keep the converged state at λ; return ΔE(λ)."""
        f = self.cb.delta_energy(lam, res.z)
        self.samples.append((lam, f))
        self.states[lam] = res.z
        self.results[lam] = res
        return f

    def slope(self, lam: float, res: NewtonResult) -> float:
        """dΔE/dλ = −νᵀ ∂rhs/∂λ − dE_flat/dλ from the equality multipliers ν
        (envelope theorem)."""
        dE = -res.eq_multipliers @ self.cb.equalities().drhs_dparam
        return float(dE - self.cb.block**2 * (lam - lam**-3))


def _reach(
    cb: CreasedBlock, states: dict, lam: float, max_halvings: int = 3
) -> tuple[NewtonResult, int]:
    """Creased state at λ from the converged state nearest in λ; on failure march
    there in 2, 4, 8 substeps (each from the previous substep's state)."""
    start = min(states, key=lambda q: abs(q - lam))
    its = 0
    for k in range(max_halvings + 1):
        z, q, res = states[start], start, None
        for t in np.linspace(start, lam, 2**k + 1)[1:]:
            res = cb.solve_state(float(t), cb.predict(z, q, float(t)))
            its += res.iterations
            if not res.success:
                break
            z, q = res.z, float(t)
        if res is not None and res.success:
            return res, its
    return res, its


def crease_root(
    block: float,
    h_tip: float,
    alpha: float,
    *,
    lam_build: float = 0.80,
    dlam: float = 0.04,
    lam_min: float = 0.55,
    xtol: float = 1e-7,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    contact_beyond_fold: bool = False,
) -> CreaseRoot:
    """λ_c with ΔE(λ_c) = 0 for one block size and mesh.

    The fold is closed at the mild stretch ``lam_build`` (squeezing it closed at a
    strain near the critical one trips a mesh-scale wrinkle just beyond the crease
    mouth, where the closing fold compresses the surface past Biot's strain). The
    root is then approached from the side ΔE > 0 (strain below critical, where the
    imposed fold is held open by the Dirichlet rows and Newton is safe) by Newton's
    method on ΔE(λ) (damped to 0.7 of the step), with the exact slope
    dΔE/dλ = −νᵀ ∂rhs/∂λ − dE_flat/dλ from the equality multipliers ν (envelope
    theorem), steps capped at ``dlam``. Beyond
    the critical strain the creased branch of large blocks ends at a turning point
    a little past the root (the crease wants to grow), so ΔE < 0 states are only
    visited by the small Newton overshoot; a bracket found that way is refined by
    Brent's method (``scipy.optimize.brentq``, to ``xtol`` in λ). Every solve
    restarts from the converged state nearest in λ (a failure is retried in 2, 4, 8
    substeps).
    """
    t0 = time.perf_counter()
    cb = CreasedBlock(
        block,
        h_tip,
        alpha,
        element=element,
        kappa=kappa,
        contact_beyond_fold=contact_beyond_fold,
    )
    search = _Search(cb)
    ident = (block, h_tip, alpha, cb.n, cb.n_elements)
    try:
        lam_c, final, note = _find_root(search, lam_build, dlam, lam_min, xtol)
    except _Failed as exc:
        return CreaseRoot(
            *ident, float("nan"), search.samples, search.its,
            time.perf_counter() - t0, exc.status, exc.message,
        )  # fmt: skip
    return CreaseRoot(
        *ident,
        float(lam_c),
        search.samples,
        search.its,
        time.perf_counter() - t0,
        "converged",
        f"{len(search.samples)} evaluations of ΔE, last {search.samples[-1][1]:.2e}"
        + note,
        _fold_multiplier(cb, final),
        cb.min_gap(final.z),
    )


def _find_root(
    search: _Search, lam_build: float, dlam: float, lam_min: float, xtol: float
) -> tuple[float, NewtonResult, str]:
    """(λ_c, the creased state there, a note for the message): the creased state at
    ``lam_build``, one-sided Newton on ΔE toward the root, and Brent's method on the
    bracket if Newton overshot it."""
    res_b, fb = _creased_start(search, lam_build)
    b, fb, res_b, over = _newton_on_dE(
        search, lam_build, fb, res_b, dlam, lam_min, xtol
    )
    if over is None:
        return b - fb / search.slope(b, res_b), res_b, ""
    a, fa = over
    return _refine_bracket(search, a, fa, b, fb, xtol)


def _creased_start(search: _Search, lam_build: float) -> tuple[NewtonResult, float]:
    """The fold closed at ``lam_build`` and the creased equilibrium there, with
    ΔE > 0 (else no root lies ahead)."""
    cb = search.cb
    try:
        z, search.its = cb.build_fold(lam_build)
    except RuntimeError as exc:
        raise _Failed("failed", str(exc)) from exc
    res = cb.solve_state(lam_build, z)
    search.its += res.iterations
    if not res.success:
        raise _Failed("failed", f"creased state at λ = {lam_build}: {res.message}")
    f = search.record(lam_build, res)
    if f <= 0:
        raise _Failed(
            "no_bracket",
            f"ΔE(λ = {lam_build}) = {f:.3e} <= 0: build the fold at a milder strain.",
        )
    return res, f


def _newton_on_dE(
    search: _Search,
    b: float,
    fb: float,
    res_b: NewtonResult,
    dlam: float,
    lam_min: float,
    xtol: float,
) -> tuple[float, float, NewtonResult, tuple[float, float] | None]:
    """One-sided damped Newton on ΔE(λ) from ΔE(b) = fb > 0 toward smaller λ.

    Returns (b, ΔE(b), state at b, None) once the Newton step is below ``xtol``, or
    (b, ΔE(b), state at b, (a, ΔE(a))) when a step lands on ΔE(a) <= 0 (a bracket
    [a, b]). A failed solve halves the step cap and retries.
    """
    cb = search.cb
    cap = dlam
    for _ in range(60):
        d = search.slope(b, res_b)
        if d <= 0:
            raise _Failed("failed", f"dΔE/dλ = {d:.3e} <= 0 at λ = {b}: no root ahead.")
        step = fb / d
        if step < xtol:
            return b, fb, res_b, None
        # Damped (0.7): ΔE is concave here and its slope grows toward the turning
        # point, so the full tangent step overshoots past the root.
        target = b - min(0.7 * step, cap)
        if target < lam_min:
            raise _Failed("no_bracket", f"ΔE > 0 down to λ = {b} (lam_min {lam_min}).")
        res = cb.solve_state(target, cb.predict(res_b.z, b, target))
        search.its += res.iterations
        if not res.success:
            cap = 0.5 * min(step, cap)
            if cap < xtol:
                raise _Failed("failed", f"Newton failed at λ = {target}: {res.message}")
            continue
        f = search.record(target, res)
        if f > 0:
            b, fb, res_b = target, f, res
        else:
            return b, fb, res_b, (target, f)
    raise _Failed("failed", "no convergence of the Newton iteration on ΔE(λ).")


def _refine_bracket(
    search: _Search, a: float, fa: float, b: float, fb: float, xtol: float
) -> tuple[float, NewtonResult, str]:
    """The root of ΔE on [a, b] (ΔE(a) <= 0 < ΔE(b)) by Brent's method, each
    evaluation a creased solve from the nearest converged state (:func:`_reach`)."""
    known = {a: fa, b: fb}

    def dE(lam: float) -> float:
        if lam not in known:
            res, n_it = _reach(search.cb, search.states, lam)
            search.its += n_it
            if not res.success:
                raise _Failed("failed", f"Newton failed at λ = {lam}: {res.message}")
            known[lam] = search.record(lam, res)
        return known[lam]

    lam_c, info = brentq(dE, a, b, xtol=xtol, maxiter=40, full_output=True, disp=False)
    note = f", bracketed, Brent to {xtol:.0e} in {info.iterations} iterations"
    return lam_c, search.results[lam_c], note


def _fold_multiplier(cb: CreasedBlock, final: NewtonResult) -> float:
    """Smallest contact force on the fold nodes, −(equality multiplier); the tip
    node also carries the symmetry line's reaction, so it is left out."""
    mu = -final.eq_multipliers[-cb.fold_dofs.size :]
    return float(np.min(mu[cb.fold_X1 > 0]))


def extrapolate_block(
    blocks: np.ndarray, values: np.ndarray
) -> tuple[float, float, float]:
    """Extrapolate v(N) = v∞ + a N^(−q) to N → ∞ with the observed order q.

    Parameters
    ----------
    blocks : block sizes N (units of L), at least three distinct.
    values : the quantity at each N (e.g. the crease strain).

    Returns
    -------
    (v∞, error bar, q). v∞ and q come from the three largest blocks (q from the
    ratio of successive differences, Aitken's Δ² for geometric N). The error bar is
    the change of v∞ when the triple is shifted to smaller blocks (with four or more
    blocks), and at least a quarter of the last extrapolation step |v(N_max) − v∞|
    (the model's next term is unknown); this is a plausible bar, not a bound.
    """
    N = np.asarray(blocks, dtype=float)
    v = np.asarray(values, dtype=float)
    o = np.argsort(N)
    N, v = N[o], v[o]
    if N.size < 3 or np.unique(N).size != N.size:
        raise SolverInputError(
            f"extrapolate_block: need at least three distinct block sizes, got {N}."
        )
    try:
        v_inf, q = three_point_limit(N[-3:], v[-3:])
    except ValueError:
        # Non-monotone: no asymptotic range; report the spread honestly.
        return float(v[-1]), float(np.ptp(v[-3:])), float("nan")
    err = 0.25 * abs(v[-1] - v_inf)
    if N.size >= 4:
        try:
            v_prev, _ = three_point_limit(N[-4:-1], v[-4:-1])
            err = max(err, abs(v_inf - v_prev))
        except ValueError:
            err = max(err, float(np.ptp(v[-4:])))
    return v_inf, float(err), q


def _root_dict(r: CreaseRoot) -> dict:
    return {
        "block_over_L": float(r.block),
        "h_tip_over_L": float(r.h_tip),
        "alpha": float(r.alpha),
        "unknowns": int(r.n_unknowns),
        "elements": int(r.n_elements),
        "crease_strain": float(r.strain_c),
        "crease_stretch": float(r.lam_c),
        "status": r.status,
        "message": r.message,
        "newton_iterations": int(r.newton_iterations),
        "wall_s": float(r.wall_s),
        "min_fold_multiplier": float(r.min_fold_multiplier),
        "min_gap": float(r.min_gap),
    }


@dataclass
class HalfspaceResult:
    """The crease-strain ladder in block size and mesh, and its extrapolation.

    ``crease_strain`` = block-extrapolated strain at the ladder's mesh plus the mesh
    correction measured at ``mesh_block`` (mesh limit minus the ladder mesh's value;
    the mesh limit is the observed-order extrapolation of the three finest meshes,
    or the finest mesh itself with fewer levels); ``crease_strain_error`` =
    block-extrapolation error bar + mesh error (|finest − mesh limit|, or
    |finest − ladder mesh| without an extrapolation).
    """

    block_roots: list[CreaseRoot]
    mesh_roots: list[CreaseRoot]
    crease_strain: float
    crease_strain_error: float
    block_extrapolated: float
    block_error: float
    block_order: float
    mesh_correction: float
    wall_s: float
    mesh_limit: float = float("nan")
    mesh_order: float = float("nan")
    mesh_error: float = float("nan")
    literature: float = 0.354
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        """JSON-serialisable headline numbers (strains dimensionless, times in s)."""
        allr = self.block_roots + self.mesh_roots
        return {
            "scene": "halfspace",
            "crease_strain": self.crease_strain,
            "crease_strain_error": self.crease_strain_error,
            "crease_stretch": 1.0 - self.crease_strain,
            "block_extrapolated_strain": self.block_extrapolated,
            "block_extrapolation_error": self.block_error,
            "block_extrapolation_order": self.block_order,
            "mesh_correction": self.mesh_correction,
            "mesh_limit_at_mesh_block": self.mesh_limit,
            "mesh_order": self.mesh_order,
            "mesh_error": self.mesh_error,
            "literature_crease_strain": self.literature,
            "block_ladder": [_root_dict(r) for r in self.block_roots],
            "mesh_ladder": [_root_dict(r) for r in self.mesh_roots],
            "unknowns": int(max(r.n_unknowns for r in allr)),
            "wall_s": float(self.wall_s),
            "notes": list(self.notes),
        }

    def arrays(self) -> dict:
        """Nested dict of (value, units) for HDF5."""

        def table(rs: list[CreaseRoot]) -> dict:
            return {
                "block_over_L": (np.array([r.block for r in rs]), "1"),
                "h_tip_over_L": (np.array([r.h_tip for r in rs]), "1"),
                "alpha": (np.array([r.alpha for r in rs]), "1"),
                "crease_strain": (np.array([r.strain_c for r in rs]), "1"),
                "unknowns": (np.array([r.n_unknowns for r in rs]), "1"),
                "newton_iterations": (
                    np.array([r.newton_iterations for r in rs]),
                    "1",
                ),
                "wall_s": (np.array([r.wall_s for r in rs]), "s"),
            }

        return {
            "block_ladder": table(self.block_roots),
            "mesh_ladder": table(self.mesh_roots),
            "crease_strain": (np.array(self.crease_strain), "1"),
            "crease_strain_error": (np.array(self.crease_strain_error), "1"),
        }


#: A coarse ladder for a fast look (about 15 s): three small blocks, coarse mesh.
QUICK: dict[str, object] = {
    "blocks": (4.0, 8.0, 16.0),
    "h_tip": 0.1,
    "alpha": 0.45,
    "mesh_block": 16.0,
    "mesh_factors": (2.0, 0.7),
}


def solve(
    blocks: tuple[float, ...] = (8.0, 16.0, 32.0, 64.0),
    h_tip: float = 0.05,
    alpha: float = 0.3,
    mesh_block: float | None = None,
    mesh_factors: tuple[float, ...] = (2.0, 0.6),
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    progress: Progress | None = None,
) -> HalfspaceResult:
    """Crease strain: block ladder at (h_tip, alpha), mesh ladder at ``mesh_block``.

    Parameters
    ----------
    blocks : block sizes N (units of the crease length L), at least three.
    h_tip, alpha : the ladder's mesh (tip size in units of L, grading rate).
    mesh_block : block of the mesh study (default: the largest block, where the
        correction matters for the limit); mesh_factors scale h_tip and alpha of the
        extra meshes there (0.5 = every element size halved, about 4× unknowns).
    progress : optional callback (done, total, message).
    """
    blocks = tuple(float(b) for b in blocks)
    if len(blocks) < 3:
        raise SolverInputError(
            f"blocks: need at least three block sizes to extrapolate, got {blocks}."
        )
    mesh_block = max(blocks) if mesh_block is None else float(mesh_block)
    t0 = time.perf_counter()
    cases = [(N, h_tip, alpha) for N in blocks]
    cases += [(mesh_block, h_tip * f, alpha * f) for f in mesh_factors]
    roots = _ladder(cases, element, kappa, progress)
    block_roots, mesh_roots = roots[: len(blocks)], roots[len(blocks) :]
    notes = [f"N={r.block:g} h={r.h_tip:g}: {r.status}: {r.message}" for r in roots]
    v_inf, err, q = _block_limit(block_roots, notes)
    mesh_limit, mesh_order, err_mesh, corr = _mesh_correction(
        [r for r in block_roots if r.block == mesh_block], mesh_roots, notes
    )
    if np.isfinite(corr):
        strain, strain_err = v_inf + corr, err + err_mesh
    else:
        strain, strain_err = v_inf, float("nan")
        notes.append("no finer converged mesh at mesh_block: mesh error unknown")
    return HalfspaceResult(
        block_roots,
        mesh_roots,
        float(strain),
        float(strain_err),
        float(v_inf),
        float(err),
        float(q),
        corr,
        time.perf_counter() - t0,
        mesh_limit=float(mesh_limit),
        mesh_order=float(mesh_order),
        mesh_error=float(err_mesh),
        notes=notes,
    )


def _ladder(
    cases: list[tuple[float, float, float]],
    element: str,
    kappa: float,
    progress: Progress | None,
) -> list[CreaseRoot]:
    """:func:`crease_root` for each (block, h_tip, alpha), with progress ticks."""
    roots = []
    for done, (N, h, a) in enumerate(cases):
        if progress is not None:
            progress(done, len(cases), f"block/L = {N:g}, h_tip = {h:g}")
        roots.append(crease_root(N, h, a, element=element, kappa=kappa))
    if progress is not None:
        progress(len(cases), len(cases), "done")
    return roots


def _block_limit(
    block_roots: list[CreaseRoot], notes: list[str]
) -> tuple[float, float, float]:
    """(strain, error bar, order) extrapolated to an infinite block from the
    converged roots (NaN, with a note, if fewer than three converged)."""
    good = [r for r in block_roots if r.status == "converged"]
    if len(good) < 3:
        notes.append("fewer than three converged block sizes: no extrapolation")
        nan = float("nan")
        return nan, nan, nan
    return extrapolate_block(
        np.array([r.block for r in good]), np.array([r.strain_c for r in good])
    )


def _mesh_correction(
    at_block: list[CreaseRoot], mesh_roots: list[CreaseRoot], notes: list[str]
) -> tuple[float, float, float, float]:
    """(mesh limit, mesh order, mesh error, correction) at the mesh study's block:
    the limit is the observed-order extrapolation v(h) = v0 + a h^p through the
    three finest converged meshes (resolution 1/h_tip), or the finest mesh itself
    with fewer levels; the correction is the limit minus the ladder mesh's value
    (the first root in ``at_block``). NaN where not known."""
    nan = float("nan")
    ref = [r for r in at_block if r.status == "converged"]
    if not ref:
        return nan, nan, nan, nan
    fine = [r for r in mesh_roots if r.status == "converged"]
    levels = sorted(ref[:1] + fine, key=lambda r: -r.h_tip)  # coarse → fine
    finest = levels[-1]
    mesh_limit = mesh_order = err_mesh = nan
    if len(levels) >= 3:
        try:
            mesh_limit, mesh_order = three_point_limit(
                np.array([1.0 / r.h_tip for r in levels[-3:]]),
                np.array([r.strain_c for r in levels[-3:]]),
            )
            err_mesh = abs(finest.strain_c - mesh_limit)
        except ValueError:
            notes.append("mesh ladder not monotone: no mesh extrapolation")
    if not np.isfinite(mesh_limit) and finest is not ref[0]:
        mesh_limit = finest.strain_c
        err_mesh = abs(finest.strain_c - ref[0].strain_c)
    corr = mesh_limit - ref[0].strain_c if np.isfinite(mesh_limit) else nan
    return mesh_limit, mesh_order, err_mesh, corr
