"""Corner location: where the active set of a piece changes along the branch.

Each constraint has a value phi (gap while inactive, multiplier while active; affine
in (z, lam)) and switches where phi = 0. A corner q solves the piece's equations
f(z, lam; A) = 0 with phi_j = 0 in place of the arclength equation (one extended
Newton solve, active set A frozen) and is accepted only if no other constraint is
violated there (else the earliest violated one is located instead); constraints
whose crossing lies within ``group_tol`` of q switch with j. Both pieces' tangents
are taken at q (the corner point carries the new piece's, oriented so that the
switched constraints become feasible).
"""

from __future__ import annotations

import numpy as np

from solver.protocol import StepFailure

from .records import ContinuationPoint
from .settings import ArclengthSettings
from .tangent import feasible_orientation, state_norm, switch_values, tangent

# a corner's switch solve goes on, after converging, for up to this many more
# iterations toward the round-off floor (Corrector(polish=...)). A corner point is
# the start of the next pieces and of fold searches, which correct it again with its
# weakly active constraints free to switch; with 1 (issue 29's first round) a fold
# search from a corner point of the l_r/20 strip diagram at B = 1e-11 no longer
# stopped on an active-set flip. Since the fold search starts an evaluation again
# from a tangent line where its chord start fails, 0 locates the same folds and gives
# the same events (Delta within 4e-7, fold Delta within 1.2e-10) on the l_r/3, 5,
# 10, 20 and quick meshes at B = 1e-11 and on the full mesh at 1e-9 and 1e-10, with
# one solve and one residual less per corner (measured: 196 solves of 1844)
SWITCH_POLISH = 0

__all__ = [
    "corner_on_piece",
    "corner_point",
    "cross_corner",
    "estimated_corner_lam",
    "first_hit",
    "locate_corner",
]


def estimated_corner_lam(problem, p0: ContinuationPoint, z1, lam1, act1):
    """Estimate lam at an active-set change after p0: follow p0's tangent until the
    first switching constraint reaches its boundary (gap 0 for one turning on,
    multiplier 0 for one turning off). Constraint values are affine in (z, lam), so
    this is exact when the piece before the corner is straight. Returns (lam, the
    event's detail)."""
    g0, m0 = (np.asarray(a, float) for a in problem.constraint_values(p0.z, p0.lam))
    g1, m1 = (
        np.asarray(a, float)
        for a in problem.constraint_values(p0.z + p0.tz, p0.lam + p0.tlam)
    )
    on = np.flatnonzero(act1 & ~p0.active)
    off = np.flatnonzero(p0.active & ~act1)
    s_hit = []
    for i in on:
        if g1[i] < g0[i]:
            s_hit.append(g0[i] / (g0[i] - g1[i]))
    for i in off:
        if m1[i] < m0[i]:
            s_hit.append(m0[i] / (m0[i] - m1[i]))
    if s_hit:
        lam_c = p0.lam + max(min(s_hit), 0.0) * p0.tlam
    else:
        lam_c = 0.5 * (p0.lam + lam1)
    detail = f"+{on.size} on {on.tolist()[:8]}, -{off.size} off {off.tolist()[:8]}"
    return float(lam_c), detail


def _frozen_corner(problem, p, ds, st: ArclengthSettings, only=None, failed=None):
    """The first corner after p found by following p's piece (active set frozen) one
    whole step ds: the candidate is the constraint (among ``only``, default all)
    whose value turns negative first, linearly between p and the corrected point,
    then :func:`corner_on_piece`. Returns (corner, switching indices) or None."""
    A = p.active
    cA = st.corrector(update_active=False, nudge=False, chord=True).solve(
        problem, p.z + ds * p.tz, p.lam + ds * p.tlam, A, anchor=(p.z, p.lam),
        normal=(p.tz, p.tlam), sigma=ds,
    )  # fmt: skip
    if not cA.success:
        return None
    idx = np.arange(A.size) if only is None else np.asarray(only)
    f0 = switch_values(problem, A, p.z, p.lam)
    f1 = switch_values(problem, A, cA.z, cA.lam)[idx]
    frac = np.where(f1 < -st.ctol, _crossing_fraction(f0[idx], f1), np.inf)
    j = int(np.argmin(frac))
    if not np.isfinite(frac[j]):
        return None
    t = float(frac[j])
    guess = (p.z + t * (cA.z - p.z), p.lam + t * (cA.lam - p.lam))
    return corner_on_piece(problem, p, int(idx[j]), guess, f0, ds, st,
                           failed=failed)  # fmt: skip


def _crossing_fraction(f0: np.ndarray, f1: np.ndarray) -> np.ndarray:
    """Where phi, linear between f0 (>= 0, feasible) and f1, reaches 0, as a fraction
    of the way (<= 1 where f1 <= 0; inf where phi does not decrease)."""
    a = np.maximum(f0, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f1 < a, a / (a - f1), np.inf)


def corner_on_piece(
    problem, p, i, guess, f0, ds, st: ArclengthSettings, tries=4, failed=None
):  # fmt: skip
    """The corner on p's piece where constraint i switches (:func:`_solve_switch`
    from ``guess``), accepted when no other constraint has switched before it: every
    phi_k(q) >= -ctol, or its crossing (linear in the way from p to q) within
    ``st.group_tol`` of q — those switch with i. Otherwise the earliest violated
    constraint is located next, up to ``tries`` solves. Returns (q, switching
    indices, i first) or None (not found, or farther than 3 ds from p).

    ``failed``: the set of (i, lam of the guess) whose solve from p has failed
    (the caller's, kept while p is the run's point): such a solve is not tried
    again (a step rejected and halved meets the same first corner from the same
    guess), and a new failure is added."""
    A = p.active
    for _ in range(tries):
        key = (int(i), float(guess[1]))
        if failed is not None and key in failed:
            return None
        q = _solve_switch(problem, p, A, i, *guess, st)
        if q is None:
            if failed is not None:
                failed.add(key)
            return None
        fq = switch_values(problem, A, q.z, q.lam)
        frac = np.where(fq < -st.ctol, _crossing_fraction(f0, fq), np.inf)
        frac[i] = np.inf
        if not np.any(frac < 1.0 - st.group_tol):
            if state_norm(problem, q.z - p.z, q.lam - p.lam) > 3.0 * ds:
                return None
            at_q = np.abs(_crossing_fraction(f0, fq) - 1.0) <= st.group_tol
            at_q[i] = False
            return q, np.concatenate([[i], np.flatnonzero(at_q)])
        i = int(np.argmin(frac))
        t = float(frac[i])
        guess = (p.z + t * (q.z - p.z), p.lam + t * (q.lam - p.lam))
    return None


def corner_point(problem, p, q, flip, ds):
    """The corner point at q with the new piece's active set (``flip`` switched) and
    its tangent, oriented so that the switched constraints become feasible, with
    the old piece's tangent at q (oriented along p's): (point, (t_z, t_lam)) or
    None. (Both pieces are factorized at q: the index on each side is known.)"""
    Bset = p.active.copy()
    Bset[flip] = ~Bset[flip]
    try:
        t_old = tangent(problem, q.z, q.lam, p.active, (p.tz, p.tlam))
        tB = tangent(problem, q.z, q.lam, Bset, t_old)
        tB, _ = feasible_orientation(problem, q.z, q.lam, *tB, Bset, p.active)
    except (StepFailure, np.linalg.LinAlgError):
        return None
    seg = state_norm(problem, q.z - p.z, q.lam - p.lam)
    pt = ContinuationPoint(
        q.z, q.lam, tB[0], tB[1], Bset, "corner", p.s + seg, q.iterations,
        q.residual_history[-1], ds, True,
    )  # fmt: skip
    return pt, t_old


def first_hit(problem, p, only=None):
    """The constraint (among ``only``, default all) whose value phi (affine in
    (z, lam)) reaches 0 first along p's tangent line, and where: (index, s, the
    values phi at p), or None when none decreases."""
    A = p.active
    f0 = switch_values(problem, A, p.z, p.lam)
    f_t = switch_values(problem, A, p.z + p.tz, p.lam + p.tlam) - f0
    idx = np.arange(A.size) if only is None else np.asarray(only)
    if idx.size == 0:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        s_hit = np.where(f_t[idx] < 0, np.maximum(f0[idx], 0.0) / -f_t[idx], np.inf)
    j = int(np.argmin(s_hit))
    if not np.isfinite(s_hit[j]):
        return None
    return int(idx[j]), float(s_hit[j]), f0


def locate_corner(problem, p, c, ds, st: ArclengthSettings, failed=None):
    """The first corner after p on p's piece, as a point on the new piece with the
    old piece's tangent there (:func:`corner_point`); None if it cannot be located
    (the step is then taken as it is, with an estimated corner).

    The candidate is the constraint switched in the step's result c whose value phi,
    affine in (z, lam), reaches 0 first along p's tangent line; the corner is
    located by :func:`corner_on_piece` (one extended Newton solve with phi_j = 0 on
    p's piece, checked against every other constraint). Failing that, the piece is
    corrected one whole step first (:func:`_frozen_corner`).
    """
    hit = first_hit(problem, p, np.flatnonzero(c.active != p.active))
    found = None
    if hit is not None and hit[1] <= 2.0 * ds:
        j, s_j, f0 = hit
        guess = (p.z + s_j * p.tz, p.lam + s_j * p.tlam)
        found = corner_on_piece(problem, p, j, guess, f0, ds, st, failed=failed)
    if found is None:
        found = _frozen_corner(problem, p, ds, st, failed=failed)
    if found is None:
        return None
    q, flip = found
    return corner_point(problem, p, q, flip, ds)


def _solve_switch(problem, p, A, i, z_guess, l_guess, st: ArclengthSettings):
    """The point of p's piece (active set A frozen) where constraint i switches,
    phi_i = 0, by one extended Newton solve from (z_guess, l_guess), with chord
    steps on the last factorization (corners come in runs, each close to the one
    before); None if it fails."""

    one = getattr(problem, "constraint_value", None)

    def switching(z, lam):
        if one is not None:  # the row alone (the problem's own, when it has one)
            gap, mult = one(z, lam, i)
            return mult if A[i] else gap
        return float(switch_values(problem, A, z, lam)[i])

    q = st.corrector(update_active=False, nudge=False, chord=True,
                     polish=SWITCH_POLISH).solve(
        problem, z_guess, l_guess, A, anchor=(p.z, p.lam), normal=(p.tz, p.tlam),
        sigma=0.0, equation=switching,
    )  # fmt: skip
    return q if q.success else None


def cross_corner(problem, p, ds, cycle_sets, st: ArclengthSettings):
    """Step over a corner where the active set cycles (the nudge of SI sec. C, made
    explicit): follow p's smooth piece (active set fixed) to the first switching
    constraint's boundary among the cycling ones (:func:`_frozen_corner`), take the
    tangent of the new piece there, oriented so that the switched constraint becomes
    feasible (its multiplier or gap grows), and correct from the corner along it.

    Returns ((corner point, old piece's tangent there), corrector result from the
    corner) or None.
    """
    A = p.active
    switched = np.zeros_like(A)
    for S in cycle_sets:
        switched |= S != A
    idx = np.flatnonzero(switched)
    if idx.size == 0:
        return None
    found = _frozen_corner(problem, p, ds, st, only=idx)
    if found is None:
        return None
    q, flip = found
    corner = corner_point(problem, p, q, flip[:1], ds)
    if corner is None:
        return None
    cp = corner[0]
    c = st.corrector(nudge=False).solve(
        problem, q.z + ds * cp.tz, q.lam + ds * cp.tlam, cp.active,
        anchor=(q.z, q.lam), normal=(cp.tz, cp.tlam), sigma=ds,
        bound=st.divergence_factor * ds,
    )  # fmt: skip
    if not c.success:
        return None
    return corner, c
