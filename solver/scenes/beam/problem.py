"""The compressed free beam between frictionless rigid plates (issue 16).

Reference beam X1 in [0, L], X2 in [0, H], H = 1 (lengths in the thickness H,
energies in mu0 H^2, forces in mu0 H, per unit depth; B in mu0 H^3), aspect
L/H in the documented range [1, 20] (the spectrum benchmark uses 2 ... 20, the
crossover ladder goes down to 1). Energy

    E = 1/2 int (|F|^2 - 2) dA + sum over both faces (B/2) int |d^2x/dS^2|^2 dS

under J = 1 (:class:`solver.mixed.MixedProblem`, pressure p the multiplier).

Ends on frictionless rigid plates: u1 = 0 on X1 = 0 and u1 = -Delta on X1 = L
(end shortening Delta >= 0, the continuation parameter; strain Delta / L), u2 free,
zero shear traction (natural). u2 = 0 at X = (0, 0) removes the vertical rigid
motion (the Hessian is invariant along it, so the index is unchanged). The plates
are mirror planes: the skin's second differences use mirror ghosts at both ends
(x1 odd about the plate, x2 even; :class:`BeamSkin`), and a sulcus at a plate is a
fold of a face onto the plate, modelled as the strip models it at X = 0: contact
x1 >= 0 (face nodes with 0 < X1 < ``contact_length``) and x1 <= L - Delta (face
nodes with L - contact_length < X1 < L), each a row with a multiplier >= 0.

The parameter enters through the end dofs: the state holds the free dofs z_f and
the full displacement is u = E z_f + Delta g, g = -1 on the u1 dofs of X1 = L
(0 elsewhere), so dr/dDelta = (H g)_f + the skin's ghost term.

Symmetry: the whole beam is computed. A half beam with a mirror at midspan is a
beam of length L/2 with the same ends: it holds only the even modes n; the first
buckling mode (n = 1, u2 ~ cos(pi X1 / L), maximal curvature at the plates) and the
buckled branch need the full beam.

Imperfection (optional, documented): ``imperfection = a`` moves the reference
nodes by X2 += a H cos(pi X1 / L) (a bow along the first buckling mode), which
unfolds the pitchfork at the first bifurcation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp
import skfem

from solver.contact import LinearInequalities
from solver.errors import SolverInputError
from solver.linsolve import Inertia
from solver.mesh import tag_rect
from solver.protocol import StepFailure
from solver.scenes.contact_scene import ContactScene
from solver.skin import second_difference_stencil

BEAM_NAMES = {"left": "plate0", "right": "plate1", "bottom": "lower", "top": "upper"}
ASPECT_RANGE = (1.0, 20.0)
FACES = ("upper", "lower")


def _graded_faces(ny: int, growth: float) -> np.ndarray:
    """X2 coordinates of ny rows on [0, 1], thinnest at both faces, each row
    ``growth`` times the previous toward the middle."""
    half = (ny + 1) // 2
    w = growth ** np.arange(half)
    rows = (
        np.concatenate([w, w[::-1]]) if ny % 2 == 0 else np.concatenate([w, w[-2::-1]])
    )
    y = np.concatenate([[0.0], np.cumsum(rows)])
    return y / y[-1]


def _graded_ends(L: float, h_max: float, h_end: float, growth: float) -> np.ndarray:
    """X1 coordinates on [0, L]: columns of h_end at both plates growing by
    ``growth`` toward midspan up to h_max (the middle filled uniformly)."""
    widths = [h_end]
    while widths[-1] * growth < h_max and 2 * sum(widths) < 0.5 * L:
        widths.append(widths[-1] * growth)
    edge = np.concatenate([[0.0], np.cumsum(widths)])
    mid = L - 2 * edge[-1]
    n_mid = max(1, int(math.ceil(mid / h_max)))
    inner = edge[-1] + np.linspace(0.0, mid, n_mid + 1)
    return np.concatenate([edge[:-1], inner, L - edge[:-1][::-1]])


def beam_mesh(
    aspect: float,
    nx: int,
    ny: int,
    growth: float = 1.25,
    imperfection: float = 0.0,
    end_h: float | None = None,
    end_growth: float = 1.2,
) -> skfem.MeshTri:
    """Tensor triangle mesh of [0, L] x [0, 1], L = ``aspect``: ``nx`` uniform
    columns, ``ny`` rows graded toward both faces (``growth`` per row toward the
    middle: the surface modes decay like exp(-k X2 / lam^2)), boundaries named
    plate0 (X1 = 0), plate1 (X1 = L), lower, upper; ``imperfection`` as in the
    module docstring. ``end_h``: columns of that width at both plates (where the
    sulcus forms) growing by ``end_growth`` up to L / nx (else uniform)."""
    lo, hi = ASPECT_RANGE
    if not (np.isfinite(aspect) and lo <= aspect <= hi):
        raise SolverInputError(
            f"aspect: expected L/H in [{lo:g}, {hi:g}], got {aspect!r}"
        )
    if int(nx) != nx or nx < 2 or int(ny) != ny or ny < 2:
        raise SolverInputError(f"nx, ny: expected integers >= 2, got {nx}, {ny}")
    if not (np.isfinite(growth) and growth >= 1.0):
        raise SolverInputError(f"growth: expected a value >= 1, got {growth}")
    if not (np.isfinite(imperfection) and abs(imperfection) < 0.1):
        raise SolverInputError(
            f"imperfection: expected an amplitude |a| < 0.1 H, got {imperfection!r}"
        )
    L = float(aspect)
    if end_h is None:
        x = np.linspace(0.0, L, int(nx) + 1)
    else:
        if not (np.isfinite(end_h) and 0 < end_h <= L / nx):
            raise SolverInputError(
                f"end_h: expected a width in (0, L/nx = {L / nx:g}], got {end_h!r}"
            )
        x = _graded_ends(L, L / nx, float(end_h), float(end_growth))
    mesh = skfem.MeshTri.init_tensor(x, _graded_faces(int(ny), growth))
    mesh = tag_rect(mesh, L, 1.0, BEAM_NAMES)
    if imperfection:
        p = mesh.p.copy()
        p[1] += imperfection * np.cos(np.pi * p[0] / L)
        mesh = skfem.MeshTri(p, mesh.t, _boundaries=mesh.boundaries)
    return mesh


class BeamSkin:
    """(B/2) int |d^2 x / dS^2|^2 dS on one face with mirror ghosts at both plates.

    Nodes S_0 = 0 < ... < S_{k-1} = L (reference arclength = X1); second differences
    at every node on the three-point non-uniform stencil, the ghosts x(-S_1) =
    (-x1(S_1), x2(S_1)) and x(2L - S_{k-2}) = (2 (L - Delta) - x1(S_{k-2}),
    x2(S_{k-2})) (mirror in the plates x1 = 0 and x1 = L - Delta), weights the dual
    cells within [0, L]. E = (B/2) sum_i w_i |D_i x + c_i(Delta)|^2 with c the
    ghost's constant part: a constant Hessian, a gradient affine in Delta.

    The energy and the stencil (:func:`solver.skin.second_difference_stencil`) are
    those of :class:`solver.skin.SkinEnergy`; the ends are not: SkinEnergy has a fixed
    mirror at S = 0 at most and a free far end, this skin a mirror at each plate, the
    far one moving with Delta (hence the constant c_i(Delta) that SkinEnergy's pure
    quadratic form cannot hold).
    """

    def __init__(self, S: np.ndarray, B: float, L: float):
        S = np.asarray(S, float)
        if S.ndim != 1 or S.size < 3 or np.any(np.diff(S) <= 0):
            raise SolverInputError("BeamSkin: S must be increasing, >= 3 nodes")
        if not (np.isfinite(B) and B >= 0):
            raise SolverInputError(f"B: expected a skin stiffness >= 0, got {B!r}")
        k = S.size
        self.B, self.L, self.k = float(B), float(L), k
        Se = np.concatenate([[-S[1]], S, [2 * S[-1] - S[-2]]])
        h = np.diff(Se)
        rows, cols1, cols2, v1, v2 = [], [], [], [], []
        self.c_slope = np.zeros(k)  # d c_i / d Delta (x1 component only)
        c0 = np.zeros(k)
        for i in range(k):
            coef = second_difference_stencil(h[i], h[i + 1])
            for j, a in zip((i - 1, i, i + 1), coef, strict=True):
                if j == -1:  # left ghost: x1 -> -x1(S_1), x2 -> x2(S_1)
                    rows.append(i), cols1.append(1), v1.append(-a)
                    cols2.append(1), v2.append(a)
                elif j == k:  # right ghost: x1 -> 2 (L - Delta) - x1(S_{k-2})
                    rows.append(i), cols1.append(k - 2), v1.append(-a)
                    cols2.append(k - 2), v2.append(a)
                    c0[i] += 2.0 * a * self.L
                    self.c_slope[i] += -2.0 * a
                else:
                    rows.append(i), cols1.append(j), v1.append(a)
                    cols2.append(j), v2.append(a)
        self.D1 = sp.csr_matrix((v1, (rows, cols1)), shape=(k, k))
        self.D2 = sp.csr_matrix((v2, (rows, cols2)), shape=(k, k))
        self.c0 = c0
        hh = np.diff(S)
        self.w = 0.5 * (np.concatenate([[0.0], hh]) + np.concatenate([hh, [0.0]]))
        W = sp.diags(self.w)
        self.K1 = self.B * (self.D1.T @ W @ self.D1)
        self.K2 = self.B * (self.D2.T @ W @ self.D2)

    def curvature(self, x: np.ndarray, delta: float) -> np.ndarray:
        """d^2 x / dS^2 at the nodes (k, 2) for positions x (k, 2)."""
        c = self.c0 + delta * self.c_slope
        return np.stack([self.D1 @ x[:, 0] + c, self.D2 @ x[:, 1]], axis=1)

    def energy(self, x: np.ndarray, delta: float) -> float:
        kv = self.curvature(x, delta)
        return 0.5 * self.B * float(np.sum(self.w[:, None] * kv**2))

    def gradient(self, x: np.ndarray, delta: float) -> np.ndarray:
        """dE/dx (k, 2)."""
        kv = self.curvature(x, delta) * self.w[:, None] * self.B
        return np.stack([self.D1.T @ kv[:, 0], self.D2.T @ kv[:, 1]], axis=1)

    def dgradient_ddelta(self) -> np.ndarray:
        """d(dE/dx)/dDelta (k, 2) (constant)."""
        g1 = self.D1.T @ (self.B * self.w * self.c_slope)
        return np.stack([g1, np.zeros(self.k)], axis=1)

    def denergy_ddelta(self, x: np.ndarray, delta: float) -> float:
        """Explicit dE/dDelta at fixed x (the ghost's constant)."""
        kv = self.curvature(x, delta)
        return self.B * float(np.sum(self.w * kv[:, 0] * self.c_slope))


class BeamProblem(ContactScene):
    """The beam as a continuation problem in Delta (see the module docstring): a
    :class:`~solver.scenes.contact_scene.ContactScene` with a mirrored skin on
    both faces (:class:`BeamSkin`), both plates' u1 and the anchor eliminated, the
    far plate moving the state (z = E w + Delta g) and the sulcus rows at both
    plates.

    Parameters
    ----------
    mesh : :func:`beam_mesh`.
    B : skin stiffness (mu0 H^3), >= 0.
    element, kappa : mixed pair and augmentation (:class:`MixedProblem`).
    contact_length : reach of the sulcus contact rows from each plate (H).
    """

    def __init__(
        self,
        mesh: skfem.MeshTri,
        B: float,
        element: str = "p2p1-aug",
        kappa: float = 10.0,
        contact_length: float = 1.0,
        linear_solver: str | None = None,
    ):
        self.L = float(np.max(mesh.p[0]))
        self.contact_length = float(contact_length)
        super().__init__(mesh, B, element, kappa, linear_solver)
        self._hcache: tuple | None = None

    # --------------------------------------------------------------- scene hooks
    def build_skin(self) -> sp.csr_matrix:
        """A :class:`BeamSkin` on each face; also ``_dskin``, the skin's constant
        d(grad)/dDelta in the full numbering."""
        mp, n = self.mp, self.mp.n
        self.face_dofs = {}
        self.skins = {}
        H_skin = sp.csr_matrix((n, n))
        self._dskin = np.zeros(n)
        for face in FACES:
            d1, d2f = mp.boundary_dofs(face, 0), mp.boundary_dofs(face, 1)
            X = mp.node_X(d1)
            self.face_dofs[face] = (d1, d2f, X)
            sk = BeamSkin(X[:, 0], self.B, self.L)
            self.skins[face] = sk
            k = X.shape[0]
            P1 = sp.csr_matrix((np.ones(k), (np.arange(k), d1)), shape=(k, n))
            P2 = sp.csr_matrix((np.ones(k), (np.arange(k), d2f)), shape=(k, n))
            H_skin = H_skin + P1.T @ sk.K1 @ P1 + P2.T @ sk.K2 @ P2
            dg = sk.dgradient_ddelta()
            self._dskin[d1] += dg[:, 0]
        return sp.csr_matrix(H_skin)

    def fixed_dofs(self) -> np.ndarray:
        """u1 on both plates and u2 at X = (0, 0); sets the parameter direction g
        (-1 on the u1 dofs of X1 = L)."""
        mp = self.mp
        e0 = mp.boundary_dofs("plate0", 0)
        e1 = mp.boundary_dofs("plate1", 0)
        d2 = mp.boundary_dofs("plate0", 1)
        self.anchor = int(d2[np.argmin(mp.node_X(d2)[:, 1])])
        self.fixed = np.unique(np.concatenate([e0, e1, [self.anchor]]))
        self.g = np.zeros(mp.n)
        self.g[e1] = -1.0
        self.end1 = e1
        return self.fixed

    def build_contact(self) -> LinearInequalities:
        """The sulcus rows: x1 >= 0 on face nodes with 0 < X1 < contact_length and
        x1 <= L - Delta on those within contact_length of X1 = L."""
        L, n = self.L, self.mp.n
        rows, rhs, drhs, names = [], [], [], []
        cl = self.contact_length
        for face in FACES:
            d1, _, X = self.face_dofs[face]
            for dof, x1 in zip(d1, X[:, 0], strict=True):
                if 1e-12 < x1 < min(cl, 0.5 * L):  # x1 >= 0: -u1 <= X1
                    rows.append((dof, -1.0)), rhs.append(x1), drhs.append(0.0)
                    names.append(f"{face}@plate0 X1={x1:.4g}")
                elif max(L - cl, 0.5 * L) < x1 < L - 1e-12:  # u1 <= L - X1 - Delta
                    rows.append((dof, 1.0)), rhs.append(L - x1), drhs.append(-1.0)
                    names.append(f"{face}@plate1 X1={x1:.4g}")
        m = len(rows)
        R = sp.csr_matrix(
            ([v for _, v in rows], (np.arange(m), [d for d, _ in rows])), shape=(m, n)
        )
        return LinearInequalities(
            R, np.array(rhs), np.array(drhs), tuple(names), kinds=tuple(["self"] * m)
        )

    # --------------------------------------------------------------- state maps
    def straight(self, delta: float) -> np.ndarray:
        """Continuation state of the exact homogeneous compression at Delta."""
        lam = 1.0 - delta / self.L
        return self.state_from_z(self.mp.homogeneous(lam))

    # --------------------------------------------------------------- energies
    def _skin_grad(self, z: np.ndarray, delta: float) -> np.ndarray:
        out = np.zeros(self.mp.n)
        u = z[: self.mp.n_u]
        for face in FACES:
            d1, d2, X = self.face_dofs[face]
            x = X + np.stack([u[d1], u[d2]], axis=1)
            gr = self.skins[face].gradient(x, delta)
            out[d1] += gr[:, 0]
            out[d2] += gr[:, 1]
        return out

    def energy(self, w: np.ndarray, delta: float) -> dict[str, float]:
        z = self.full_z(w, delta)
        u = z[: self.mp.n_u]
        skin = 0.0
        for face in FACES:
            d1, d2, X = self.face_dofs[face]
            x = X + np.stack([u[d1], u[d2]], axis=1)
            skin += self.skins[face].energy(x, delta)
        bulk = self.mp.stored_energy(z)
        return {"energy": bulk + skin, "energy_bulk": bulk, "energy_skin": skin}

    def end_force(self, w: np.ndarray, delta: float) -> float:
        """Compressive plate force dE/dDelta along the equilibrium branch (mu0 H):
        g . grad L + the skin's explicit term - sum pi drhs (envelope theorem)."""
        z = self.full_z(w, delta)
        grad = self.mp.gradient(z) + self._skin_grad(z, delta)
        u = z[: self.mp.n_u]
        explicit = 0.0
        for face in FACES:
            d1, d2, X = self.face_dofs[face]
            x = X + np.stack([u[d1], u[d2]], axis=1)
            explicit += self.skins[face].denergy_ddelta(x, delta)
        pi = w[self.n_free :]
        return float(grad @ self.g + explicit - pi @ self.ineq.drhs_dparam)

    # --------------------------------------------------------------- protocol
    def _hdata(self, w: np.ndarray, delta: float) -> np.ndarray:
        c = self._hcache
        if c is not None and c[1] == delta and np.array_equal(c[0], w):
            return c[2]
        hd = self.mp.hessian_data(self.full_z(w, delta))
        self._hcache = (np.array(w, copy=True), float(delta), hd)
        return hd

    def _grad_full(self, z: np.ndarray, lam: float) -> np.ndarray:
        return self.mp.gradient(z) + self._skin_grad(z, lam)

    def dres_dparam(self, w, lam, active):
        indptr, indices = self.mp.hessian_pattern
        n = self.mp.n
        Hm = sp.csr_matrix((self._hdata(w, lam), indices, indptr), shape=(n, n))
        dg = Hm @ self.g + self._H_skin @ self.g + self._dskin
        out = np.zeros(self.size)
        out[: self.n_free] = dg[self.free]
        out[self.n_free :] = np.where(active, self.ineq.drhs_dparam, 0.0)
        return out

    def kkt_values(self, w, lam, active) -> np.ndarray:
        return self.kkt.data(self._hdata(w, lam), active, self.spring_k)

    def inner(self, a, b):
        """Arclength inner product: the MEAN over the free u dofs (so |w| is an RMS
        displacement in H, mesh-independent); pressures and multipliers carry no
        length."""
        nu = self._n_free_u
        return float(np.einsum("i,i->", a[:nu], b[:nu])) / nu

    def stability_index(self, w, lam, active) -> int:
        """Constrained index from the inertia of the symmetric KKT factorization
        (Sylvester: n_negative - n_p - |A|); -1 if undecided."""
        try:
            self.factorize_at(w, lam, active)
        except StepFailure as exc:
            self.last_stability = {"inertia": Inertia(0, 0, 0, False, str(exc))}
            return -1
        idx, inn = self.kkt.index(np.asarray(active, dtype=bool))
        self.last_stability = {"index": idx, "inertia": inn}
        return idx

    # --------------------------------------------------------------- outputs
    def surface_strains(self, w, lam) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per face (X1, 1 - tangential stretch) at its nodes."""
        z = self.full_z(w, lam)
        out = {}
        for face in FACES:
            X1, lx = self.mp.surface_stretch(z, face)
            out[face] = (X1, 1.0 - lx)
        return out

    def measures(self, w, lam, active) -> dict[str, Any]:
        """Per-point observables (lengths in H). ``inner_strain``: the largest
        surface strain at the plates (X1 = 0 or L, either face: the inner face at
        the point of maximum curvature of the first mode); ``sway``: u2 of the
        mid-thickness at X1 = L minus that at X1 = 0 (the first mode's end-to-end
        deflection; the midspan deflection of this mode vanishes)."""
        z = self.full_z(w, lam)
        ss = self.surface_strains(w, lam)
        ends = {
            f"strain_{f}_{e}": float(ss[f][1][i])
            for f in FACES
            for e, i in (("0", 0), ("L", -1))
        }
        inner = max(ends.values())
        u = z[: self.mp.n_u]
        sway = []
        for name in ("plate0", "plate1"):
            d = self.mp.boundary_dofs(name, 1)
            X2 = self.mp.node_X(d)[:, 1]
            sway.append(float(np.interp(0.5, X2, u[d])))
        act = np.asarray(active, dtype=bool) if self.m else np.zeros(0, bool)
        e = self.energy(w, lam)
        return {
            "delta": float(lam),
            "strain": float(lam) / self.L,
            "end_force": self.end_force(w, lam),
            "inner_strain": inner,
            "sway": sway[1] - sway[0],
            "n_active_self": int(np.count_nonzero(act)),
            **e,
            **ends,
        }


def mode_numbers(prob: BeamProblem, v: np.ndarray) -> tuple[int, str]:
    """(n, family) of a mode v (full u numbering) of the straight beam: the dominant
    cos(n pi X1 / L) component, n >= 1, of u2 on the faces (least squares on
    n = 0 .. n_nodes - 1; n = 0 is the rigid shift the anchor u2(0, 0) = 0 adds),
    flexural if the faces' u2 are in phase, necking if opposite."""
    coefs = {}
    for face in FACES:
        d2 = prob.mp.boundary_dofs(face, 1)
        X1 = prob.mp.node_X(d2)[:, 0]
        n = np.arange(X1.size)
        basis = np.cos(np.pi * n[None, :] * X1[:, None] / prob.L)
        coefs[face], *_ = np.linalg.lstsq(basis, v[d2], rcond=None)
    tot = np.abs(coefs["upper"]) + np.abs(coefs["lower"])
    k = 1 + int(np.argmax(tot[1:]))
    same = coefs["upper"][k] * coefs["lower"][k] > 0
    return k, "flexural" if same else "necking"


def state_fields(prob: BeamProblem, w: np.ndarray, delta: float) -> dict[str, Any]:
    """Deformed mesh vertices x (2, n_vertices), triangles t (3, n_elements), the
    element-mean stored energy density 1/2 (|F|^2 - 2) (mu0) and ``focus``, the
    deformed inner corner at the plate X1 = 0 (the face with the larger strain
    there), for plots."""
    z = prob.full_z(w, delta)
    u, _ = prob.mp.split(z)
    vd = prob.mp.ubasis.nodal_dofs[0]
    mesh = prob.mp.mesh
    x = mesh.p + u[vd].T
    F = prob.mp.quadrature_fields(z)["F"]
    dens = 0.5 * (np.sum(F**2, axis=(-2, -1)) - 2.0)
    wq = prob.mp.quadrature_fields(z)["dx"]
    ss = prob.surface_strains(w, delta)
    inner = max(FACES, key=lambda f: ss[f][1][0])
    corner = prob.mp.positions(z, inner)[0]
    return {
        "focus": corner,
        "x": x,
        "t": mesh.t,
        "energy_density": np.sum(dens * wq, axis=1) / np.sum(wq, axis=1),
    }
