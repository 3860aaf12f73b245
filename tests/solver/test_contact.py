"""Contact and equality rows: builders, parameter dependence, validation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solver.contact import (
    LinearEqualities,
    LinearInequalities,
    dirichlet,
    plate_contact,
    self_contact,
)
from solver.errors import SolverInputError


def test_self_and_plate_rows_encode_x1_bounds() -> None:
    n = 10
    X1 = np.array([0.0, 0.1, 0.25])
    dofs = np.array([7, 2, 4])
    sc = self_contact(dofs, X1, n)
    pc = plate_contact(dofs, X1, n)
    rng = np.random.default_rng(0)
    z = rng.normal(scale=0.3, size=n)
    x1 = X1 + z[dofs]
    # self: x1 >= 0  <=>  -u1 <= X1 ; residual = -x1.
    np.testing.assert_allclose(sc.residual(z), -x1)
    np.testing.assert_allclose(sc.violation(z), np.maximum(-x1, 0.0))
    # plate at Delta: x1 <= Delta/2 ; residual = x1 - Delta/2.
    for delta in (0.0, 0.4, 1.3):
        np.testing.assert_allclose(pc.residual(z, delta), x1 - delta / 2)
    both = sc.stack(pc)
    assert both.m == 6 and both.kinds == ("self",) * 3 + ("plate",) * 3
    np.testing.assert_array_equal(both.of_kind("plate"), [3, 4, 5])
    np.testing.assert_allclose(both.drhs_dparam, [0, 0, 0, 0.5, 0.5, 0.5])
    sub = both.subset([1, 4])
    np.testing.assert_allclose(sub.residual(z, 0.4), both.residual(z, 0.4)[[1, 4]])


def test_dirichlet_rows() -> None:
    eq = dirichlet([3, 1], [0.5, -1.0], 5)
    z = np.arange(5.0)
    np.testing.assert_allclose(eq.residual(z), [3 - 0.5, 1 + 1.0])
    np.testing.assert_allclose(dirichlet([0, 2], 0.0, 5).rhs, [0.0, 0.0])
    assert LinearEqualities.empty(5).m == 0 and LinearInequalities.empty(5).n == 5


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: self_contact([0, 1], [0.0], 4), "2 dofs but 1"),
        (lambda: plate_contact([0, 9], [0.0, 1.0], 4), r"\[0, 4\)"),
        (lambda: self_contact([1, 1], [0.0, 1.0], 4), "repeated"),
        (lambda: LinearInequalities(sp.identity(3), np.zeros(2)), r"shape \(3,\)"),
        (
            lambda: LinearInequalities(sp.identity(2), np.zeros(2), kinds=("a",)),
            "1 kinds for 2 rows",
        ),
        (
            lambda: dirichlet([0], 0.0, 3).stack(dirichlet([0], 0.0, 4)),
            "3 and 4 unknowns",
        ),
    ],
    ids=["length", "range", "repeated", "rhs-shape", "kinds", "stack"],
)
def test_bad_input_is_named(call, match) -> None:
    with pytest.raises(SolverInputError, match=match):
        call()
