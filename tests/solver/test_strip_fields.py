"""The picture fields of a strip state: element energy densities integrate to the
bulk's stored energy, vertices move with the displacement, the mirror image is
symmetric."""

from __future__ import annotations

import numpy as np

from solver.scenes import strip
from solver.scenes.strip_fields import element_energy_density, state_picture


def _problem():
    return strip.StripProblem(strip.strip_mesh(1e-4, h_min_factor=2.0, alpha=0.6), 1e-4)


def test_element_densities_integrate_to_the_stored_energy():
    prob = _problem()
    rng = np.random.default_rng(0)
    X = prob.mp.node_X(np.arange(prob.mp.n_u))
    z = np.zeros(prob.mp.n)
    # a smooth displacement u = (0.1 X1 X2, -0.05 X1^2) at every u dof
    comp = np.arange(prob.mp.n_u) % 2
    z[: prob.mp.n_u] = np.where(
        comp == 0, 0.1 * X[:, 0] * X[:, 1], -0.05 * X[:, 0] ** 2
    )
    z[prob.mp.n_u :] = rng.normal(size=prob.mp.n_p)  # pressures do not enter W
    e = element_energy_density(prob.mp, z)
    area = np.sum(prob.mp.quadrature_fields(z)["dx"], axis=1)
    np.testing.assert_allclose(np.sum(e * area), prob.mp.stored_energy(z), rtol=1e-12)


def test_picture_moves_the_vertices_and_mirrors():
    prob = _problem()
    w = np.zeros(prob.size)
    pic0 = state_picture(prob, w)
    n = pic0["x"].shape[0] // 2
    np.testing.assert_allclose(pic0["x"][n:, 0], -pic0["x"][:n, 0])
    np.testing.assert_allclose(pic0["energy_density"], 0.0, atol=1e-14)
    w[: prob.n_free] = np.linspace(-1e-3, 1e-3, prob.n_free)
    pic = state_picture(prob, w, mirror=False)
    u = prob.full_z(w)[: prob.mp.n_u].reshape(-1, 2)
    np.testing.assert_allclose(pic["x"] - pic0["x"][:n], u, rtol=0, atol=1e-15)
    assert np.abs(u).max() > 0 and pic["tri"].max() < n
