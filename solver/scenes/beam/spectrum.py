"""Linear instabilities of the straight (homogeneously compressed) beam from the
inertia of the constrained Hessian, against the exact dispersion roots.

Along the straight branch u = homogeneous compression at stretch lam = 1 - Delta/L
(an exact equilibrium of every element pair, :meth:`MixedProblem.homogeneous`), the
constrained index I(eps) (negative directions of the Hessian of the Lagrangian on
{J = 1 linearized, end conditions}) counts the linear instabilities passed: it
equals the number of exact critical strains below eps
(:func:`solver.scenes.beam.dispersion.beam_thresholds`). The thresholds are located
by spectrum slicing: a scan of I on a grid, then bisection on the count in every
interval where it jumps, until the interval is shorter than ``tol`` (several
thresholds closer than ``tol`` are reported as one interval with multiplicity).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from solver.errors import SolverInputError
from solver.stability import lowest_eigs

from .problem import BeamProblem, beam_mesh, mode_numbers


@dataclass
class Threshold:
    """One linear instability: strain bracket [lo, hi] where the index goes from
    ``index_below`` to ``index_below + multiplicity``."""

    lo: float
    hi: float
    index_below: int
    multiplicity: int
    n: int = -1
    family: str = ""

    @property
    def strain(self) -> float:
        return 0.5 * (self.lo + self.hi)


@dataclass
class Spectrum:
    """Outcome of :func:`straight_spectrum`: the thresholds (ascending), the scan
    (strain grid, index at each), mesh parameters and cost."""

    aspect: float
    B: float
    mesh: dict[str, Any]
    n_unknowns: int
    thresholds: list[Threshold]
    scan_strain: np.ndarray = field(repr=False)
    scan_index: np.ndarray = field(repr=False)
    n_factorizations: int = 0
    wall_time_s: float = 0.0

    def strains(self) -> list[float]:
        """Threshold strains with multiplicity, ascending."""
        out = []
        for t in self.thresholds:
            out += [t.strain] * t.multiplicity
        return out


def straight_index(prob: BeamProblem, strain: float) -> int:
    """Constrained index of the straight beam at end strain ``strain``."""
    d = strain * prob.L
    act = np.zeros(prob.m, dtype=bool)
    idx = prob.stability_index(prob.straight(d), d, act)
    if idx < 0:  # undecided (a zero eigenvalue at the scan point): nudge
        d *= 1 + 1e-9
        idx = prob.stability_index(prob.straight(d), d, act)
    if idx < 0:
        raise SolverInputError(
            f"strain {strain}: the inertia of the straight beam is undecided"
        )
    return idx


def dirichlet_rows(prob: BeamProblem) -> sp.csr_matrix:
    d = prob.fixed
    return sp.csr_matrix(
        (np.ones(d.size), (np.arange(d.size), d)), shape=(d.size, prob.mp.n)
    )


def critical_mode(prob: BeamProblem, strain: float, k: int = 1) -> np.ndarray:
    """The k-th lowest constrained eigenvector (full u-p numbering, pressure part
    zero) of the straight beam at ``strain`` (mass-normalized)."""
    d = strain * prob.L
    z = prob.full_z(prob.straight(d), d)
    H = sp.csr_matrix(prob.mp.hessian(z) + prob._H_skin)
    e = lowest_eigs(
        H, prob.mp.mass_u(), dirichlet_rows(prob), k=k, n_pressure=prob.mp.n_p
    )
    return e.vectors[:, k - 1]


def slice_thresholds(
    prob: BeamProblem,
    strain_max: float,
    *,
    n_scan: int = 46,
    tol: float = 1e-6,
    max_thresholds: int | None = None,
) -> tuple[list[Threshold], np.ndarray, list[int]]:
    """Spectrum slicing on ``prob``'s straight branch (module docstring): the
    thresholds below ``strain_max`` (sorted), the scan grid and its counts."""
    grid = np.linspace(0.0, strain_max, n_scan)[1:]
    counts: list[int] = []
    found: list[Threshold] = []
    lo, clo = 0.0, 0

    def split(a: float, ca: int, b: float, cb: int) -> None:
        if cb == ca:
            return
        if b - a <= tol:
            found.append(Threshold(a, b, ca, cb - ca))
            return
        mid = 0.5 * (a + b)
        cm = straight_index(prob, mid)
        split(a, ca, mid, cm)
        split(mid, cm, b, cb)

    for s in grid:
        c = straight_index(prob, s)
        counts.append(c)
        if c < clo:
            raise SolverInputError(
                f"aspect {prob.L}: the index decreased from {clo} to {c} at strain "
                f"{s:.4f} along the straight branch"
            )
        split(lo, clo, s, c)
        lo, clo = s, c
        if max_thresholds is not None and clo >= max_thresholds:
            break
    found.sort(key=lambda t: t.lo)
    return found, grid, counts


def straight_spectrum(
    aspect: float,
    *,
    B: float = 0.0,
    nx: int = 32,
    ny: int = 8,
    growth: float = 1.3,
    strain_max: float = 0.45,
    n_scan: int = 46,
    tol: float = 1e-6,
    max_thresholds: int | None = None,
    identify: bool = False,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
) -> Spectrum:
    """Thresholds of the straight beam of aspect L/H up to ``strain_max`` (module
    docstring); ``identify``: mode number and family of each (one eigen-solve
    just above it). ``max_thresholds`` stops after that many."""
    t0 = time.perf_counter()
    if not 0 < strain_max < 1:
        raise SolverInputError(f"strain_max: expected (0, 1), got {strain_max}")
    prob = BeamProblem(beam_mesh(aspect, nx, ny, growth), B, element, kappa)
    n0 = prob.kkt.fact.n_factorizations
    found, grid, counts = slice_thresholds(
        prob, strain_max, n_scan=n_scan, tol=tol, max_thresholds=max_thresholds
    )
    if identify:
        for t in found:
            if t.multiplicity == 1:
                v = critical_mode(prob, t.hi, k=t.index_below + 1)
                t.n, t.family = mode_numbers(prob, v)
    return Spectrum(
        aspect=float(aspect), B=float(B),
        mesh={"nx": nx, "ny": ny, "growth": growth, "element": element,
              "kappa": kappa},
        n_unknowns=prob.size, thresholds=found,
        scan_strain=grid[: len(counts)], scan_index=np.array(counts),
        n_factorizations=prob.kkt.fact.n_factorizations - n0,
        wall_time_s=time.perf_counter() - t0,
    )  # fmt: skip
