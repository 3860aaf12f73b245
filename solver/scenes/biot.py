"""Biot's surface instability of a homogeneously compressed incompressible
neo-Hookean block (plane strain, dimensionless: mu0 = 1, lengths in block widths).

The block [0, w] x [0, d] (w = 1, depth d >> w) is compressed homogeneously,
x1 = lam X1, x2 = X2 / lam, p = 1/lam^2 (traction-free upper surface), with sliding
sides (u1 = 0 on X1 = 0, u1 = (lam - 1) w on X1 = w) and a sliding bottom (u2 = 0 on
X2 = 0). The homogeneous state is an equilibrium for every lam; its stability is the
index of the Hessian of the Lagrangian on {Dirichlet rows, discrete J = 1}
(:func:`solver.stability.constrained_index`). For a half-space the index stays 0 until
Biot's critical stretch, the real root of

    lam^3 + lam^2 + lam - 1 = 0,   lam_B = 0.5436890127,   1/lam_B = tribonacci
    constant (real root of m^3 = m^2 + m + 1),

where every surface wavelength becomes critical at once (no length scale). The sliding
sides select the modes u2 ~ cos(m pi X1 / w); the longest (m = 1) decays over about a
wavelength, so a block several wavelengths deep isolates it. An earlier zero, with a
mesh-scale mode, is a spurious instability of the element pair.

The critical stretch is the first zero (from lam = 1 downward) of the lowest
eigenvalue mu_1(lam) of K v = mu M v on the constraint null space: a scan of the
inertia brackets it, Brent's method on mu_1 refines it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp

from ..errors import SolverInputError
from ..mesh import BLOCK_NAMES, layered_rect
from ..mixed import MixedProblem
from ..stability import constrained_index, is_stable, lowest_eigs


def biot_critical_stretch() -> float:
    """Exact lam_B = 1/T, T the tribonacci constant (real root of m^3 - m^2 - m - 1)."""
    r = np.roots([1.0, -1.0, -1.0, -1.0])
    T = float(np.real(r[np.argmin(np.abs(np.imag(r)))]))
    return 1.0 / T


LAMBDA_BIOT = biot_critical_stretch()

Progress = Callable[[int, int | None, str], None]


@dataclass
class BiotResult:
    """Outcome of :func:`solve`.

    Attributes
    ----------
    critical_stretch : first zero of the lowest constrained eigenvalue (nan if none).
    critical_strain : 1 - critical_stretch.
    error : critical_stretch - LAMBDA_BIOT.
    mode_number : m of the dominant cos(m pi X1 / w) component of the critical mode's
        surface displacement u2 (1 = the resolved Biot mode; large m = mesh-scale).
    spurious : True if the first zero is a mode with m > mode_number_max_physical.
    scan_stretch, scan_index : the inertia scan (lam descending, index at each).
    """

    element: str
    kappa: float
    nx: int
    depth: float
    n_unknowns: int
    n_elements: int
    h_top: float
    critical_stretch: float
    critical_strain: float
    error: float
    mode_number: int
    spurious: bool
    status: str
    message: str
    iterations: int
    wall_time_s: float
    scan_stretch: np.ndarray = field(repr=False)
    scan_index: np.ndarray = field(repr=False)
    residual_history: list[float] = field(default_factory=list, repr=False)
    mode_X1: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    mode_u2: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def summary(self) -> dict:
        """JSON-serialisable headline numbers."""
        return {
            "scene": "biot",
            "status": self.status,
            "message": self.message,
            "critical_stretch": float(self.critical_stretch),
            "critical_strain": float(self.critical_strain),
            "exact_critical_stretch": LAMBDA_BIOT,
            "error": float(self.error),
            "mode_number": int(self.mode_number),
            "spurious": bool(self.spurious),
            "element": self.element,
            "kappa": float(self.kappa),
            "nx": int(self.nx),
            "depth": self.depth,
            "h_top": self.h_top,
            "n_elements": int(self.n_elements),
            "unknowns": int(self.n_unknowns),
            "iterations": int(self.iterations),
            "wall_time_s": self.wall_time_s,
        }

    def arrays(self) -> dict:
        """Nested dict of (value, units) tuples for HDF5."""
        return {
            "scan": {
                "stretch": (self.scan_stretch, "1"),
                "index": (self.scan_index, "1"),
            },
            "critical_mode": {
                "X1": (self.mode_X1, "block width"),
                "u2": (self.mode_u2, "arbitrary (normalized to max 1)"),
            },
            "eigenvalue_history": (np.asarray(self.residual_history), "mu0/L^2"),
        }


def dirichlet_rows(problem: MixedProblem) -> sp.csr_matrix:
    """Unit rows fixing u1 on "symmetry" and "side" and u2 on "bottom"."""
    d = np.unique(
        np.concatenate(
            [
                problem.boundary_dofs("symmetry", 0),
                problem.boundary_dofs("side", 0),
                problem.boundary_dofs("bottom", 1),
            ]
        )
    )
    return sp.csr_matrix(
        (np.ones(d.size), (np.arange(d.size), d)), shape=(d.size, problem.n)
    )


def build_problem(
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    nx: int = 8,
    depth: float = 8.0,
    growth: float = 1.2,
    top_refinement: int = 4,
) -> MixedProblem:
    """The block mesh (width 1, ``nx`` columns; rows of 1/(top_refinement nx) at the
    top growing by ``growth`` downward up to 1) and its mixed problem.

    The top rows are thinner than the columns because the Biot mode has a boundary
    layer: in reference coordinates its two components decay like exp(-k X2) and
    exp(-k X2 / lam^2), and at lam_B the second is 3.4 times faster (measured: with
    square top elements the error of lam_c is 10 times larger)."""
    if not depth >= 1.0:
        raise SolverInputError(f"depth: expected a block depth >= 1 width, got {depth}")
    if int(nx) != nx or nx < 1:
        raise SolverInputError(f"nx: expected an integer >= 1, got {nx}")
    mesh = layered_rect(
        1.0, depth, nx=int(nx), h_top=1.0 / (top_refinement * nx), growth=growth,
        h_max=1.0,
        names=BLOCK_NAMES,
    )  # fmt: skip
    return MixedProblem(mesh, element, kappa=kappa)


def mode_number(problem: MixedProblem, v: np.ndarray) -> int:
    """Dominant m of u2 ~ cos(m pi X1) on the upper surface for a mode vector v (a
    least-squares fit on m = 0 .. n_nodes - 1, below the nodes' Nyquist limit, so a
    mesh-scale mode cannot alias to a long one)."""
    d = problem.boundary_dofs("upper", 1)
    X1 = problem.node_X(d)[:, 0]
    m = np.arange(X1.size)
    basis = np.cos(np.pi * m[None, :] * X1[:, None])
    c, *_ = np.linalg.lstsq(basis, v[d], rcond=None)
    return int(np.argmax(np.abs(c)))


def _checked_nx(
    refine: int | None, nx: int, lam_max: float, lam_min: float, dlam: float
) -> int:
    """The scan's inputs checked (SolverInputError naming the bad one) and nx, set
    by ``refine`` if given."""
    if refine is not None:
        if int(refine) != refine or not 0 <= refine <= 6:
            raise SolverInputError(
                f"refine: expected an integer in [0, 6], got {refine!r}"
            )
        nx = 2 ** (int(refine) + 1)
    for name, val in (("lam_max", lam_max), ("lam_min", lam_min), ("dlam", dlam)):
        if not (np.isfinite(val) and val > 0):
            raise SolverInputError(f"{name}: expected a positive number, got {val}")
    if not lam_min < lam_max <= 1.0:
        raise SolverInputError(
            f"lam_min, lam_max: expected 0 < lam_min < lam_max <= 1, got {lam_min}, "
            f"{lam_max}"
        )
    return nx


def _inertia_scan(
    P: MixedProblem,
    C: sp.csr_matrix,
    lams: np.ndarray,
    progress: Progress | None,
) -> tuple[list[int], float | None, float | None, str]:
    """The index at each stretch of ``lams`` (descending) up to the first unstable
    one: (indices, lo, hi, failure), [lo, hi] the bracket of the first zero (None
    where the scan found no change of stability), failure the message of an
    undecided stability ("" if none)."""
    total = lams.size
    idx = []
    lo = hi = None

    def index_at(lam: float):
        r = constrained_index(P.hessian(P.homogeneous(lam)), C)
        if r.status == "singular":
            # exactly singular at a scan point: nudge (a zero eigenvalue there)
            r = constrained_index(P.hessian(P.homogeneous(lam * (1 + 1e-7))), C)
        return r

    failure = ""
    for i, lam in enumerate(lams):
        r = index_at(float(lam))
        if r.status != "ok":
            failure = f"stability at lam = {lam:.4f} not decided: {r.message}"
            break
        k = r.index
        idx.append(k)
        if progress is not None:
            progress(i + 1, total, f"biot scan lam={lam:.3f} index={k}")
        if not is_stable(k):
            hi, lo = float(lams[i - 1]) if i else None, float(lam)
            break
    return idx, lo, hi, failure


def _failed(message: str, iterations: int, t0: float, common: dict) -> BiotResult:
    """A failed result: no critical stretch, the scan and mesh in ``common``."""
    return BiotResult(
        critical_stretch=np.nan, critical_strain=np.nan, error=np.nan,
        mode_number=-1, spurious=False, status="failed", message=message,
        iterations=iterations, wall_time_s=time.perf_counter() - t0, **common,
    )  # fmt: skip


def _refined_critical(
    P: MixedProblem,
    M: sp.spmatrix,
    C: sp.csr_matrix,
    lo: float,
    hi: float,
    xtol: float,
    n_scan: int,
    total: int,
    t0: float,
    progress: Progress | None,
    common: dict,
) -> BiotResult:
    """Brent's method on the lowest constrained eigenvalue mu_1 in the inertia
    bracket [lo, hi] (after checking mu_1 changes sign there), and the critical
    mode's number m and surface displacement u2."""
    history: list[float] = []

    def mu1(lam: float) -> float:
        e = lowest_eigs(P.hessian(P.homogeneous(lam)), M, C, k=2)
        history.append(float(e.eigenvalues[0]))
        return float(e.eigenvalues[0])

    f_hi, f_lo = mu1(hi), mu1(lo)
    if not (f_hi > 0 > f_lo):
        return _failed(
            f"inertia brackets [{lo}, {hi}] but the lowest eigenvalue does not "
            f"change sign there ({f_lo:.3g}, {f_hi:.3g})",
            n_scan, t0, common,
        )  # fmt: skip
    lam_c, info = so.brentq(mu1, lo, hi, xtol=xtol, full_output=True)
    e = lowest_eigs(P.hessian(P.homogeneous(lam_c)), M, C, k=1)
    v = e.vectors[:, 0]
    m = mode_number(P, v)
    d = P.boundary_dofs("upper", 1)
    u2 = v[d] / np.max(np.abs(v[d]))
    spurious = bool(m > 1)
    msg = (
        f"first zero at lam = {lam_c:.7f} (error {lam_c - LAMBDA_BIOT:+.2e}), mode "
        f"m = {m}" + (" (mesh-scale: spurious)" if spurious else " (Biot mode)")
    )
    if progress is not None:
        progress(total, total, msg)
    return BiotResult(
        critical_stretch=float(lam_c),
        critical_strain=float(1.0 - lam_c),
        error=float(lam_c - LAMBDA_BIOT),
        mode_number=m,
        spurious=spurious,
        status="converged" if info.converged else "failed",
        message=msg if info.converged else f"Brent did not converge: {info.flag}",
        iterations=n_scan + info.function_calls,
        wall_time_s=time.perf_counter() - t0,
        residual_history=history,
        mode_X1=P.node_X(d)[:, 0],
        mode_u2=u2,
        **common,
    )


def solve(
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    nx: int = 16,
    depth: float = 8.0,
    growth: float = 1.2,
    top_refinement: int = 4,
    lam_max: float = 0.99,
    lam_min: float = 0.3,
    dlam: float = 0.02,
    xtol: float = 1e-9,
    refine: int | None = None,
    progress: Progress | None = None,
) -> BiotResult:
    """Critical stretch of the Biot block for one element pair and mesh.

    Parameters
    ----------
    element, kappa : element pair and augmentation (see :mod:`solver.elements`).
    nx : elements across the block width (the surface mode has half a wavelength
        across it).
    depth : block depth in widths (>= 1).
    growth : row thickness growth factor downward.
    top_refinement : top rows are 1/(top_refinement nx) thick.
    lam_max, lam_min, dlam : inertia scan from lam_max down to lam_min in steps dlam.
    xtol : tolerance of Brent's method on the stretch.
    refine : if given, overrides nx with nx = 2^(refine + 1) (refine = 3 is the
        default nx = 16: error -2.9e-5 in about 15 s; refine = 2: -1.6e-4 in 3 s).
    progress : optional callback (done, total, message).
    """
    t0 = time.perf_counter()
    nx = _checked_nx(refine, nx, lam_max, lam_min, dlam)
    P = build_problem(element, kappa, nx, depth, growth, top_refinement)
    C = dirichlet_rows(P)
    M = P.mass_u()
    lams = np.arange(lam_max, lam_min - 1e-12, -dlam)
    idx, lo, hi, failure = _inertia_scan(P, C, lams, progress)
    common = {
        "element": element,
        "kappa": P.kappa,
        "nx": int(nx),
        "depth": float(depth),
        "n_unknowns": P.n,
        "n_elements": P.mesh.t.shape[1],
        "h_top": 1.0 / (top_refinement * nx),
        "scan_stretch": lams[: len(idx)],
        "scan_index": np.array(idx),
    }
    if failure or lo is None or hi is None:
        msg = failure or (
            f"index stayed 0 from {lam_max} down to {lam_min}: no instability found"
            if lo is None
            else f"already unstable at lam_max = {lam_max} (index {idx[0]})"
        )
        return _failed(msg, len(idx), t0, common)
    return _refined_critical(
        P, M, C, lo, hi, xtol, len(idx), lams.size, t0, progress, common
    )
