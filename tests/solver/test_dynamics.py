"""The backward-Euler L² gradient flow (:mod:`solver.flow`): exact answers where they
exist, the energy inequality along real trajectories, the flow's endpoints against
the continuation's branches, and first-order convergence in Δt on the strip.

The strip cases run on ``--quick``'s mesh at B = 1e-7 (one S-curve, ~30 s under
load, shared by the module); the flows use a loose step control (``rate_tol``)
where only the endpoint and the energy inequality are checked, which hold for any
Δt.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solver.flow.integrator import (
    QuadraticFlow,
    gradient_flow,
    project_admissible,
    values_on_pattern,
)
from solver.flow.selfsimilar import collapse, growth_window, power_law_fit
from solver.flow.strip_flow import (
    flow_problem_from_restart,
    loading_start,
    run_strip_flow,
    sulcus_size,
    unloading_start,
)
from solver.scenes import strip

B = 1e-7


# ---------------------------------------------------------------- exact cases
def _quadratic(n: int = 6, seed: int = 0) -> tuple[QuadraticFlow, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    C = rng.standard_normal((n, n))
    K = A @ A.T + np.eye(n)
    M = C @ C.T + n * np.eye(n)
    return QuadraticFlow(K, M), rng.standard_normal(n)


def test_quadratic_flow_is_reproduced_at_first_order_in_dt():
    """M x' = -K x: x(T) = exp(-M^-1 K T) x0; backward Euler's error halves with Δt."""
    q, x0 = _quadratic()
    T = 1.0
    exact = q.exact(x0, T)
    errs = []
    for n in (10, 20, 40, 80):
        r = gradient_flow(q, x0, 0.0, dt0=T / n, t_end=T, adaptive=False, v_stop=0.0)
        assert r.status == "t_end" and len(r.steps) == n
        errs.append(np.linalg.norm(r.final_state - exact))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.05), orders
    assert errs[-1] < 0.02 * np.linalg.norm(exact - x0)


def test_quadratic_step_energy_identity_and_inequality():
    """For E = ½xᵀKx a BE step dissipates exactly E_n - E_{n+1} = |Δx|²_M/Δt +
    ½ΔxᵀKΔx, so the recorded defect E_{n+1} + |Δx|²_M/(2Δt) - E_n equals
    -(|Δx|²_M/(2Δt) + ½ΔxᵀKΔx) < 0."""
    q, x0 = _quadratic(seed=1)
    r = gradient_flow(q, x0, 0.0, dt0=0.05, t_end=0.5, adaptive=False, v_stop=0.0)
    states = [x0]
    for _ in range(len(r.steps)):
        states.append(
            gradient_flow(
                q, states[-1], 0.0, dt0=0.05, t_end=0.05, adaptive=False, v_stop=0.0
            ).final_state
        )
    for k, s in enumerate(r.steps):
        dx = states[k + 1] - states[k]
        expected = -(q.metric_norm2(dx) / (2 * s.dt) + 0.5 * dx @ (q.K @ dx))
        assert s.defect == pytest.approx(expected, rel=1e-9, abs=1e-14)
        assert s.defect < 0
    assert r.energy_ok


def test_adaptive_steps_follow_the_exact_decay():
    q, x0 = _quadratic(seed=2)
    r = gradient_flow(q, x0, 0.0, dt0=1e-4, rate_tol=0.02, t_end=2.0, v_stop=0.0)
    assert r.status == "t_end"
    dts = r.column("dt")
    assert dts.max() > 20 * dts[0]  # it grew
    exact = q.exact(x0, 2.0)
    assert np.linalg.norm(r.final_state - exact) < 0.05 * np.linalg.norm(x0)


def test_values_on_pattern_rejects_entries_outside_it():
    P = sp.csr_matrix(np.array([[1.0, 0.0], [1.0, 1.0]]))
    A = sp.csr_matrix(np.array([[2.0, 0.0], [3.0, 4.0]]))
    np.testing.assert_array_equal(values_on_pattern(P.indptr, P.indices, A), [2, 3, 4])
    with pytest.raises(ValueError, match="outside"):
        values_on_pattern(P.indptr, P.indices, sp.csr_matrix(np.ones((2, 2))))


def test_power_law_fit_recovers_a_known_exponent_and_onset():
    t = np.geomspace(1e-4, 1.0, 60) + 0.3
    l = 0.02 * (t - 0.3) ** 0.5
    l_sat = np.minimum(l, 0.015)  # saturation above the window
    f = power_law_fit(t, l_sat, 1e-4, 0.01)
    assert f["ok"]
    assert f["beta"] == pytest.approx(0.5, abs=1e-6)
    assert f["t0"] == pytest.approx(0.3, abs=1e-6)
    assert f["lam_at_half"] == pytest.approx(0.02**2, rel=1e-5)
    assert f["beta_local_max"] == pytest.approx(0.5, abs=1e-6)
    assert f["beta_local_min"] == pytest.approx(0.5, abs=1e-6)
    w = growth_window(l_sat, 1e-4, 0.01)
    assert np.all(l_sat[w] <= 0.01) and l_sat[w[-1] + 1] > 0.01


def test_collapse_of_an_exactly_self_similar_family():
    X1 = np.linspace(0.0, 0.5, 400)
    x_s = np.column_stack([X1, np.zeros_like(X1)])

    def profile(l):
        v2 = -l * np.exp(-((X1 / l) ** 2))
        return x_s + np.column_stack([0.1 * v2, v2])

    ls = np.array([0.01, 0.02, 0.04])
    c = collapse(X1, np.array([profile(l) for l in ls]), x_s, ls)
    assert max(c["spread_scaled"]) < 1e-3
    assert min(c["spread_unscaled"]) > 0.1


# ---------------------------------------------------------------- the strip
@pytest.fixture(scope="module")
def scurve():
    br = strip.trace_strip(B, **strip.quick_mesh())
    assert br.status == "complete", br.message
    return br


@pytest.fixture(scope="module")
def prob(scurve):
    return flow_problem_from_restart(scurve.restart)


def test_strip_flow_problem_without_metric_is_the_strip_problem(scurve, prob):
    base = strip.StripProblem(strip.strip_mesh(B, **strip.quick_mesh()), B)
    w = scurve.restart.w[5]
    act = scurve.restart.active[5]
    d = scurve.restart.delta[5]
    np.testing.assert_allclose(prob.residual(w, d, act), base.residual(w, d, act))
    # with the metric on, the residual gains M (z - z_n)/dt on the free u dofs only
    anchor = w.copy()
    anchor[: prob.n_free_u] *= 0.999
    prob.set_flow(1e3, anchor)
    try:
        r = prob.residual(w, d, act) - base.residual(w, d, act)
        nu = prob.n_free_u
        np.testing.assert_allclose(
            r[:nu], 1e3 * (prob.M_free @ (w[:nu] - anchor[:nu])), rtol=1e-10
        )
        assert not np.any(r[nu:])
        # the factorized KKT system is the assembled Jacobian plus shift M on the
        # free u block: solving with it returns v from J_shift v (to round-off)
        pad = sp.csr_matrix((w.size - nu, w.size - nu))
        J = base.jacobian(w, d, act) + sp.block_diag([1e3 * prob.M_free, pad])
        v = np.random.default_rng(0).standard_normal(w.size)
        v[prob.n_free :] = 0.0
        x = prob.jacobian_solve(w, d, act, J @ v)
        assert np.linalg.norm(x - v) <= 1e-8 * np.linalg.norm(v)
    finally:
        prob.set_flow(0.0, None)


@pytest.fixture(scope="module")
def loading_flow(scurve, prob):
    start = loading_start(scurve.restart, scurve.events)
    return run_strip_flow(prob, scurve.restart, start, dt0=1e-6, rate_tol=0.3)


@pytest.fixture(scope="module")
def unloading_flow(scurve, prob):
    start = unloading_start(scurve.restart, scurve.events)
    return run_strip_flow(prob, scurve.restart, start, dt0=1e-6, rate_tol=0.3)


@pytest.mark.parametrize("which", ["loading_flow", "unloading_flow"])
def test_energy_decreases_at_every_step(which, request):
    fl = request.getfixturevalue(which)
    r = fl.flow
    assert r.status == "equilibrium", r.message
    d = r.column("defect")
    assert np.all(d <= r.defect_tol), d.max()
    # non-increasing to round-off (the last steps sit at the equilibrium)
    assert np.all(np.diff(r.energies) <= r.defect_tol)
    assert r.energies[-1] < r.energies[0]


def test_flow_past_the_loading_fold_ends_on_the_sulcus_branch(loading_flow):
    fl = loading_flow
    assert fl.start.delta < fl.start.delta_event  # past the fold
    assert fl.size["contact_length"][0] == 0.0  # no self-contact at the start
    ref = fl.reference
    assert ref["n_active_self"] > 0 and ref["index"] == 0
    e = fl.endpoint
    assert e["same_active_set"] == 1.0
    assert e["h"] < 1e-6 * ref["h"]
    assert e["energy_rel"] < 1e-9
    assert e["plate_force_rel"] < 1e-5
    # the sulcus grew through self-contact from none to the branch's
    assert fl.size["depth"][-1] > 0.5 * ref["depth"] > 0


def test_flow_past_the_unloading_corner_ends_on_the_smooth_branch(unloading_flow):
    fl = unloading_flow
    assert fl.start.delta > fl.start.delta_event
    assert fl.measures["n_active_self"][0] > 0
    ref = fl.reference
    assert ref["n_active_self"] == 0 and ref["index"] == 0
    e = fl.endpoint
    assert e["same_active_set"] == 1.0
    assert e["h"] < 1e-6 * ref["h"]
    assert e["energy_rel"] < 1e-9
    # the sulcus vanished in finite time: self-contact gone before the end
    gone = np.flatnonzero(fl.measures["n_active_self"] == 0)
    assert gone.size and fl.times[gone[0]] < 0.1 * fl.times[-1]


def test_sulcus_depth_converges_at_first_order_in_dt(scurve, prob):
    """l(T) at fixed Δt = T/n, n = 4 … 32, on the unloading flow over T = 1e-3
    (the sulcus shrinking; the active set no longer changes after the first step):
    successive differences halve (observed order → 1)."""
    start = unloading_start(scurve.restart, scurve.events)
    w0, a0, _ = project_admissible(prob, start.w0, start.delta, start.active0)
    h_s = sulcus_size(prob, start.w_s, start.active0, 0.0)["h"]
    T = 1e-3
    depth = []
    for n in (4, 8, 16, 32):
        r = gradient_flow(
            prob, w0, start.delta, a0, dt0=T / n, t_end=T, adaptive=False, v_stop=0.0
        )
        assert r.status == "t_end" and len(r.steps) == n and r.energy_ok
        depth.append(sulcus_size(prob, r.final_state, r.final_active, h_s)["depth"])
    diffs = np.diff(depth)
    orders = np.log2(np.abs(diffs[:-1] / diffs[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.25), (depth, orders)
    assert abs(orders[-1] - 1.0) <= abs(orders[0] - 1.0) + 0.02
