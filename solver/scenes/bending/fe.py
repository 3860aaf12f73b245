"""First bifurcation of Rivlin's pure bending from the FE constrained-Hessian
inertia (plane strain, incompressible neo-Hookean, mu0 = 1, lengths in the block
thickness a = 1).

Reference block X1 in [0, L] (length, L = 1 / eta), X2 in [0, 1] (depth below the
outer face; the inner face X2 = 1 is "inner", X2 = 0 "outer", the ends X1 = 0, L
"end_lo", "end_hi"). Load: the inner-face stretch lam_i, i.e. the curvature angle
alpha = (lam_i^-2 - lam_i^2) / 2 per unit length. The ends slide without friction on
the rigid planes through the centre c at the angles theta = -+omega, omega =
alpha L / 2: for every node on an end, with n the plane's unit normal,

    n . (X + u - c) = 0           (one equality row per end node),

Rivlin's exact state (:func:`solver.scenes.strip.rivlin.rivlin_fields`, placed with
X1 -> X1 - L/2) satisfies them at the nodes, so it starts Newton
(:class:`solver.newton.KKT`, the rows as multiplier equalities) on the discrete
equilibrium; the inner and outer faces are free. The equilibrium's stability is the
index of the Hessian of the Lagrangian of :class:`solver.mixed.MixedProblem` on
{pressure rows, end rows} (:func:`solver.stability.constrained_index`), and its lowest
constrained eigenvalue mu_1 (:func:`solver.stability.lowest_eigs`, mass-weighted)
passes through zero at the bifurcation: an inertia scan in lam_i brackets the first
zero from lam_i = 1 downward, Brent's method on mu_1 refines it.

Mesh: a tensor grid, ``nx`` columns along the length, rows graded toward the inner
face by the fixed map X2 = 1 - (e^(beta (1 - t)) - 1) / (e^beta - 1), t uniform in
``ny`` rows (so halving both h halves every element: an h-family with one shape),
each cell cut into four triangles by its centre. The crossed cells make the mesh
mirror-symmetric about every column line, the ends included: with the uniform
columns the discrete problem keeps the continuum's symmetries (rotation by one
column about the centre, reflection in an end plane), so the discrete unwrinkled
state has no component on any wrinkle mode and its bifurcations stay exact
pitchforks. (With one-diagonal cells the mirror symmetry is broken, the
bifurcation is imperfect, and Newton from Rivlin's state stalls near lam_cr:
measured, residual 3.4e-6 at lam_i = 0.5588 on 6 x 16 cells.)
The mode's number of half-wavelengths k along the block is read from the
tangential displacement of the inner face, u_t ~ sin(k pi X1 / L).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp
import skfem

from solver.contact import LinearEqualities
from solver.errors import SolverInputError
from solver.mesh import tag_rect
from solver.mixed import MixedProblem
from solver.newton import KKT, newton
from solver.rivlin import RivlinBending
from solver.scenes.strip.rivlin import rivlin_fields
from solver.stability import constrained_index, is_stable, lowest_eigs

BLOCK_NAMES = {"left": "end_lo", "right": "end_hi", "bottom": "outer", "top": "inner"}

__all__ = ["BLOCK_NAMES", "BendingBlock", "FECritical", "block_mesh", "critical"]


def curvature_angle(lam_i: float, a: float = 1.0) -> float:
    """alpha (1/L) of Rivlin's state with inner-face stretch lam_i, thickness a:
    alpha a = (lam_i^-2 - lam_i^2) / 2."""
    if not (np.isfinite(lam_i) and 0.0 < lam_i < 1.0):
        raise SolverInputError(
            f"lam_i: expected an inner-face stretch in (0, 1), got {lam_i}"
        )
    return 0.5 * (lam_i**-2 - lam_i**2) / a


def block_mesh(eta: float, nx: int, ny: int, beta: float = 2.0) -> skfem.MeshTri:
    """The graded tensor mesh of the module docstring ([0, 1/eta] x [0, 1])."""
    if not (np.isfinite(eta) and eta > 0):
        raise SolverInputError(f"eta: expected thickness / length > 0, got {eta}")
    for name, v in (("nx", nx), ("ny", ny)):
        if int(v) != v or v < 1:
            raise SolverInputError(f"{name}: expected an integer >= 1, got {v}")
    if not (np.isfinite(beta) and beta >= 0):
        raise SolverInputError(f"beta: expected a grading >= 0, got {beta}")
    L = 1.0 / eta
    t = np.linspace(0.0, 1.0, int(ny) + 1)
    y = t if beta == 0 else 1.0 - np.expm1(beta * (1.0 - t)) / np.expm1(beta)
    y[0], y[-1] = 0.0, 1.0
    x = np.linspace(0.0, L, int(nx) + 1)
    nxp, nyp = x.size, y.size
    X, Y = np.meshgrid(x, y, indexing="ij")
    xc = 0.5 * (x[1:] + x[:-1])
    yc = 0.5 * (y[1:] + y[:-1])
    XC, YC = np.meshgrid(xc, yc, indexing="ij")
    p = np.vstack(
        [
            np.concatenate([X.ravel(), XC.ravel()]),
            np.concatenate([Y.ravel(), YC.ravel()]),
        ]
    )
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    bl, br = i * nyp + j, (i + 1) * nyp + j
    tl, tr = bl + 1, br + 1
    c = nxp * nyp + i * ny + j
    t = np.hstack([[bl, br, c], [br, tr, c], [tr, tl, c], [tl, bl, c]])
    mesh = skfem.MeshTri(p, t)
    return tag_rect(mesh, L, 1.0, BLOCK_NAMES)


class BendingBlock:
    """The sliding-end block on a mesh: Rivlin's state, the end rows, the discrete
    equilibrium and its constrained spectrum at an inner-face stretch."""

    def __init__(self, mesh: skfem.MeshTri, element: str = "p2p1-aug", kappa=10.0):
        self.P = MixedProblem(mesh, element, kappa=kappa)
        self.L = float(mesh.p[0].max())
        self.M = self.P.mass_u()
        self.ends = {
            s: self.P.boundary_dofs(name, 0)
            for s, name in ((-1, "end_lo"), (1, "end_hi"))
        }
        self.inner = self.P.boundary_dofs("inner", 0)

    def exact(self, lam_i: float):
        """(RivlinBending, u_fun, p_fun, centre) of the exact state at lam_i."""
        alpha = curvature_angle(lam_i)
        u0, p0 = rivlin_fields(alpha, 1.0)
        s = np.array([0.5 * self.L, 0.0])
        bent = RivlinBending(alpha, 1.0)

        def shifted(X):
            X = np.asarray(X)
            return X - s.reshape((2,) + (1,) * (X.ndim - 1))

        def u_fun(X):
            return u0(shifted(X))

        def p_fun(X):
            return p0(shifted(X))

        # rivlin_fields: x = (r sin th, r_o - r cos th), centre (L/2, r_o) here
        return bent, u_fun, p_fun, np.array([0.5 * self.L, bent.r_o])

    def end_rows(self, lam_i: float) -> LinearEqualities:
        """n . u = n . (c - X) on every end node, n the end plane's normal."""
        bent, _, _, c = self.exact(lam_i)
        omega = 0.5 * bent.alpha * self.L
        rows, cols, vals, rhs = [], [], [], []
        m = 0
        for side, d in self.ends.items():
            th = side * omega
            nrm = np.array([math.cos(th), math.sin(th)])  # normal to (sin, -cos)
            X = self.P.node_X(d)
            for j, dof in enumerate(d):
                rows += [m, m]
                cols += [dof, dof + 1]
                vals += [nrm[0], nrm[1]]
                rhs.append(float(nrm @ (c - X[j])))
                m += 1
        C = sp.csr_matrix((vals, (rows, cols)), shape=(m, self.P.n))
        return LinearEqualities(C, np.array(rhs))

    def equilibrium(self, lam_i: float, tol: float = 1e-10):
        """Newton from the exact state's interpolant; (z, eq rows, NewtonResult)."""
        _, u_fun, p_fun, _ = self.exact(lam_i)
        z0 = self.P.state(u_fun, p_fun)
        eq = self.end_rows(lam_i)
        res = newton(self.P, z0, KKT(eq=eq), tol=tol, max_iter=30)
        return res.z, eq, res

    def errors(self, lam_i: float, z: np.ndarray) -> dict[str, float]:
        """L2 errors of the positions and of the pressure (= lam_r^2 - sigma_rr)
        of a discrete state against Rivlin's exact ones."""
        _, u_fun, p_fun, _ = self.exact(lam_i)
        q = self.P.quadrature_fields(z)
        X, dx = q["X"], q["dx"]
        eu = np.sqrt(np.sum(dx * np.sum((q["u"] - u_fun(X)) ** 2, 0)))
        ep = np.sqrt(np.sum(dx * (q["p"] - p_fun(X)) ** 2))
        return {"position_l2": float(eu), "pressure_l2": float(ep)}

    def mode_k(self, lam_i: float, v: np.ndarray) -> int:
        """Half-wavelengths k of the inner face's tangential displacement
        u_t ~ sin(k pi X1 / L) of a mode v (least squares on k < nodes)."""
        bent, _, _, _ = self.exact(lam_i)
        d = self.inner
        X1 = self.P.node_X(d)[:, 0]
        th = bent.alpha * (X1 - 0.5 * self.L)
        ut = np.cos(th) * v[d] + np.sin(th) * v[d + 1]
        k = np.arange(1, X1.size)
        basis = np.sin(np.pi * k[None, :] * X1[:, None] / self.L)
        c, *_ = np.linalg.lstsq(basis, ut, rcond=None)
        return int(k[np.argmax(np.abs(c))])


@dataclass
class FECritical:
    """Outcome of :func:`critical`: the first zero lam_cr of the lowest constrained
    eigenvalue along Rivlin's path, its mode k, the inertia scan, cost, and the
    discrete equilibrium's distance from the exact state at lam_cr."""

    eta: float
    nx: int
    ny: int
    beta: float
    element: str
    n_unknowns: int
    critical_stretch: float
    k: int
    status: str
    message: str
    newton_iterations: int
    wall_time_s: float
    errors: dict[str, float] = field(default_factory=dict)
    scan_stretch: list[float] = field(default_factory=list)
    scan_index: list[int] = field(default_factory=list)

    @property
    def critical_strain(self) -> float:
        return 1.0 - self.critical_stretch

    def summary(self) -> dict:
        """JSON-serialisable headline numbers."""
        return {
            "scene": "bending",
            "method": "fe",
            "status": self.status,
            "message": self.message,
            "eta": float(self.eta),
            "critical_stretch": float(self.critical_stretch),
            "critical_strain": float(self.critical_strain),
            "k": int(self.k),
            "nx": self.nx,
            "ny": self.ny,
            "element": self.element,
            "unknowns": int(self.n_unknowns),
            "wall_time_s": float(self.wall_time_s),
            **{k: float(v) for k, v in self.errors.items()},
        }


def critical(
    eta: float,
    nx: int,
    ny: int,
    *,
    beta: float = 2.0,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    scan: np.ndarray | None = None,
    bracket: tuple[float, float] | None = None,
    xtol: float = 1e-9,
) -> FECritical:
    """lam_cr of the sliding-end block of thickness / length ``eta`` on an nx x ny
    mesh (see the module docstring). ``scan``: the descending stretches of the
    inertia scan (default 0.95 to 0.65 by 0.05, then 0.60 to 0.45 by 0.01);
    ``bracket`` (lo, hi), if given, replaces the scan; its ends are checked by
    inertia (index > 0 at lo, 0 at hi)."""
    t0 = time.perf_counter()
    B = BendingBlock(block_mesh(eta, nx, ny, beta), element, kappa)
    probe = _Probe(B)
    common = dict(
        eta=eta, nx=int(nx), ny=int(ny), beta=beta, element=element,
        n_unknowns=B.P.n,
    )  # fmt: skip
    scan_l: list[float] = []
    scan_i: list[int] = []
    try:
        if bracket is None:
            lo, hi = _scan_bracket(probe, scan, scan_l, scan_i)
        else:
            lo, hi = _checked_bracket(probe, bracket, scan_l, scan_i)
        lam_c, info = so.brentq(
            lambda x: probe.mu1(x)[0], lo, hi, xtol=xtol, full_output=True
        )
        _, e = probe.mu1(lam_c)
        z, _ = probe.at(lam_c)
        kmode = B.mode_k(lam_c, e.vectors[:, 0])
        errs = B.errors(lam_c, z)
    except _Failed as exc:
        return FECritical(
            critical_stretch=math.nan, k=-1, status="failed", message=str(exc),
            newton_iterations=probe.iterations,
            wall_time_s=time.perf_counter() - t0,
            scan_stretch=scan_l, scan_index=scan_i, **common,
        )  # fmt: skip
    return FECritical(
        critical_stretch=float(lam_c), k=kmode,
        status="converged" if info.converged else "failed",
        message=f"first zero of mu_1 at lam_i = {lam_c:.8f}, mode k = {kmode}",
        newton_iterations=probe.iterations, wall_time_s=time.perf_counter() - t0,
        errors=errs, scan_stretch=scan_l, scan_index=scan_i, **common,
    )  # fmt: skip


class _Probe:
    """The block's discrete equilibrium at an inner-face stretch and, there, the
    constrained index and lowest eigenpairs; counts the Newton iterations."""

    def __init__(self, B: BendingBlock) -> None:
        self.B = B
        self.iterations = 0

    def at(self, lam):
        z, eq, res = self.B.equilibrium(lam)
        self.iterations += res.iterations
        if not res.success:
            raise _Failed(f"Newton at lam_i = {lam:.6f}: {res.message}")
        return z, eq

    def index(self, lam):
        z, eq = self.at(lam)
        r = constrained_index(self.B.P.hessian(z), eq.rows)
        if r.status != "ok":
            raise _Failed(f"inertia at lam_i = {lam:.6f}: {r.message}")
        return r.index

    def mu1(self, lam):
        z, eq = self.at(lam)
        e = lowest_eigs(self.B.P.hessian(z), self.B.M, eq.rows, k=2)
        return float(e.eigenvalues[0]), e


def _scan_bracket(
    probe: _Probe,
    scan: np.ndarray | None,
    scan_l: list[float],
    scan_i: list[int],
) -> tuple[float, float]:
    """The inertia scan down ``scan`` (default 0.95 to 0.65 by 0.05, then 0.60 to
    0.45 by 0.01) to the first unstable stretch: the bracket (lo, hi) of the first
    zero; the stretches and indices met are appended to ``scan_l``, ``scan_i``."""
    lo = hi = None
    if scan is None:
        scan = np.concatenate(
            [np.arange(0.95, 0.62, -0.05), np.arange(0.60, 0.4499, -0.01)]
        )
    for lam in scan:
        k = probe.index(float(lam))
        scan_l.append(float(lam))
        scan_i.append(int(k))
        if not is_stable(k):
            if len(scan_l) == 1:
                raise _Failed(f"already unstable at lam_i = {lam:.4f}")
            lo, hi = float(lam), scan_l[-2]
            break
    if lo is None:
        raise _Failed(f"index 0 down to lam_i = {scan[-1]:.4f}")
    return lo, hi


def _checked_bracket(
    probe: _Probe,
    bracket: tuple[float, float],
    scan_l: list[float],
    scan_i: list[int],
) -> tuple[float, float]:
    """A given bracket (lo, hi) checked by inertia (index > 0 at lo, 0 at hi); the
    stretches hi, lo and their indices are appended to ``scan_l``, ``scan_i``."""
    lo, hi = bracket
    for lam in (hi, lo):
        scan_l.append(float(lam))
        scan_i.append(int(probe.index(lam)))
    if not (is_stable(scan_i[0]) and not is_stable(scan_i[1])):
        raise _Failed(
            f"bracket {bracket}: index {scan_i[1]} at lo and {scan_i[0]} at "
            "hi, expected > 0 and 0"
        )
    return lo, hi


class _Failed(Exception):
    pass
