"""The half-space crease with skin (solver.scenes.halfspace_skin) on coarse meshes:
the exact flat state, the skinless limit against the imposed-length crease of
solver.scenes.halfspace on the same mesh, finite-difference checks of the
residual's Jacobian and parameter derivative, and a traced branch end."""

from __future__ import annotations

import numpy as np
import pytest

from solver.continuation import FixedParameter
from solver.errors import SolverInputError
from solver.newton import newton
from solver.scenes.halfspace import CreasedBlock
from solver.scenes.halfspace_skin import (
    SkinnedBlock,
    block_mesh,
    close_crease,
    follow_crease_end,
)


@pytest.fixture(scope="module")
def creased() -> CreasedBlock:
    return CreasedBlock(4.0, 0.2, 0.6)


def test_flat_state_is_an_exact_equilibrium_with_zero_excess_energy() -> None:
    prob = SkinnedBlock(block_mesh(0.2, h_min_factor=2.0, alpha=0.6), B=0.2**3)
    delta = prob.delta(0.3)
    w0 = prob.homogeneous_state(delta)
    act = prob.is_plate.copy()
    r = newton(prob, w0, FixedParameter(delta, act, update_active=False), tol=1e-10)
    assert r.success, r.message
    z = prob.full_z(r.z)
    np.testing.assert_allclose(z, prob.full_z(w0), atol=1e-11)
    # zero to round-off of the energies summed (E_flat ~ 0.2 here)
    scale = prob.flat_energy(delta)
    np.testing.assert_allclose(prob.delta_energy(r.z, delta), 0.0, atol=1e-10 * scale)
    # wall force = -dE_half/d(Δ/2): N (λ⁻³ − λ) for the half block of depth N
    lam = delta / 2
    force = float(np.sum(r.z[prob.n_free :][prob.is_plate]))
    np.testing.assert_allclose(0.5 * force, -0.5 * (lam - lam**-3), rtol=1e-9)


@pytest.mark.parametrize("lam", [0.8, 0.7])
def test_skinless_limit_reproduces_the_imposed_crease(
    creased: CreasedBlock, lam: float
) -> None:
    """B = 0 with the self-contact rows X1 ≤ L held active is the imposed-length
    crease of solver.scenes.halfspace (same mesh, fold x1 = 0, side at λN):
    the same state and energy."""
    z_ref, _ = creased.build_fold(0.8)
    if lam != 0.8:
        r = creased.solve_state(lam, z_ref)
        assert r.success, r.message
        z_ref = r.z
    prob = SkinnedBlock(creased.mesh, B=0.0)
    w, delta, act = close_crease(prob, 1.0 - lam, 1.0, tol=1e-10)
    assert np.isclose(delta / (2 * prob.block), lam)
    np.testing.assert_allclose(
        prob.delta_energy(w, delta), creased.delta_energy(lam, z_ref), rtol=1e-8
    )
    np.testing.assert_allclose(
        prob.full_z(w)[: prob.mp.n_u], z_ref[: prob.mp.n_u], atol=1e-8
    )


def _state(prob: SkinnedBlock, seed: int = 3) -> tuple[np.ndarray, float, np.ndarray]:
    rng = np.random.default_rng(seed)
    delta = prob.delta(0.35)
    w = prob.homogeneous_state(delta)
    w[: prob.n_free] += 1e-3 * rng.standard_normal(prob.n_free)
    w[prob.n_free :] = rng.uniform(0.0, 1.0, prob.m)
    act = prob.initial_active(0.1)
    act[rng.choice(prob.m, 3, replace=False)] ^= True
    return w, delta, act


def test_jacobian_and_parameter_derivative_match_finite_differences() -> None:
    prob = SkinnedBlock(block_mesh(0.2, h_min_factor=2.0, alpha=0.6), B=0.2**3)
    w, delta, act = _state(prob)
    J = prob.jacobian(w, delta, act)
    rng = np.random.default_rng(7)
    v = rng.standard_normal(w.size)
    h = 1e-6
    fd = prob.residual(w + h * v, delta, act) - prob.residual(w - h * v, delta, act)
    fd /= 2 * h
    np.testing.assert_allclose(J @ v, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    fl = (prob.residual(w, delta + h, act) - prob.residual(w, delta - h, act)) / (2 * h)
    np.testing.assert_allclose(prob.dres_dparam(w, delta, act), fl, atol=1e-8)
    # the factorized solve is the assembled Jacobian's
    x = prob.jacobian_solve(w, delta, act, v)
    np.testing.assert_allclose(J @ x, v, atol=1e-8 * np.abs(v).max())


def test_skin_energy_is_in_the_residual() -> None:
    """The residual is the gradient of the half's energy on the free dofs (finite
    difference of bulk Lagrangian + skin), with the skin switched on."""
    prob = SkinnedBlock(block_mesh(0.2, h_min_factor=2.0, alpha=0.6), B=0.05)
    w, delta, act = _state(prob, seed=11)
    w[prob.n_free :] = 0.0
    g = prob.residual(w, delta, np.zeros(prob.m, bool))[: prob.n_free]
    rng = np.random.default_rng(5)
    v = np.zeros_like(w)
    v[: prob.n_free] = rng.standard_normal(prob.n_free)
    h = 1e-6
    fd = (prob.energy_half(w + h * v) - prob.energy_half(w - h * v)) / (2 * h)
    np.testing.assert_allclose(g @ v[: prob.n_free], fd, rtol=1e-6)


def test_a_coarse_trace_passes_the_end_of_the_branch() -> None:
    """On a coarse mesh the crease branch traced toward smaller strain has a point
    of smallest strain strictly inside the traced path (the end has been passed),
    where the contact still holds and the crease is within a few l_r."""
    r = follow_crease_end(0.04, 0.3676, h_min_factor=3.0, alpha=0.5, max_wall_s=300.0)
    s = r.summary()
    assert r.status == "stopped", r.message
    assert 0 < r.end_index < len(r.points) - 1
    strains = [p["strain"] for p in r.points]
    assert s["end_strain"] == min(strains)
    assert s["end_contact_nodes"] > 0
    assert 0 < s["end_contact_last_over_l_r"] < 4.0


def test_block_mesh_rejects_a_skin_length_outside_the_block() -> None:
    with pytest.raises(SolverInputError, match="l_r"):
        block_mesh(2.0)


def test_the_anchored_block_is_the_flows_block_problem() -> None:
    """``SkinnedBlock(bottom="anchor")`` on the scene's mesh is the problem that
    :func:`solver.flow.halfspace_flow.block_flow_problem` builds on the same block
    (its sides named for the strip's rules): the same eliminated dofs, contact rows
    and, at a perturbed state, the same residual and Newton step."""
    from solver.flow.halfspace_flow import block_flow_problem

    B = 0.2**3
    flow = block_flow_problem(B, h_min_factor=2.0, alpha=0.6)
    prob = SkinnedBlock(block_mesh(0.2, h_min_factor=2.0, alpha=0.6), B,
                        bottom="anchor")  # fmt: skip
    assert np.array_equal(prob.mp.mesh.p, flow.mp.mesh.p)
    assert np.array_equal(prob.free, flow.free)
    assert (prob.ineq.rows != flow.ineq.rows).nnz == 0
    assert prob.ineq.kinds == flow.ineq.kinds
    delta = prob.delta(0.3)
    w = prob.homogeneous_state(delta)
    w[: prob.n_free] += 1e-3 * np.random.default_rng(5).standard_normal(prob.n_free)
    act = np.zeros(prob.m, dtype=bool)
    act[prob.is_plate] = True
    r = prob.residual(w, delta, act)
    np.testing.assert_allclose(r, flow.residual(w, delta, act), rtol=0, atol=1e-13)
    step, step_flow = (p.jacobian_solve(w, delta, act, r) for p in (prob, flow))
    np.testing.assert_allclose(step, step_flow, rtol=1e-9, atol=1e-12)
    with pytest.raises(SolverInputError, match="bottom"):
        SkinnedBlock(block_mesh(0.2, h_min_factor=2.0, alpha=0.6), B, bottom="free")
