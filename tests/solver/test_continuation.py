"""Rough continuation on small problems with exact answers.

* scalar S-curve f = z^3 - z + lam: folds at z = +-1/sqrt(3), lam = +-2/(3 sqrt 3);
* a coupled two-dof potential V = x^4/4 - x^2/2 + k/2 (y - a x)^2 + lam (x + y):
  equilibria x^3 - x + (1 + a) lam = 0, folds at lam = +-2/(3 sqrt 3)/(1 + a);
* contact corners: state (x, pi), constraint 1 - x >= 0 with multiplier pi, free piece
  x = lam, contact piece x = 1, lam = 1 + c pi. For c < 0 the curve turns back at the
  corner (sharper than 90 degrees) and the plain active set cycles; for c > 0 it does
  not;
* a problem that cannot be solved beyond lam = 1/2 (StepFailure): retried, reported.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from exact_problems import LAM_FOLD, SCurve, TwoDof
from exact_problems import upper_root as _upper_root

from solver.continuation import (
    ArclengthSettings,
    FixedParameter,
    natural_parameter,
    pseudo_arclength,
    tangent,
)
from solver.continuation.folds import locate_fold
from solver.errors import SolverInputError
from solver.newton import newton
from solver.protocol import ContinuationProblem, StepFailure


class Corner:
    """State (x, pi); constraint gap 1 - x >= 0, multiplier pi >= 0.

    Row 0: x - lam + c pi = 0; row 1: 1 - x = 0 if active, pi = 0 if not. Free
    piece x = lam (pi = 0); contact piece x = 1, lam = 1 + c pi.
    """

    def __init__(self, c):
        self.c = c  # contact piece: lam = 1 + c * pi

    def residual(self, z, lam, active):
        x, p = z
        r1 = (1.0 - x) if active[0] else p
        return np.array([x - lam + self.c * p, r1])

    def jac(self, active):
        return np.array([[1.0, self.c], [-1.0, 0.0] if active[0] else [0.0, 1.0]])

    def jacobian_solve(self, z, lam, active, rhs):
        return np.linalg.solve(self.jac(active), rhs)

    def dres_dparam(self, z, lam, active):
        return np.array([-1.0, 0.0])

    def inner(self, a, b):
        return float(np.dot(a, b))

    def constraint_values(self, z, lam):
        return np.array([1.0 - z[0]]), np.array([z[1]])


class FoldThenCorner:
    """State (x, pi); row 0: F(x) - lam + pi = 0 with F(x) = 3x - x^3 (a fold at
    x = 1, lam = 2); gap X_C - x >= 0 with X_C = 1.1, just past the fold: the free
    piece lam = F(x) rises to the fold and falls to the corner at lam = F(X_C), where
    the contact piece x = X_C, lam = F(X_C) + pi rises again (a reversing corner)."""

    X_C = 1.1

    def residual(self, z, lam, active):
        x, p = z
        r1 = (self.X_C - x) if active[0] else p
        return np.array([3.0 * x - x**3 - lam + p, r1])

    def jacobian_solve(self, z, lam, active, rhs):
        J = np.array([[3.0 - 3.0 * z[0] ** 2, 1.0],
                      [-1.0, 0.0] if active[0] else [0.0, 1.0]])  # fmt: skip
        return np.linalg.solve(J, rhs)

    def dres_dparam(self, z, lam, active):
        return np.array([-1.0, 0.0])

    def inner(self, a, b):
        return float(np.dot(a, b))

    def constraint_values(self, z, lam):
        return np.array([self.X_C - z[0]]), np.array([z[1]])


class Breaks:
    """f = z - lam, but the problem cannot be evaluated beyond lam = 1/2."""

    def residual(self, z, lam, active):
        return z - lam

    def jacobian_solve(self, z, lam, active, rhs):
        if lam > 0.5:
            raise StepFailure(f"material model undefined at lam={lam}")
        return rhs

    def dres_dparam(self, z, lam, active):
        return -np.ones(1)

    def inner(self, a, b):
        return float(np.dot(a, b))


def test_protocol_is_satisfied_by_the_toys():
    for prob in (SCurve(), TwoDof(), Corner(1.0), Breaks()):
        assert isinstance(prob, ContinuationProblem)


@pytest.mark.parametrize(
    "prob,z",
    [(SCurve(), np.array([0.3])), (TwoDof(), np.array([0.4, -0.7]))],
    ids=["s-curve", "two-dof"],
)
def test_toy_jacobians_match_finite_differences(prob, z):
    lam, eps = 0.1, 1e-6
    n = z.size
    jac_fd = np.column_stack(
        [
            (
                prob.residual(z + eps * e, lam, None)
                - prob.residual(z - eps * e, lam, None)
            )
            / (2 * eps)
            for e in np.eye(n)
        ]
    )
    inv = prob.jacobian_solve(z, lam, None, np.eye(n))
    np.testing.assert_allclose(jac_fd @ inv, np.eye(n), atol=1e-8)
    dl = (prob.residual(z, lam + eps, None) - prob.residual(z, lam - eps, None)) / (
        2 * eps
    )
    np.testing.assert_allclose(dl, prob.dres_dparam(z, lam, None), atol=1e-8)


def test_natural_parameter_fails_at_the_s_curve_fold():
    lams = np.linspace(-1.0, 1.0, 81)
    res = natural_parameter(SCurve(), np.array([_upper_root(-1.0)]), lams, max_jump=0.5)
    assert res.status == "failed"
    assert "jumped" in res.message or "Newton failed" in res.message
    lam_fail = lams[len(res.points)]
    # it fails on the first parameter value past the fold, and never reaches the
    # unstable middle branch (3 z^2 - 1 < 0)
    assert LAM_FOLD < lam_fail <= LAM_FOLD + (lams[1] - lams[0])
    z = np.array([p.z[0] for p in res.points])
    assert np.all(3 * z**2 - 1 > 0)


def test_arclength_passes_both_folds_of_the_s_curve():
    res = pseudo_arclength(
        SCurve(),
        np.array([_upper_root(-1.0)]),
        -1.0,
        ArclengthSettings(
            ds=0.05, ds_max=0.1, lam_min=-1.0 - 1e-9, lam_max=1.0, tol=1e-12
        ),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    folds = res.folds
    assert len(folds) == 2
    np.testing.assert_allclose([f.lam for f in folds], [LAM_FOLD, -LAM_FOLD], atol=1e-9)
    zf = [res.points[f.point_index].z[0] for f in folds]
    np.testing.assert_allclose(zf, [1 / math.sqrt(3), -1 / math.sqrt(3)], atol=1e-4)
    z = np.array([p.z[0] for p in res.points])
    assert np.any(3 * z**2 - 1 < -0.5), "the unstable middle branch was traced"
    np.testing.assert_allclose(res.points[-1].lam, 1.0, atol=1e-12)
    np.testing.assert_allclose(
        res.points[-1].z[0], -_upper_root(-1.0), atol=1e-9
    )  # lower branch: by symmetry z(-lam) = -z(lam)
    for p in res.points:
        np.testing.assert_allclose(p.z**3 - p.z + p.lam, 0.0, atol=1e-10)


def test_arclength_locates_the_folds_of_a_coupled_two_dof_problem():
    prob = TwoDof(k=2.0, a=0.5)
    lam_fold = LAM_FOLD / (1 + prob.a)
    x0 = _upper_root(-1.0 * (1 + prob.a))  # x^3 - x + (1 + a) lam = 0 at lam = -1
    z0 = np.array([x0, prob.a * x0 + 1.0 / prob.k])  # y - a x = -lam/k
    res = pseudo_arclength(
        prob,
        z0,
        -1.0,
        ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0, tol=1e-12),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    np.testing.assert_allclose(
        [f.lam for f in res.folds], [lam_fold, -lam_fold], atol=1e-9
    )
    # the Hessian's index along the branch: 0, then 1 between the folds, then 0
    idx = [int(np.sum(np.linalg.eigvalsh(prob.jac(p.z)) < 0)) for p in res.points]
    fold_i = [f.point_index for f in res.folds]
    assert set(idx[: fold_i[0]]) == {0}
    assert set(idx[fold_i[0] + 1 : fold_i[1]]) == {1}
    assert set(idx[fold_i[1] + 1 :]) == {0}


def test_resuming_from_a_stored_point_continues_the_branch():
    prob = SCurve()
    res = pseudo_arclength(
        prob,
        np.array([_upper_root(-1.0)]),
        -1.0,
        ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0, max_steps=12),
        direction=+1.0,
    )
    assert res.status == "stopped"
    p = res.points[-1]
    res2 = pseudo_arclength(
        prob,
        p.z,
        p.lam,
        ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0),
        direction=(p.tz, p.tlam),
    )
    assert res2.status == "complete"
    assert len(res2.folds) == 2


@pytest.mark.parametrize(
    "corners, nudge",
    [("estimate", False), ("estimate", True), ("locate", False)],
    ids=["plain-active-set", "nudge", "located-ahead"],
)
def test_reversing_contact_corner_needs_the_nudge_or_its_location(corners, nudge):
    prob = Corner(c=-1.0)  # contact piece lam = 1 - pi: the curve turns back
    res = pseudo_arclength(
        prob,
        np.array([0.0, 0.0]),
        0.0,
        ArclengthSettings(
            ds=0.4,
            ds_min=0.1,
            ds_max=0.4,
            lam_min=-0.5,
            max_steps=40,
            nudge=nudge,
            corners=corners,
        ),
        direction=+1.0,
    )
    if corners == "estimate" and not nudge:
        # the plain active-set corrector cycles at a reversing corner (SI sec. C)
        assert res.status == "failed"
        assert "cycles" in res.message
        assert all(p.active is not None and not p.active[0] for p in res.points)
        return
    assert res.status == "complete", res.message
    assert len(res.corners) == 1
    assert not res.folds
    corner = res.corners[0]
    assert corner.reverses
    np.testing.assert_allclose(corner.lam, 1.0, atol=1e-12)
    after = res.points[corner.point_index]
    assert after.nudged and after.active[0]
    # beyond the corner: x = 1, lam = 1 - pi, pi >= 0, and lam decreases to lam_min
    for p in res.points[corner.point_index :]:
        np.testing.assert_allclose(p.z[0], 1.0, atol=1e-12)
        np.testing.assert_allclose(p.lam, 1.0 - p.z[1], atol=1e-12)
        assert p.z[1] >= 0
    np.testing.assert_allclose(res.points[-1].lam, -0.5, atol=1e-12)


@pytest.mark.parametrize("ds_max", [0.5, 0.3, 0.1, 0.02])
def test_a_fold_just_before_a_corner_is_found_whatever_the_step(ds_max):
    prob = FoldThenCorner()
    res = pseudo_arclength(
        prob,
        np.array([0.5, 0.0]),
        1.375,
        ArclengthSettings(ds=ds_max, ds_max=ds_max, lam_max=2.5),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    kinds = [e.kind for e in res.events]
    assert kinds == ["fold", "corner"], res.events
    fold, corner = res.events
    np.testing.assert_allclose(fold.lam, 2.0, atol=1e-9)
    x_c = FoldThenCorner.X_C
    np.testing.assert_allclose(corner.lam, 3.0 * x_c - x_c**3, atol=1e-12)
    assert corner.reverses  # falling on the free piece, rising on the contact one


def test_non_reversing_corner_passes_without_nudge():
    prob = Corner(c=1.0)  # contact piece lam = 1 + pi: a 60-degree corner
    res = pseudo_arclength(
        prob,
        np.array([0.0, 0.0]),
        0.0,
        ArclengthSettings(ds=0.3, ds_max=0.3, lam_max=2.0, nudge=False),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    assert len(res.corners) == 1
    assert not res.corners[0].reverses
    np.testing.assert_allclose(res.corners[0].lam, 1.0, atol=1e-12)
    end = res.points[-1]
    np.testing.assert_allclose([end.z[0], end.z[1], end.lam], [1.0, 1.0, 2.0])


def test_failing_step_is_retried_smaller_then_reported():
    ds_min = 1e-4
    res = pseudo_arclength(
        Breaks(),
        np.zeros(1),
        0.0,
        ArclengthSettings(
            ds=0.1, ds_min=ds_min, ds_max=0.2, lam_max=1.0, max_steps=2000
        ),
        direction=+1.0,
    )
    assert res.status == "failed"
    assert "ds_min" in res.message and "material model undefined" in res.message
    assert res.n_rejected >= 3
    lam = res.lam()
    assert np.all(lam <= 0.5)
    assert 0.5 - lam[-1] < 2 * ds_min  # got as close as the floor allows
    # the failed attempts right before the report halve down below the floor
    tail = [ds for ds, ok, _ in res.steps[-3:]]
    np.testing.assert_allclose(tail[1] / tail[0], 0.5)
    np.testing.assert_allclose(tail[2] / tail[1], 0.5)
    for p in res.points:  # every kept point is a solution
        np.testing.assert_allclose(p.z[0], p.lam, atol=1e-12)


def test_tangent_is_unit_and_oriented():
    prob = SCurve()
    z = np.array([_upper_root(-1.0)])
    tz, tl = tangent(prob, z, -1.0, None)
    np.testing.assert_allclose(tz**2 + tl**2, 1.0)
    assert tl > 0
    tz2, tl2 = tangent(prob, z, -1.0, None, orient=(-tz, -tl))
    np.testing.assert_allclose([tz2[0], tl2], [-tz[0], -tl])


def test_bad_step_bounds_are_rejected_with_the_values():
    with pytest.raises(SolverInputError, match="ds_min <= ds <= ds_max"):
        pseudo_arclength(
            SCurve(), np.ones(1), 0.0, ArclengthSettings(ds=1.0, ds_max=0.1)
        )


class Comb:
    """n decoupled contacts on a curved path: rows x_i - a_i lam^2 + c pi_i = 0 and
    (active) 1 - x_i = 0 or (inactive) pi_i = 0; gap 1 - x_i >= 0. Contact i closes
    exactly at lam_i = 1/sqrt(a_i) (c > 0: the branch goes on, no reversal)."""

    def __init__(self, a, c=0.5):
        self.a, self.c, self.n = np.asarray(a, float), c, len(a)

    def split(self, z):
        return z[: self.n], z[self.n :]

    def residual(self, z, lam, active):
        x, p = self.split(z)
        r1 = np.where(active, 1.0 - x, p)
        return np.concatenate([x - self.a * lam**2 + self.c * p, r1])

    def jacobian_solve(self, z, lam, active, rhs):
        n = self.n
        J = np.zeros((2 * n, 2 * n))
        i = np.arange(n)
        J[i, i], J[i, n + i] = 1.0, self.c
        J[n + i, i] = np.where(active, -1.0, 0.0)
        J[n + i, n + i] = np.where(active, 0.0, 1.0)
        return np.linalg.solve(J, rhs)

    def dres_dparam(self, z, lam, active):
        return np.concatenate([-2.0 * self.a * lam, np.zeros(self.n)])

    def inner(self, a, b):
        return float(np.dot(a, b))

    def constraint_values(self, z, lam):
        x, p = self.split(z)
        return 1.0 - x, p


COMB_LAM = np.array([0.5, 0.5004, 0.6, 0.60001, 0.8])  # two pairs close together


@pytest.mark.parametrize("ds_max", [0.3, 0.03, 0.003])
def test_located_corners_are_exact_and_one_per_contact_whatever_the_step(ds_max):
    prob = Comb(1.0 / COMB_LAM**2)
    n = COMB_LAM.size
    res = pseudo_arclength(
        prob,
        np.zeros(2 * n),
        0.0,
        ArclengthSettings(
            ds=min(0.1, ds_max), ds_max=ds_max, lam_max=1.0, tol=1e-12, max_steps=5000
        ),
        active0=np.zeros(n, bool),
        direction=1.0,
    )
    assert res.status == "complete", res.message
    lam_c = np.array([e.lam for e in res.corners])
    np.testing.assert_allclose(lam_c, COMB_LAM, rtol=0, atol=1e-9)
    switched = [e.detail.split("]")[0] for e in res.corners]
    assert switched == [f"switch [{i}" for i in range(n)]


def test_estimated_corners_merge_close_contacts_at_long_steps():
    """The former bookkeeping (corners="estimate") takes the step that changes the
    active set as it is: contacts closing within one step are one event, so the
    event list depends on the step sizes (the failure the located corners fix)."""
    prob = Comb(1.0 / COMB_LAM**2)
    n = COMB_LAM.size
    counts = []
    for ds_max in (0.3, 0.003):
        res = pseudo_arclength(
            prob,
            np.zeros(2 * n),
            0.0,
            ArclengthSettings(
                ds=min(0.1, ds_max),
                ds_max=ds_max,
                lam_max=1.0,
                tol=1e-12,
                max_steps=5000,
                corners="estimate",
            ),
            active0=np.zeros(n, bool),
            direction=1.0,
        )
        counts.append(len(res.corners))
    assert counts[0] < n and counts[0] != counts[1], counts


def test_group_tol_switches_simultaneous_contacts_together():
    lam = np.array([0.5, 0.5, 0.7])  # two contacts close at exactly the same lam
    prob = Comb(1.0 / lam**2)
    res = pseudo_arclength(
        prob,
        np.zeros(6),
        0.0,
        ArclengthSettings(ds=0.05, ds_max=0.05, lam_max=1.0, tol=1e-12),
        active0=np.zeros(3, bool),
        direction=1.0,
    )
    assert [e.detail.split("]")[0] for e in res.corners] == [
        "switch [0, 1",
        "switch [2",
    ]
    np.testing.assert_allclose([e.lam for e in res.corners], [0.5, 0.7], atol=1e-9)


def test_corners_option_is_checked():
    with pytest.raises(SolverInputError, match="corners"):
        pseudo_arclength(SCurve(), np.ones(1), 0.0, ArclengthSettings(corners="guess"))


def test_a_run_of_corners_is_capped_and_the_step_then_taken_as_it_is(monkeypatch):
    """A sequence of located corners that does not reach a regular point ends after
    MAX_CORNER_RUN corners: the step is then accepted with an estimated corner."""
    import solver.continuation.arclength as cont

    monkeypatch.setattr(cont, "MAX_CORNER_RUN", 1)  # only the start's own set
    prob = Comb(1.0 / COMB_LAM**2)
    n = COMB_LAM.size
    res = pseudo_arclength(
        prob,
        np.zeros(2 * n),
        0.0,
        ArclengthSettings(ds=0.1, ds_max=0.3, lam_max=1.0, tol=1e-12),
        active0=np.zeros(n, bool),
        direction=1.0,
    )
    assert res.status == "complete", res.message
    assert res.corners and all("estimated" in e.detail for e in res.corners)


class TwoDofCached(TwoDof):
    """TwoDof that keeps its last factorized Jacobian (``solve_recent``: chord
    steps) and counts the factorizations."""

    def __init__(self):
        super().__init__()
        self.J = None
        self.n_fact = 0

    def jacobian_solve(self, z, lam, active, rhs):
        self.J = self.jac(z)
        self.n_fact += 1
        return np.linalg.solve(self.J, rhs)

    def solve_recent(self, z, lam, active, rhs):
        return None if self.J is None else np.linalg.solve(self.J, rhs)


def _on_two_dof(prob, lam):
    """The TwoDof equilibrium on the upper branch at lam (x^3 - x + (1+a) lam = 0)."""
    x = _upper_root(lam * (1 + prob.a))
    return np.array([x, prob.a * x - lam / prob.k])


@pytest.mark.parametrize("stale_at", [None, [0.9, 0.4], [-3.0, 6.0]])
def test_chord_steps_reach_the_same_point_with_fewer_factorizations(stale_at):
    """A chord corrector from a near guess converges to the Newton corrector's point
    (to the tolerance) and factorizes less; a stale Jacobian from far away
    (chord steps that do not contract) is dropped and the point still reached."""
    lam = -0.3
    exact = _on_two_dof(TwoDof(), lam)
    guess = exact + np.array([2e-3, -1e-3])
    plain, chord = TwoDofCached(), TwoDofCached()
    if stale_at is not None:
        chord.J = chord.jac(np.array(stale_at))
    a = newton(plain, guess, FixedParameter(lam, None), tol=1e-12)
    b = newton(chord, guess, FixedParameter(lam, None, chord=True), tol=1e-12)
    assert a.success and b.success, (a.message, b.message)
    np.testing.assert_allclose(b.z, exact, atol=1e-11)
    np.testing.assert_allclose(a.z, exact, atol=1e-11)
    if stale_at is None:
        assert chord.n_fact < plain.n_fact
    else:
        assert chord.n_fact <= plain.n_fact + 1


def _upper_fold_x(res):
    return [res.points[f.point_index].z[0] for f in res.folds]


def test_the_fold_search_polishes_below_the_run_tolerance():
    """With a loose tolerance (1e-5) the located folds are still the folds to 1e-12 in
    lam, with residuals below 1e-12: their correctors go on toward round-off. (Their
    place along the branch, x, is the fold search's stop: |t_lam| at 1e-4 of its
    bracket's ends.)"""
    prob = TwoDof(k=2.0, a=0.5)
    lam_fold = LAM_FOLD / (1 + prob.a)
    z0 = _on_two_dof(prob, -1.0)
    res = pseudo_arclength(
        prob,
        z0,
        -1.0,
        ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0, tol=1e-5),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    np.testing.assert_allclose([f.lam for f in res.folds], [lam_fold, -lam_fold],
                               atol=1e-12)  # fmt: skip
    x_fold = 1.0 / math.sqrt(3.0)
    np.testing.assert_allclose(_upper_fold_x(res), [x_fold, -x_fold], atol=1e-5)
    for f in res.folds:
        assert res.points[f.point_index].residual_norm < 1e-12


class SCurveBreaksNearFold(SCurve):
    """The S-curve whose linear solves fail (StepFailure) for z in (lo, hi): a
    window around the fold z = 1/sqrt(3) that the fold search's later evaluations
    fall into, its first one (at z ~ 0.593 from p at z = 0.75, q at z = 0.4) not."""

    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi

    def jacobian_solve(self, z, lam, active, rhs):
        if self.lo < z[0] < self.hi:
            raise StepFailure(f"no solve at z = {z[0]:.6f}")
        return super().jacobian_solve(z, lam, active, rhs)


def _on_s_curve(prob, x, ref):
    from solver.continuation import ContinuationPoint

    lam = x - x**3
    tz, tl = tangent(prob, np.array([x]), lam, None, ref)
    return ContinuationPoint(np.array([x]), lam, tz, tl, None)


def _fold_search(prob):
    p = _on_s_curve(prob, 0.75, (np.array([-1.0]), 1.0))
    q = _on_s_curve(prob, 0.40, (p.tz, p.tlam))
    s = prob.inner(p.tz, q.z - p.z) + p.tlam * (q.lam - p.lam)
    return p, q, s, locate_fold(prob, p, q, s, 1e-12, 12, 1e-12, 1e-9)


def test_a_fold_search_whose_corrector_fails_inside_the_bracket_reports_no_fold():
    """Regression (issue 24): the search used to return its last corrected point as
    the fold when a later corrector failed, here z = 0.593 with t_lam = 5e-2 (the
    fold is at z = 0.577, t_lam = 0). Now the fold is not located: no point, the
    bracket (s along the step, on either side of t_lam = 0) holds the true fold,
    and the reason names the failure."""
    zf = 1.0 / math.sqrt(3.0)
    p, q, s, f = _fold_search(SCurveBreaksNearFold(zf - 0.004, zf + 0.004))
    assert f.point is None
    assert "corrector failed" in f.reason
    assert f.t_lam > f.tol  # the one point it had is not a fold
    # the true fold's arclength along p's tangent lies in the bracket
    s_fold = p.tz[0] * (zf - p.z[0]) + p.tlam * (LAM_FOLD - p.lam)
    lo, hi = f.bracket_s
    assert lo < s_fold < hi
    # without the window the same search locates it
    p, q, s, g = _fold_search(SCurve())
    assert g.point is not None and abs(g.point.tlam) <= g.tol
    np.testing.assert_allclose(g.point.lam, LAM_FOLD, atol=1e-9)


def test_a_fold_search_starts_again_from_a_tangent_line_where_the_chord_guess_fails(
    monkeypatch,
):  # fmt: skip
    """An evaluation whose corrector fails from the chord guess (here made to start
    far off the branch, beyond the divergence bound) is corrected again from the
    nearest known state's tangent line, and the fold is located at its exact place;
    with both starts failing the search reports no fold, naming the failure."""
    from solver.continuation import folds

    def far(self, s):
        return np.array([50.0]), 0.0

    monkeypatch.setattr(folds._Search, "guess", far)
    p, q, s, f = _fold_search(SCurve())
    assert f.point is not None and abs(f.point.tlam) <= f.tol, f.reason
    np.testing.assert_allclose(f.point.lam, LAM_FOLD, atol=1e-9)
    np.testing.assert_allclose(f.point.z, [1.0 / math.sqrt(3.0)], atol=1e-4)
    monkeypatch.setattr(folds._Search, "tangent_guess", far)
    p, q, s, g = _fold_search(SCurve())
    assert g.point is None and "corrector failed" in g.reason


class SCurveIndexed(SCurve):
    """The S-curve with its stability index (negative eigenvalues of the Jacobian
    3z^2 - 1), or with a constant one (a fold that no eigenvalue crosses)."""

    def __init__(self, constant=None):
        self.constant = constant

    def stability_index(self, z, lam, active):
        if self.constant is not None:
            return self.constant
        return int(3 * z[0] ** 2 - 1 < 0)


@pytest.mark.parametrize("constant", [None, 0], ids=["index-flips", "no-flip"])
def test_a_fold_is_reported_only_where_the_index_changes_by_one(constant):
    res = pseudo_arclength(
        SCurveIndexed(constant),
        np.array([_upper_root(-1.0)]),
        -1.0,
        ArclengthSettings(ds=0.05, ds_max=0.1, lam_max=1.0, tol=1e-12),
        direction=+1.0,
    )
    assert res.status == "complete", res.message
    assert len(res.folds) == 2
    for f in res.folds:
        if constant is None:
            assert f.located and abs(f.t_lam) <= f.t_lam_tol
            assert sorted(f.index_sides) == [0, 1]
            assert res.points[f.point_index].label == "fold"
        else:
            assert not f.located and f.t_lam is None
            assert f.detail.startswith("fold not located")
            assert "stability index 0 -> 0" in f.detail
    if constant is not None:
        assert not any(p.label == "fold" for p in res.points)


def test_a_failed_switch_solve_is_not_retried_from_the_same_point(monkeypatch):
    """corner_on_piece with the caller's ``failed`` set: a switch solve that failed
    from p for constraint i from one guess is recorded, and the same call again
    (a rejected step halved meets the same first corner) returns None without
    solving; another guess or constraint is still solved."""
    from solver.continuation import corners
    from solver.continuation.records import ContinuationPoint
    from solver.continuation.settings import ArclengthSettings

    calls = []

    def failing(problem, p, A, i, z_guess, l_guess, st):
        calls.append((i, l_guess))
        return None

    monkeypatch.setattr(corners, "_solve_switch", failing)
    p = ContinuationPoint(np.zeros(2), 0.0, np.ones(2), 0.0, np.zeros(3, bool),
                          "start", 0.0, 0, 0.0, 0.1)  # fmt: skip
    st, f0 = ArclengthSettings(), np.ones(3)
    failed: set = set()
    guess = (np.ones(2), 0.25)
    for _ in range(2):
        assert corners.corner_on_piece(None, p, 1, guess, f0, 0.1, st,
                                       failed=failed) is None  # fmt: skip
    assert calls == [(1, 0.25)] and failed == {(1, 0.25)}
    corners.corner_on_piece(None, p, 1, (np.ones(2), 0.5), f0, 0.1, st, failed=failed)
    corners.corner_on_piece(None, p, 2, guess, f0, 0.1, st, failed=failed)
    assert calls == [(1, 0.25), (1, 0.5), (2, 0.25)]
    # without the set every call solves
    corners.corner_on_piece(None, p, 1, guess, f0, 0.1, st)
    assert len(calls) == 4


@pytest.mark.parametrize(
    "history,factor",
    [([1.0, 200.0], 0.125), ([1.0, 0.5], math.sqrt(0.1)), ([1e-4, 1e-6], 0.5),
     ([1.0], 0.5), ([], 0.5), ([1.0, math.nan], 0.5), ([0.0, 1.0], 0.5),
     ([1.0, 0.0], 0.5)],
)  # fmt: skip
def test_a_rejected_step_is_cut_by_the_step_controls_rule(history, factor):
    """clip(sqrt(kappa_target / kappa), 1/8, 1/2) with kappa the failed
    corrector's first residual ratio (kappa_target 0.05); 1/2 without one."""
    from solver.continuation.arclength import _rejected_step_factor

    assert _rejected_step_factor(history, 0.05) == pytest.approx(factor, rel=1e-12)
