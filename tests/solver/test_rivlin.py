"""Rivlin's pure bending: closed form and FE convergence."""

from __future__ import annotations

import numpy as np
import pytest

from solver import rivlin
from solver.errors import SolverInputError


def test_closed_form_is_incompressible_traction_free_and_balanced():
    ex = rivlin.RivlinBending(alpha=0.6, a=1.0)
    np.testing.assert_allclose(ex.sigma_rr(np.array([ex.r_i, ex.r_o])), 0.0, atol=1e-13)
    np.testing.assert_allclose(ex.r_o**2 - ex.r_i**2, 2 * ex.a / ex.alpha)
    # det of the map's Jacobian is 1 (central differences)
    X = np.array([[0.1, 0.5, 0.9], [0.2, -0.4, 0.7]])
    h = 1e-6
    J = []
    for k in range(2):
        e = np.zeros((2, 1))
        e[k] = h
        J.append((ex.positions(X + e) - ex.positions(X - e)) / (2 * h))
    det = J[0][0] * J[1][1] - J[0][1] * J[1][0]
    np.testing.assert_allclose(det, 1.0, rtol=1e-8)
    # moment = int sigma_tt r dr and the net force int sigma_tt dr vanishes
    r = np.linspace(ex.r_i, ex.r_o, 200001)
    stt = ex.sigma_rr(r) + (ex.alpha * r) ** 2 - 1 / (ex.alpha * r) ** 2
    np.testing.assert_allclose(np.trapezoid(stt * r, r), ex.moment, rtol=1e-9)
    np.testing.assert_allclose(np.trapezoid(stt, r), 0.0, atol=1e-9)


def test_small_curvature_limit_is_the_plane_strain_beam():
    """M -> E' I alpha with E' = 4 mu0 (incompressible plane strain), I = a^3/12."""
    ex = rivlin.RivlinBending(alpha=1e-3, a=1.0)
    np.testing.assert_allclose(ex.moment, 4 * ex.alpha / 12, rtol=1e-5)


def test_fe_bending_converges_at_the_expected_rates():
    """P2/P1+kappa: L2 displacement error O(h^3), pressure O(h^2), and the reaction
    moment (a derivative of the energy) at least O(h^3)."""
    res = [rivlin.solve(n=n, element="p2p1-aug") for n in (2, 4, 8)]
    assert all(r.status == "converged" for r in res), [r.message for r in res]
    h = np.log([r.h for r in res])
    rate_x = np.polyfit(h, np.log([r.shape_error_l2 for r in res]), 1)[0]
    rate_p = np.polyfit(h, np.log([r.pressure_error_l2 for r in res]), 1)[0]
    rate_m = np.polyfit(h, np.log([abs(r.moment_error) for r in res]), 1)[0]
    assert rate_x > 2.75, f"shape L2 rate {rate_x:.2f}, expected 3"
    assert rate_p > 1.75, f"pressure L2 rate {rate_p:.2f}, expected 2"
    assert rate_m > 3.0, f"moment rate {rate_m:.2f}, expected >= 3"
    assert abs(res[-1].moment_error) < 1e-4 * res[-1].moment_exact


def test_plain_taylor_hood_reports_the_bent_state_unstable():
    """The inner face is compressed to lambda = 0.75, beyond the spurious-mode onset
    of plain P2/P1 on fine meshes: it finds the right shape but a positive index, and
    says so; the augmented pair finds it stable."""
    plain = rivlin.solve(n=16, element="p2p1", steps=3)
    assert plain.status == "unstable" and plain.index > 0, plain.message
    assert plain.shape_error < 1e-4
    aug = rivlin.solve(n=16, element="p2p1-aug", steps=6)
    assert aug.status == "converged" and aug.index == 0, aug.message


def test_too_large_load_steps_are_reported_not_returned():
    """Three load steps on the 16x16 mesh land on a stationary point with an inverted
    element (the Lagrangian is polynomial in F): reported as failed."""
    r = rivlin.solve(n=16, element="p2p1-aug", steps=3)
    assert r.status == "failed" and "inverted" in r.message


@pytest.mark.parametrize(
    ("kw", "name"), [({"alpha": -1.0}, "alpha"), ({"a": 0.0}, "a")]
)
def test_bad_parameters(kw, name):
    with pytest.raises(SolverInputError, match=name):
        rivlin.RivlinBending(**({"alpha": 0.5, "a": 1.0} | kw))
