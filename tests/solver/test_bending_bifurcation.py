"""The first bifurcation of Rivlin's pure bending: the 1D incremental solution
(compound-matrix ODE) against exact answers, the FE path against Rivlin's exact
state, and the FE constrained-Hessian inertia against the ODE."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.rivlin import RivlinBending
from solver.scenes.bending import fe
from solver.scenes.bending import incremental as inc
from solver.scenes.biot import LAMBDA_BIOT


def test_state_scaled_to_unit_inner_radius_is_rivlins():
    st = inc.unit_inner_radius_state(0.6)
    np.testing.assert_allclose([st.r_i, st.r_o, st.alpha * st.r_i], [1, 0.6**-2, 0.6])
    # the vectorized coefficients use Rivlin's own pressure
    r = np.linspace(st.r_i, st.r_o, 7)
    A = inc.stroh_matrix(r, 3.0, 0.6)
    lam = st.alpha * r
    p = st.pressure_at_radius(r)
    # V' row: (T + p (n U + V)/r) / b_r
    np.testing.assert_allclose(A[:, 1, 3], lam**2, rtol=1e-14)
    np.testing.assert_allclose(A[:, 1, 1], p / r * lam**2, rtol=1e-13)
    np.testing.assert_allclose(A[3], inc.stroh_matrix(r[3], 3.0, 0.6), rtol=1e-14)
    # the curvature angle of the FE load: alpha a = (lam^-2 - lam^2) / 2
    alpha = fe.curvature_angle(0.6)
    np.testing.assert_allclose(RivlinBending(alpha, 1.0).r_i * alpha, 0.6, rtol=1e-13)


@pytest.mark.parametrize("lam", [0.9, 0.7, 0.55])
def test_rigid_translation_is_a_root_at_n_1(lam):
    """u = e_x (U = 1, V = -1, n = 1) is traction-free: D(lam, 1) = 0 for every
    lam, while n = 2 is not a root there."""
    assert abs(inc.dispersion(lam, 1.0).value) < 1e-12
    assert abs(inc.dispersion(lam, 2.0).value) > 1e-2


def test_magnus_converges_at_fourth_order():
    d = [inc.dispersion(0.56, 10.0, steps=s).value for s in (50, 100, 200)]
    order = math.log2(abs(d[0] - d[1]) / abs(d[1] - d[2]))
    assert 3.7 < order < 4.4, f"Magnus order {order:.2f}, expected 4"


def test_three_integrations_share_the_root():
    """The Magnus root of n = 5 is bracketed to 1e-7 by the adaptive compound
    integration and by direct shooting (two independent integrations)."""
    root = inc.neutral_stretch(5.0, lam_hi=0.6, lam_lo=0.5, dlam=0.02)
    for method in ("compound", "shooting"):
        lo = inc.dispersion(root - 1e-7, 5.0, method=method).value
        hi = inc.dispersion(root + 1e-7, 5.0, method=method).value
        assert np.sign(lo) != np.sign(hi), (method, lo, hi)


def test_large_mode_number_tends_to_biot():
    """The mode lives in a layer r_i / n deep at the inner face, a free surface
    under homogeneous compression lam_i: lam_cr(n) -> lam_B = 0.5436890 like 1/n
    (measured from above), and the Richardson extrapolation in 1/n, 1/n^2 of
    n = 50, 100, 200 lands on lam_B (measured 3.9e-5 above; 5.9e-6 from 100, 200,
    400)."""
    ns = np.array([50.0, 100.0, 200.0])
    lam = np.array(
        [
            inc.neutral_stretch(n, lam_hi=0.56, lam_lo=0.5437, dlam=0.005, steps=8 * n)
            for n in ns
        ]
    )
    d = lam - LAMBDA_BIOT
    assert np.all(d > 0) and np.all(np.diff(d) < 0), d
    rate = np.polyfit(np.log(ns), np.log(d), 1)[0]
    assert -1.15 < rate < -0.8, f"rate {rate:.3f} in n, expected -1"
    extrap = (8 * lam[2] - 6 * lam[1] + lam[0]) / 3
    assert abs(extrap - LAMBDA_BIOT) < 1e-4, extrap - LAMBDA_BIOT


def test_block_picks_the_highest_root_over_modes():
    """Blocks with the same k eta have the same modes: eta = 2 (k = 2) and 4
    (k = 1) bifurcate at the same stretch; every k's own root is below it."""
    b2 = inc.block_critical_stretch(2.0, k_max=4)
    b4 = inc.block_critical_stretch(4.0, k_max=3)
    assert (b2.k, b4.k) == (2, 1)
    np.testing.assert_allclose(b2.critical_stretch, b4.critical_stretch, atol=1e-11)
    np.testing.assert_allclose(b2.n, b4.n, rtol=1e-10)
    others = [v for k, v in b2.per_k.items() if k != b2.k and np.isfinite(v)]
    assert all(v < b2.critical_stretch for v in others)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: inc.dispersion(1.2, 3.0), "lam_i"),
        (lambda: inc.dispersion(0.6, -1.0), "n: expected"),
        (lambda: inc.dispersion(0.6, 3.0, method="euler"), "method"),
        (lambda: inc.neutral_stretch(1.0), "rigid"),
        (lambda: inc.block_critical_stretch(0.2, k_max=3), "half turn"),
        (lambda: fe.block_mesh(1.0, 0, 4), "nx"),
        (lambda: fe.curvature_angle(0.0), "lam_i"),
    ],
)
def test_bad_input_is_refused_with_its_name(call, match):
    with pytest.raises(SolverInputError, match=match):
        call()


def test_crossed_mesh_is_mirror_symmetric_about_its_middle():
    m = fe.block_mesh(2.5, 5, 6, beta=3.0)
    L = 1 / 2.5
    a = np.round(m.p.T, 12)
    b = np.round(np.c_[L - m.p[0], m.p[1]], 12)
    assert {tuple(r) for r in a} == {tuple(r) for r in b}


def test_fe_path_converges_to_rivlins_exact_state():
    """Discrete equilibria with sliding ends against Rivlin: positions O(h^3),
    pressure (= lam_r^2 - sigma_rr) O(h^2), in L2; the end planes' reactions
    carry Rivlin's bending moment."""
    errs, moments = [], []
    lam = 0.7
    for ny in (4, 8, 16):
        B = fe.BendingBlock(fe.block_mesh(2.5, max(2, round(ny / 2.5)), ny, 3.0))
        z, eq, res = B.equilibrium(lam)
        assert res.success, res.message
        errs.append(B.errors(lam, z))
        bent, _, _, c = B.exact(lam)
        # the rows are end_lo's then end_hi's nodes; the reaction on end_hi is
        # its multipliers along the plane's normal e_theta at distance |x_j - c|
        d = B.ends[1]
        x = B.P.node_X(d) + np.c_[z[d], z[d + 1]]
        rj = np.linalg.norm(x - c, axis=1)
        mu = res.eq_multipliers[B.ends[-1].size :]
        moments.append(abs(np.sum(mu * rj)) - bent.moment)
    h = np.log([1 / 4, 1 / 8, 1 / 16])
    rx = np.polyfit(h, np.log([e["position_l2"] for e in errs]), 1)[0]
    rp = np.polyfit(h, np.log([e["pressure_l2"] for e in errs]), 1)[0]
    assert rx > 2.75, f"position rate {rx:.2f}, expected 3"
    assert rp > 1.75, f"pressure rate {rp:.2f}, expected 2"
    assert abs(moments[-1]) < 1e-4 * bent.moment, moments
    assert abs(moments[-1]) < abs(moments[0]) / 8, moments


def test_fe_inertia_finds_the_ode_bifurcation():
    """eta = 5 (k = 1): the first zero of the lowest constrained eigenvalue on two
    meshes approaches the ODE's lam_cr at order > 3, with the same mode k."""
    ode = inc.block_critical_stretch(5.0, k_max=3)
    res = []
    for nx, ny in ((2, 8), (4, 16)):
        r = fe.critical(
            5.0, nx, ny, beta=3.0,
            bracket=(ode.critical_stretch - 0.01, ode.critical_stretch + 0.01),
        )  # fmt: skip
        assert r.status == "converged", r.message
        assert r.k == ode.k
        res.append(r.critical_stretch - ode.critical_stretch)
    json.dumps(r.summary()), json.dumps(ode.summary())  # serialisable
    assert r.summary()["k"] == ode.summary()["k"] == 1
    order = math.log2(abs(res[0]) / abs(res[1]))
    assert order > 3.0, f"FE order {order:.2f} ({res}), expected 4"
    assert abs(res[1]) < 1e-3, res
