"""The compressed free beam (issue 16): exact dispersion relation, FE straight-beam
spectrum against it, the slender (Euler) limit with mesh convergence, index
counting, and the buckled branch leaving the straight one along the mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.scenes.beam import dispersion as dsp
from solver.scenes.beam.problem import BeamProblem, BeamSkin, beam_mesh
from solver.scenes.beam.spectrum import straight_index, straight_spectrum
from solver.scenes.biot import LAMBDA_BIOT

# ------------------------------------------------------------ exact relation


def test_short_waves_reach_biot_for_both_families():
    assert dsp.BIOT_STRETCH == pytest.approx(LAMBDA_BIOT, abs=1e-13)
    for fam in dsp.FAMILIES:
        lam = dsp.critical_stretches(60.0, fam)[0]
        assert abs(lam - LAMBDA_BIOT) < 1e-12
    # flexural from below, necking from above (in strain), converging
    for kH in (3.0, 6.0, 9.0):
        assert dsp.critical_strain(kH, "flexural") < dsp.BIOT_STRAIN
        assert dsp.critical_strain(kH, "necking") > dsp.BIOT_STRAIN


def test_long_waves_give_euler_with_the_derived_correction():
    # eps = (kH)^2/12 (1 + (kH)^2/120 + O(kH^4)): the remainder shrinks like kH^4
    rem = []
    for kH in (0.4, 0.2, 0.1):
        e = dsp.critical_strain(kH, "flexural")
        assert e == pytest.approx(dsp.euler_strain(kH), rel=kH**2 / 100)
        rem.append(e / dsp.euler_strain(kH, corrected=True) - 1.0)
    orders = np.log2(np.array(rem[:-1]) / np.array(rem[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.3)


def test_accumulation_rate_is_exp_minus_kH():
    # eps_B - eps_n ~ C exp(-n pi H / L): tanh(k h) = 1 - 2 exp(-k H) + ...
    aspect = 2.0
    th = dsp.beam_thresholds(aspect, 10, strain_max=dsp.BIOT_STRAIN)
    flex = [t["strain"] for t in th if t["family"] == "flexural"]
    gap = dsp.BIOT_STRAIN - np.array(flex[4:10])
    rate = -np.polyfit(np.arange(5, 11), np.log(gap), 1)[0]
    assert rate == pytest.approx(math.pi / aspect, rel=0.02)


def test_skin_stiffens_the_relation():
    kH = 2.0
    e0 = dsp.critical_strain(kH, "flexural")
    e1 = dsp.critical_strain(kH, "flexural", B=1e-2)
    assert e1 > e0


# ------------------------------------------------------------ the FE scene


def test_straight_state_is_an_equilibrium_with_the_exact_force():
    prob = BeamProblem(beam_mesh(4.0, 8, 4), B=1e-3)
    act = np.zeros(prob.m, dtype=bool)
    for delta in (0.4, 1.2):
        w = prob.straight(delta)
        assert np.max(np.abs(prob.residual(w, delta, act))) < 1e-12
        lam = 1.0 - delta / prob.L
        assert prob.end_force(w, delta) == pytest.approx(lam**-3 - lam, rel=1e-12)


def test_parameter_derivative_and_jacobian_match_finite_differences():
    prob = BeamProblem(beam_mesh(3.0, 6, 3), B=1e-2)
    rng = np.random.default_rng(1)
    d = 0.5
    w = prob.straight(d)
    w[: prob.n_free] += 1e-2 * rng.standard_normal(prob.n_free)
    act = np.zeros(prob.m, dtype=bool)
    act[::3] = True
    w[prob.n_free :] = rng.random(prob.m)
    h = 1e-6
    fd = (prob.residual(w, d + h, act) - prob.residual(w, d - h, act)) / (2 * h)
    assert np.max(np.abs(fd - prob.dres_dparam(w, d, act))) < 1e-6 * np.max(np.abs(fd))
    v = rng.standard_normal(prob.size)
    jv = (prob.residual(w + h * v, d, act) - prob.residual(w - h * v, d, act)) / (2 * h)
    x = prob.jacobian_solve(w, d, act, jv)
    assert np.max(np.abs(x - v)) < 1e-5 * np.max(np.abs(v))


def test_mirror_skin_vanishes_on_straight_faces_and_matches_its_gradient():
    S = np.concatenate([[0.0], np.sort(np.random.default_rng(2).random(9)) * 2, [2.0]])
    S = np.unique(S)
    sk = BeamSkin(S, 0.3, 2.0)
    lam, delta = 0.8, 0.4
    x = np.stack([lam * S, np.full(S.size, 0.7)], axis=1)
    assert sk.energy(x, delta) < 1e-20  # roundoff of (1e2)^2 stencils
    y = x + 0.05 * np.random.default_rng(3).standard_normal(x.shape)
    g = sk.gradient(y, delta)
    h = 1e-6
    for i, c in [(0, 1), (3, 0), (S.size - 1, 1), (S.size - 2, 0)]:
        e = np.zeros_like(y)
        e[i, c] = h
        fd = (sk.energy(y + e, delta) - sk.energy(y - e, delta)) / (2 * h)
        assert g[i, c] == pytest.approx(fd, rel=1e-6, abs=1e-9)
    fd = (sk.energy(y, delta + h) - sk.energy(y, delta - h)) / (2 * h)
    assert sk.denergy_ddelta(y, delta) == pytest.approx(fd, rel=1e-6)


def test_bad_aspect_is_rejected():
    with pytest.raises(SolverInputError, match="aspect"):
        beam_mesh(50.0, 8, 4)


# ------------------------------------------------------------ FE spectrum


def test_fe_spectrum_converges_to_the_exact_roots():
    aspect = 8.0
    exact = [t["strain"] for t in dsp.beam_thresholds(aspect, 4, strain_max=0.2)]
    errs = []
    for nx, ny in ((8, 2), (16, 4)):
        sp_ = straight_spectrum(
            aspect, nx=nx, ny=ny, strain_max=0.13, tol=1e-8, n_scan=14, identify=True
        )
        fe = sp_.strains()
        assert len(fe) == 3
        assert [t.n for t in sp_.thresholds] == [1, 2, 3]
        assert all(t.family == "flexural" for t in sp_.thresholds)
        errs.append(np.array(fe) - np.array(exact[:3]))
    assert np.all(errs[1] > 0)  # conforming displacements: stiffer
    order = np.log2(errs[0] / errs[1])
    assert np.all(order > 2.5)  # P2 displacements: observed about 3.5
    assert np.all(np.abs(errs[1]) < 1e-2 * np.array(exact[:3]))  # 16 x 4 mesh: < 1 %


def test_slender_buckling_strain_is_euler_within_the_thickness_correction():
    # L/H = 16: kH = pi/16; Euler (kH)^2/12 differs from the exact root by
    # (kH)^2/120 = 3.2e-4 relative; the FE converges to the root, not to Euler
    aspect = 16.0
    kH = math.pi / aspect
    e_euler = dsp.euler_strain(kH)
    e_exact = dsp.critical_strain(kH)
    fe = []
    for nx, ny in ((8, 2), (16, 4), (32, 8)):  # uniform refinement
        s = straight_spectrum(
            aspect,
            nx=nx,
            ny=ny,
            growth=1.0,
            strain_max=0.006,
            n_scan=4,
            tol=1e-10,
            max_thresholds=1,
        )
        fe.append(s.thresholds[0].strain)
    fe = np.array(fe)
    assert abs(fe[-1] - e_euler) / e_euler < 2e-3  # stated tolerance: 0.2 %
    err = fe - e_exact
    order = np.log2(err[:-1] / err[1:])
    assert np.all(order > 3.0), order  # observed 3.8, 3.7
    assert abs(err[-1]) < 0.2 * abs(e_exact - e_euler)  # resolves the correction


def test_straight_index_counts_the_instabilities_passed():
    aspect = 6.0
    prob = BeamProblem(beam_mesh(aspect, 24, 6), B=0.0)
    exact = np.array(
        [t["strain"] for t in dsp.beam_thresholds(aspect, 12, strain_max=0.4)]
    )
    # strains midway between consecutive exact thresholds (far from each)
    probes = 0.5 * (exact[:-1] + exact[1:])[:5]
    for s in probes:
        assert straight_index(prob, s) == int(np.count_nonzero(exact < s))


# ------------------------------------------------------------ branch switching


def test_buckled_branch_leaves_the_straight_one_along_the_mode():
    from solver.scenes.beam.branches import switch_point
    from solver.scenes.beam.spectrum import slice_thresholds

    prob = BeamProblem(beam_mesh(8.0, 16, 4), B=1e-4)
    th, _, _ = slice_thresholds(prob, 0.02, n_scan=4, tol=1e-10, max_thresholds=1)
    eps_c = th[0].hi
    dc = eps_c * prob.L
    act = np.zeros(prob.m, dtype=bool)
    out, phi = [], None
    for a in (0.02, 0.01, 0.005):
        w, d, phi, c = switch_point(prob, eps_c, a, phi)
        assert c.success
        # offset from the straight state at the same Delta, along the mode
        off = w - prob.straight(d)
        cos = prob.inner(off, phi) / math.sqrt(prob.inner(off, off))
        out.append((a, d - dc, 1.0 - cos))
        assert prob.stability_index(w, d, act) == 0  # supercritical: stable
    assert straight_index(prob, 1.01 * eps_c) == 1
    a, dd, mis = np.array(out).T
    # pitchfork: Delta - Delta_c ~ c a^2 (c > 0), the offset turns into the mode
    assert np.all(dd > 0)
    assert np.all(np.abs(np.log2(dd[:-1] / dd[1:]) - 2.0) < 0.1)
    assert np.all(np.diff(mis) < 0) and mis[-1] < 1e-4


def test_imperfection_bows_the_reference_along_the_first_mode():
    a = 0.01
    m0, m1 = beam_mesh(4.0, 8, 4), beam_mesh(4.0, 8, 4, imperfection=a)
    dy = m1.p[1] - m0.p[1]
    assert np.allclose(dy, a * np.cos(np.pi * m0.p[0] / 4.0))
    assert set(m1.boundaries) == {"plate0", "plate1", "lower", "upper"}
    # the perfect beam's straight state is no longer an equilibrium
    prob = BeamProblem(m1, B=0.0)
    r = prob.residual(prob.straight(0.4), 0.4, np.zeros(prob.m, dtype=bool))
    assert np.max(np.abs(r)) > 1e-4


def test_cli_rejects_an_aspect_out_of_range(tmp_path, capsys):
    from sulcus_lab.cli import main

    rc = main(["solve", "beam", "--aspect", "40", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--aspect" in err and "[1, 20]" in err


def test_fe_skin_shifts_the_threshold_as_the_dispersion_relation_says():
    # the mirror skin (B k^4 in the traction conditions) raises eps_1 of L/H = 4
    # by 3.5e-3 at B = 1e-2; the FE follows to < 1 % of that shift, converging
    aspect, B = 4.0, 1e-2
    kH = math.pi / aspect
    e0, eB = dsp.critical_strain(kH), dsp.critical_strain(kH, B=B)
    errs = []
    for nx, ny in ((16, 4), (32, 8)):
        s = straight_spectrum(aspect, B=B, nx=nx, ny=ny, strain_max=0.1, tol=1e-10,
                              n_scan=4, max_thresholds=1)  # fmt: skip
        errs.append(s.thresholds[0].strain - eB)
    assert abs(errs[1]) < 0.01 * (eB - e0)
    assert abs(errs[1]) < abs(errs[0]) / 4
