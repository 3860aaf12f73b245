"""The corrector class, the fixed-parameter Newton (one solver, one result type) and
the checked settings of a continuation run, on problems with exact answers.

* the S-curve f = z^3 - z + lam (folds at z = +-1/sqrt(3), lam = +-2/(3 sqrt 3)):
  the corrector on a hyperplane across the fold lands on the curve, on the far side;
  at fixed lam near the fold it reaches the root with its residual squaring;
* the two-dof potential V = x^4/4 - x^2/2 + k/2 (y - a x)^2 + lam (x + y) at fixed lam:
  its equilibrium (x^3 - x + (1 + a) lam = 0, y = a x - lam/k) reached by each method
  of :func:`solver.newton.newton` (continuation protocol, KKT, Dirichlet).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from exact_problems import LAM_FOLD, Z_FOLD, SCurve, TwoDof
from exact_problems import upper_root as _upper_root

from solver.continuation import (
    ArclengthSettings,
    Corrector,
    FixedParameter,
    pseudo_arclength,
    tangent,
)
from solver.dirichlet import Dirichlet
from solver.errors import SolverInputError
from solver.newton import KKT, NewtonResult, newton

# ---------------------------------------------------------------- the corrector


def test_the_corrector_crosses_the_fold_onto_the_curve():
    """From a point of the upper branch before its fold, toward smaller z (lam rising
    to LAM_FOLD, then falling), a predictor that passes the fold: the corrected
    point is on the curve and on the hyperplane, past the fold."""
    prob = SCurve()
    z0 = 0.62  # on the upper branch, just above the fold at Z_FOLD = 0.577
    lam0 = z0 - z0**3
    tz, tl = tangent(prob, np.array([z0]), lam0, None, (np.array([-1.0]), 0.0))
    ds = 0.1  # the predictor passes the fold (z0 - Z_FOLD = 0.043)
    c = Corrector(tol=1e-12).solve(
        prob, np.array([z0]) + ds * tz, lam0 + ds * tl, None,
        anchor=(np.array([z0]), lam0), normal=(tz, tl), sigma=ds,
    )  # fmt: skip
    assert isinstance(c, NewtonResult)
    assert c.success and c.status == "converged", c.message
    z = float(c.z[0])
    # on the curve, on the hyperplane, and beyond the fold (z < Z_FOLD)
    assert abs(z**3 - z + c.lam) <= 1e-12
    assert abs(tz[0] * (z - z0) + tl * (c.lam - lam0) - ds) <= 1e-12
    assert z < Z_FOLD < z0
    # the contraction estimate of the step control: second step / first, < 1
    assert 0.0 < c.contraction < 1.0


def test_the_corrector_at_fixed_lam_near_the_fold_converges_quadratically():
    """Hyperplane normal (0, 1): Newton in z on z^3 - z + lam1 = 0 with the root z1
    = Z_FOLD + 0.05 (Df = 3 z1^2 - 1 = 0.18), from z1 + 0.1. The residual squares:
    r_{k+1} <= C r_k^2 with C = max|f''| / (2 min|f'|^2) on [z1, z1 + 0.1]."""
    prob = SCurve()
    z1 = Z_FOLD + 0.05
    lam1 = z1 - z1**3
    c = Corrector(tol=1e-14, max_iter=20).solve(
        prob, np.array([z1 + 0.1]), lam1, None, anchor=(np.array([z1 + 0.1]), lam1),
        normal=(np.zeros(1), 1.0), sigma=0.0,
    )  # fmt: skip
    assert c.success, c.message
    assert abs(c.z[0] - z1) <= 1e-13 and c.lam == lam1
    h = np.array(c.residual_history)
    C = 6 * (z1 + 0.1) / (2 * (3 * z1**2 - 1) ** 2)
    big = h[h > 1e-12]
    assert big.size >= 3, h
    assert np.all(big[1:] <= C * big[:-1] ** 2), (h, C)


def test_a_corrector_that_runs_out_of_iterations_fails_with_its_reason():
    prob = SCurve()
    c = Corrector(tol=1e-14, max_iter=2).solve(
        prob, np.array([3.0]), 0.0, None, anchor=(np.array([3.0]), 0.0),
        normal=(np.zeros(1), 1.0), sigma=0.0,
    )  # fmt: skip
    assert not c.success and c.status == "failed"
    assert c.message.startswith("no convergence in 2 iterations")
    assert math.isnan(c.contraction)
    assert len(c.residual_history) == 3  # before each of the 2 steps and after


def test_a_corrector_is_a_frozen_value():
    c = Corrector(tol=1e-9)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.tol = 1e-3  # type: ignore[misc]


# ---------------------------------------------------------------- one Newton


@pytest.mark.parametrize("lam", [-0.3, 0.1])
def test_every_newton_method_reaches_the_exact_equilibrium(lam):
    """One solver, one result type: the two-dof equilibrium at fixed lam by the
    continuation protocol (FixedParameter), by the KKT method (no constraints) and
    by the Dirichlet method (nothing prescribed), each to its tolerance."""
    prob = TwoDof(lam_fixed=lam)
    x = _upper_root(lam * (1 + prob.a))
    exact = np.array([x, prob.a * x - lam / prob.k])
    z0 = exact + np.array([0.08, -0.05])
    results = {
        "fixed-parameter": newton(prob, z0, FixedParameter(lam), tol=1e-12),
        "kkt": newton(prob, z0, KKT(), tol=1e-12),
        "dirichlet": newton(prob, z0, Dirichlet(np.array([], dtype=int)), tol=1e-12),
    }
    for name, r in results.items():
        assert isinstance(r, NewtonResult), name
        assert r.success, (name, r.message)
        np.testing.assert_allclose(r.z, exact, atol=1e-11, err_msg=name)
        assert r.iterations == len(r.residual_history) - 1, name
    assert results["fixed-parameter"].lam == lam


def test_the_default_iteration_cap_is_the_methods_own():
    """max_iter None: each method's default_max_iter (12, 50, 30) is the cap a far
    start runs into."""
    prob = SCurve()
    far = newton(prob, np.array([50.0]), FixedParameter(0.0), tol=1e-15)
    assert not far.success and f"in {FixedParameter.default_max_iter} it" in far.message


@pytest.mark.parametrize("tol,max_iter", [(0.0, 5), (-1e-9, 5), (1e-10, 0)])
def test_newton_rejects_a_tolerance_or_cap_it_cannot_use(tol, max_iter):
    with pytest.raises(SolverInputError, match="newton: need"):
        newton(SCurve(), np.array([1.0]), FixedParameter(0.0), tol=tol,
               max_iter=max_iter)  # fmt: skip


# ---------------------------------------------------------------- the settings


@pytest.mark.parametrize(
    "field,value",
    [
        ("ds", 0.0), ("ds", -1e-3), ("ds", math.nan), ("ds_max", math.inf),
        ("ds_min", 1.0), ("corners", "guess"), ("lam_min", math.nan),
        ("tol", 0.0), ("kappa_target", -0.1), ("nudge_fraction", 0.0),
        ("divergence_factor", math.inf), ("ctol", -1e-12), ("fold_tol", math.nan),
        ("group_tol", -1.0), ("max_iter", 0), ("max_iter", 2.5), ("max_steps", -1),
        ("cycle_repeats", True),
    ],
)  # fmt: skip
def test_settings_reject_a_bad_value_naming_it(field, value):
    with pytest.raises(SolverInputError) as err:
        ArclengthSettings(**{field: value})
    assert field in str(err.value), err.value


def test_settings_are_frozen_and_give_the_runs_corrector():
    st = ArclengthSettings(tol=1e-9, max_iter=7, ctol=1e-11, ds=0.05)
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.ds = 0.1  # type: ignore[misc]
    c = st.corrector(chord=True)
    assert (c.tol, c.max_iter, c.ctol, c.chord) == (1e-9, 7, 1e-11, True)
    # a changed copy is checked again
    with pytest.raises(SolverInputError, match="ds_min <= ds <= ds_max"):
        dataclasses.replace(st, ds=1.0)


def test_the_driver_takes_only_a_settings_object():
    with pytest.raises(SolverInputError, match="ArclengthSettings"):
        pseudo_arclength(SCurve(), np.ones(1), 0.0, {"ds": 0.1})  # type: ignore[arg-type]


def test_the_settings_drive_the_run_to_both_folds():
    """With its settings the run follows the S-curve through both folds to lam_max,
    the folds at their exact lam."""
    st = ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0, tol=1e-12)
    res = pseudo_arclength(SCurve(), np.array([_upper_root(-1.0)]), -1.0, st,
                           direction=+1.0)  # fmt: skip
    assert res.status == "complete", res.message
    np.testing.assert_allclose(sorted(f.lam for f in res.folds),
                               [-LAM_FOLD, LAM_FOLD], atol=1e-9)  # fmt: skip


# ------------------------------------------- chord steps: mixing, reuse, divergence


class StaleDiagonal:
    """f(z, lam) = a z + c z^3 - lam e (decoupled, exact roots per coordinate) with
    a stale Jacobian for the chord steps (``solve_recent``: diag(m), set by the
    test) and counts of the factorizations and of the solved columns."""

    def __init__(self, a, c, m):
        self.a, self.c, self.m = (np.asarray(v, float) for v in (a, c, m))
        self.n_fact = 0
        self.cols: list[int] = []
        self.flam_calls = 0

    def residual(self, z, lam, active):
        return self.a * z + self.c * z**3 - lam

    def jacobian_solve(self, z, lam, active, rhs):
        self.n_fact += 1
        return rhs / (self.a + 3 * self.c * z**2)[:, None]

    def solve_recent(self, z, lam, active, rhs):
        self.cols.append(rhs.shape[1])
        return rhs / self.m[:, None]

    def dres_dparam(self, z, lam, active):
        self.flam_calls += 1
        return -np.ones_like(self.a)

    def inner(self, u, v):
        return float(np.dot(u, v))

    def root(self, lam):
        """Each coordinate's real root of c z^3 + a z - lam = 0 (a, c > 0)."""
        out = []
        for a, c in zip(self.a, self.c, strict=True):
            r = np.roots([c, 0.0, a, -lam])
            out.append(float(r[np.abs(r.imag) < 1e-9].real[0]))
        return np.array(out)


def _fixed_lam(prob, z0, lam, **kw):
    """The corrector at fixed lam (hyperplane normal (0, 1), sigma 0)."""
    c = Corrector(tol=1e-12, nudge=False, chord=True, stall_factor=None, **kw)
    return c.solve(prob, z0, lam, None, anchor=(z0, lam),
                   normal=(np.zeros_like(z0), 1.0), sigma=0.0)  # fmt: skip


def _two_slow_modes():
    """Linear in six coordinates (c = 0): the chord iteration's matrix is diagonal
    with rates 1 - a/m: 0 in four coordinates, 0.5 and -0.4 in two (the slow
    modes that a Jacobian factorized elsewhere leaves)."""
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    m = a.copy()
    m[1] = a[1] / 0.5  # rate 1 - 0.5 = 0.5
    m[4] = a[4] / 1.4  # rate -0.4
    return a, np.zeros(6), m


def test_anderson_mixing_removes_the_chord_steps_slow_modes():
    """Two slow modes (rates 0.5 and -0.4): plain chord steps contract by 0.5, so
    the corrector factorizes; depth-2 mixing removes both modes (on a linear map
    Anderson type II is a Krylov method: exact after the modes' number of steps)
    and reaches the root with no factorization, in a few steps."""
    a, c, m = _two_slow_modes()
    lam = 0.7
    z0 = np.full(6, 0.3)
    plain = StaleDiagonal(a, c, m)
    r0 = _fixed_lam(plain, z0, lam)
    mixed = StaleDiagonal(a, c, m)
    r2 = _fixed_lam(mixed, z0, lam, anderson=2)
    exact = lam / a
    for r in (r0, r2):
        assert r.success, r.message
        np.testing.assert_allclose(r.z, exact, atol=1e-12)
    assert plain.n_fact >= 1
    assert mixed.n_fact == 0
    assert r2.iterations <= 5
    # with depth 1 only one slow mode at a time is removed: more steps, or a
    # factorization
    one = StaleDiagonal(a, c, m)
    r1 = _fixed_lam(one, z0, lam, anderson=1)
    assert r1.success
    assert (one.n_fact, r1.iterations) > (mixed.n_fact, r2.iterations)


@pytest.mark.parametrize("rate", [0.3, -0.5, 0.9, 0.6])
def test_a_mixed_step_is_the_secant_extrapolation_unless_it_stretches_far(rate):
    """One slow mode of rate rho (d1 = rho d0): depth-1 mixing is the secant
    step d1 / (1 - rho), taken when it is at most ANDERSON_MAX_STRETCH times d1
    (rho = 0.3, -0.5: it lands on the fixed point), else the raw chord step d1
    (rho = 0.9: ten times d1; rho = 0.6: 2.5 times)."""
    from solver.continuation.corrector import ANDERSON_MAX_STRETCH, _Iteration

    prob = StaleDiagonal(np.ones(1), np.zeros(1), np.ones(1))
    z0, d0 = np.array([1.0]), np.array([-0.4])
    run = _Iteration(Corrector(anderson=1, chord=True, nudge=False), prob, z0, 0.0,
                     None, (z0, 0.0), (np.zeros(1), 1.0), 0.0, None, None,
                     None)  # fmt: skip
    assert run.mixed(z0, 0.0, d0, 0.0)[0] is d0  # nothing to mix with yet
    d1 = rate * d0
    step, _ = run.mixed(z0 + d0, 0.0, d1, 0.0)
    stretch = 1.0 / (1.0 - rate)
    if abs(stretch) <= ANDERSON_MAX_STRETCH:
        np.testing.assert_allclose(step, d1 * stretch, rtol=1e-12)
        np.testing.assert_allclose(z0 + d0 + step, z0 + d0 / (1.0 - rate))
    else:
        np.testing.assert_array_equal(step, d1)


def test_anderson_mixing_on_a_nonlinear_problem_reaches_the_same_root():
    """Cubic springs with a Jacobian factorized at another state: the mixed chord
    steps reach the exact roots (to the tolerance) with fewer factorizations than
    plain chord steps."""
    a = np.array([1.0, 1.5, 2.0, 4.0])
    c = np.array([0.5, 2.0, 0.1, 1.0])
    z_old = np.array([0.2, 0.1, 0.3, 0.0])  # where the stale Jacobian was made
    m = a + 3 * c * z_old**2
    lam = 0.9
    exact = StaleDiagonal(a, c, m).root(lam)
    z0 = exact + np.array([3e-2, -2e-2, 1e-2, 2e-2])
    plain, mixed = StaleDiagonal(a, c, m), StaleDiagonal(a, c, m)
    r0 = _fixed_lam(plain, z0, lam)
    r2 = _fixed_lam(mixed, z0, lam, anderson=2)
    for r in (r0, r2):
        assert r.success, r.message
        np.testing.assert_allclose(r.z, exact, atol=1e-11)
    assert mixed.n_fact < plain.n_fact


def test_chord_steps_reuse_the_parameter_solve_while_it_is_the_same():
    """df/dlam of one active set is one array: after the first chord step only
    Df a = -f is solved (one column), and the result is the exact root."""
    a, c, m = _two_slow_modes()
    prob = StaleDiagonal(a, c, m)
    r = _fixed_lam(prob, np.full(6, 0.3), 0.7, anderson=2)
    assert r.success
    assert prob.cols[0] == 2 and prob.cols[1:] and set(prob.cols[1:]) == {1}
    np.testing.assert_allclose(r.z, 0.7 / a, atol=1e-12)


class ChangingRate(StaleDiagonal):
    """df/dlam that changes with the state (lam z): no reuse possible."""

    def residual(self, z, lam, active):
        return self.a * z - lam * (1.0 + 0.1 * z)

    def jacobian_solve(self, z, lam, active, rhs):
        self.n_fact += 1
        return rhs / (self.a - 0.1 * lam)[:, None]

    def dres_dparam(self, z, lam, active):
        return -(1.0 + 0.1 * z)


def test_a_parameter_rate_that_changes_is_solved_at_every_chord_step():
    a, c, m = _two_slow_modes()
    prob = ChangingRate(a, c, m)
    lam = 0.7
    r = _fixed_lam(prob, np.full(6, 0.3), lam, anderson=2)
    assert r.success, r.message
    assert prob.cols and set(prob.cols) == {2}
    np.testing.assert_allclose(r.z, lam / (a - 0.1 * lam), atol=1e-12)


class Exponential:
    """f(z) = exp(z) - 1 - lam: Newton from z = -5 jumps to z ~ 142 (residual
    ~1e61), then creeps back by about 1 per step."""

    def __init__(self):
        self.n_fact = 0

    def residual(self, z, lam, active):
        return np.exp(z) - 1.0 - lam

    def jacobian_solve(self, z, lam, active, rhs):
        self.n_fact += 1
        return rhs / np.exp(z)[:, None]

    def dres_dparam(self, z, lam, active):
        return -np.ones(1)

    def inner(self, u, v):
        return float(np.dot(u, v))


def test_a_newton_step_that_raises_the_residual_tenfold_fails_at_once():
    prob = Exponential()
    z0 = np.array([-5.0])
    kw = dict(anchor=(z0, 0.0), normal=(np.zeros(1), 1.0), sigma=0.0)
    fast = Corrector(tol=1e-12, nudge=False, max_residual_growth=10.0).solve(
        prob, z0, 0.0, None, **kw)  # fmt: skip
    assert not fast.success
    assert "diverging at iteration 1" in fast.message
    assert prob.n_fact == 1
    slow = Exponential()
    r = Corrector(tol=1e-12, nudge=False).solve(slow, z0, 0.0, None, **kw)
    assert not r.success and slow.n_fact > 1  # the same start, without the test
    # a start inside the basin converges with the test on
    ok = Corrector(tol=1e-12, nudge=False, max_residual_growth=10.0).solve(
        Exponential(), np.array([0.4]), 0.0, None,
        anchor=(np.array([0.4]), 0.0), normal=(np.zeros(1), 1.0), sigma=0.0,
    )  # fmt: skip
    assert ok.success and abs(ok.z[0]) < 1e-12


class NoRoot:
    """f(z) = z^2 + c: no root, the residual's floor c at z = 0; Newton from
    near 0 first lowers the residual, then jumps (z -> z/2 - c/(2z))."""

    def __init__(self, c=1e-8):
        self.c, self.n_fact = c, 0

    def residual(self, z, lam, active):
        return z * z + self.c

    def jacobian_solve(self, z, lam, active, rhs):
        self.n_fact += 1
        return rhs / (2.0 * z)[:, None]

    def dres_dparam(self, z, lam, active):
        return np.zeros(1)

    def inner(self, u, v):
        return float(np.dot(u, v))


def test_a_newton_step_that_raises_a_small_residual_fails_at_once():
    """basin_growth: within BASIN_TOL_FACTOR tol a Newton step that raises the
    residual ends the corrector (no solution near: z^2 + c has no root), where
    without the test it runs on until max_iter; a converging start is
    unaffected."""
    from solver.continuation.corrector import BASIN_TOL_FACTOR

    z0 = np.array([2e-4])
    kw = dict(anchor=(z0, 0.0), normal=(np.zeros(1), 1.0), sigma=0.0)
    tol = 1e-12
    assert NoRoot().residual(z0, 0.0, None)[0] < BASIN_TOL_FACTOR * tol
    quick = NoRoot()
    r = Corrector(tol=tol, nudge=False, basin_growth=1.0, stall_factor=None).solve(
        quick, z0, 0.0, None, **kw)  # fmt: skip
    assert not r.success and "diverging" in r.message
    assert r.residual_history[-1] > r.residual_history[-2]
    slow = NoRoot()
    s = Corrector(tol=tol, nudge=False, stall_factor=None).solve(
        slow, z0, 0.0, None, **kw)  # fmt: skip
    assert not s.success and "no convergence" in s.message
    assert quick.n_fact < slow.n_fact
    ok = Corrector(tol=tol, nudge=False, basin_growth=1.0).solve(
        Exponential(), np.array([1e-3]), 0.0, None,
        anchor=(np.array([1e-3]), 0.0), normal=(np.zeros(1), 1.0), sigma=0.0,
    )  # fmt: skip
    assert ok.success and abs(ok.z[0]) < 1e-12


def test_the_settings_carry_the_mixing_and_the_divergence_test():
    st = ArclengthSettings(anderson=3, max_residual_growth=5.0)
    c = st.corrector(chord=True)
    assert (c.anderson, c.max_residual_growth) == (3, 5.0)
    assert st.corrector(anderson=0).anderson == 0  # the step's own option wins
    off = ArclengthSettings(max_residual_growth=None).corrector()
    assert off.max_residual_growth is None
    d = ArclengthSettings()
    assert (d.anderson, d.max_residual_growth) == (2, 10.0)
    assert d.corrector().basin_growth == 1.0
    assert ArclengthSettings(basin_growth=None).corrector().basin_growth is None


@pytest.mark.parametrize(
    "field,value",
    [("anderson", -1), ("anderson", 1.5), ("anderson", True),
     ("max_residual_growth", 1.0), ("max_residual_growth", 0.5),
     ("max_residual_growth", math.inf), ("max_residual_growth", math.nan),
     ("basin_growth", 0.5), ("basin_growth", math.inf), ("basin_growth", math.nan)],
)  # fmt: skip
def test_settings_reject_a_bad_mixing_depth_or_divergence_factor(field, value):
    with pytest.raises(SolverInputError) as err:
        ArclengthSettings(**{field: value})
    assert field in str(err.value), err.value
