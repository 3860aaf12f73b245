"""Half-space crease scene on coarse meshes: exact flat state, energy sensitivity,
the crease root's contact geometry, the block extrapolation and the mesh."""

from __future__ import annotations

import json

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.mesh import BLOCK_NAMES, graded_rect
from solver.newton import KKT, newton
from solver.scenes import halfspace
from solver.scenes.halfspace import (
    CreasedBlock,
    crease_root,
    extrapolate_block,
    solve,
)

COARSE = {"block": 4.0, "h_tip": 0.2, "alpha": 0.6}


@pytest.fixture(scope="module")
def coarse() -> CreasedBlock:
    return CreasedBlock(COARSE["block"], COARSE["h_tip"], COARSE["alpha"])


def test_flat_state_is_an_exact_discrete_equilibrium(coarse: CreasedBlock) -> None:
    lam = 0.7
    z = coarse.problem.homogeneous(lam)
    res = newton(
        coarse.problem,
        z,
        KKT(eq=coarse.equalities(fold=0.0), ineq=coarse.ineq, param=lam),
    )
    assert res.success and res.iterations == 0, res.message
    np.testing.assert_allclose(coarse.delta_energy(lam, z), 0.0, atol=1e-12)
    # Side reaction = -dE_flat/dλ: Σ μ_side · N = -N²(λ - λ⁻³) · ... by the envelope
    # theorem dE/dλ = -ν · drhs/dλ with ν the equality multipliers.
    eq = coarse.equalities(fold=0.0)
    dE = -res.eq_multipliers @ eq.drhs_dparam
    np.testing.assert_allclose(dE, coarse.block**2 * (lam - lam**-3), rtol=1e-10)


def test_creased_energy_sensitivity_matches_multipliers(coarse: CreasedBlock) -> None:
    lam = 0.66
    z, _ = coarse.build_fold(0.8)
    for q in (0.74, 0.70, lam):
        r = coarse.solve_state(q, z)
        assert r.success, r.message
        z = r.z
    eps = 1e-5
    ep = coarse.problem.energy(coarse.solve_state(lam + eps, z).z)
    em = coarse.problem.energy(coarse.solve_state(lam - eps, z).z)
    dE = -r.eq_multipliers @ coarse.equalities().drhs_dparam
    np.testing.assert_allclose((ep - em) / (2 * eps), dE, rtol=1e-6)


@pytest.fixture(scope="module")
def root():
    return crease_root(COARSE["block"], COARSE["h_tip"], COARSE["alpha"])


def test_crease_root_zeroes_the_energy(root, coarse: CreasedBlock) -> None:
    assert root.status == "converged", root.message
    lams, dEs = np.array(root.samples).T
    assert dEs[0] > 0, "the root is approached from the side ΔE > 0"
    # Independent check: march a fresh creased state to λ_c; ΔE must vanish there
    # (relative to the energies sampled) and change sign across it.
    z, _ = coarse.build_fold(0.8)
    lam = 0.8
    for q in np.linspace(0.8, root.lam_c, 6)[1:]:
        r = coarse.solve_state(q, coarse.predict(z, lam, q))
        assert r.success, r.message
        z, lam = r.z, q
    scale = np.abs(dEs).max()
    assert abs(coarse.delta_energy(lam, z)) < 1e-6 * scale
    r = coarse.solve_state(lam + 1e-3, coarse.predict(z, lam, lam + 1e-3))
    assert r.success and coarse.delta_energy(lam + 1e-3, r.z) > 0
    # the root's state does not penetrate the mirror plane beyond the fold
    assert root.min_gap > -1e-9, root.min_gap
    # A physical window, not a tuned value: the crease precedes Biot's wrinkling
    # (strain 0.456) and this small, coarse block shifts it upward from ~0.35.
    assert 0.30 < root.strain_c < 0.456, root.strain_c


def test_a_bracket_is_refined_to_the_newton_root(root, coarse: CreasedBlock) -> None:
    """The bracket path of the root search (taken when a Newton step on ΔE(λ)
    overshoots the root): Brent's method on [λ_c - 0.01, λ_c + 0.01], each ΔE a
    creased solve from the nearest converged state, lands on the root the one-sided
    Newton iteration found (to its step tolerance 1e-7) with |ΔE| at round-off of
    the sampled energies, and every state it solved is kept."""
    search = halfspace._Search(coarse)
    z, _ = coarse.build_fold(0.8)
    lam = 0.8
    ends = {}
    for q in (*np.linspace(0.8, root.lam_c + 0.01, 5)[1:], root.lam_c - 0.01):
        r = coarse.solve_state(q, coarse.predict(z, lam, q))
        assert r.success, r.message
        z, lam = r.z, q
        ends[q] = search.record(q, r)
    a, b = root.lam_c - 0.01, root.lam_c + 0.01
    assert ends[a] < 0 < ends[b]
    n0 = len(search.samples)
    lam_c, final, note = halfspace._refine_bracket(search, a, ends[a], b, ends[b], 1e-9)
    assert abs(lam_c - root.lam_c) < 1e-6, (lam_c, root.lam_c)
    scale = np.abs(np.array(root.samples)[:, 1]).max()
    assert abs(coarse.delta_energy(lam_c, final.z)) < 1e-6 * scale
    assert len(search.samples) > n0 and "Brent" in note


def test_fold_geometry_and_contact(coarse: CreasedBlock) -> None:
    z, _ = coarse.build_fold(0.8)
    r = coarse.solve_state(0.65, z)
    assert r.success, r.message
    P = coarse.problem
    x = P.positions(r.z, "upper")
    X = P.node_X(P.boundary_dofs("upper", 0))
    fold = X[:, 0] <= 1.0 + 1e-12
    np.testing.assert_allclose(x[fold, 0], 0.0, atol=1e-12)
    assert x[~fold, 0].min() > -1e-9, "self-contact x1 >= 0 violated"
    # The tip (X = (0, N)) lies below the far surface (x2 = N/λ): the fold has a
    # depth of order L; the fold nodes rise monotonically from tip to mouth.
    depth = x[-1, 1] - x[0, 1]
    assert 0.5 < depth < 3.0, depth
    assert np.all(np.diff(x[fold, 1]) > 0), "fold nodes must rise from tip to mouth"
    print(f"fold depth {depth:.3f} L, mouth at {x[fold][-1]}, far {x[-1]}")


@pytest.mark.parametrize("q", [1.0, 2.0, 3.0], ids=["1/N", "1/N^2", "1/N^3"])
def test_block_extrapolation_recovers_power_laws(q: float) -> None:
    N = np.array([4.0, 8.0, 16.0, 32.0])
    v = 0.3525 + 0.4 * N**-q
    v_inf, err, q_obs = extrapolate_block(N, v)
    np.testing.assert_allclose(v_inf, 0.3525, atol=1e-12)
    np.testing.assert_allclose(q_obs, q, rtol=1e-8)
    # with a next-order term the bar must cover the truth
    v2 = v + 0.3 * N ** (-q - 1)
    v_inf2, err2, _ = extrapolate_block(N, v2)
    assert abs(v_inf2 - 0.3525) <= err2, (v_inf2, err2)


def test_block_extrapolation_input() -> None:
    with pytest.raises(SolverInputError, match="three distinct"):
        extrapolate_block([8.0, 16.0], [0.36, 0.355])


def _block_mesh(side: float, foci: np.ndarray, **kw):
    """The half-space block's mesh rule (as in ``CreasedBlock``)."""
    return graded_rect(
        side, side, focus=foci, names=BLOCK_NAMES, distance="centroid", **kw
    )


def test_graded_block_sizes_and_boundaries() -> None:
    foci = np.array([[0.0, 4.0], [1.0, 4.0]])
    m = _block_mesh(4.0, foci, h_min=0.1, alpha=0.4, h_max=1.0)
    assert set(m.boundaries) == {"symmetry", "upper", "bottom", "side"}
    p, t = m.p, m.t
    c = p[:, t].mean(axis=1)
    r = np.min(np.linalg.norm(c.T[:, None, :] - foci[None], axis=2), axis=1)
    diam = np.max(
        [np.linalg.norm(p[:, t[i]] - p[:, t[(i + 1) % 3]], axis=0) for i in range(3)],
        axis=0,
    )
    assert np.all(diam <= 1.0001 * np.clip(0.4 * r, 0.1, 1.0))
    # conforming: every boundary facet lies on one of the four named sides
    nb = sum(v.size for v in m.boundaries.values())
    assert nb == m.boundary_facets().size
    cb = CreasedBlock(4.0, 0.1, 0.4, h_max=1.0)  # the scene meshes by this rule
    assert np.array_equal(cb.mesh.p, m.p) and np.array_equal(cb.mesh.t, m.t)
    with pytest.raises(SolverInputError, match="h_min.*larger than the domain"):
        _block_mesh(1.0, foci, h_min=2.0, alpha=0.4, h_max=3.0)


def test_solve_combines_block_and_mesh_ladders(tmp_path, monkeypatch) -> None:
    """The aggregation on synthetic roots with a known limit: strain(N, h) = 0.35 +
    0.5/N² + 0.4 h², so the ladder at h = 0.05 extrapolates to 0.351 and the mesh
    ladder at N = 16 (h = 0.1, 0.05, 0.025) extrapolates to 0.35 + 0.5/256: the
    corrected result is 0.35 exactly."""

    def fake_root(block, h_tip, alpha, **kw):
        strain = 0.35 + 0.5 / block**2 + 0.4 * h_tip**2
        return halfspace.CreaseRoot(
            block, h_tip, alpha, 100, 40, 1.0 - strain, [], 7, 0.1, "converged", "ok"
        )

    monkeypatch.setattr(halfspace, "crease_root", fake_root)
    res = solve(blocks=(8.0, 16.0, 32.0, 64.0), h_tip=0.05, mesh_factors=(2.0, 0.5))
    np.testing.assert_allclose(res.block_extrapolated, 0.351, atol=1e-12)
    np.testing.assert_allclose(res.block_order, 2.0, rtol=1e-8)
    np.testing.assert_allclose(res.mesh_order, 2.0, rtol=1e-8)
    np.testing.assert_allclose(res.mesh_correction, -0.001, atol=1e-12)
    np.testing.assert_allclose(res.crease_strain, 0.35, atol=1e-12)
    np.testing.assert_allclose(res.mesh_error, 0.4 * 0.025**2, rtol=1e-8)
    assert res.crease_strain_error >= res.mesh_error
    s = res.summary()
    (tmp_path / "summary.json").write_text(json.dumps(s))
    assert s["scene"] == "halfspace" and len(s["block_ladder"]) == 4
    assert res.arrays()["block_ladder"]["crease_strain"][1] == "1"
    # with one finer mesh only, the correction is the finest mesh's change
    one = solve(blocks=(8.0, 16.0, 32.0), h_tip=0.05, mesh_factors=(0.5,))
    np.testing.assert_allclose(one.mesh_correction, 0.4 * (0.025**2 - 0.05**2))
    with pytest.raises(SolverInputError, match="three block sizes"):
        solve(blocks=(4.0, 8.0))


def test_summary_of_a_real_coarse_root_is_json(root) -> None:
    res = halfspace.HalfspaceResult(
        [root], [], root.strain_c, np.nan, np.nan, np.nan, np.nan, np.nan, 1.0
    )
    doc = json.loads(json.dumps(res.summary()))
    assert doc["crease_strain"] == pytest.approx(root.strain_c, rel=1e-15)
