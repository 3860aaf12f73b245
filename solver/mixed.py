"""Mixed displacement-pressure finite elements for plane-strain incompressible
neo-Hookean solids (total Lagrangian, dimensionless: mu0 = 1, lengths in L_s).

The discrete Lagrangian of the bulk is

    L(u, p) = int_Omega [ 1/2 (|F|^2 - 2) - p (J - 1) + (kappa/2) (J - 1)^2 ] dA,

F = I + grad u, J = det F, with the pressure p the multiplier of J = 1 and the
consistent augmentation kappa >= 0 (only for the "-aug" pairs; it vanishes, with its
first variation, on incompressible fields, so it does not change solutions, only the
discrete stability of the constrained Hessian). Energies are per unit depth in
mu0 L_s^2.

State layout: ``z = [u_dofs, p_dofs]``; the displacement dofs are interleaved by
component, ``u[2 j + c]`` = component c (0 = x1, 1 = x2) of scalar dof j of the
displacement element. The Hessian has the u-u block, the u-p coupling and a zero p-p
block (no perturbed Lagrangian is used): it is the KKT matrix of the incompressibility
constraint. Assembly is vectorized numpy over elements and quadrature points on a
sparsity pattern computed once (scikit-fem provides bases, dofs and quadrature). On
affine triangles (every MeshTri1) the element sums are dense matrix products over
all elements with the reference shape functions (:class:`_AffineKernels`), and the
fields F, p of a state are computed once for its gradient and Hessian.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem

from . import neohookean as nh
from .elements import get_pair
from .errors import SolverInputError
from .linsolve import single_threaded_blas


class _Pattern:
    """A fixed CSR pattern and the map from element-local entries to its slots, so
    assembly is one ``np.bincount``."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n: int):
        key = rows.astype(np.int64) * n + cols.astype(np.int64)
        ukey, self.inverse = np.unique(key, return_inverse=True)
        r = ukey // n
        self.indices = (ukey % n).astype(np.int32)
        self.indptr = np.searchsorted(r, np.arange(n + 1)).astype(np.int32)
        self.nnz = ukey.size
        self.n = n


class _State:
    """The fields of one state at the quadrature points, each (nq, nel) (point
    index first: the kernels' products run over elements): the deformation
    gradient's entries ``F[i][l]`` = F_il, the pressure ``p`` and J = det F
    (computed once per state, shared by the gradient and the Hessian)."""

    __slots__ = ("F", "p", "J")

    def __init__(self, F, p: np.ndarray):
        self.F = F
        self.p = p
        self.J = F[0][0] * F[1][1] - F[0][1] * F[1][0]

    def matrix(self) -> np.ndarray:
        """F as one (nel, nq, 2, 2) array."""
        F = self.F
        return np.stack(
            [
                np.stack([F[0][0].T, F[0][1].T], -1),
                np.stack([F[1][0].T, F[1][1].T], -1),
            ],
            -2,
        )


class _AffineKernels:
    """Element kernels for affine triangles as dense matrix products over all
    elements at once.

    On an affine triangle the shape-function gradients are the reference ones
    mapped by the element's constant inverse Jacobian G_e (2x2):
    dphi[e, q, a, l] = sum_r dhat[q, a, r] G_e[r, l], with dhat the same for every
    element, and the pressure functions psi[q, b] are the reference ones. So

    * the reference displacement gradient Y[q, r, i, e] = sum_a dhat[q, a, r]
      u[e, a, i] is one (2 nq, nloc) x (nloc, 2 nel) product, F = I + Y G_e;
    * the gradient's u part ru[a, i, e] = sum_(q, r) dhat[q, a, r] Pt[q, r, i, e]
      with Pt = G_e (w P)^T, one (nloc, 2 nq) x (2 nq, 2 nel) product;
    * with Ct = G_e cof(F)^T (g_ak = sum_r dhat[q, a, r] Ct[r, k]), the Hessian's
      kappa sum_q w g_ak g_bm = sum_(q, r, s) (dhat[q, a, r] dhat[q, b, s])
      (kappa w Ct[r, k] Ct[s, m]), a (nloc^2, 4 nq) x (4 nq, 4 nel) product;
      -sum_q w g_ak psi_b likewise with (nloc npl, 2 nq) x (2 nq, 2 nel); and
      sum_q w s (dphi_a x dphi_b) = det G_e sum_q w s (dhat_a x dhat_b), since the
      cross product of two vectors mapped by G_e scales by det G_e.

    Every pointwise array is (nq, ..., nel), elements last, so the products are
    single matrix products with a long dimension and the pointwise algebra runs
    over long contiguous rows. The element values go straight to the fixed CSR
    pattern's slots (one ``np.bincount``). Equal to the general kernels of
    :class:`MixedProblem` to round-off (tests/solver/test_mixed.py); used when
    the mesh's elements are affine, which :meth:`build` checks on the basis.
    """

    def __init__(self, mp: MixedProblem, dhat, G, psi, s_uu, s_up, s_pu):
        ne, nq = mp._w.shape
        nl, npl = mp._nloc, mp._npl
        self.ne, self.nq, self.nl, self.npl = ne, nq, nl, npl
        self.w = np.ascontiguousarray(mp._w.T)  # (nq, nel)
        self.kappa = mp.kappa
        self.G = [
            [np.ascontiguousarray(G[:, r, c]) for c in range(2)] for r in range(2)
        ]
        self.detG = G[:, 0, 0] * G[:, 1, 1] - G[:, 0, 1] * G[:, 1, 0]
        # DhT[2 q + r, a] = dhat[q, a, r]
        self.DhT = np.ascontiguousarray(dhat.transpose(0, 2, 1).reshape(2 * nq, nl))
        self.Dh = np.ascontiguousarray(self.DhT.T)
        self.psi = np.ascontiguousarray(psi)  # (nq, npl)
        self.psiT = np.ascontiguousarray(psi.T)
        # DDT[nl a + b, 4 q + 2 r + s] = dhat[q, a, r] dhat[q, b, s]
        DD = np.einsum("qar,qbs->abqrs", dhat, dhat)
        self.DDT = np.ascontiguousarray(DD.reshape(nl * nl, 4 * nq))
        # DPT[npl a + b, 2 q + r] = dhat[q, a, r] psi[q, b]
        DP = np.einsum("qar,qb->abqr", dhat, psi)
        self.DPT = np.ascontiguousarray(DP.reshape(nl * npl, 2 * nq))
        # XhT[nl a + b, q] = dhat_a x dhat_b
        Xh = (dhat[:, :, None, 0] * dhat[:, None, :, 1]
              - dhat[:, :, None, 1] * dhat[:, None, :, 0])  # fmt: skip
        self.XhT = np.ascontiguousarray(Xh.reshape(nq, nl * nl).T)
        # gathers: uT[a, i, e] = u dof of component i of local node a of element e
        self.uT = np.ascontiguousarray(mp._edu.reshape(ne, nl, 2).transpose(1, 2, 0))
        self.pT = np.ascontiguousarray(mp._edp.T)  # (npl, nel)
        self.g_slots = np.concatenate([self.uT.ravel(), self.pT.ravel()])
        self.n, self.nnz = mp.n, mp._pattern.nnz
        # Hessian slots in the kernels' value order: uu (a, b, k, m, e) at
        # (2a + k, 2b + m), up and pu (a, b, k, e) at (2a + k, b)
        suu = s_uu.reshape(ne, nl, 2, nl, 2).transpose(1, 3, 2, 4, 0)
        sup = s_up.reshape(ne, nl, 2, npl).transpose(1, 3, 2, 0)
        spu = s_pu.reshape(ne, nl, 2, npl).transpose(1, 3, 2, 0)
        if self.kappa:
            self.h_slots = np.concatenate([suu.ravel(), sup.ravel(), spu.ravel()])
        else:
            self.h_slots = np.concatenate([
                sup.ravel(), spu.ravel(), suu[:, :, 0, 1].ravel(),
                suu[:, :, 1, 0].ravel(),
            ])  # fmt: skip
        self._build_half(mp._edu, suu, sup)

    def _build_half(self, edu: np.ndarray, suu: np.ndarray, sup: np.ndarray) -> None:
        """The maps of :meth:`half_element_values`: one entry of each symmetric
        pair of the element matrix, the local uu pairs (a, k) <= (b, m) (index
        2a + k <= 2b + m: node pairs a < b with every (k, m), then a = b with
        (k, m) = (0, 0), (0, 1), (1, 1); with kappa = 0 only the eps_km terms
        vary, and they vanish for a = b) and the up block, each at the pattern
        slot of (min(I, J), max(I, J)) for its global dofs I, J: a caller that
        wants the upper triangle of a matrix that contains H gets it without the
        mirrored entries."""
        nl, ne = self.nl, self.ne
        ia, ib = np.triu_indices(nl, 1)  # node pairs a < b
        self.DDT_off = np.ascontiguousarray(self.DDT[nl * ia + ib])
        self.XhT_off = np.ascontiguousarray(self.XhT[nl * ia + ib])
        ic = np.arange(nl)
        self.DDT_diag = np.ascontiguousarray(self.DDT[nl * ic + ic])
        dofs = edu.reshape(ne, nl, 2)  # global dof of (e, a, k)

        def slots(pa, pb, pk, pm):  # (entries, ne), the upper of the two slots
            I, J = dofs[:, pa, pk].T, dofs[:, pb, pm].T
            return np.where(I <= J, suu[pa, pb, pk, pm], suu[pb, pa, pm, pk])

        k4, m4 = np.divmod(np.arange(4), 2)
        if self.kappa:
            off = slots(np.repeat(ia, 4), np.repeat(ib, 4), np.tile(k4, ia.size),
                        np.tile(m4, ia.size))  # (pair, k, m)  # fmt: skip
            k3, m3 = np.array([0, 0, 1]), np.array([0, 1, 1])
            diag = slots(np.repeat(ic, 3), np.repeat(ic, 3), np.tile(k3, nl),
                         np.tile(m3, nl))  # (a, (k, m) of 00 01 11)  # fmt: skip
            uu = [off.ravel(), diag.ravel()]
        else:  # (0, 1) then (1, 0) of the pairs a < b
            uu = [slots(ia, ib, 0 * ia, 0 * ia + 1).ravel(),
                  slots(ia, ib, 0 * ia + 1, 0 * ia).ravel()]  # fmt: skip
        self.h_slots_half = np.concatenate(uu + [sup.ravel()])

    @classmethod
    def build(cls, mp: MixedProblem, s_uu, s_up, s_pu) -> _AffineKernels | None:
        """The kernels of ``mp``, or None when its basis is not that of affine
        triangles (gradients not dhat G_e, or pressure functions differing between
        elements, beyond 1e-10 relative)."""
        mesh = mp.mesh
        p, t = mesh.p, mesh.t
        if t.shape[0] != 3 or mesh.doflocs.shape != p.shape:
            return None
        Jm = np.stack([(p[:, t[1]] - p[:, t[0]]).T, (p[:, t[2]] - p[:, t[0]]).T], -1)
        G = np.linalg.inv(Jm)  # (nel, r, l): d xi_r / d x_l
        dphi = mp._dphi  # (nel, nq, a, l)
        dhat = dphi[0] @ Jm[0]  # (nq, a, r)
        scale = float(np.max(np.abs(dphi)))
        again = np.einsum("qar,erl->eqal", dhat, G)
        psi = mp._psi
        if np.max(np.abs(again - dphi)) > 1e-10 * scale or np.max(
            np.abs(psi - psi[0])
        ) > 1e-10 * max(float(np.max(np.abs(psi))), 1.0):
            return None
        single_threaded_blas()
        return cls(mp, dhat, G, psi[0], s_uu, s_up, s_pu)

    def fields(self, z: np.ndarray) -> _State:
        nq, ne, G = self.nq, self.ne, self.G
        ue = z[self.uT].reshape(self.nl, 2 * ne)
        Y = (self.DhT @ ue).reshape(nq, 2, 2, ne)  # (q, r, i, e)
        F = [[Y[:, 0, i] * G[0][c] + Y[:, 1, i] * G[1][c] for c in range(2)]
             for i in range(2)]  # fmt: skip
        F[0][0] += 1.0
        F[1][1] += 1.0
        return _State(F, self.psi @ z[self.pT])

    def gradient(self, st: _State) -> np.ndarray:
        F, G, w = st.F, self.G, self.w
        g = st.J - 1.0
        c = self.kappa * g - st.p
        # P = F + c cof F, then w P
        wc = w * c
        wP = [[w * F[0][0] + wc * F[1][1], w * F[0][1] - wc * F[1][0]],
              [w * F[1][0] - wc * F[0][1], w * F[1][1] + wc * F[0][0]]]  # fmt: skip
        Pt = np.empty((self.nq, 2, 2, self.ne))  # (q, r, i, e)
        for r in range(2):
            for i in range(2):
                Pt[:, r, i] = G[r][0] * wP[i][0] + G[r][1] * wP[i][1]
        ru = self.Dh @ Pt.reshape(2 * self.nq, 2 * self.ne)  # (a, (i, e))
        rp = self.psiT @ (-w * g)  # (b, e)
        return np.bincount(
            self.g_slots, weights=np.concatenate([ru.ravel(), rp.ravel()]),
            minlength=self.n,
        )  # fmt: skip

    def hessian_values(self, st: _State) -> np.ndarray:
        """The state-dependent Hessian entries on the pattern (the constant
        Laplacian part not included)."""
        vals = self.element_values(st)
        return np.bincount(self.h_slots, weights=vals, minlength=self.nnz)

    def _cofactor_terms(self, st: _State):
        """(s, Ct, Tup) of a state: s = kappa (J - 1) - p, Ct[q, r, k, e] =
        (G cof(F)^T)[r, k] and the up block's element entries Tup (a, b, k, e)."""
        F, G, w = st.F, self.G, self.w
        ne, nq = self.ne, self.nq
        s = self.kappa * (st.J - 1.0) - st.p
        C = [[F[1][1], -F[1][0]], [-F[0][1], F[0][0]]]  # cof F
        Ct = np.empty((nq, 2, 2, ne))
        for r in range(2):
            for k in range(2):
                Ct[:, r, k] = G[r][0] * C[k][0] + G[r][1] * C[k][1]
        Tup = (self.DPT @ (-w[:, None, None] * Ct).reshape(2 * nq, 2 * ne)).ravel()
        return s, Ct, Tup

    def half_element_values(self, st: _State) -> np.ndarray:
        """The state-dependent element Hessian entries of one of each symmetric
        pair (the up block once), one per :attr:`h_slots_half` entry: on the
        upper triangle the same sums as :meth:`element_values` (the mirrored
        entries are equal, so they are not computed; nor the eps_km term of
        a = b, dphi_a x dphi_a = 0)."""
        w, ne, nq, kappa = self.w, self.ne, self.nq, self.kappa
        s, Ct, Tup = self._cofactor_terms(st)
        Xs = self.XhT_off @ (w * s * self.detG)  # (pairs a < b, ne)
        if not kappa:
            return np.concatenate([Xs.ravel(), -Xs.ravel(), Tup])
        kCt = (kappa * w)[:, None, None] * Ct
        E = (kCt[:, :, None, :, None] * Ct[:, None, :, None, :]).reshape(4 * nq, 4, ne)
        Toff = (self.DDT_off @ E.reshape(4 * nq, 4 * ne)).reshape(-1, 2, 2, ne)
        Toff[:, 0, 1] += Xs
        Toff[:, 1, 0] -= Xs
        E3 = E[:, [0, 1, 3]]  # (k, m) = (0, 0), (0, 1), (1, 1)
        Tdiag = self.DDT_diag @ E3.reshape(4 * nq, 3 * ne)
        return np.concatenate([Toff.ravel(), Tdiag.ravel(), Tup])

    def element_values(self, st: _State) -> np.ndarray:
        """The state-dependent element Hessian entries, one per :attr:`h_slots`
        entry (their pattern slots; the sum per slot is the Hessian's)."""
        w, ne, nq, nl, kappa = self.w, self.ne, self.nq, self.nl, self.kappa
        s, Ct, Tup = self._cofactor_terms(st)
        Xs = self.XhT @ (w * s * self.detG)  # (nl^2, ne)
        if not kappa:
            return np.concatenate([Tup, Tup, Xs.ravel(), -Xs.ravel()])
        kCt = (kappa * w)[:, None, None] * Ct
        E = kCt[:, :, None, :, None] * Ct[:, None, :, None, :]  # (q, r, s, k, m, e)
        Tuu = (self.DDT @ E.reshape(4 * nq, 4 * ne)).reshape(nl * nl, 2, 2, ne)
        Tuu[:, 0, 1] += Xs
        Tuu[:, 1, 0] -= Xs
        return np.concatenate([Tuu.ravel(), Tup, Tup])


class MixedProblem:
    """Discrete mixed neo-Hookean problem on a scikit-fem triangle mesh.

    Parameters
    ----------
    mesh : skfem.MeshTri
        Reference configuration with named boundaries (``mesh.boundaries``).
    element : str
        Element pair name, see :mod:`solver.elements` ("p2p1", "p2p1-aug",
        "p2b-p1dg", "p2b-p1dg-aug", "p1p0").
    kappa : float
        Augmentation (units mu0); used only by the "-aug" pairs (the plain pairs use 0).
    intorder : int, optional
        Quadrature order (default from the element table).

    Notes
    -----
    ``energy``/``gradient``/``hessian`` are those of L(u, p) above; the stored energy
    1/2 int (|F|^2 - 2) alone is ``stored_energy``.
    """

    def __init__(
        self,
        mesh: skfem.MeshTri,
        element: str = "p2p1-aug",
        kappa: float = 10.0,
        intorder: int | None = None,
    ):
        if not isinstance(mesh, skfem.MeshTri):
            raise SolverInputError(
                f"mesh: expected a skfem.MeshTri, got {type(mesh).__name__}"
            )
        pair = get_pair(element)
        if not np.isfinite(kappa) or kappa < 0:
            raise SolverInputError(f"kappa: expected a finite value >= 0, got {kappa}")
        self._check_orientation(mesh)
        self.mesh = mesh
        self.pair = pair
        self.element = element
        self.kappa = float(kappa) if pair.augmented else 0.0
        self._build_bases(pair.intorder if intorder is None else int(intorder))
        self._build_shape_values()
        self._build_dof_maps()
        s_uu, s_up, s_pu = self._build_hessian_constants()
        # reference positions of the scalar displacement dofs (nan for bubbles)
        self._X = self.ubasis.doflocs.T.copy()
        self._nodal = ~np.isnan(self._X[:, 0])
        self._affine = _AffineKernels.build(self, s_uu, s_up, s_pu)
        self._state: tuple[np.ndarray, _State] | None = None  # the last state's fields
        self._loop: np.ndarray | None = None  # outer boundary loop (outline)
        self._bnd_dofs: dict[str, np.ndarray] = {}  # _boundary_scalar_dofs's

    # ------------------------------------------------------------------ setup
    def _build_bases(self, order: int) -> None:
        """The displacement and pressure bases (sharing the quadrature) and the
        unknowns' counts: z = (u interleaved per scalar dof, p)."""
        pair = self.pair
        self.ubasis = skfem.CellBasis(self.mesh, pair.displacement(), intorder=order)
        self.pbasis = skfem.CellBasis(
            self.mesh, pair.pressure(), quadrature=self.ubasis.quadrature
        )
        ub, pb = self.ubasis, self.pbasis
        self.n_scalar = int(ub.N)
        self.n_u = int(2 * ub.N)
        self.n_p = int(pb.N)
        self.n = self.n_u + self.n_p

    def _build_shape_values(self) -> None:
        """Shape functions, their gradients and the quadrature weights per element."""
        ub, pb = self.ubasis, self.pbasis
        nloc = ub.element_dofs.shape[0]
        # (nel, nq, nloc, 2): gradients of the scalar displacement shape functions
        self._dphi = np.stack([ub.basis[a][0].grad for a in range(nloc)], axis=0)
        self._dphi = np.transpose(self._dphi, (2, 3, 0, 1))
        self._phi = np.stack([np.asarray(ub.basis[a][0]) for a in range(nloc)], axis=-1)
        npl = pb.element_dofs.shape[0]
        self._psi = np.stack([np.asarray(pb.basis[b][0]) for b in range(npl)], axis=-1)
        self._w = ub.dx  # (nel, nq)
        self._nloc, self._npl = nloc, npl

    def _build_dof_maps(self) -> None:
        """Element dof maps and the sparsity pattern of the (u, p) Hessian."""
        ed = self.ubasis.element_dofs.T  # (nel, nloc)
        self._edu = (2 * ed[:, :, None] + np.arange(2)[None, None, :]).reshape(
            ed.shape[0], -1
        )  # (nel, 2 nloc), local index 2 a + c
        self._edp = self.pbasis.element_dofs.T + self.n_u  # (nel, npl)
        eu, ep, npl = self._edu, self._edp, self._npl
        nu_l = eu.shape[1]
        r_uu = np.broadcast_to(eu[:, :, None], (eu.shape[0], nu_l, nu_l))
        c_uu = np.broadcast_to(eu[:, None, :], (eu.shape[0], nu_l, nu_l))
        r_up = np.broadcast_to(eu[:, :, None], (eu.shape[0], nu_l, npl))
        c_up = np.broadcast_to(ep[:, None, :], (eu.shape[0], nu_l, npl))
        rows = np.concatenate([r_uu.ravel(), r_up.ravel(), c_up.ravel()])
        cols = np.concatenate([c_uu.ravel(), c_up.ravel(), r_up.ravel()])
        self._pattern = _Pattern(rows, cols, self.n)
        self._gdofs = np.concatenate([eu.ravel(), ep.ravel()])

    def _build_hessian_constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The element Hessian's constant parts and the slot maps of hessian_data;
        returns the pattern slots of the uu, up and pu element blocks."""
        # Lap[e, a, b] = sum_q w dphi_a . dphi_b,
        # X[e, q, a, b] = dphi_a x dphi_b = dphi_a,1 dphi_b,2 - dphi_a,2 dphi_b,1
        d, nloc, npl = self._dphi, self._nloc, self._npl
        self._lap = np.einsum("eq,eqal,eqbl->eab", self._w, d, d)
        X = (d[..., :, None, 0] * d[..., None, :, 1]
             - d[..., :, None, 1] * d[..., None, :, 0])  # fmt: skip
        self._cross = np.ascontiguousarray(X.reshape(X.shape[0], X.shape[1], -1))
        # slot maps of hessian_data: its values are [T, T's K_up columns for the
        # transposed block, Xs at (2a, 2b+1), -Xs at (2a+1, 2b)] plus the constant
        ne, nu_l = self._edu.shape
        inv = self._pattern.inverse
        s_uu = inv[: ne * nu_l * nu_l].reshape(ne, nu_l, nu_l)
        s_up = inv[ne * nu_l * nu_l : ne * nu_l * (nu_l + npl)].reshape(ne, nu_l, npl)
        s_pu = inv[ne * nu_l * (nu_l + npl) :].reshape(ne, nu_l, npl)
        s_T = np.concatenate([s_uu, s_up], axis=2) if self.kappa else s_up
        self._h_slots = np.concatenate([
            s_T.ravel(), s_pu.ravel(),
            s_uu[:, 0::2, 1::2].ravel(), s_uu[:, 1::2, 0::2].ravel(),
        ])  # fmt: skip
        self._h_const = np.bincount(
            np.concatenate([s_uu[:, 0::2, 0::2].ravel(), s_uu[:, 1::2, 1::2].ravel()]),
            weights=np.concatenate([self._lap.ravel(), self._lap.ravel()]),
            minlength=self._pattern.nnz,
        )
        # (nel, nloc, 2 nq) with column 2 q + l: dphi_a,l at point q (gradient)
        self._dphi_r = np.ascontiguousarray(
            d.transpose(0, 2, 1, 3).reshape(d.shape[0], nloc, -1)
        )
        return s_uu, s_up, s_pu

    # ------------------------------------------------------------------ checks
    @staticmethod
    def _check_orientation(mesh: skfem.MeshTri) -> None:
        """Reject degenerate triangles and folded (inverted) ones: across every
        interior facet the two opposite vertices must lie on opposite sides."""
        p, t = mesh.p, mesh.t
        a = p[:, t[1]] - p[:, t[0]]
        b = p[:, t[2]] - p[:, t[0]]
        area2 = a[0] * b[1] - a[1] * b[0]
        scale = np.max(np.ptp(p, axis=1)) ** 2
        bad = np.flatnonzero(np.abs(area2) <= 1e-14 * scale)
        if bad.size:
            raise SolverInputError(
                f"mesh: {bad.size} degenerate elements (zero area), first index "
                f"{bad[0]}; expected triangles of positive area"
            )
        f2t = mesh.f2t
        inner = np.flatnonzero(f2t[1] >= 0)
        fa, fb = mesh.facets[:, inner]
        d = p[:, fb] - p[:, fa]

        def side(tri: np.ndarray) -> np.ndarray:
            # the vertex of ``tri`` not on the facet
            tt = t[:, tri]
            opp = np.where(
                (tt[0] != fa) & (tt[0] != fb),
                tt[0],
                np.where((tt[1] != fa) & (tt[1] != fb), tt[1], tt[2]),
            )
            q = p[:, opp] - p[:, fa]
            return d[0] * q[1] - d[1] * q[0]

        folded = np.flatnonzero(side(f2t[0, inner]) * side(f2t[1, inner]) >= 0)
        if folded.size:
            el = f2t[0, inner[folded[0]]]
            raise SolverInputError(
                f"mesh: {folded.size} interior facets with both neighbours on the same "
                f"side (inverted elements), e.g. at element {el}; expected a valid "
                "non-overlapping triangulation"
            )

    def check_state(self, z: np.ndarray) -> None:
        """Raise SolverInputError if the deformation of ``z`` inverts an element
        (J <= 0 at a quadrature point)."""
        J = self.jacobian_det(z)
        bad = np.flatnonzero(np.min(J, axis=1) <= 0)
        if bad.size:
            raise SolverInputError(
                f"z: the deformation inverts {bad.size} elements (det F <= 0), first "
                f"element {bad[0]} with min J = {J[bad[0]].min():.3g}; expected J > 0"
            )

    def _check_z(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        if z.shape != (self.n,):
            raise SolverInputError(
                f"z: expected a state of shape ({self.n},), got {z.shape}"
            )
        return z

    # ------------------------------------------------------------ kinematics
    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, p): the (n_scalar, 2) nodal displacements and the pressure dofs."""
        z = self._check_z(z)
        return z[: self.n_u].reshape(-1, 2), z[self.n_u :]

    def _state_of(self, z: np.ndarray) -> _State:
        """The fields of state z (affine kernels), reused while z is unchanged."""
        z = self._check_z(z)
        last = self._state
        if last is not None and np.array_equal(last[0], z):
            return last[1]
        st = self._affine.fields(z)
        self._state = (z.copy(), st)
        return st

    def _fields(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F, p) at the quadrature points: (nel, nq, 2, 2) and (nel, nq)."""
        if self._affine is not None:
            st = self._state_of(z)
            return st.matrix(), st.p.T.copy()
        return self._fields_general(z)

    def _fields_general(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = self._check_z(z)
        ue = z[self._edu].reshape(-1, self._nloc, 2)
        F = np.matmul(ue.transpose(0, 2, 1)[:, None], self._dphi)  # (nel, nq, 2, 2)
        F[..., 0, 0] += 1.0
        F[..., 1, 1] += 1.0
        p = np.einsum("eb,eqb->eq", z[self._edp], self._psi)
        return F, p

    def jacobian_det(self, z: np.ndarray) -> np.ndarray:
        """J = det F at every quadrature point, shape (n_elements, n_quadrature)."""
        if self._affine is not None:
            return self._state_of(z).J.T.copy()
        F, _ = self._fields(z)
        return nh.det(F)

    # --------------------------------------------------------------- energies
    def energy(self, z: np.ndarray) -> float:
        """Bulk Lagrangian L(u, p) (mu0 L_s^2)."""
        F, p = self._fields(z)
        return float(np.sum(self._w * nh.density(F, p, self.kappa)))

    def stored_energy(self, z: np.ndarray) -> float:
        """Stored neo-Hookean energy 1/2 int (|F|^2 - 2) dA (mu0 L_s^2)."""
        F, _ = self._fields(z)
        return float(np.sum(self._w * nh.stored_density(F)))

    def constraint_violation(self, z: np.ndarray) -> float:
        """L2 norm of J - 1 over the domain (sqrt(int (J-1)^2 dA))."""
        F, _ = self._fields(z)
        return float(np.sqrt(np.sum(self._w * (nh.det(F) - 1.0) ** 2)))

    def gradient(self, z: np.ndarray) -> np.ndarray:
        """dL/dz, shape (n,): [int P : grad v, -int q (J - 1)]."""
        if self._affine is not None:
            return self._affine.gradient(self._state_of(z))
        return self._gradient_general(z)

    def _gradient_general(self, z: np.ndarray) -> np.ndarray:
        """:meth:`gradient` by per-element products (any element geometry)."""
        F, p = self._fields_general(z)
        P, dp = nh.first_derivatives(F, p, self.kappa)
        ne, nq = p.shape
        wP = P * self._w[:, :, None, None]  # (ne, nq, i, l)
        # ru[e, a, i] = sum_(q, l) dphi[e, q, a, l] wP[e, q, i, l]: one (nloc, 2 nq)
        # by (2 nq, 2) product per element
        ru = np.matmul(self._dphi_r, wP.transpose(0, 1, 3, 2).reshape(ne, 2 * nq, 2))
        rp = np.matmul((self._w * dp)[:, None, :], self._psi)[:, 0]
        return np.bincount(
            self._gdofs, weights=np.concatenate([ru.ravel(), rp.ravel()]),
            minlength=self.n,
        )  # fmt: skip

    def _hessian_pieces(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state-dependent parts of the element Hessians (see :meth:`hessian_data`):
        T = sum_q w g [kappa g, -psi] of shape (nel, 2 nloc, 2 nloc + npl) (only its
        K_up columns, (nel, 2 nloc, npl), when kappa = 0) and the cross-product term
        Xs[e, a, b] = sum_q w s (dphi_a x dphi_b), (nel, nloc * nloc)."""
        F, p = self._fields_general(z)
        ne, nq = p.shape
        nl = self._nloc
        s, C = nh.second_derivative_terms(F, p, self.kappa)  # C: (ne, nq, k, l)
        d = self._dphi  # (ne, nq, a, l)
        # g[e, q, a, k] = sum_l C[k, l] dphi_a,l, flattened to local index 2 a + k
        g = (d[..., 0, None] * C[:, :, None, :, 0]
             + d[..., 1, None] * C[:, :, None, :, 1])  # fmt: skip
        g = g.reshape(ne, nq, 2 * nl)
        wg = (g * self._w[:, :, None]).transpose(0, 2, 1)  # (ne, 2 nl, nq)
        if self.kappa:
            R = np.concatenate([self.kappa * g, -self._psi], axis=2)
        else:
            R = -self._psi
        T = np.matmul(wg, R)
        Xs = np.matmul((self._w * s)[:, None, :], self._cross)[:, 0]
        return T, Xs

    @property
    def hessian_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(indptr, indices) of the fixed CSR pattern of :meth:`hessian`."""
        return self._pattern.indptr, self._pattern.indices

    def hessian_data(self, z: np.ndarray) -> np.ndarray:
        """Values of d2L/dz2 on :attr:`hessian_pattern` (one ``np.bincount``).

        With d2w/dF2 = I + s D2J + kappa c c^T (s = kappa (J - 1) - p, c = cof F,
        :func:`solver.neohookean.second_derivative_terms`) and grad v = e_k dphi_a^T for
        the local dof (a, k) (local index 2 a + k), the element matrices are, summed
        over the quadrature points with weights w,

            K_uu[(a, k), (b, m)] = delta_km Lap_ab + eps_km sum_q w s (dphi_a x dphi_b)
                                   + kappa sum_q w g_ak g_bm,
            K_up[(a, k), b]      = -sum_q w g_ak psi_b,     g_ak = (C dphi_a)_k,

        since D2J : (e_k dphi_a^T) (x) (e_m dphi_b^T) = eps_km dphi_a x dphi_b
        (eps_12 = 1 = -eps_21). Lap_ab = sum_q w dphi_a . dphi_b is assembled once;
        the other terms are scattered straight from their element arrays
        (:meth:`_hessian_pieces`) to the pattern's slots by precomputed maps. On
        affine triangles the same sums are dense products over all elements
        (:class:`_AffineKernels`).
        """
        if self._affine is not None:
            return self._h_const + self._affine.hessian_values(self._state_of(z))
        return self._hessian_data_general(z)

    def _hessian_data_general(self, z: np.ndarray) -> np.ndarray:
        """:meth:`hessian_data` by per-element products (any element geometry)."""
        return self._h_const + np.bincount(
            self._h_slots, weights=self._element_values_general(z),
            minlength=self._pattern.nnz,
        )  # fmt: skip

    def _element_values_general(self, z: np.ndarray) -> np.ndarray:
        T, Xs = self._hessian_pieces(z)
        return np.concatenate([T.ravel(), T[:, :, T.shape[2] - self._npl :].ravel(),
                               Xs.ravel(), -Xs.ravel()])  # fmt: skip

    def hessian_parts(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(const, slots, values) with :meth:`hessian_data` = const +
        ``np.bincount(slots, weights=values, minlength=nnz)``: the constant part
        on the pattern, and the element entries with their pattern slots (``const``
        and ``slots`` are the same arrays at every call), for a caller that
        scatters the element entries straight into a larger matrix
        (:meth:`solver.kkt.FixedKKT.data_parts`)."""
        if self._affine is not None:
            vals = self._affine.element_values(self._state_of(z))
            return self._h_const, self._affine.h_slots, vals
        return self._h_const, self._h_slots, self._element_values_general(z)

    def hessian_half_parts(
        self, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """As :meth:`hessian_parts` with one entry of each symmetric pair of the
        element matrices (at the slot of its upper-triangle position, the up
        block once): a caller that scatters into an upper triangle
        (:meth:`solver.kkt.FixedKKT.data_parts_upper`) needs no more. ``const``
        is the full pattern's. None where the kernels are not the affine ones."""
        if self._affine is None:
            return None
        vals = self._affine.half_element_values(self._state_of(z))
        return self._h_const, self._affine.h_slots_half, vals

    def hessian(self, z: np.ndarray) -> sp.csr_matrix:
        """d2L/dz2, symmetric csr (n, n): [[K_uu, K_up], [K_up^T, 0]]."""
        indptr, indices = self.hessian_pattern
        return sp.csr_matrix(
            (self.hessian_data(z), indices.copy(), indptr.copy()),
            shape=(self.n, self.n),
        )

    def mass_u(self) -> sp.csr_matrix:
        """Displacement mass matrix int v . w dA, csr (n_u, n_u) (for eigenproblems)."""
        ne = self._w.shape[0]
        m = np.einsum("eq,eqa,eqb->eab", self._w, self._phi, self._phi)
        ml = np.zeros((ne, self._nloc, 2, self._nloc, 2))
        ml[:, :, 0, :, 0] = m
        ml[:, :, 1, :, 1] = m
        ml = ml.reshape(ne, 2 * self._nloc, 2 * self._nloc)
        eu = self._edu
        r = np.broadcast_to(eu[:, :, None], ml.shape).ravel()
        c = np.broadcast_to(eu[:, None, :], ml.shape).ravel()
        return sp.csr_matrix((ml.ravel(), (r, c)), shape=(self.n_u, self.n_u))

    def mass_p(self) -> sp.csr_matrix:
        """Pressure mass matrix int q r dA, csr (n_p, n_p)."""
        m = np.einsum("eq,eqa,eqb->eab", self._w, self._psi, self._psi)
        ep = self._edp - self.n_u
        r = np.broadcast_to(ep[:, :, None], m.shape).ravel()
        c = np.broadcast_to(ep[:, None, :], m.shape).ravel()
        return sp.csr_matrix((m.ravel(), (r, c)), shape=(self.n_p, self.n_p))

    def quadrature_fields(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Fields at the quadrature points: ``X`` (2, nel, nq) reference points, ``u``
        (2, nel, nq), ``F`` (nel, nq, 2, 2), ``p`` (nel, nq) and the weights ``dx``
        (nel, nq) (reference area element), e.g. for error norms."""
        F, p = self._fields(z)
        ue = self._check_z(z)[self._edu].reshape(-1, self._nloc, 2)
        u = np.einsum("eai,eqa->ieq", ue, self._phi)
        return {
            "X": np.asarray(self.ubasis.global_coordinates()),
            "u": u,
            "F": F,
            "p": p,
            "dx": self._w,
        }

    def load_vector(self, body_force) -> np.ndarray:
        """int b . v dA as a state-sized vector (zero pressure part), for a body force
        ``body_force(X) -> (2, ...)`` evaluated at the quadrature points (units mu0 /
        L_s); subtract it from :meth:`gradient` to get the loaded residual."""
        X = np.asarray(self.ubasis.global_coordinates())
        b = np.asarray(body_force(X), dtype=float)
        if b.shape != X.shape:
            raise SolverInputError(
                f"body_force: expected values of shape {X.shape}, got {b.shape}"
            )
        r = np.einsum("ieq,eq,eqa->eai", b, self._w, self._phi).reshape(b.shape[1], -1)
        f = np.zeros(self.n)
        np.add.at(f, self._edu.ravel(), r.ravel())
        return f

    # ------------------------------------------------------------ boundaries
    def _boundary_scalar_dofs(self, name: str) -> np.ndarray:
        """The nodal scalar dofs of boundary ``name``, sorted along it (found once
        per name: the per-point measures ask for them at every point)."""
        cache = self._bnd_dofs
        if name in cache:
            return cache[name].copy()
        bnd = self.mesh.boundaries or {}
        if name not in bnd:
            raise SolverInputError(
                f"boundary: unknown boundary name {name!r}; the mesh has {sorted(bnd)}"
            )
        d = self.ubasis.get_dofs(bnd[name]).all()
        d = d[self._nodal[d]]
        X = self._X[d]
        axis = int(np.ptp(X[:, 0]) < np.ptp(X[:, 1]))
        cache[name] = d[np.argsort(X[:, axis], kind="stable")]
        return cache[name].copy()

    def boundary_dofs(self, name: str, component: int) -> np.ndarray:
        """u dof indices of component ``component`` (0 = x1, 1 = x2) of the nodes on
        boundary ``name`` (P2 midside nodes included), ordered by X1 for a boundary
        that runs along X1 and by X2 otherwise."""
        if component not in (0, 1):
            raise SolverInputError(f"component: expected 0 or 1, got {component!r}")
        return 2 * self._boundary_scalar_dofs(name) + component

    def node_X(self, dofs: np.ndarray) -> np.ndarray:
        """Reference positions (k, 2) of the nodes of u dof indices ``dofs``."""
        dofs = np.asarray(dofs)
        if dofs.size and (dofs.min() < 0 or dofs.max() >= self.n_u):
            raise SolverInputError(f"dofs: expected u dof indices in [0, {self.n_u})")
        return self._X[dofs // 2]

    def positions(self, z: np.ndarray, name: str) -> np.ndarray:
        """Deformed positions x = X + u (k, 2) of boundary ``name``'s nodes, ordered
        along it as in :meth:`boundary_dofs`."""
        u, _ = self.split(z)
        d = self._boundary_scalar_dofs(name)
        return self._X[d] + u[d]

    def surface_stretch(
        self, z: np.ndarray, name: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """(X_along, lambda_t): the tangential stretch |dx/dS| along boundary ``name``
        at its nodes, S the reference arclength; second-order differences on the P2
        nodes (``np.gradient`` on the non-uniform S)."""
        d = self._boundary_scalar_dofs(name)
        X = self._X[d]
        x = self.positions(z, name)
        S = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))]
        )
        dx = np.gradient(x, S, axis=0)
        axis = int(np.ptp(X[:, 0]) < np.ptp(X[:, 1]))
        return X[:, axis], np.linalg.norm(dx, axis=1)

    def _boundary_loop(self) -> np.ndarray:
        """Scalar dofs around the outer boundary, counter-clockwise, starting at the
        boundary vertex nearest (min X1, max X2), midside nodes included."""
        mesh = self.mesh
        bf = mesh.boundary_facets()
        adj: dict[int, list[tuple[int, int]]] = {}
        for f in bf:
            a, b = (int(v) for v in mesh.facets[:, f])
            adj.setdefault(a, []).append((b, int(f)))
            adj.setdefault(b, []).append((a, int(f)))
        if any(len(v) != 2 for v in adj.values()):
            raise SolverInputError("mesh: the boundary is not a single closed curve")
        P = mesh.p
        corner = np.array([P[0].min(), P[1].max()])
        verts = np.array(sorted(adj))
        start = int(verts[np.argmin(np.sum((P[:, verts].T - corner) ** 2, axis=1))])
        order, facets = [start], []
        prev, cur = -1, start
        while True:
            (b0, f0), (b1, f1) = adj[cur]
            b, f = (b1, f1) if b0 == prev else (b0, f0)
            facets.append(f)
            if b == start:
                break
            order.append(b)
            prev, cur = cur, b
        if len(order) != len(adj):
            raise SolverInputError("mesh: the boundary is not a single closed curve")
        xy = P[:, order].T
        area2 = np.sum(
            xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1]
        )
        nd, fd = self.ubasis.nodal_dofs, self.ubasis.facet_dofs
        loop = []
        for v, f in zip(order, facets, strict=True):
            loop.append(nd[0, v])
            if fd.shape[0]:
                loop.append(fd[0, f])
        loop = np.array(loop)
        if area2 < 0:  # walked clockwise: reverse, keeping the start
            loop = np.concatenate([loop[:1], loop[1:][::-1]])
        return loop

    def outline(self, z: np.ndarray) -> np.ndarray:
        """Closed deformed boundary (m, 2), counter-clockwise, starting at the node
        nearest the reference corner (min X1, max X2) (X = (0, W) for the strip);
        the first point is not repeated."""
        u, _ = self.split(z)
        if self._loop is None:  # the mesh's: walked once (a Python loop of facets)
            self._loop = self._boundary_loop()
        loop = self._loop
        return self._X[loop] + u[loop]

    # ------------------------------------------------------------- states
    def interpolate_u(self, fun) -> np.ndarray:
        """u dofs (n_u,) of the nodal interpolant of ``fun(X) -> (2, k)`` (X of shape
        (2, k)); bubble coefficients are set to zero (exact for quadratic fields since
        the bubbles are hierarchical)."""
        u = np.zeros((self.n_scalar, 2))
        X = self._X[self._nodal].T
        u[self._nodal] = np.asarray(fun(X), dtype=float).T
        return u.ravel()

    def interpolate_p(self, fun) -> np.ndarray:
        """Pressure dofs (n_p,) of the nodal interpolant of ``fun(X) -> (k,)``."""
        return np.asarray(fun(self.pbasis.doflocs), dtype=float).reshape(self.n_p)

    def state(self, u_fun, p_fun) -> np.ndarray:
        """z from a displacement field u_fun(X) -> (2, k) and a pressure p_fun(X)."""
        return np.concatenate([self.interpolate_u(u_fun), self.interpolate_p(p_fun)])

    def homogeneous(self, lam: float) -> np.ndarray:
        """Homogeneous plane-strain compression x1 = lam X1, x2 = X2 / lam with the
        pressure p = 1/lam^2 that makes the upper surface (normal X2) traction-free:
        P e2 = (F - p cof F) e2 = (0, 1/lam - p lam) = 0. Exact in every pair."""
        if not np.isfinite(lam) or lam <= 0:
            raise SolverInputError(f"lam: expected a stretch > 0, got {lam}")
        return self.state(
            lambda X: np.array([(lam - 1.0) * X[0], (1.0 / lam - 1.0) * X[1]]),
            lambda X: np.full(X.shape[1:], 1.0 / lam**2),
        )
