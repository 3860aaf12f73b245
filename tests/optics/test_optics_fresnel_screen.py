"""Fresnel coefficients and exact pixel deposition."""

from __future__ import annotations

import numpy as np
import pytest

from optics.errors import OpticsInputError
from optics.fresnel import reflectance, thin_gap_reflectance, transmittance_pair
from optics.screen import deposit_pairs, deposit_points, gaussian_blur, pixel_edges


@pytest.mark.parametrize(
    ("n1", "n2"),
    [(1.0, 1.41), (1.41, 1.0), (1.0, 1.9), (1.33, 1.41)],
    ids=["air-pdms", "pdms-air", "air-glass", "water-pdms"],
)
def test_energy_conservation_Rs_Ts_and_Rp_Tp(n1, n2):
    theta = np.linspace(0, np.pi / 2 - 1e-6, 400)
    if n1 > n2:
        theta = theta[np.sin(theta) < n2 / n1 * (1 - 1e-9)]
    c = np.cos(theta)
    Ts, Tp = transmittance_pair(n1, n2, c)
    np.testing.assert_allclose(
        reflectance(n1, n2, c, "s") + Ts, 1.0, rtol=0, atol=1e-14
    )
    np.testing.assert_allclose(
        reflectance(n1, n2, c, "p") + Tp, 1.0, rtol=0, atol=1e-14
    )


def test_normal_incidence_brewster_and_critical_angle():
    n1, n2 = 1.0, 1.41
    R0 = ((n1 - n2) / (n1 + n2)) ** 2
    for pol in ("s", "p", "unpolarized"):
        np.testing.assert_allclose(reflectance(n1, n2, 1.0, pol), R0, rtol=1e-14)
    tb = np.arctan(n2 / n1)
    np.testing.assert_allclose(reflectance(n1, n2, np.cos(tb), "p"), 0.0, atol=1e-30)
    crit = np.arcsin(1 / 1.41)
    assert reflectance(1.41, 1.0, np.cos(crit + 1e-6), "s") == 1.0
    assert reflectance(1.41, 1.0, np.cos(crit - 1e-3), "s") < 1.0


def test_thin_gap_sums_the_multiple_reflections():
    c = np.cos(np.linspace(0, 0.7, 20))  # below the PDMS/air critical angle 0.787
    R = reflectance(1.41, 1.0, c, "s")
    Rg = thin_gap_reflectance(1.41, 1.0, c, "s")
    # incoherent sum: T1 T2 (1 + R² + R⁴ + ...) = (1 - R)² / (1 - R²)
    np.testing.assert_allclose(1 - Rg, (1 - R) ** 2 / (1 - R**2), rtol=1e-14)
    assert np.all(thin_gap_reflectance(1.41, 1.0, np.cos(0.8), "p") == 1.0)


def brute_overlap(xa, xb, power, edges):
    lo, hi = np.minimum(xa, xb), np.maximum(xa, xb)
    out = np.zeros(len(edges) - 1)
    for a, b, p in zip(lo, hi, power, strict=True):
        if b == a:
            j = np.searchsorted(edges, a, side="right") - 1
            if 0 <= j < len(out):
                out[j] += p
            continue
        ov = np.clip(np.minimum(b, edges[1:]) - np.maximum(a, edges[:-1]), 0, None)
        out += p * ov / (b - a)
    return out


@pytest.mark.parametrize("uniform", [True, False], ids=["uniform", "nonuniform"])
def test_pair_deposition_is_the_exact_overlap(uniform):
    rng = np.random.default_rng(7)
    edges = (
        np.linspace(-1, 1, 41)
        if uniform
        else np.sort(np.r_[-1, 1, rng.uniform(-1, 1, 39)])
    )
    xa = rng.uniform(-1.5, 1.5, 500)
    width = rng.choice([0.0, 1e-9, 1e-3, 0.05, 0.5, 3.0], 500)
    xb = xa + width * rng.choice([-1, 1], 500)
    power = rng.uniform(0, 2, 500)
    got = deposit_pairs(xa, xb, power, edges)
    np.testing.assert_allclose(
        got, brute_overlap(xa, xb, power, edges), rtol=1e-11, atol=1e-12
    )


def test_point_deposits_and_power_inside_the_raster():
    edges = np.linspace(0, 1, 11)
    got = deposit_points([0.05, 0.05, 0.999, 1.5, -0.1], [1, 2, 3, 4, 5], edges)
    np.testing.assert_array_equal(got, [3, 0, 0, 0, 0, 0, 0, 0, 0, 3])
    # a deposit that covers the raster keeps only the covered fraction
    np.testing.assert_allclose(deposit_pairs([-1.0], [2.0], [3.0], edges).sum(), 1.0)


def test_blur_keeps_interior_power_and_matches_the_gaussian():
    edges = np.linspace(-5, 5, 1001)
    irr = np.zeros(1000)
    irr[500] = 1.0 / 0.01  # unit power in one pixel
    out = gaussian_blur(irr, edges, 0.2)
    np.testing.assert_allclose(np.sum(out * 0.01), 1.0, rtol=1e-12)
    x = 0.5 * (edges[1:] + edges[:-1]) - 0.005
    gauss = np.exp(-0.5 * (x / 0.2) ** 2) / (0.2 * np.sqrt(2 * np.pi))
    np.testing.assert_allclose(out, gauss, rtol=0, atol=2e-3 * gauss.max())


@pytest.mark.parametrize(
    ("edges", "xr"),
    [
        ([0, 1, 1], None),
        ([2.0], None),
        (None, (1, 0, 10)),
        (None, (0, 1, 0)),
        (None, None),
    ],
    ids=["repeated", "single", "reversed", "no-pixels", "missing"],
)
def test_bad_pixels_are_rejected(edges, xr):
    with pytest.raises(OpticsInputError):
        pixel_edges(edges, xr)
