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
    br = strip.follow_strip(B, **strip.quick_mesh())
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


# ---------------------------------------------------------------- growth laws (no t0)
from solver.flow.growth import (  # noqa: E402
    analyse_growth,
    beta_lambda,
    growth_rates,
    saturation_fit,
    sqrt_verdict,
    window_stats,
)
from solver.flow.integrator import flow_tolerance, step_tolerance  # noqa: E402


def _power_law(beta: float, t0: float, decades: float, n: int = 300, seed: int = 1):
    """l = 0.3 (t − t0)^β at uneven (jittered log-spaced) times over ``decades``
    of l from l = 1e-4."""
    rng = np.random.default_rng(seed)
    s = np.sort(np.geomspace(1.0, 10 ** (decades / beta), n) * rng.uniform(0.9, 1.1, n))
    tau = (1e-4 / 0.3) ** (1 / beta) * s
    return tau + t0, 0.3 * tau**beta


@pytest.mark.parametrize("beta", [0.5, 0.3, 0.8], ids=lambda b: f"beta={b}")
@pytest.mark.parametrize("t0", [0.0, -2e-3, 5.0], ids=lambda t: f"t0={t:g}")
def test_beta_lambda_recovers_the_exponent_without_t0(beta, t0):
    t, l = _power_law(beta, t0, decades=2.0)
    g = growth_rates(t, l)
    b = beta_lambda(g["l"], g["Lambda"])
    inner = (g["l"] > 2e-4) & (g["l"] < 5e-3)
    np.testing.assert_allclose(b[inner], beta, rtol=2e-3)
    st = window_stats(g["l"], b, 2e-4, 5e-3)
    assert st["covered_decades"] > 1.3
    assert sqrt_verdict(st) == ("sqrt(t)" if beta == 0.5 else "not sqrt(t)")


def test_window_stats_by_l_are_not_swamped_by_many_small_steps():
    """A flow that lingers: 150 steps over the first 0.05 decade where β_Λ = 0.1,
    then 50 steps over 1.95 decades at β_Λ = 0.5. The step median is 0.1; per
    decade of l the median is 0.5, and the band holds from where the linear
    interpolation across the gap (−3.95 … −3.9 in log l) passes 0.47, 92.5 % of
    the way, to the end: 2 − 3.90375 = 1.904 decades."""
    l = np.r_[np.geomspace(1e-4, 10**-3.95, 150), np.geomspace(10**-3.9, 1e-2, 50)]
    b = np.where(l < 10**-3.93, 0.1, 0.5)
    st = window_stats(l, b, 1e-4, 1e-2, n_log=2000)
    assert st["median"] == pytest.approx(0.1)
    assert st["by_l"]["median"] == pytest.approx(0.5)
    assert st["by_l"]["p10"] == pytest.approx(0.5)
    assert st["by_l"]["in_band_decades"] == pytest.approx(1.904, abs=2e-3)
    # the same for the rate's plateau: Λ = 5 on the lingering steps, 1 after
    from solver.flow.growth import _median_by_l

    assert _median_by_l(l, np.where(b < 0.3, 5.0, 1.0)) == pytest.approx(1.0)


def test_sqrt_verdict_needs_a_decade():
    t, l = _power_law(0.5, 0.0, decades=0.6)
    g = growth_rates(t, l)
    st = window_stats(g["l"], beta_lambda(g["l"], g["Lambda"]), 1e-4, 1e-2)
    assert st["band_run_decades"] > 0.4
    assert sqrt_verdict(st).startswith("undecided")


def test_c_eff_and_friction_from_a_synthetic_energy_budget():
    """E = E0 − c l² and per-step dissipation ‖Δx‖² = κ l_m² Δl² (a self-similar
    motion of friction κ): c_eff = c and D/(l² l̇²) = κ exactly; Λ = 4c/κ up to
    the step's balance ratio."""
    c, kappa = 0.7, 3.0
    t = np.cumsum(np.r_[0.0, np.geomspace(1e-6, 1e-2, 80)])
    l = np.sqrt(1e-6 + (4 * c / kappa) * t)
    E = -c * l**2
    lm, dl, dt = 0.5 * (l[1:] + l[:-1]), np.diff(l), np.diff(t)
    g = growth_rates(t, l, E, kappa * lm**2 * dl**2 / dt, dt)
    np.testing.assert_allclose(g["c_eff"], c, rtol=1e-10)
    np.testing.assert_allclose(g["friction"], kappa, rtol=1e-10)
    np.testing.assert_allclose(g["Lambda"], 4 * c / kappa, rtol=1e-10)
    np.testing.assert_allclose(g["balance"], 1.0, rtol=1e-10)


def test_saturation_law_is_recovered():
    l_f, lam, p = 0.014, 0.42, 1.9
    l = np.geomspace(1e-5, 0.95 * l_f, 200)
    Lam = lam * (1 - l / l_f) ** p
    f = saturation_fit(l, Lam, l_f, 1e-5)
    assert f["ok"]
    assert f["lam"] == pytest.approx(lam, rel=1e-10)
    assert f["p"] == pytest.approx(p, rel=1e-10)


def test_shrinking_sulcus_exponent_from_minus_lambda():
    """l = (t_v − t)^0.5 · 0.2: −d(l²)/dt constant, β_Λ = 1/2 over the window."""
    t = np.linspace(0.0, 0.999, 400)
    l = 0.2 * np.sqrt(1.0 - t)
    g = analyse_growth(t, l, l_lo=0.01, l_hi=0.19, shrinking=True)
    assert g["verdict"] == "sqrt(t)"
    assert g["Lambda_plateau"] == pytest.approx(0.04, rel=1e-9)


class _TolProblem:
    def __init__(self, tol):
        self.tol = tol

    def newton_tol(self):
        return self.tol

    def set_flow(self, shift, anchor):
        pass

    def residual(self, w, lam, active):
        return np.asarray(w, float)


def test_flow_tolerance_is_the_problems_own_and_relative_to_the_force():
    q, _ = _quadratic()
    assert flow_tolerance(q) == 1e-10  # no newton_tol: the default
    p = _TolProblem(3e-8)
    assert flow_tolerance(p) == 3e-8
    w = np.full(4, 0.5)  # residual norm 1
    assert step_tolerance(p, w, 0.0, None, 3e-8, 1e-6) == pytest.approx(1e-6)
    assert step_tolerance(p, 1e-3 * w, 0.0, None, 3e-8, 1e-6) == 3e-8
    assert step_tolerance(p, w, 0.0, None, 3e-8, 0.0) == 3e-8


def test_metric_round_off_scales_with_the_shift(prob, scurve):
    w = np.asarray(scurve.restart.w[0], float)
    prob.set_flow(0.0, None)
    assert prob.metric_round_off(w) == 0.0
    try:
        prob.set_flow(1e6, w)
        a = prob.metric_round_off(w)
        prob.set_flow(1e8, w)
        assert prob.metric_round_off(w) == pytest.approx(100 * a, rel=1e-12)
        assert 0 < a < 1e-6
    finally:
        prob.set_flow(0.0, None)


def test_loading_flow_records_l_from_its_start_and_the_growth_observables(
    loading_flow,
):
    fl = loading_flow
    assert fl.size["l"][0] == 0.0
    # the depth below x_s(Δ*) and l differ by the start's offset only
    off = fl.size["depth"] - fl.size["l"]
    np.testing.assert_allclose(off, off[0], atol=1e-14)
    from sulcus_lab.pipeline.dynamics import analyse_flow

    an = analyse_flow(fl)
    g = an["growth"]
    # B = 1e-7: l_f / l_r is a few, the window 15 l_r ... 0.1 l_f is empty
    assert an["l_f_over_l_r"] < 150
    assert g["window"]["n"] == 0 and g["verdict"].startswith("undecided")
    s = g["series"]
    assert s["Lambda"].size == len(fl.flow.steps)
    # Λ = 4 c_eff / κ up to each step's balance ratio (an identity of the flow)
    ok = np.isfinite(s["c_eff"]) & np.isfinite(s["friction"]) & (s["Lambda"] > 0)
    np.testing.assert_allclose(
        s["Lambda"][ok] * s["balance"][ok] ** 0,
        4 * s["c_eff"][ok] / s["friction"][ok] / s["balance"][ok],
        rtol=1e-8,
    )
    # the BE energy inequality bounds the balance ratio below by 1/2
    assert np.all(s["balance"][ok] >= 0.5 - 1e-9)


# ---------------------------------------------------------------- the control
from solver.flow.halfspace_flow import (  # noqa: E402
    block_flow_problem,
    plate_delta,
    push_forward,
    run_block_flow,
    seed_crease,
)


@pytest.fixture(scope="module")
def block():
    return block_flow_problem(1e-6, seed_mouth=0.1, h_max=0.25)


def test_homogeneous_block_is_an_equilibrium_and_push_forward_is_exact(block):
    mp = block.mp
    z = push_forward(mp, mp.homogeneous(0.7), 0.6 / 0.7)
    nu = mp.n_u
    np.testing.assert_allclose(z[:nu], mp.homogeneous(0.6)[:nu], atol=1e-14)
    w = block.state_from_z(mp.homogeneous(0.6))
    d = plate_delta(0.6)
    gap, _ = block.constraint_values(w, d)
    act = np.abs(gap) <= 1e-12
    assert np.all(act[block.is_plate]) and not np.any(act[block.is_self])
    from solver.continuation import FixedParameter
    from solver.newton import newton

    c = newton(block, w, FixedParameter(d, act), tol=block.newton_tol(), max_iter=5)
    assert c.success and c.iterations <= 3
    nf = block.n_free
    # the exact equilibrium to Newton's tolerance over the softest mode at ε = 0.4
    # (a state off equilibrium would move by O(ε) = O(0.1))
    np.testing.assert_allclose(c.z[:nf], w[:nf], atol=1e-5)


def test_seeded_crease_grows_above_the_crease_strain(block):
    """ε = 0.42 > 0.354: the released seed grows under the flow, every step
    admissible and energy-decreasing."""
    strain, grows = 0.42, True
    lam = 1.0 - strain
    w0, a0 = seed_crease(block, lam, 0.1)
    gap, _ = block.constraint_values(w0, plate_delta(lam))
    assert gap.min() >= -1e-12  # admissible: the push-forward keeps x1 >= 0
    fl = run_block_flow(
        block, lam, w0, a0, L0=0.1, dt0=1e-6, rate_tol=0.3, max_steps=40, v_stop=0.0
    )
    assert fl.flow.energy_ok
    assert np.all(np.diff(fl.flow.energies) <= fl.flow.defect_tol)
    d = fl.size["depth"]
    assert (d[-1] > 1.05 * d[0]) if grows else (d[-1] < 0.95 * d[0]), d[[0, -1]]


def test_friction_log_law_is_recovered_and_told_from_a_constant():
    from solver.flow.growth import friction_log_fit

    l = np.geomspace(1e-4, 1e-1, 50)
    f = friction_log_fit(l, 2.5 * np.log(0.7 / l), 1e-4, 1e-1)
    assert f["k"] == pytest.approx(2.5, rel=1e-10)
    assert f["L_star"] == pytest.approx(0.7, rel=1e-10)
    assert f["rms_rel_residual"] < 1e-12 < f["constant_rms_rel_residual"]
    c = friction_log_fit(l, np.full(l.size, 3.0), 1e-4, 1e-1)
    assert abs(c["k"]) < 1e-12 and c["constant_rms_rel_residual"] < 1e-12


@pytest.mark.slow
def test_flow_step_jacobian_is_solved_at_a_tiny_time_step():
    """Regression: the control at B = 1e-12 (seed 15 l_r, ε = 0.42) failed in its
    first steps with "jacobian_solve returned non-finite values". The stored
    state is the start of its fourth step (Δt = 1.7e-12): there the unscaled KKT
    matrix (entries 3e-24 ... 1.6e9) got a perturbed pivot from PARDISO and a
    solve that was NaN in every entry. The time-step-scaled system
    (strip_flow._ScaledFlowKKT) must give the solution of J x = r: finite, its
    residual at round-off, and the flow step's inertia (index 0: the metric makes
    the step's energy convex, so n_negative = n_p + |A|)."""
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "block_flow_step_B1e-12.npz")
    B = 1e-12
    prob = block_flow_problem(B, seed_mouth=15.0 * B ** (1.0 / 3.0))
    w, act = data["w"], data["active"]
    assert prob.size == w.size
    delta, shift = float(data["delta"]), float(data["shift"])
    prob.set_flow(shift, w)
    r = prob.residual(w, delta, act)
    rhs = np.column_stack([-r, prob.dres_dparam(w, delta, act)])
    x = prob.jacobian_solve(w, delta, act, rhs)
    assert np.all(np.isfinite(x))
    # J x against rhs, J assembled from the unscaled KKT entries
    nf = prob.n_free
    S = prob.kkt.matrix(prob._kkt_values(w, act))
    C = prob.kkt.C
    A = sp.diags(act.astype(float))
    J = sp.bmat([[S[:nf, :nf], C.T], [-(A @ C), sp.diags((~act).astype(float))]])
    res = np.linalg.norm(J @ x[:, 0] - rhs[:, 0]) / np.linalg.norm(rhs[:, 0])
    assert res < 1e-10, res
    inn = prob._flow_kkt().kkt.fact.inertia()
    assert inn.decided, inn.reason
    assert inn.n_negative == prob.mp.n_p + int(np.count_nonzero(act))
