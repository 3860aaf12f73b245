"""The Rayleigh speed of the pre-strained incompressible neo-Hookean half-space
(:mod:`solver.rayleigh`) against exact answers: the classical incompressible Rayleigh
cubic at zero strain, Biot's stretch (tribonacci) where it vanishes, and a secular
determinant assembled here from the incremental equations (not from either formula)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize as so

from solver import rayleigh
from solver.errors import SolverInputError
from solver.scenes.biot import LAMBDA_BIOT


def _classical_eta() -> float:
    """The root in (0, 1) of eta^3 - 8 eta^2 + 24 eta - 16 (incompressible Rayleigh)."""
    r = np.roots([1.0, -8.0, 24.0, -16.0])
    real = [float(np.real(x)) for x in r if abs(np.imag(x)) < 1e-12]
    return next(x for x in real if 0 < x < 1)


def _determinant(X: float, lam: float) -> float:
    """det of the traction-free conditions for the two partial waves of the
    neo-Hookean half-space at stretch lam, with u = curl psi, the incremental
    nominal stress S_ij = lam_j^2 H_ij - p0 cof(H)_ij - q delta_ij, p0 = 1/lam^2,
    written out component by component (rows S_12 = 0, S_22 = 0; columns: the
    wave exp(k x2) and the wave exp(k s x2), k = 1)."""
    a, g = lam**2, 1.0 / lam**2
    s = math.sqrt((a - X) / g)
    cols = []
    for sj in (1.0, s):
        # psi = exp(i x1 + sj x2): H11 = i sj, H12 = sj^2, H21 = 1, H22 = -i sj
        H11, H12, H21, H22 = 1j * sj, sj**2, 1.0 + 0j, -1j * sj
        # q from the x1 momentum balance: i q = (-a + g sj^2 + X) u1, u1 = sj
        q = (-a + g * sj**2 + X) * sj / 1j
        S12 = g * H12 + g * H21  # lam_2^2 H12 - p0 (-H21)
        S22 = g * H22 - g * H11 - q  # lam_2^2 H22 - p0 H11 - q
        cols.append((S12, S22))
    (a11, a21), (a12, a22) = cols
    return float(np.real((a11 * a22 - a12 * a21) / 1j))


def test_zero_strain_is_the_classical_incompressible_rayleigh_root():
    eta = _classical_eta()
    assert rayleigh.ETA_RAYLEIGH == pytest.approx(eta, rel=1e-13)
    v = rayleigh.neohookean_speed(1.0)
    assert v == pytest.approx(math.sqrt(eta), rel=1e-13)
    assert round(v, 4) == 0.9553
    a, b, g = rayleigh.neohookean_moduli(1.0)
    assert rayleigh.squared_speed(a, b, g) == pytest.approx(eta, rel=1e-12)


def test_speed_vanishes_at_biots_stretch():
    assert rayleigh.LAMBDA_BIOT == pytest.approx(LAMBDA_BIOT, rel=1e-14)
    assert round(rayleigh.LAMBDA_BIOT, 7) == 0.5436890
    assert abs(rayleigh.neohookean_squared_speed(LAMBDA_BIOT)) < 1e-14
    a, b, g = rayleigh.neohookean_moduli(LAMBDA_BIOT)
    assert abs(rayleigh.squared_speed(a, b, g)) < 1e-12


@pytest.mark.parametrize("lam", [1.3, 1.0, 0.9, 0.7, 0.6, 0.56, 0.55, 0.5, 0.45])
def test_dowaikh_ogden_root_equals_the_closed_form(lam):
    a, b, g = rayleigh.neohookean_moduli(lam)
    X = rayleigh.squared_speed(a, b, g)
    assert X == pytest.approx(rayleigh.neohookean_squared_speed(lam), abs=1e-12)
    assert (X < 0) == (lam < LAMBDA_BIOT)


@pytest.mark.parametrize("lam", [1.2, 1.0, 0.8, 0.6, 0.55])
def test_closed_form_is_the_root_of_the_assembled_determinant(lam):
    a = lam**2
    X_exact = rayleigh.neohookean_squared_speed(lam)
    # the determinant also vanishes at s = 1 (the two waves coincide): bracket away
    # from X = a - 1/lam^2 (s = 1) and from X = a (s = 0)
    s1 = a - 1.0 / lam**2
    lo = max(-10.0, min(s1, X_exact) - 1.0) if X_exact < s1 else s1 + 1e-9
    hi = s1 - 1e-9 if X_exact < s1 else a - 1e-12
    X = so.brentq(_determinant, lo, hi, args=(lam,), xtol=1e-15)
    assert X == pytest.approx(X_exact, abs=1e-11)


def test_general_equation_with_normal_prestress_stays_consistent():
    # a normal pre-stress shifts the root; with alpha = gamma = beta = 1 the classical
    # equation is recovered at sigma2 = 0 and a bigger sigma2 lowers the speed
    X0 = rayleigh.squared_speed(1.0, 1.0, 1.0, 0.0)
    X1 = rayleigh.squared_speed(1.0, 1.0, 1.0, 0.1)
    assert X0 == pytest.approx(rayleigh.ETA_RAYLEIGH, rel=1e-12)
    assert abs(rayleigh.secular(X1, 1.0, 1.0, 1.0, 0.1)) < 1e-12
    assert X1 != pytest.approx(X0, abs=1e-6)


@pytest.mark.parametrize("lam", [0.0, -1.0, float("nan")])
def test_bad_stretch_names_the_argument(lam):
    with pytest.raises(SolverInputError, match="lam"):
        rayleigh.neohookean_speed(lam)


@pytest.mark.parametrize("lam", [0.9, 0.7, 0.6])
def test_fe_surface_packet_of_the_compressed_block_travels_at_the_exact_speed(lam):
    # the homogeneously compressed Biot block (sliding sides) has the Rayleigh
    # standing waves u2 ~ cos(m pi X1) as exact eigenmodes: the packet built from the
    # modes near the asked frequency has that wavenumber and the exact phase speed
    import scipy.sparse as sp

    from solver.scenes.biot import build_problem, dirichlet_rows
    from solver.scenes.strip_spectrum import pencil, surface_packet

    P = build_problem(nx=16, depth=4.0)
    z = P.homogeneous(lam)
    pen = pencil(sp.csr_matrix(P.hessian(z)), P.mass_u(), dirichlet_rows(P), P.n_p)
    v_exact = rayleigh.neohookean_speed(lam)
    m = 4
    pk = surface_packet(pen, P, m * np.pi, v_exact, lam, n_modes=12)
    assert pk.k_X == pytest.approx(m * np.pi, rel=2e-3), "wavenumber of the packet"
    assert pk.phase_speed == pytest.approx(v_exact, rel=2e-2), (
        f"FE speed {pk.phase_speed:.5f} vs exact {v_exact:.5f}"
    )
    # a guessed speed 20 % off still returns the exact speed: the shift only sets
    # the frequency, the measured wavenumber follows the true speed
    pk2 = surface_packet(pen, P, m * np.pi, 1.2 * v_exact, lam, n_modes=12)
    assert pk2.phase_speed == pytest.approx(v_exact, rel=3e-2)
