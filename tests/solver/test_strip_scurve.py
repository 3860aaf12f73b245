"""One whole S-curve of the bent strip on a coarse mesh: what must hold whatever the
numbers (the structure of Fig. 2), and the stability index read from the Newton
factorization's inertia against the independent penalty count.

The mesh is ``--quick``'s (far from converged strains); the checks are
structural: a loading fold where the index goes 0 -> 1, a reversing corner where
self-contact switches on, the plate force equal to -dE/dDelta along the branch, a
positive energy barrier between the fold and the unloading event, and the loading
fold strain above the smooth-branch strain at the unloading Delta.
"""

from __future__ import annotations

import numpy as np
import pytest

from solver.continuation import FixedParameter
from solver.linsolve import available_backends
from solver.newton import newton
from solver.scenes import strip

B = 1e-7  # at B = 1e-6 the sulcus forms without a fold on this mesh (measured)
COARSE = strip.quick_mesh()
SOLVERS = [s for s in ("pardiso", "superlu") if s in available_backends()]


@pytest.fixture(scope="module", params=SOLVERS[:1])
def scurve(request):
    br = strip.follow_strip(B, linear_solver=request.param, **COARSE)
    assert br.status == "complete", br.message
    return br


def _fold_index(br) -> int:
    return next(e["point_index"] for e in br.events if e["kind"] == "fold")


def test_loading_fold_changes_the_index_from_0_to_1(scurve):
    i = _fold_index(scurve)
    idx = scurve.column("index")
    assert np.all(idx[:i] == 0), idx[: i + 1]
    assert idx[i + 1] == 1, idx[i - 2 : i + 4]


def test_the_unloading_event_is_a_reversing_corner_where_self_contact_sets_in(
    scurve,
):
    an = strip.analyse_branch(scurve)
    assert an["unloading"] is not None and an["unloading"]["kind"] == "corner"
    rev = [e for e in scurve.events if e["kind"] == "corner" and e["reverses"]]
    k = rev[0]["point_index"]
    n_self = np.array([p.n_active_self for p in scurve.points])
    assert n_self[k] > n_self[_fold_index(scurve)], (n_self, k)
    # after it the state is stable again: the bottom (self-contacting) branch
    assert scurve.points[k + 1].index == 0


def _second_divided_difference(x, y) -> float:
    (x0, x1, x2), (y0, y1, y2) = x, y
    return 2.0 * ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0)


def test_plate_force_is_minus_dE_dDelta_along_the_branch(scurve):
    """L(Delta_j+1) - L(Delta_j) = -int F dDelta between neighbours with the same
    active set, to the trapezoid rule's error dd^3 |F''| / 12 (F'' from the
    neighbouring points, with a safety factor 4). L is the discrete Lagrangian
    (stored + skin - int p (J - 1) + kappa/2 int (J - 1)^2, whole slab) whose
    Delta-derivative the plate multipliers are (envelope theorem); the branch's
    ``energy`` column is the stored + skin energy, which differs from L by the
    constraint terms (J = 1 holds only weakly on P2/P1): 1e-3 relative in dE on
    this mesh (measured)."""
    prob = strip.StripProblem(strip.strip_mesh(B, **COARSE), B)
    d = scurve.column("delta")
    F = scurve.column("plate_force")
    E = np.array([
        2.0 * (prob.mp.energy(z) + prob.skin.energy(z))
        for z in (prob.full_z(w) for w in scurve.restart.w)
    ])  # fmt: skip
    regular = np.array([p.label == "regular" for p in scurve.points])
    checked = 0
    for j in range(1, len(d) - 2):
        if not regular[j - 1 : j + 3].all():
            continue  # an event (a kink) nearby
        dd = d[j + 1] - d[j]
        dE = E[j + 1] - E[j]
        trapz = -0.5 * (F[j] + F[j + 1]) * dd
        f2 = max(
            abs(_second_divided_difference(d[j - 1 : j + 2], F[j - 1 : j + 2])),
            abs(_second_divided_difference(d[j : j + 3], F[j : j + 3])),
        )
        tol = 4.0 * abs(dd) ** 3 * f2 / 12.0 + 1e-9 * abs(dE) + 1e-13
        assert abs(dE - trapz) <= tol, (j, dE, trapz, tol)
        checked += 1
    assert checked >= 10, checked


def test_the_barrier_between_fold_and_unloading_is_positive(scurve):
    dE = strip.analyse_branch(scurve)["energy_barrier"]["dE"]
    inner = [x for x in dE[1:-1] if x is not None]
    assert inner and all(x > 0 for x in inner), dE


def test_the_barrier_samples_do_not_depend_on_where_newton_starts(scurve, monkeypatch):
    """The samples' Newton from the nearest state's tangent line (the Euler
    start) reaches the equilibria that Newton from the state itself reaches."""
    from solver.scenes.strip import analysis as an

    euler = an.resample_branch(scurve)
    monkeypatch.setattr(an, "EULER_MIN_TLAM", np.inf)  # from the states alone
    plain = an.resample_branch(scurve)
    assert euler["E_mid_method"] == plain["E_mid_method"]
    assert euler["E_mid_method"].count("newton") >= 1
    # the same equilibria to Newton's tolerance: energies to 1e-8 of their size
    # (measured 4e-9), the barrier (their difference, ~1e-3 of them) to 1e-4
    for key in ("E_top", "E_mid"):
        np.testing.assert_allclose(euler[key], plain[key], rtol=1e-8)
    dE_e, dE_p = (np.array(x["dE"][1:-1], float) for x in (euler, plain))
    np.testing.assert_allclose(dE_e, dE_p, rtol=1e-4)


def test_loading_fold_strain_is_above_the_unloading_smooth_strain(scurve):
    an = strip.analyse_branch(scurve)
    assert an["loading_fold"]["strain_X0"] > an["unloading"]["strain_X0_smooth"]


def test_the_index_comes_from_the_factorization_at_every_point(scurve):
    used = scurve.stats["index_from"]
    total = sum(used.values())
    assert used["inertia"] >= 0.99 * total, used


def test_inertia_index_agrees_with_the_penalty_count_on_the_branch_states(scurve):
    """Each state of the run: the index from the KKT factorization's inertia equals
    the penalty count wherever both decide (folds excluded: there an eigenvalue
    vanishes and neither is meaningful), on both sides of the fold."""
    prob = strip.StripProblem(strip.strip_mesh(B, **COARSE), B)
    states = scurve.restart
    n_both, seen = 0, set()
    for k in range(states.n_points):
        if scurve.points[k].label == "fold":
            continue
        w, lam, act = states.w[k], states.delta[k], states.active[k]
        c = newton(prob, w, FixedParameter(lam, act), tol=1e-10, max_iter=5)
        assert c.success, c.message
        inertia = prob.stability_index(c.z, c.lam, c.active)
        assert prob.last_stability.decided and prob.last_stability.method != "penalty"
        pen = prob.stability_index_penalty(c.z, c.lam, c.active)
        if pen >= 0:
            assert inertia == pen, (k, inertia, pen)
            n_both += 1
            seen.add(inertia)
    assert n_both >= 10 and seen >= {0, 1}, (n_both, seen)


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_backend_solves_the_jacobian_system(solver):
    """The symmetric KKT solve equals a direct solve of the nonsymmetric
    continuation Jacobian (relative residual), for a random active set."""
    import scipy.sparse.linalg as spla

    prob = strip.StripProblem(strip.strip_mesh(1e-4, h_min_factor=0.5), 1e-4,
                              linear_solver=solver)  # fmt: skip
    w, d0, act, _ = strip.bend_into_horseshoe(prob)
    rng = np.random.default_rng(1)
    act = act | (rng.uniform(size=act.size) < 0.2)
    rhs = rng.standard_normal((prob.size, 2))
    x = prob.jacobian_solve(w, d0, act, rhs)
    J = prob.jacobian(w, d0, act)
    res = np.abs(J @ x - rhs).max() / np.abs(rhs).max()
    assert res < 1e-9, res
    ref = spla.splu(J).solve(rhs)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-7 * np.abs(ref).max())


def test_index_bounds_bracket_the_weakly_active_rows(scurve):
    """The index with weakly active rows released bounds it from above; exactly at
    a located corner the switching row is weakly active (its multiplier starts at
    0), so the bounds are reported there."""
    lo = scurve.column("index")
    hi = scurve.column("index_upper")
    weak = scurve.column("n_weak")
    ok = (lo >= 0) & (hi >= 0)
    assert np.all(hi[ok] >= lo[ok]), np.c_[lo, hi][ok]
    assert np.all(hi[weak == 0] == lo[weak == 0])
    assert np.any(weak > 0), "no weakly active row at any corner"


def test_plate_force_slope_from_the_tangent_matches_the_branch(scurve):
    """dF/dDelta from the exact tangent against the central difference of F over
    neighbouring regular points (second order in the spacing)."""
    d = scurve.column("delta")
    F = scurve.column("plate_force")
    S = scurve.column("plate_force_slope")
    regular = np.array([p.label == "regular" for p in scurve.points])
    folds = np.array([e["Delta"] for e in scurve.events if e["kind"] == "fold"])
    n = 0
    for j in range(1, len(d) - 1):
        if not regular[j - 1 : j + 2].all():
            continue
        h1, h2 = d[j] - d[j - 1], d[j + 1] - d[j]
        # F(Delta) has a square-root singularity at a fold (dF/dDelta ~
        # |Delta - Delta_f|^(-1/2)): the difference quotient is only accurate where
        # the spacing is small against the distance to it
        if folds.size and np.abs(d[j - 1 : j + 2, None] - folds).min() < abs(h1) + abs(
            h2
        ):
            continue
        # three-point derivative on an uneven grid (exact for quadratics)
        fd = (F[j + 1] * h1**2 - F[j - 1] * h2**2 + F[j] * (h2**2 - h1**2)) / (
            h1 * h2 * (h1 + h2)
        )
        # measured: agreement to 2e-4 where the steps are short, 2e-2 at the
        # first (long) steps
        np.testing.assert_allclose(S[j], fd, rtol=0.05)
        n += 1
    assert n >= 10
