"""The strip scene: derivatives, the exact Rivlin state, the plate-force identity,
the stability index against the exact KKT inertia, input validation.

(The full S-curve takes about a minute even on a coarse mesh: it is exercised by
``benchmarks/continuation.py``, not here.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.continuation import FixedParameter
from solver.errors import SolverInputError
from solver.mesh import graded_rect
from solver.newton import newton
from solver.scenes import strip
from solver.scenes.strip import (
    StripProblem,
    bend_into_horseshoe,
    extrapolate_B,
    rivlin_fields,
    rivlin_radii,
)

W = strip.W_DEFAULT


def _coarse(B: float = 1e-4, h: float = W / 2) -> StripProblem:
    mesh = graded_rect(0.5, W, focus=(0.0, W), h_min=h, alpha=1.0, h_max=h)
    return StripProblem(mesh, B)


def _fixed_delta(prob, w, delta, act, tol=1e-10):
    return newton(prob, w, FixedParameter(delta, act), tol=tol, max_iter=30)


def test_rivlin_radii_satisfy_incompressibility_and_free_surfaces():
    alpha = 0.9 * math.pi
    r_o, r_i = rivlin_radii(alpha, W)
    np.testing.assert_allclose(alpha * r_o * alpha * r_i, 1.0, rtol=1e-12)
    np.testing.assert_allclose(alpha * (r_o**2 - r_i**2) / 2, W, rtol=1e-12)


def test_residual_jacobian_and_dparam_match_finite_differences():
    prob = _coarse()
    rng = np.random.default_rng(3)
    u_fun, p_fun = rivlin_fields(0.8 * math.pi, W)
    z = prob.mp.state(u_fun, p_fun)
    w = prob.state_from_z(z, rng.uniform(0, 1e-3, prob.m))
    w[: prob.n_free] += 1e-3 * rng.standard_normal(prob.n_free)
    act = rng.uniform(size=prob.m) < 0.3
    prob.spring_k = 2.0
    prob.spring_target = z[prob.end_dofs] + 0.01
    delta = 0.7
    J = prob.jacobian(w, delta, act)
    v = rng.standard_normal(prob.size)
    eps = 1e-6
    fd = prob.residual(w + eps * v, delta, act) - prob.residual(w - eps * v, delta, act)
    fd /= 2 * eps
    np.testing.assert_allclose(J @ v, fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max())
    fl = prob.residual(w, delta + eps, act) - prob.residual(w, delta - eps, act)
    fl /= 2 * eps
    np.testing.assert_allclose(prob.dres_dparam(w, delta, act), fl, atol=1e-9)
    sol = prob.jacobian_solve(w, delta, act, np.column_stack([v, 2 * v]))
    np.testing.assert_allclose(J @ sol[:, 0], v, atol=1e-8)
    # one constraint's values (a corner's switch equation) are those rows
    gap, pi = prob.constraint_values(w, delta)
    for i in range(prob.m):
        g_i, m_i = prob.constraint_value(w, delta, i)
        assert abs(g_i - gap[i]) <= 1e-14 * max(1.0, np.abs(gap).max())
        assert m_i == pi[i]


def _rivlin_error(h: float) -> float:
    """Solve the bent strip with the end faces tied (stiff springs) to Rivlin's
    positions and return the L2 displacement error against Rivlin's field."""
    prob = _coarse(B=0.0, h=h)
    alpha = 0.8 * math.pi
    u_fun, p_fun = rivlin_fields(alpha, W)
    z = prob.mp.state(u_fun, p_fun)
    prob.spring_k = 1e6  # tie error ~ end traction / k ~ 1e-8, below the FE error
    prob.spring_target = z[prob.end_dofs].copy()
    w = prob.state_from_z(z)
    act = np.zeros(prob.m, dtype=bool)
    c = _fixed_delta(prob, w, 10.0, act, tol=1e-9)  # plates far away
    assert c.success, c.message
    q = prob.mp.quadrature_fields(prob.full_z(c.z))
    u_ex = u_fun(q["X"])
    return float(np.sqrt(np.sum(q["dx"] * np.sum((q["u"] - u_ex) ** 2, axis=0))))


def test_discrete_bending_converges_to_rivlin_at_third_order():
    hs = np.array([W / 1, W / 2, W / 4])
    errs = np.array([_rivlin_error(h) for h in hs])
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert rate > 2.5, f"observed L2 rate {rate:.2f} (errors {errs}), expected ~3"


@pytest.fixture(scope="module")
def released():
    prob = _coarse(B=1e-4, h=W / 2)
    w, delta0, act, log = bend_into_horseshoe(prob, theta_end=0.45 * math.pi)
    return prob, w, delta0, act, log


def test_spring_release_ends_free_with_the_plates_carrying_the_load(released):
    prob, w, delta0, act, log = released
    assert prob.spring_k == 0.0 and log[-1]["k"] == 0.0
    assert all(r["converged"] for r in log)
    assert np.any(act & prob.is_plate), "the plates hold the horseshoe"
    np.testing.assert_allclose(
        np.linalg.norm(prob.residual(w, delta0, act)), 0.0, atol=1e-9
    )
    gap, pi = prob.constraint_values(w, delta0)
    assert np.all(gap >= -1e-12) and np.all(pi >= -1e-12)


def test_an_index_asked_for_again_is_not_factorized_again(released):
    """The strip keeps its last answers of stability_index and
    index_upper_bound: the same state again costs no factorization (the
    continuation asks before a fold search, the record after it); another
    state is factorized."""
    prob, w, delta0, act, _ = released
    prob.factorize_at(w + 1e-9, delta0, act)  # the factorization elsewhere
    n0 = prob.n_factorizations
    idx = prob.stability_index(w, delta0, act)
    up = prob.index_upper_bound(w, delta0, act, idx)
    n1 = prob.n_factorizations
    assert n1 > n0
    assert prob.stability_index(w, delta0, act) == idx
    assert prob.index_upper_bound(w, delta0, act, idx) == up
    prob.factorize_at(w + 1e-9, delta0, act)
    n2 = prob.n_factorizations
    assert prob.stability_index(w, delta0, act) == idx  # from the kept answer
    assert prob.n_factorizations == n2
    assert prob.stability_index(w + 2e-9, delta0, act) == idx
    assert prob.n_factorizations == n2 + 1  # another state: factorized
    prob.spring_k = 1e-3  # another Jacobian at the same state: factorized
    try:
        prob.stability_index(w, delta0, act)
        assert prob.n_factorizations == n2 + 2
    finally:
        prob.spring_k = 0.0


def test_plate_force_equals_minus_dE_dDelta(released):
    prob, w, delta, act, _ = released
    force = prob.measures(w, delta, act)["plate_force"]
    assert force > 0

    def lagrangian(d):
        r = _fixed_delta(prob, w, d, act)
        assert r.success and np.array_equal(r.active, act)
        z = prob.full_z(r.z)
        return 2.0 * (prob.mp.energy(z) + prob.skin.energy(z))

    eps = 1e-5
    dE = (lagrangian(delta + eps) - lagrangian(delta - eps)) / (2 * eps)
    np.testing.assert_allclose(force, -dE, rtol=1e-5)


def test_penalty_index_agrees_with_exact_kkt_inertia(released):
    prob, w, delta0, act, _ = released
    ref = prob.stability_index_kkt(w, delta0, act)
    assert ref.status == "ok", ref.message
    assert prob.stability_index_penalty(w, delta0, act) == ref.index == 0
    assert prob.stability_index(w, delta0, act) == 0
    # an unstable state: homogeneous compression far past Biot's stretch 0.544
    z = prob.mp.homogeneous(0.35)
    w2 = prob.state_from_z(z)
    none = np.zeros(prob.m, dtype=bool)
    ref2 = prob.stability_index_kkt(w2, 10.0, none)
    assert ref2.status == "ok", ref2.message
    assert ref2.index > 0
    assert prob.stability_index_penalty(w2, 10.0, none) == ref2.index
    assert prob.stability_index(w2, 10.0, none) == ref2.index


def test_extrapolation_recovers_a_known_limit_and_its_order():
    """Data s0 + c l^q (l = B^(1/3)) with q = 1 and q = 2: the limit and the order
    are recovered without assuming q."""
    B = np.array([1e-7, 1e-8, 1e-9, 1e-10, 1e-11])
    for q in (1.0, 2.0):
        y = 0.456 + 3.0 * (B ** (1 / 3)) ** q
        fit = extrapolate_B(B, y)
        assert fit["method"] == "power law", fit
        np.testing.assert_allclose(fit["limit"], 0.456, atol=1e-9)
        np.testing.assert_allclose(fit["exponent_in_l_r"], q, rtol=1e-6)
        assert fit["stderr"] < 1e-8
    assert extrapolate_B([1e-7], [0.5])["limit"] is None
    # only the asymptotic range enters when B_max is given
    y = 0.456 + 3.0 * B ** (1 / 3)
    y_off = y.copy()
    y_off[0] = 0.9
    fit = extrapolate_B(B, y_off, B_max=1e-8)
    assert fit["n"] == 4
    np.testing.assert_allclose(fit["limit"], 0.456, atol=1e-9)


def test_extrapolation_falls_back_to_a_plateau_when_the_data_show_no_order():
    """A sequence that levels off and turns up (as the recorded loading-fold
    strains do) is reported as a plateau with the last change as its error."""
    B = np.array([1e-9, 1e-10, 1e-11, 1e-12, 1e-13])
    y = np.array([0.457565, 0.452758, 0.451390, 0.451209, 0.451315])
    fit = extrapolate_B(B, y)
    assert fit["method"] == "plateau", fit
    assert fit["limit"] == y[-1] and fit["stderr"] == pytest.approx(1.06e-4)
    assert len(fit["residuals"]) == 5  # of the rejected power law, for the chart


@pytest.mark.parametrize("bad", [-1e-9, float("nan"), 1.0], ids=str)
def test_solve_rejects_bad_B(bad):
    with pytest.raises(SolverInputError, match="B"):
        strip.solve(B=bad)


def test_a_stored_point_resumes_the_branch_where_it_was():
    first = strip.follow_strip(1e-4, h_min_factor=0.5, max_steps=3)
    assert first.status == "stopped" and "max_steps" in first.message
    r = first.restart
    assert r.w.shape == (len(first.points), first.n_unknowns)
    again = strip.resume_strip(r, 2, max_steps=2)
    np.testing.assert_allclose(again.points[0].delta, first.points[2].delta)
    np.testing.assert_allclose(
        again.points[0].energy, first.points[2].energy, rtol=1e-9
    )
    # same direction as the stored tangent: Delta keeps decreasing
    assert again.points[1].delta < again.points[0].delta
    with pytest.raises(SolverInputError, match="index"):
        strip.resume_strip(r, 99)


def test_resuming_with_the_prior_branch_joins_points_events_and_states():
    first = strip.follow_strip(1e-4, h_min_factor=0.5, max_steps=3)
    whole = strip.resume_strip(first.restart, -1, prior=first, max_steps=2)
    n1 = len(first.points)
    assert len(whole.points) > n1
    np.testing.assert_allclose(whole.points[n1 - 1].delta, first.points[-1].delta)
    assert whole.restart.w.shape[0] == len(whole.points)
    d = whole.column("delta")
    assert np.all(np.diff(d) < 0)  # one continuous branch, no duplicated start


def test_scene_parameters_round_trip_and_older_records_take_defaults():
    p = strip.StripParams(B=1e-8, h_min_factor=4.0, h_max=0.02, ds_max=0.1)
    assert strip.StripParams.from_dict(p.to_dict()) == p
    # h_max None is stored as NaN (an HDF5 attribute) and read back as None
    q = strip.StripParams(B=1e-8)
    assert math.isnan(q.to_dict()["h_max"])
    assert strip.StripParams.from_dict(q.to_dict()) == q
    # a record written before ds, ds_max, overshoot, linear_solver and h_max were
    # stored; "scene" and "n_unknowns" are the record's, not parameters
    old = {"scene": "strip", "B": 1e-7, "W": W, "element": "p2p1-aug",
           "kappa": 10.0, "h_min_factor": 3.0, "alpha": 0.3,
           "theta_end": 0.45 * math.pi, "n_unknowns": 6370}  # fmt: skip
    assert strip.StripParams.from_dict(old) == strip.StripParams(
        B=1e-7, h_min_factor=3.0
    )
    assert strip.StripParams.of(p, alpha=0.4) == strip.StripParams(
        B=1e-8, h_min_factor=4.0, h_max=0.02, ds_max=0.1, alpha=0.4
    )
    with pytest.raises(SolverInputError, match="h_minimum: not a strip scene"):
        strip.StripParams.of(1e-7, h_minimum=0.1)
    # h_min (the smallest element in L_s, B = 0's mesh) is a parameter, stored
    r = strip.StripParams.of(0.0, h_min=2e-5)
    assert strip.StripParams.from_dict(r.to_dict()) == r
    with pytest.raises(SolverInputError, match="B"):
        strip.StripParams.from_dict({"W": W})
    with pytest.raises(SolverInputError, match="B"):
        strip.StripParams(B=0.1)


def test_a_branch_without_a_restart_record_says_so():
    first = strip.follow_strip(1e-4, h_min_factor=0.5, max_steps=1, keep_restart=False)
    assert first.restart is None
    with pytest.raises(SolverInputError, match="restart"):
        strip.resume_strip(first, -1)


def test_the_corrector_reaches_1e_10_on_the_finest_mesh_of_the_ladder():
    """Issue 24: on h_min = l_r/40 the skin force K_s x, formed as a product, cancelled
    (l_r/h)³ digits and the correctors stalled at 1.5-2.5e-9. From the first
    differences of u (:mod:`solver.skin`) Newton at B = 1e-12 on l_r/40 reaches
    below 1e-10 at the converged horseshoe, where the product K_s x evaluates the
    residual of the same state more than ten times larger."""
    from solver.scenes.strip import StripParams
    from solver.scenes.strip.horseshoe import bend_into_horseshoe

    fine = StripParams.of(1e-12, h_min_factor=40.0).problem()
    assert fine.newton_tol() == fine.NEWTON_TOL
    w, delta0, act, log = bend_into_horseshoe(fine)
    assert all(step["converged"] for step in log)
    c = newton(
        fine, w, FixedParameter(delta0, act, stall_factor=None), tol=1e-10, max_iter=6
    )
    assert c.success and c.residual_history[-1] <= 1e-10, c.residual_history
    r = fine.residual(c.z, delta0, c.active)
    assert float(np.linalg.norm(r)) <= 1e-10
    sk = fine.skin
    z = fine.full_z(c.z)
    product = sk._P.T @ (sk.skin._K @ sk.positions(z).ravel())
    r_product = r.copy()
    r_product[: fine.n_free] += (product - sk.gradient(z))[fine.free]
    assert float(np.linalg.norm(r_product)) > 10 * float(np.linalg.norm(r))
