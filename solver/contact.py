"""Linear constraints on the state z = [u dofs, p dofs]: contact inequalities and
equalities (Dirichlet, symmetry, imposed folds).

Inequalities are written ``rows @ z <= rhs(param)`` with a right-hand side linear in
one load parameter,

    rhs(param) = rhs + param · drhs_dparam,

and a multiplier μ_i ≥ 0 per row with complementarity μ_i (rows_i z − rhs_i) = 0; the
Lagrangian is L = E + μᵀ(rows z − rhs), so μ is the contact force conjugate to the
constrained displacement (mu0 L_s per unit depth).

- Self-contact with the mirror image at X1 = 0: x1 = X1 + u1 ≥ 0 on Γ, written
  −u1 ≤ X1 (drhs_dparam = 0).
- Plate contact at x1 = Δ/2 on the outer surface: u1 ≤ Δ/2 − X1 (param = Δ,
  drhs_dparam = 1/2). At equilibrium dE_half/dΔ = −μᵀ drhs_dparam = −½ Σ μ for the
  computed right half, so the plate force Σ μ equals −dE/dΔ of the whole
  (mirror-symmetric) slab, E = 2 E_half.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from solver.errors import SolverInputError

__all__ = [
    "LinearEqualities",
    "LinearInequalities",
    "dirichlet",
    "plate_contact",
    "self_contact",
]


def _as_rows(rows, n: int | None, who: str) -> sp.csr_matrix:
    R = sp.csr_matrix(rows, dtype=float)
    if n is not None and R.shape[1] != n:
        raise SolverInputError(f"{who}: rows must have {n} columns, got {R.shape[1]}.")
    return R


@dataclass(frozen=True)
class LinearEqualities:
    """Equality rows ``rows @ z = rhs(param)``, rhs(param) = rhs + param·drhs_dparam.

    Parameters
    ----------
    rows : (m, n) sparse matrix.
    rhs : (m,) right-hand side at param = 0.
    drhs_dparam : (m,) or None (zero).
    names : optional labels, one per row.
    """

    rows: sp.csr_matrix
    rhs: np.ndarray
    drhs_dparam: np.ndarray | None = None
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        R = _as_rows(self.rows, None, type(self).__name__)
        b = np.asarray(self.rhs, dtype=float).reshape(-1)
        if b.shape != (R.shape[0],):
            raise SolverInputError(
                f"{type(self).__name__}: rhs must have shape ({R.shape[0]},), got "
                f"{b.shape}."
            )
        d = (
            np.zeros_like(b)
            if self.drhs_dparam is None
            else np.asarray(self.drhs_dparam, float).reshape(-1)
        )
        if d.shape != b.shape:
            raise SolverInputError(
                f"{type(self).__name__}: drhs_dparam must have shape {b.shape}, got "
                f"{d.shape}."
            )
        names = tuple(self.names) if len(self.names) else tuple([""] * b.size)
        if len(names) != b.size:
            raise SolverInputError(
                f"{type(self).__name__}: {len(names)} names for {b.size} rows."
            )
        object.__setattr__(self, "rows", R)
        object.__setattr__(self, "rhs", b)
        object.__setattr__(self, "drhs_dparam", d)
        object.__setattr__(self, "names", names)

    @property
    def m(self) -> int:
        return self.rows.shape[0]

    @property
    def n(self) -> int:
        return self.rows.shape[1]

    def rhs_at(self, param: float = 0.0) -> np.ndarray:
        """rhs + param · drhs_dparam, shape (m,)."""
        return self.rhs + float(param) * self.drhs_dparam

    def residual(self, z: np.ndarray, param: float = 0.0) -> np.ndarray:
        """rows @ z − rhs(param), shape (m,)."""
        return self.rows @ z - self.rhs_at(param)

    @classmethod
    def empty(cls, n: int) -> LinearEqualities:
        return cls(sp.csr_matrix((0, n)), np.zeros(0))

    def stack(self, other: LinearEqualities) -> LinearEqualities:
        """Rows of self followed by rows of other (same kind, same n)."""
        if other.n != self.n:
            raise SolverInputError(
                f"cannot stack constraints on {self.n} and {other.n} unknowns."
            )
        return type(self)(
            sp.vstack([self.rows, other.rows]).tocsr(),
            np.r_[self.rhs, other.rhs],
            np.r_[self.drhs_dparam, other.drhs_dparam],
            self.names + other.names,
            **self._extra_stack(other),
        )

    def _extra_stack(self, other) -> dict:
        return {}

    def subset(self, idx: np.ndarray) -> LinearEqualities:
        """The rows idx (as equalities, e.g. an active set)."""
        idx = np.asarray(idx, dtype=np.int64)
        return LinearEqualities(
            self.rows[idx],
            self.rhs[idx],
            self.drhs_dparam[idx],
            tuple(self.names[i] for i in idx),
        )


@dataclass(frozen=True)
class LinearInequalities(LinearEqualities):
    """Inequality rows ``rows @ z <= rhs(param)`` with multipliers ≥ 0.

    ``kinds`` labels each row's constraint family ("self", "plate", ...), so that
    results can report the active sets and the plate force per family.
    """

    kinds: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        super().__post_init__()
        kinds = tuple(self.kinds) if len(self.kinds) else tuple([""] * self.m)
        if len(kinds) != self.m:
            raise SolverInputError(
                f"LinearInequalities: {len(kinds)} kinds for {self.m} rows."
            )
        object.__setattr__(self, "kinds", kinds)

    def _extra_stack(self, other) -> dict:
        return {"kinds": self.kinds + other.kinds}

    @classmethod
    def empty(cls, n: int) -> LinearInequalities:
        return cls(sp.csr_matrix((0, n)), np.zeros(0))

    def violation(self, z: np.ndarray, param: float = 0.0) -> np.ndarray:
        """max(rows @ z − rhs(param), 0), shape (m,)."""
        return np.maximum(self.residual(z, param), 0.0)

    def of_kind(self, kind: str) -> np.ndarray:
        """Indices of the rows of one family."""
        return np.flatnonzero(np.asarray(self.kinds) == kind)


def _check_dofs(dofs, X1, n: int, who: str) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(dofs, dtype=np.int64).reshape(-1)
    x = np.asarray(X1, dtype=float).reshape(-1)
    if d.shape != x.shape:
        raise SolverInputError(
            f"{who}: {d.size} dofs but {x.size} reference positions X1; pass the x1 "
            f"dofs of the boundary nodes and node_X(dofs)[:, 0]."
        )
    if d.size and (d.min() < 0 or d.max() >= n):
        raise SolverInputError(
            f"{who}: dof indices must lie in [0, {n}), got [{d.min()}, {d.max()}]."
        )
    if np.unique(d).size != d.size:
        raise SolverInputError(f"{who}: repeated dof indices.")
    return d, x


def _unit_rows(d: np.ndarray, sign: float, n: int) -> sp.csr_matrix:
    return sp.csr_matrix(
        (np.full(d.size, sign), (np.arange(d.size), d)), shape=(d.size, n)
    )


def self_contact(dofs_x1: Sequence[int], X1: Sequence[float], n: int):
    """Self-contact x1 ≥ 0 on Γ: rows −u1 ≤ X1 (kind "self").

    Parameters
    ----------
    dofs_x1 : indices of u1 of Γ's nodes in z (CORE's ``boundary_dofs("upper", 0)``).
    X1 : their reference X1 (``node_X(dofs)[:, 0]``).
    n : length of z.
    """
    d, x = _check_dofs(dofs_x1, X1, n, "self_contact")
    return LinearInequalities(
        _unit_rows(d, -1.0, n),
        x.copy(),
        np.zeros(d.size),
        tuple(f"self[{i}]" for i in range(d.size)),
        kinds=tuple(["self"] * d.size),
    )


def plate_contact(dofs_x1: Sequence[int], X1: Sequence[float], n: int):
    """Plate contact x1 ≤ Δ/2 on the outer surface: u1 ≤ Δ/2 − X1 (kind "plate").

    The parameter is Δ (L_s): ``rhs_at(delta)``. Plate force = Σ μ over these rows.
    """
    d, x = _check_dofs(dofs_x1, X1, n, "plate_contact")
    return LinearInequalities(
        _unit_rows(d, 1.0, n),
        -x,
        np.full(d.size, 0.5),
        tuple(f"plate[{i}]" for i in range(d.size)),
        kinds=tuple(["plate"] * d.size),
    )


def dirichlet(dofs: Sequence[int], values: Sequence[float] | float, n: int):
    """Equalities z[dofs] = values (e.g. u1 = 0 on the symmetry line)."""
    d = np.asarray(dofs, dtype=np.int64).reshape(-1)
    v = np.broadcast_to(np.asarray(values, dtype=float), d.shape).copy()
    _check_dofs(d, v, n, "dirichlet")
    return LinearEqualities(_unit_rows(d, 1.0, n), v)
