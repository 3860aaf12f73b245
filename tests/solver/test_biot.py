"""Biot scene: the first zero of the constrained Hessian of the compressed block."""

from __future__ import annotations

import json

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.scenes import biot


def test_exact_stretch_is_the_inverse_tribonacci_constant():
    lam = biot.LAMBDA_BIOT
    np.testing.assert_allclose(lam**3 + lam**2 + lam - 1.0, 0.0, atol=1e-15)
    T = 1.0 / lam
    np.testing.assert_allclose(T**3, T**2 + T + 1.0, rtol=1e-14)
    np.testing.assert_allclose(1.0 - lam, 0.456311, atol=5e-7)


def test_default_pair_converges_to_biot_without_spurious_modes():
    """P2/P1 + kappa = 10: the first zero is the long (m = 1) surface mode and its
    error shrinks at an observed order of about 3 (measured -1.2e-2, -1.4e-3)."""
    res = [biot.solve(nx=nx) for nx in (2, 4)]
    for r in res:
        assert r.status == "converged", r.message
        assert r.mode_number == 1 and not r.spurious, r.message
        assert np.all(r.scan_index[:-1] == 0)
    err = np.abs([r.error for r in res])
    rate = np.log(err[0] / err[1]) / np.log(2.0)
    assert err[1] < 2e-3, f"error {err[1]:.2e} at nx=4"
    assert rate > 2.5, f"observed order {rate:.2f} (errors {err})"


def test_plain_taylor_hood_has_an_early_spurious_zero():
    """Plain P2/P1 goes unstable at 15-30 % strain by a mesh-scale mode, far before
    Biot's 45.6 %: the scene reports it as spurious."""
    r = biot.solve(element="p2p1", nx=4)
    assert r.critical_stretch > 0.7, r.message
    assert r.spurious and r.mode_number > 1, r.message
    assert "spurious" in r.message


def test_summary_and_arrays_are_serialisable():
    r = biot.solve(nx=2)
    s = r.summary()
    json.dumps(s)
    for key in ("critical_stretch", "critical_strain", "unknowns", "wall_time_s"):
        assert key in s
    np.testing.assert_allclose(s["critical_strain"], 1 - s["critical_stretch"])
    a = r.arrays()
    value, units = a["scan"]["stretch"]
    assert value.shape == r.scan_index.shape and units == "1"


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"depth": 0.5}, "depth"),
        ({"nx": 0}, "nx"),
        ({"lam_min": 0.9, "lam_max": 0.8}, "lam_min"),
        ({"element": "q2q1"}, "element"),
    ],
    ids=["depth", "nx", "lam-range", "element"],
)
def test_bad_parameters_are_named(kw, name):
    with pytest.raises(SolverInputError, match=name):
        biot.solve(**kw)
