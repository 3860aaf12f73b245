"""The element-pair table: dof counts, exactness of the interpolation, names."""

from __future__ import annotations

import numpy as np
import pytest
import skfem

from solver.elements import PAIRS, get_pair
from solver.errors import SolverInputError
from solver.mixed import MixedProblem

# (scalar displacement dofs, pressure dofs) on an n x n structured mesh
COUNTS = {
    "p2p1": lambda n: ((2 * n + 1) ** 2, (n + 1) ** 2),
    "p2p1-aug": lambda n: ((2 * n + 1) ** 2, (n + 1) ** 2),
    "p2b-p1dg": lambda n: ((2 * n + 1) ** 2 + 2 * n * n, 3 * 2 * n * n),
    "p2b-p1dg-aug": lambda n: ((2 * n + 1) ** 2 + 2 * n * n, 3 * 2 * n * n),
    "p1p0": lambda n: ((n + 1) ** 2, 2 * n * n),
}


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_dof_counts(name):
    n = 3
    m = skfem.MeshTri.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    P = MixedProblem(m, name)
    ns, npr = COUNTS[name](n)
    assert (P.n_scalar, P.n_p) == (ns, npr)
    assert P.n == 2 * ns + npr
    assert P.kappa == (10.0 if PAIRS[name].augmented else 0.0)


@pytest.mark.parametrize("name", ["p2p1", "p2b-p1dg"])
def test_quadratic_fields_are_interpolated_exactly(name):
    m = skfem.MeshTri.init_tensor(np.linspace(0, 1, 4), np.linspace(0, 2, 5))
    P = MixedProblem(m, name)

    def u(X):
        return np.array([X[0] ** 2 - X[0] * X[1], 0.5 * X[1] ** 2 + X[0]])

    q = P.quadrature_fields(P.state(u, lambda X: X[0] + 2 * X[1]))
    np.testing.assert_allclose(q["u"], u(q["X"]), atol=1e-13)
    np.testing.assert_allclose(q["p"], q["X"][0] + 2 * q["X"][1], atol=1e-13)


def test_unknown_pair_lists_the_known_ones():
    with pytest.raises(SolverInputError, match="p2p1-aug"):
        get_pair("taylor-hood")
