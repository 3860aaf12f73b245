"""Finite-difference checks of the pointwise neo-Hookean Lagrangian density."""

from __future__ import annotations

import numpy as np
import pytest

from solver import neohookean as nh


@pytest.fixture
def sample():
    rng = np.random.default_rng(1)
    F = np.eye(2) + 0.3 * rng.standard_normal((5, 3, 2, 2))
    p = rng.standard_normal((5, 3))
    return F, p


@pytest.mark.parametrize("kappa", [0.0, 7.0], ids=["plain", "augmented"])
def test_first_derivatives_match_central_differences(sample, kappa):
    F, p = sample
    P, dp = nh.first_derivatives(F, p, kappa)
    e = 1e-6
    for i in range(2):
        for j in range(2):
            dF = np.zeros((2, 2))
            dF[i, j] = e
            fd = (nh.density(F + dF, p, kappa) - nh.density(F - dF, p, kappa)) / (2 * e)
            np.testing.assert_allclose(P[..., i, j], fd, rtol=1e-7, atol=1e-8)
    fd = (nh.density(F, p + e, kappa) - nh.density(F, p - e, kappa)) / (2 * e)
    np.testing.assert_allclose(dp, fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("kappa", [0.0, 7.0], ids=["plain", "augmented"])
def test_second_derivatives_match_central_differences(sample, kappa):
    F, p = sample
    A, C = nh.second_derivatives(F, p, kappa)
    e = 1e-6
    for a in range(4):
        dF = np.zeros(4)
        dF[a] = e
        dF = dF.reshape(2, 2)
        Pp, dpp = nh.first_derivatives(F + dF, p, kappa)
        Pm, dpm = nh.first_derivatives(F - dF, p, kappa)
        fd = ((Pp - Pm) / (2 * e)).reshape(F.shape[:-2] + (4,))
        np.testing.assert_allclose(A[..., :, a], fd, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(C[..., a], (dpp - dpm) / (2 * e), atol=1e-7)
    np.testing.assert_allclose(A, np.swapaxes(A, -1, -2), atol=1e-14)


def test_augmentation_vanishes_on_incompressible_fields():
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    F = R @ np.array([[2.0, 0.3], [0.0, 0.5]])  # det = 1
    P0, _ = nh.first_derivatives(F, np.array(0.7), 0.0)
    P1, _ = nh.first_derivatives(F, np.array(0.7), 50.0)
    np.testing.assert_allclose(nh.density(F, 0.7, 50.0), nh.density(F, 0.7, 0.0))
    np.testing.assert_allclose(P1, P0, atol=1e-13)
    np.testing.assert_allclose(nh.stored_density(F), 0.5 * (4 + 0.09 + 0.25 - 2))
