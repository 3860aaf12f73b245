"""Rough continuation: pseudo-arclength fused with the active-set method (SI sec. C).

The curve f(z, lam; A) = 0 (protocol in :mod:`solver.protocol`) is followed in the
arclength s of w = (z, lam), with |w|^2 = inner(z, z) + lam^2. One step:

predictor   w_pred = w_k + ds t_k,
corrector   Newton on  f(z, lam; A) = 0,  <n, w - w_k> = sigma,
            with n = t_k and sigma = ds (the hyperplane through w_pred orthogonal to
            t_k). The bordered system is solved by two solves of the plain tangent:
            Df a = -f, Df b = df/dlam, then
            dlam = (sigma - <n, w - w_k> - <n_z, a>) / (n_lam - <n_z, b>),
            dz = a - dlam b.
active set  after every Newton update: add constraints with gap < 0, drop active ones
            whose multiplier < 0 (all at once, primal-dual active set).
nudge       if the active set cycles while the iterates stay bounded (a discretization
            corner sharper than 90 degrees: neither piece meets the hyperplane on its
            feasible side) the corrector is pushed off the corner along the guessed
            forward direction of the underlying curve. First (``_cross_corner``):
            the old piece is followed with its active set frozen to where the first
            switching constraint reaches its bound (gap or multiplier 0: an affine
            equation that replaces the arclength one in a single extended Newton
            solve) - the corner, reported with its lam - and the corrector
            restarts there along the new piece's tangent, oriented so that the
            switched constraint becomes feasible. If that fails, the SI's in-corrector
            nudge: the hyperplane normal becomes a chord guess (sum of the feasibly
            oriented tangents of the cycling sets) and w is moved by a small multiple
            of it at each further cycle.
tangent     t = (-b, 1)/|(-b, 1)|, oriented by t_k . t > 0, or by the chord
            w_{k+1} - w_k across a corner (each activation flips det Df).
step        accepted: ds <- ds * clip(sqrt(kappa_target / kappa), 1/2, 2) with kappa
            the corrector contraction |dw_2|/|dw_1| (not above 1 after a corner),
            bounded by [ds_min, ds_max]; rejected (no convergence, non-finite values,
            StepFailure, divergence): ds <- ds/2 and retry; below ds_min the run stops
            with status "failed", keeping every point computed.
folds       sign change of dlam/ds between two points with the same active set,
            located by Brent's method on the arclength (``_locate_fold``). A fold
            is reported (its point accepted, event ``located=True`` with its t_lam
            and the stop tolerance) only when |t_lam| there is within the search's
            stop tolerance and, for a problem with the optional method
            ``stability_index(z, lam, active) -> int`` (the constrained index; < 0
            when undecided), the index differs by one at the two points around it.
            Otherwise the event says "fold not located" with the lam bracket the
            search ended with and why (a corrector failed inside it, the active set
            changed, ...): a missing fold, never a value.
corners     ``corners="locate"`` (default): a corner is located on the old piece
            (active set frozen) before the step when a constraint's value phi (gap
            turning on, multiplier turning off; affine in (z, lam)) reaches 0 along
            the tangent line within the step, else when the step's corrector
            changes the active set (the candidate is then the switched constraint
            that reaches 0 first along the tangent). The corner q solves the
            piece's equations with phi_j = 0 in place of the arclength equation
            (one extended Newton solve) and is accepted only if no other
            constraint is violated there (else the earliest violated one is
            located instead). Both pieces' tangents are taken at q: where the old
            one's dlam/ds has the other sign than at the point before, a fold lies
            on the old piece before the corner and is located first; the corner
            reverses when the two tangents point to opposite sides in lam. The
            run goes on from q on the new piece (j switched, together with
            constraints that reach their bound within ``group_tol`` of the way),
            keeping the step's point when it lies on that piece. Each switch is
            then its own event at its own lam, independent of the step sizes (node
            by node through a contact zone); the cost is about three
            factorizations per corner (the extended solve and the two tangents).
            ``corners="estimate"``: the step is accepted as it is and the corner's
            lam estimated by linear interpolation of the switching constraints
            along the tangent (cheaper; contacts closing within one step merge
            into one event, so the event list depends on the step sizes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from solver.allocator import keep_freed_memory
from solver.errors import SolverInputError
from solver.protocol import ContinuationProblem, StepFailure, has_constraints

__all__ = [
    "ContinuationPoint",
    "ContinuationResult",
    "CorrectorResult",
    "Event",
    "correct",
    "natural_parameter",
    "pseudo_arclength",
    "solve_at",
    "tangent",
]


@dataclass
class ContinuationPoint:
    """A converged point of the curve (state, parameter, unit tangent, active set)."""

    z: np.ndarray
    lam: float
    tz: np.ndarray
    tlam: float
    active: np.ndarray | None
    label: str = "regular"  # "start", "regular", "fold", "corner", "end"
    s: float = 0.0  # accumulated arclength (chords)
    iterations: int = 0
    residual_norm: float = 0.0
    step: float = 0.0
    nudged: bool = False


@dataclass(frozen=True)
class Event:
    """A fold (dlam/ds changes sign) or a corner (active-set change)."""

    kind: str
    lam: float
    point_index: int
    detail: str = ""
    reverses: bool = False  # a corner where dlam/ds also changes sign
    # folds: located or not; t_lam at the fold point and the search's stop
    # tolerance on it; the lam bracket of the search; the index on its two sides
    located: bool | None = None
    t_lam: float | None = None
    t_lam_tol: float | None = None
    bracket: tuple[float, float] | None = None
    index_sides: tuple[int, int] | None = None


@dataclass
class ContinuationResult:
    """Outcome of a continuation run; every converged point is kept, even on failure.

    ``status`` is "complete" (the parameter range was reached), "stopped" (max_steps
    or the callback asked to stop) or "failed" (``message`` says where and why).
    ``steps`` records every attempted step as (ds, accepted, reason).
    """

    points: list[ContinuationPoint] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    status: str = "complete"
    message: str = ""
    steps: list[tuple[float, bool, str]] = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def success(self) -> bool:
        return self.status != "failed"

    @property
    def folds(self) -> list[Event]:
        return [e for e in self.events if e.kind == "fold"]

    @property
    def corners(self) -> list[Event]:
        return [e for e in self.events if e.kind == "corner"]

    @property
    def n_rejected(self) -> int:
        return sum(1 for _, ok, _ in self.steps if not ok)

    def lam(self) -> np.ndarray:
        return np.array([p.lam for p in self.points])


@dataclass
class CorrectorResult:
    """Outcome of one corrector solve."""

    converged: bool
    z: np.ndarray
    lam: float
    active: np.ndarray | None
    iterations: int
    residual_history: list[float]
    contraction: float
    nudged: bool
    message: str
    active_changes: int = 0
    cycle_sets: list[np.ndarray] = field(default_factory=list)
    tangent: tuple[np.ndarray, float] | None = None  # set when a step is accepted


# ---------------------------------------------------------------- small helpers


def _key(active: np.ndarray | None) -> bytes:
    return (
        b""
        if active is None
        else np.packbits(active).tobytes() + bytes([len(active) % 256])
    )


def _norm(problem: ContinuationProblem, z: np.ndarray, lam: float) -> float:
    return math.sqrt(max(problem.inner(z, z), 0.0) + lam * lam)


def _norm2_r(problem, f: np.ndarray) -> float:
    """Squared residual norm: the problem's ``norm2_r`` if it has one (pacopy), else
    ``inner(f, f)``."""
    fn = getattr(problem, "norm2_r", None)
    return float(fn(f)) if callable(fn) else float(problem.inner(f, f))


def _solve2(problem, z, lam, active, f, flam):
    """Two solves of the plain tangent with one call: Df [a, b] = [-f, df/dlam]."""
    sol = problem.jacobian_solve(z, lam, active, np.column_stack([-f, flam]))
    sol = np.asarray(sol, dtype=float)
    if sol.shape != (z.size, 2):
        raise SolverInputError(
            "The return value of `jacobian_solve` has wrong shape: expected "
            f"{(z.size, 2)}, actual {sol.shape}."
        )
    if not np.all(np.isfinite(sol)):
        raise StepFailure("jacobian_solve returned non-finite values")
    return sol[:, 0], sol[:, 1]


def _solve2_recent(problem, z, lam, active, f, flam):
    """As :func:`_solve2` with the problem's last factorization, made at another
    state (a chord step; the problem's optional ``solve_recent``), or None when it
    has none for ``active``."""
    sol = problem.solve_recent(z, lam, active, np.column_stack([-f, flam]))
    if sol is None:
        return None
    sol = np.asarray(sol, dtype=float).reshape(z.size, 2)
    if not np.all(np.isfinite(sol)):
        return None
    return sol[:, 0], sol[:, 1]


def tangent(
    problem: ContinuationProblem,
    z: np.ndarray,
    lam: float,
    active: np.ndarray | None,
    orient: tuple[np.ndarray, float] | None = None,
) -> tuple[np.ndarray, float]:
    """Unit tangent (t_z, t_lam) of the curve at (z, lam) for active set ``active``.

    Df b = df/dlam, t = (-b, 1)/|(-b, 1)|; oriented so that <t, orient> > 0 when
    ``orient`` is given, else so that t_lam >= 0.
    """
    flam = np.asarray(problem.dres_dparam(z, lam, active), dtype=float)
    b = np.asarray(problem.jacobian_solve(z, lam, active, flam[:, None]), float)
    b = b.reshape(-1)
    if not np.all(np.isfinite(b)):
        raise StepFailure("jacobian_solve returned non-finite values (tangent)")
    tz, tl = -b, 1.0
    nrm = _norm(problem, tz, tl)
    tz, tl = tz / nrm, tl / nrm
    if orient is None:
        sign = 1.0
    else:
        sign = problem.inner(tz, orient[0]) + tl * orient[1]
    if sign < 0:
        tz, tl = -tz, -tl
    return tz, tl


def _update_active(problem, z, lam, active, ctol):
    if active is None:
        return None
    gap, mult = problem.constraint_values(z, lam)
    new = active.copy()
    new[~active & (np.asarray(gap) < -ctol)] = True
    new[active & (np.asarray(mult) < -ctol)] = False
    return new


def _feasible_orientation(problem, z, lam, tz, tl, active, ref_active):
    """Orient the tangent of ``active`` so that the constraints it switched relative
    to ``ref_active`` become more feasible along it: newly active ones gain multiplier,
    newly released ones gain gap. (The constraint values are affine in (z, lam).)"""
    g0, m0 = (np.asarray(a, float) for a in problem.constraint_values(z, lam))
    g1, m1 = (np.asarray(a, float) for a in problem.constraint_values(z + tz, lam + tl))
    on = active & ~ref_active
    off = ref_active & ~active
    score = float(np.sum((m1 - m0)[on]) + np.sum((g1 - g0)[off]))
    return ((tz, tl) if score >= 0 else (-tz, -tl)), score


# ---------------------------------------------------------------- corrector


def correct(
    problem: ContinuationProblem,
    z_init: np.ndarray,
    lam_init: float,
    active: np.ndarray | None,
    *,
    anchor: tuple[np.ndarray, float],
    normal: tuple[np.ndarray, float],
    sigma: float,
    tol: float = 1e-10,
    max_iter: int = 12,
    ctol: float = 1e-12,
    bound: float = math.inf,
    nudge: bool = True,
    nudge_fraction: float = 0.1,
    max_nudges: int = 20,
    ref_active: np.ndarray | None = None,
    ref_tangent: tuple[np.ndarray, float] | None = None,
    cycle_repeats: int = 2,
    update_active: bool = True,
    equation: Callable[[np.ndarray, float], float] | None = None,
    stall_factor: float | None = 0.5,
    chord: bool = False,
    chord_after: int = 0,
    polish: int = 0,
) -> CorrectorResult:
    """Newton/active-set corrector on f = 0 and <normal, w - anchor> = sigma.

    ``equation`` replaces the hyperplane by another AFFINE scalar equation
    e(z, lam) = 0 (e.g. a switching constraint's gap or multiplier at a corner, which
    are affine in the state): the bordered step uses its exact directional values,
    e(z + v, lam) - e(z, lam) and e(z, lam + 1) - e(z, lam); no nudge with it.
    ``stall_factor``: the corrector gives up (a rejected step, to be halved) when
    from its fifth iteration on, with no active-set change in the last three, two
    Newton steps have not reduced the residual below ``stall_factor`` times its
    value before them: Newton contracts quadratically near a solution, so this is a
    corrector that will not converge (it would run all ``max_iter``).

    ``chord``: where the problem has ``solve_recent`` (solves with its last
    factorized Jacobian, made at another state), a step is first taken with that
    one (a chord, or modified Newton, step: no factorization) and kept when it
    reduces the residual to at most ``CHORD_RATE`` times its value; one that
    reduces it less is kept but the next step factorizes, and one that does not
    reduce it is undone and the step redone with the Jacobian at the iterate (as
    without ``chord``). After every such factorization chord steps are tried again.
    The converged point satisfies the same tolerance either way; only the work to
    reach it changes. ``chord_after``: chord steps from that iteration on; with 1
    the first step is Newton's, at the predictor, and the second one a chord step
    on that Jacobian, which equals Newton's to first order in the first step, so
    the contraction estimate (second step / first) that steers the step size is
    Newton's.

    ``polish``: after converging, up to this many more iterations, each kept while
    it lowers the residual (the best iterate is returned): toward the round-off
    floor, where the point must be known better than the tolerance says (the fold
    search, whose t_lam, and so the fold's place along the branch, moves with the
    state's error ~ |J^-1| tol; measured: the strain at the loading fold moved by
    1.6e-5 between two runs that differed only in how equally exact linear algebra
    reached tol).

    A fixed-parameter Newton solve is ``normal = (0, 1)``, ``sigma = 0``.
    ``bound`` is the largest allowed |w - anchor| (divergence guard). ``ref_active`` and
    ``ref_tangent`` (the previous point's active set and tangent) orient the tangents
    used for the chord guess of the nudge. ``update_active=False`` keeps the active
    set fixed (the smooth piece through a corner). Never raises for a failed solve:
    returns ``converged=False`` with the reason.
    """
    z = np.array(z_init, dtype=float)
    lam = float(lam_init)
    act = None if active is None else np.array(active, dtype=bool)
    za, la = anchor
    nz, nl = normal
    hist: list[float] = []
    steps: list[float] = []
    seen: dict[bytes, int] = {}
    cycle_sets: dict[bytes, np.ndarray] = {}
    nudging = False
    n_nudges = 0
    n_changes = 0
    nudge_step = nudge_fraction * max(abs(sigma), 1e-12)
    if act is not None:
        seen[_key(act)] = 1
    if equation is not None:
        nudge = False
    last_change = -1
    can_chord = chord and callable(getattr(problem, "solve_recent", None))
    chord_ok = can_chord
    best: tuple | None = None  # (z, lam, act, rn) of the best converged iterate
    n_polish = 0
    chord_from: tuple | None = None  # (z, lam, f, g, rn) before a chord step

    def eq_value(zz, ll):
        if equation is not None:
            return float(equation(zz, ll))
        return problem.inner(nz, zz - za) + nl * (ll - la) - sigma

    def eq_lin(vz, vl):
        """Change of the (affine) equation along (vz, vl)."""
        if equation is not None:
            return float(equation(z + vz, lam + vl)) - float(equation(z, lam))
        return problem.inner(nz, vz) + nl * vl

    def fail(msg: str, it: int) -> CorrectorResult:
        return CorrectorResult(
            False,
            z,
            lam,
            act,
            it,
            hist,
            math.nan,
            nudging,
            msg,
            n_changes,
            list(cycle_sets.values()),
        )

    for it in range(max_iter + 1):
        try:
            if act is not None and update_active:
                new = _update_active(problem, z, lam, act, ctol)
                if not np.array_equal(new, act):
                    n_changes += 1
                    last_change = it
                    steps.clear()
                    k = _key(new)
                    seen[k] = seen.get(k, 0) + 1
                    cycle_sets[k] = new
                    cycle_sets.setdefault(_key(act), act)
                    if seen[k] > cycle_repeats:
                        if not nudge:
                            act = new
                            return fail(
                                "active set cycles (no nudge allowed) after "
                                f"{n_changes} changes at lam={lam:.10g}",
                                it,
                            )
                        if n_nudges >= max_nudges:
                            act = new
                            return fail(
                                f"active set still cycles after {n_nudges} nudges "
                                f"at lam={lam:.10g}",
                                it,
                            )
                        if not nudging:
                            nz, nl = _chord_guess(
                                problem,
                                z,
                                lam,
                                list(cycle_sets.values()),
                                ref_active,
                                ref_tangent,
                            )
                            nudging = True
                            seen = {k: 1}
                        # nudge: move the iterate and the hyperplane forward
                        z = z + nudge_step * nz
                        lam = lam + nudge_step * nl
                        sigma = sigma + nudge_step
                        n_nudges += 1
                    act = new
            f = np.asarray(problem.residual(z, lam, act), dtype=float)
            if f.shape != z.shape:
                raise SolverInputError(
                    "The return value of `residual` has wrong shape: expected "
                    f"{z.shape}, actual {f.shape}."
                )
            g = eq_value(z, lam)
            rn = math.sqrt(max(_norm2_r(problem, f), 0.0) + g * g)
            redo = False
            if chord_from is not None:
                rn0 = chord_from[4]
                if last_change == it:  # judged against another active set: kept
                    pass
                elif not rn < rn0:  # includes a non-finite residual: undone
                    z, lam, f, g, rn = chord_from
                    steps.pop()
                    chord_ok, redo = False, True
                elif rn > CHORD_RATE * rn0:
                    chord_ok = False
                chord_from = None
            if not math.isfinite(rn):
                return fail(f"non-finite residual at lam={lam:.10g}", it)
            if not redo:
                hist.append(rn)
            if (
                stall_factor is not None
                and it >= 5
                and last_change < it - 2
                and rn > tol
                and rn > stall_factor * hist[-3]
            ):
                return fail(
                    f"corrector stalled at iteration {it} (residual {rn:.3e} after "
                    f"{hist[-3]:.3e}) at lam={lam:.10g}",
                    it,
                )
            if rn <= tol or best is not None:
                improved = best is None or rn < best[3]
                if improved:
                    best = (z, lam, act, rn)
                if not (improved and n_polish < polish and it < max_iter):
                    kappa = 0.0
                    if len(steps) >= 2 and steps[0] > 0:
                        kappa = steps[1] / steps[0]
                    z, lam, act = best[0], best[1], best[2]
                    return CorrectorResult(True, z, lam, act, it, hist, kappa,
                                           nudging, "converged", n_changes)  # fmt: skip
                n_polish += 1
            if it == max_iter:
                break
            flam = np.asarray(problem.dres_dparam(z, lam, act), dtype=float)
            sol = None
            if chord_ok and it >= chord_after:
                sol = _solve2_recent(problem, z, lam, act, f, flam)
            if sol is None:
                a, b = _solve2(problem, z, lam, act, f, flam)
                chord_ok = can_chord  # chord steps with this factorization next
            else:
                a, b = sol
                chord_from = (z, lam, f, g, rn)
            den = eq_lin(np.zeros_like(z), 1.0) - eq_lin(b, 0.0)
            if den == 0.0 or not math.isfinite(den):
                return fail("singular bordered system", it)
            dl = (-g - eq_lin(a, 0.0)) / den
            dz = a - dl * b
        except StepFailure as exc:
            return fail(f"problem could not solve: {exc}", it)
        except (np.linalg.LinAlgError, FloatingPointError, ArithmeticError) as exc:
            return fail(f"linear algebra failure: {exc}", it)
        steps.append(_norm(problem, dz, dl))
        z = z + dz
        lam = lam + dl
        if _norm(problem, z - za, lam - la) > bound:
            if chord_from is not None:  # a chord step out of bounds: undone
                z, lam = chord_from[0], chord_from[1]
                steps.pop()
                chord_ok, chord_from = False, None
                continue
            return fail(
                f"corrector diverged (|w - w_k| > {bound:.3g}) at lam={lam:.10g}", it
            )
    return fail(
        f"no convergence in {max_iter} iterations (residual {hist[-1]:.3e}) "
        f"at lam={lam:.10g}",
        max_iter,
    )


def solve_at(
    problem: ContinuationProblem,
    z_init: np.ndarray,
    lam: float,
    active: np.ndarray | None,
    **opts: Any,
) -> CorrectorResult:
    """Newton/active-set solve at the fixed parameter ``lam`` from ``z_init``: the
    corrector with ``normal = (0, 1)``, ``sigma = 0`` and no nudge (keywords of
    :func:`correct` pass through)."""
    opts.setdefault("stall_factor", None)  # a fixed-parameter solve may start far
    return correct(
        problem,
        z_init,
        lam,
        active,
        anchor=(z_init, lam),
        normal=(np.zeros_like(z_init), 1.0),
        sigma=0.0,
        nudge=False,
        **opts,
    )


def _chord_guess(problem, z, lam, sets, ref_active, ref_tangent):
    """Guess the forward direction of the underlying smooth curve at a corner: the sum
    of the tangents of the cycling active sets, each oriented feasibly (the previous
    point's set by the previous tangent)."""
    tz_sum = np.zeros_like(z)
    tl_sum = 0.0
    for s in sets:
        tz, tl = tangent(problem, z, lam, s, None)
        if ref_active is not None and np.array_equal(s, ref_active):
            if ref_tangent is not None:
                if problem.inner(tz, ref_tangent[0]) + tl * ref_tangent[1] < 0:
                    tz, tl = -tz, -tl
        elif ref_active is not None:
            (tz, tl), _ = _feasible_orientation(problem, z, lam, tz, tl, s, ref_active)
        tz_sum = tz_sum + tz
        tl_sum += tl
    nrm = _norm(problem, tz_sum, tl_sum)
    if nrm < 1e-12:
        raise StepFailure("chord guess vanishes (opposite tangents)")
    return tz_sum / nrm, tl_sum / nrm


# ---------------------------------------------------------------- drivers


def _corner_lam(problem, p0: ContinuationPoint, z1, lam1, act1) -> tuple[float, str]:
    """Estimate lam at an active-set change after p0: follow p0's tangent until the
    first switching constraint reaches its boundary (gap 0 for one turning on,
    multiplier 0 for one turning off). Constraint values are affine in (z, lam), so
    this is exact when the piece before the corner is straight."""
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


def _check_start(problem, z0):
    for name in ("residual", "jacobian_solve", "dres_dparam", "inner"):
        if not callable(getattr(problem, name, None)):
            raise SolverInputError(
                f"problem lacks the protocol method `{name}` (see solver.protocol)"
            )
    z0 = np.asarray(z0, dtype=float)
    if z0.ndim != 1:
        raise SolverInputError(f"z0 must be a 1-D state vector, got shape {z0.shape}")
    return z0


def _initial_active(problem, z0, lam0, active0):
    if not has_constraints(problem):
        return None
    gap, mult = problem.constraint_values(z0, lam0)
    m = np.asarray(gap).size
    if active0 is None:
        return np.zeros(m, dtype=bool)
    a = np.asarray(active0, dtype=bool)
    if a.shape != (m,):
        raise SolverInputError(
            f"active0 must have shape ({m},) (one flag per constraint), got {a.shape}"
        )
    return a.copy()


#: located corners in a row without a regular point before a step is taken as it
#: is (a corner sequence that does not advance the branch ends)
MAX_CORNER_RUN = 64
# a located corner farther than RUN_SPAN times the last step from the point before
# it starts a new run of corners (see _Run._new_in_run)
RUN_SPAN = 1e-3
# a corner predicted within the step is taken when located within AHEAD_REACH steps
AHEAD_REACH = 1.5
# a step whose corner is not located is retried shorter while ds > LOCATE_RETRY ds_min
LOCATE_RETRY = 1e3
# a chord step (correct(chord=True)) is kept as one when it reduces the residual to
# at most this fraction (Newton's own steps contract quadratically; a chord that
# contracts less is no cheaper than a factorization)
CHORD_RATE = 0.1
# the fold search's correctors go on, after converging, for up to POLISH_ITER
# more iterations toward the residual's round-off floor (correct(polish=...))
POLISH_ITER = 2
# the fold search stops where |t_lam| is this fraction of its bracket's ends
# (_locate_fold): below, t_lam is the state's round-off, not the fold's
FOLD_REL = 1e-4


@dataclass(frozen=True)
class _Settings:
    """The knobs of one :func:`pseudo_arclength` run that its steps share."""

    tol: float
    max_iter: int
    ctol: float
    divergence_factor: float
    cycle_repeats: int
    nudge: bool
    nudge_fraction: float
    locate_folds: bool
    fold_tol: float
    corners: str
    group_tol: float
    kappa_target: float
    ds_min: float = 0.0

    @property
    def newton(self) -> dict[str, Any]:
        return {"tol": self.tol, "max_iter": self.max_iter, "ctol": self.ctol}


def pseudo_arclength(
    problem: ContinuationProblem,
    z0: np.ndarray,
    lam0: float,
    *,
    active0: np.ndarray | None = None,
    direction: float | tuple[np.ndarray, float] = -1.0,
    ds: float = 1e-2,
    ds_min: float = 1e-7,
    ds_max: float = 1e-1,
    lam_min: float = -math.inf,
    lam_max: float = math.inf,
    max_steps: int = 500,
    tol: float = 1e-10,
    max_iter: int = 12,
    kappa_target: float = 0.05,
    nudge: bool = True,
    nudge_fraction: float = 0.1,
    ctol: float = 1e-12,
    locate_folds: bool = True,
    fold_tol: float = 1e-9,
    divergence_factor: float = 10.0,
    callback: Callable[[ContinuationPoint], str | None] | None = None,
    progress: Callable[[int, int | None, str], None] | None = None,
    correct_start: bool = True,
    cycle_repeats: int = 2,
    corners: str = "locate",
    group_tol: float = 1e-6,
) -> ContinuationResult:
    """Follow the curve f(z, lam; A) = 0 from (z0, lam0) by rough continuation.

    Parameters
    ----------
    problem : the protocol of :mod:`solver.protocol`.
    z0, lam0 : start (corrected at fixed lam0 first unless ``correct_start=False``).
    active0 : initial active set (default: none active).
    direction : sign of dlam/ds at the start, or a tangent (t_z, t_lam) to orient by
        (to resume from a stored point).
    ds, ds_min, ds_max : initial arclength step and its bounds.
    lam_min, lam_max : the run ends ("complete") on the first point outside, which is
        replaced by the solution exactly at the bound.
    tol : corrector tolerance on sqrt(|f|^2 + g^2) (problem norm).
    corners : "locate" (default): every active-set change is crossed at its located
        corner, one switching constraint at a time (constraints that switch within
        ``group_tol`` of the step's arclength of the first switch together), and a
        fold between a point and the corner after it is located too, so the event
        list is a property of the branch, not of the step sizes; "estimate":
        the step that changes the active set is accepted as it is and the corner's
        lam is estimated from the switching constraints (the former behaviour).
    callback : called with every accepted point; a returned string stops the run with
        that message (status "stopped").
    progress : ``(done, total, message)`` after every step.

    Returns
    -------
    ContinuationResult; never raises for numerical failure (status "failed").
    """
    t_start = time.perf_counter()
    keep_freed_memory()
    z0 = _check_start(problem, z0)
    _check_steps(ds, ds_min, ds_max)
    if corners not in ("locate", "estimate"):
        raise SolverInputError(
            f"corners must be 'locate' or 'estimate', got {corners!r}"
        )
    st = _Settings(
        tol, max_iter, ctol, divergence_factor, cycle_repeats, nudge, nudge_fraction,
        locate_folds, fold_tol, corners, group_tol, kappa_target, ds_min,
    )  # fmt: skip
    res = ContinuationResult()
    try:
        p = _start_point(problem, z0, lam0, active0, direction, correct_start, st)
    except _StartFailure as exc:
        res.status, res.message = "failed", str(exc)
        res.wall_time_s = time.perf_counter() - t_start
        return res
    res.points.append(p)
    if callback is not None and (msg := callback(p)):
        res.status, res.message = "stopped", msg
        return res
    run = _Run(problem, res, st, callback)
    n_steps = 0
    while True:
        if n_steps >= max_steps:
            res.status = "stopped"
            res.message = f"max_steps={max_steps} reached at lam={p.lam:.10g}"
            break
        n_steps += 1
        step = run.step(p, ds)
        if step is None:  # rejected: halve
            ds *= 0.5
            if ds < ds_min:
                res.status = "failed"
                res.message = (
                    f"step failed below ds_min={ds_min:g} at lam={p.lam:.10g} "
                    f"(point {len(res.points) - 1}): {res.steps[-1][2]}"
                )
                break
            continue
        p, c, kinked, crossed = step
        if c is None:  # a located corner, the step after it taken next
            n_steps -= 1  # a corner is not a step (each is a distinct active set)
            if progress is not None:
                progress(n_steps, max_steps, f"lam={p.lam:.6g} ds={ds:.2e} (corner)")
            if run.stop_msg:
                res.status, res.message = "stopped", run.stop_msg
                break
            continue
        p, lam_out = run.finish(p, c, ds, crossed, lam_min, lam_max)
        if progress is not None:
            progress(n_steps, max_steps, f"lam={p.lam:.6g} ds={ds:.2e}")
        if lam_out:
            res.status = "complete"
            res.message = f"reached lam={p.lam:.10g}"
            break
        if run.stop_msg:
            res.status, res.message = "stopped", run.stop_msg
            break
        ds = _next_step(ds, c.contraction, kinked, st.kappa_target, ds_min, ds_max)
    res.wall_time_s = time.perf_counter() - t_start
    return res


class _StartFailure(Exception):
    """The start point or its tangent could not be computed."""


def _check_steps(ds: float, ds_min: float, ds_max: float) -> None:
    for name, val in (("ds", ds), ("ds_min", ds_min), ("ds_max", ds_max)):
        if not (val > 0 and math.isfinite(val)):
            raise SolverInputError(f"{name} must be a positive number, got {val!r}")
    if not ds_min <= ds <= ds_max:
        raise SolverInputError(
            f"need ds_min <= ds <= ds_max, got {ds_min!r}, {ds!r}, {ds_max!r}"
        )


def _start_point(problem, z0, lam0, active0, direction, correct_start, st):
    """The corrected start point with its oriented tangent."""
    act0 = _initial_active(problem, z0, lam0, active0)
    lam0 = float(lam0)
    its, rn = 0, [0.0]
    if correct_start:
        c = solve_at(problem, z0, lam0, act0, **st.newton)
        if not c.converged:
            raise _StartFailure(f"start point: {c.message}")
        z0, lam0, act0, its, rn = c.z, c.lam, c.active, c.iterations, c.residual_history
    try:
        if isinstance(direction, tuple):
            tz, tl = tangent(problem, z0, lam0, act0, direction)
        else:
            tz, tl = tangent(problem, z0, lam0, act0, None)
            if direction < 0:
                tz, tl = -tz, -tl
    except (StepFailure, np.linalg.LinAlgError) as exc:
        raise _StartFailure(f"start tangent: {exc}") from exc
    return ContinuationPoint(z0, lam0, tz, tl, act0, "start", 0.0, its, rn[-1], 0.0)


def _next_step(ds, kappa, kinked, kappa_target, ds_min, ds_max) -> float:
    """ds * clip(sqrt(kappa_target / kappa), 1/2, 2), not above 1 after a corner."""
    factor = 2.0 if kappa <= 0 else math.sqrt(kappa_target / kappa)
    factor = min(max(factor, 0.5), 2.0)
    if kinked:
        factor = min(factor, 1.0)
    return min(max(ds * factor, ds_min), ds_max)


class _Run:
    """The steps of one continuation run: predict and correct, cross or locate the
    corners, orient the tangents, detect and locate the folds, record the events."""

    def __init__(self, problem, res: ContinuationResult, st: _Settings, callback):
        self.problem, self.res, self.st, self.callback = problem, res, st, callback
        self.stop_msg: str | None = None
        # active sets met in the current run of located corners (no regular point
        # between them): a corner that would return to one is not taken (a cycle)
        self.run_sets: set[bytes] = set()

    def accept(self, pt: ContinuationPoint) -> None:
        self.res.points.append(pt)
        if self.callback is not None:
            self.stop_msg = self.callback(pt) or self.stop_msg

    def event(self, kind, lam, index, detail="", reverses=False) -> None:
        self.res.events.append(Event(kind, float(lam), index, detail, bool(reverses)))

    # ------------------------------------------------------------ one step
    def step(self, p: ContinuationPoint, ds: float):
        """One predictor-corrector step from p. Returns None (rejected: the reason is
        in ``res.steps``), or (p', c, kinked, crossed): p' the point the accepted
        step starts from (p, or a corner point accepted on the way), c the corrector
        result with its tangent in ``c.tangent`` (None when the step ended at a
        located corner p'), kinked whether the step met a corner or a nudge (the
        next step is not longer) and crossed whether p' is a corner stepped over
        where the active set cycled."""
        if self.st.corners == "locate" and p.active is not None:
            ahead = self._corner_ahead(p, ds)
            if ahead is not None:
                return ahead, None, True, False
        c, base, crossed = self._predict_correct(p, ds)
        if c.converged:
            self._tangent_into(c, base)
        if not c.converged:
            self.res.steps.append((ds, False, c.message))
            return None
        if crossed is not None:
            q, t_old = crossed
            self._accept_corner(p, q, t_old, "crossed (nudge along the new piece)")
            p = crossed = q
            if (
                self.st.corners == "locate"
                and _changed(q, c)
                and self._new_in_run(q, q)
            ):
                # more switches after the crossed corner: each is located from it
                self.res.steps.append((ds, True, "over the corner"))
                return q, None, True, True
        elif self._locating(p, c):
            found = _locate_corner(self.problem, p, c, ds, self.st)
            if found is not None and self._new_in_run(p, found[0]):
                q, t_old = found
                self._accept_corner(p, q, t_old, "located")
                self.res.steps.append((ds, True, "to the corner"))
                if _continues(self.problem, q, c):
                    return q, c, True, False  # the step's end is on the new piece
                return q, None, True, False
            if found is None and ds > LOCATE_RETRY * self.st.ds_min:
                # a step that jumped several switches at once whose first corner is
                # not found on the old piece: a shorter step is tried (the corner is
                # then seen ahead or met one switch at a time) before the step is
                # taken as it is with an estimated corner
                self.res.steps.append((ds, False, "corner not located: shorter step"))
                return None
        self.res.steps.append((ds, True, "nudged" if c.nudged else c.message))
        kinked = crossed is not None or c.nudged or _changed(p, c)
        return p, c, bool(kinked), crossed is not None

    def _locating(self, p, c) -> bool:
        if not self.run_sets and p.active is not None:
            self.run_sets.add(_key(p.active))
        return self.st.corners == "locate" and _changed(p, c) and not c.nudged

    def _new_in_run(self, p, q) -> bool:
        """Whether the corner q (reached from p) may be taken: not onto an active
        set met before in this run of corners (a cycle), and the run shorter than
        ``MAX_CORNER_RUN`` (then the next step is taken as it is); records it. A
        run is the corners met at one place: one farther than ``RUN_SPAN`` times
        the last step from p starts a new run (a contact zone closing node by
        node is a long sequence of corners, each a distinct place)."""
        if _norm(self.problem, q.z - p.z, q.lam - p.lam) > RUN_SPAN * max(
            p.step, 1e-300
        ):
            self.run_sets = {_key(p.active)}
        k = _key(q.active)
        if k in self.run_sets or len(self.run_sets) >= MAX_CORNER_RUN:
            return False
        self.run_sets.add(k)
        return True

    def _corner_ahead(self, p, ds):
        """The corner on p's piece within the step ds, located before stepping: the
        constraint whose value phi (affine in (z, lam)) reaches 0 first along p's
        tangent line within ds is located (:func:`_corner_on_piece`, which checks
        every other constraint) and taken when it lies within ``AHEAD_REACH`` ds of
        p; saves the step's corrector that would have crossed it. Returns the
        corner point (accepted, with its events) or None (no corner predicted, or
        not located there: the step is taken)."""
        problem, st = self.problem, self.st
        if not self.run_sets:
            self.run_sets.add(_key(p.active))
        hit = _first_hit(problem, p)
        if hit is None or not hit[1] <= ds:
            return None
        j, s_j, f0 = hit
        guess = (p.z + s_j * p.tz, p.lam + s_j * p.tlam)
        found = _corner_on_piece(problem, p, j, guess, f0, ds, st)
        if found is None:
            return None
        q, flip = found
        if _norm(problem, q.z - p.z, q.lam - p.lam) > AHEAD_REACH * ds:
            return None
        corner = _corner_point(problem, p, q, flip, ds)
        if corner is None or not self._new_in_run(p, corner[0]):
            return None
        self._accept_corner(p, *corner, "located ahead")
        self.res.steps.append((ds, True, "to the corner ahead"))
        return corner[0]

    def _predict_correct(self, p, ds):
        """The corrector from the predictor p + ds t on the hyperplane through it;
        where the active set cycles, the corner is stepped over (``_cross_corner``)
        or, failing that, the SI's nudge inside the corrector."""
        st, problem = self.st, self.problem
        kw = dict(
            anchor=(p.z, p.lam), normal=(p.tz, p.tlam), sigma=ds,
            bound=st.divergence_factor * ds, **st.newton,
        )  # fmt: skip
        pred = (p.z + ds * p.tz, p.lam + ds * p.tlam)
        c = correct(problem, *pred, p.active, nudge=False,
                    cycle_repeats=st.cycle_repeats, chord=True, chord_after=1,
                    **kw)  # fmt: skip
        if c.converged or not c.cycle_sets or not st.nudge:
            return c, p, None
        crossed = _cross_corner(problem, p, ds, c.cycle_sets, st)
        if crossed is not None:
            corner, c = crossed
            return c, corner[0], corner
        if c.message.startswith("active set cycles"):
            # SI sec. C as written: nudge inside the corrector along a chord guess
            # (only after a detected cycle: without one the nudging corrector
            # repeats the failed one exactly)
            c = correct(problem, *pred, p.active, nudge=True,
                        nudge_fraction=st.nudge_fraction, ref_active=p.active,
                        ref_tangent=(p.tz, p.tlam), **kw)  # fmt: skip
        return c, p, None

    def _tangent_into(self, c, base) -> None:
        """The tangent at c, oriented along the branch: by base's tangent on a smooth
        piece; across a corner or a nudge (each activation flips det Df) so that the
        switched constraints become more feasible forward, else by the chord."""
        problem = self.problem
        try:
            tang = tangent(problem, c.z, c.lam, c.active, (base.tz, base.tlam))
            corner = _changed(base, c)
            if corner or c.nudged:
                chord = (c.z - base.z, c.lam - base.lam)
                tang = tangent(problem, c.z, c.lam, c.active, chord)
                if corner:
                    tang, score = _feasible_orientation(
                        problem, c.z, c.lam, *tang, c.active, base.active
                    )
                    if score == 0.0:
                        tang = tangent(problem, c.z, c.lam, c.active, chord)
        except (StepFailure, np.linalg.LinAlgError) as exc:
            c.converged, c.message = False, f"tangent failed: {exc}"
            return
        c.tangent = tang

    def _accept_corner(self, p, q, t_old, how: str) -> None:
        """Accept the corner q reached from p along p's piece, whose tangent at q is
        ``t_old``: a fold on that piece between p and q (dlam/ds changes sign) is
        located and recorded first; the corner reverses when the two pieces'
        tangents at q point to opposite sides in lam."""
        if t_old[1] * p.tlam < 0:
            self._fold_before_corner(p, q, t_old)
        i_sw = np.flatnonzero(q.active != p.active)
        self.event("corner", q.lam, len(self.res.points),
                   f"switch {i_sw.tolist()}, {how}", q.tlam * t_old[1] < 0)  # fmt: skip
        self.accept(q)

    def _fold_before_corner(self, p, q, t_old) -> None:
        """The fold on p's piece before its corner q: q as a point of that piece
        (its tangent ``t_old``) at its arclength along p's tangent."""
        s_q = self.problem.inner(p.tz, q.z - p.z) + p.tlam * (q.lam - p.lam)
        q_old = ContinuationPoint(q.z, q.lam, t_old[0], t_old[1], p.active, "corner",
                                  q.s, step=s_q)  # fmt: skip
        self._fold(p, q_old, s_q, " (on the piece before a corner)")

    # ------------------------------------------------------------ the new point
    def finish(self, p, c, ds, crossed, lam_min, lam_max):
        """Accept c as the point after p: clipped to a lam bound, the fold between p
        and it located when dlam/ds changes sign, an estimated corner recorded when
        the active set changed within the step. Returns (new point, at a bound)."""
        problem, st = self.problem, self.st
        tz, tl = c.tangent
        lam_out = (c.lam < lam_min) or (c.lam > lam_max)
        if lam_out:
            bnd = lam_min if c.lam < lam_min else lam_max
            e = solve_at(problem, c.z, bnd, c.active, **st.newton)
            if e.converged:
                try:
                    tz, tl = tangent(problem, e.z, e.lam, e.active, (tz, tl))
                    c = e
                except (StepFailure, np.linalg.LinAlgError):
                    pass
        seg = _norm(problem, c.z - p.z, c.lam - p.lam)
        corner = _changed(p, c)
        reverses = (tl * p.tlam) < 0
        label = "end" if lam_out else ("corner" if corner else "regular")
        new = ContinuationPoint(
            c.z, c.lam, tz, tl, c.active, label, p.s + seg, c.iterations,
            c.residual_history[-1], ds, c.nudged or crossed,
        )  # fmt: skip
        if reverses and not corner and not c.nudged:
            self._fold(p, new, seg)
        self.run_sets.clear()
        if corner:
            lam_c, detail = _corner_lam(problem, p, c.z, c.lam, c.active)
            if c.nudged:
                detail += ", nudged"
            if st.corners == "locate":
                detail += ", estimated (not located)"
            self.event("corner", lam_c, len(self.res.points), detail, reverses)
        self.accept(new)
        return new, lam_out

    def _fold(self, p, q, s: float, where: str = "") -> None:
        """Record the fold between p and q (q at arclength s along p's tangent, its
        t_lam of the other sign): located by :func:`_locate_fold` when
        ``locate_folds`` (the fold point accepted, its |t_lam| within the search's
        stop tolerance and, where the problem counts it, the stability index one
        apart on the two sides), else "fold not located" at the mid lam of the
        bracket the search ended with (the reason in the detail, no point
        accepted); ``where`` is added to the detail."""
        st = self.st
        if not (st.locate_folds and s > 0):
            self.res.events.append(Event(
                "fold", 0.5 * (p.lam + q.lam), len(self.res.points),
                "fold not located (not searched)" + where, True, located=False,
                bracket=(float(p.lam), float(q.lam)),
            ))  # fmt: skip
            return
        f = _locate_fold(self.problem, p, q, s, st.tol, st.max_iter, st.ctol,
                         st.fold_tol)  # fmt: skip
        if f.point is not None:
            self.accept(f.point)
            self.res.events.append(Event(
                "fold", float(f.point.lam), len(self.res.points) - 1,
                "located" + where, False, located=True, t_lam=float(f.point.tlam),
                t_lam_tol=f.tol, bracket=f.bracket, index_sides=f.index_sides,
            ))  # fmt: skip
            return
        lo, hi = f.bracket
        self.res.events.append(Event(
            "fold", 0.5 * (lo + hi), len(self.res.points),
            f"fold not located: between the points at lam = {lo:.10g} and "
            f"{hi:.10g} (arclength {f.bracket_s[0]:.6g} to {f.bracket_s[1]:.6g} "
            f"of the step; smallest |t_lam| {f.t_lam:.3g}, tolerance {f.tol:.3g}): "
            f"{f.reason}" + where, True, located=False,
            t_lam_tol=f.tol, bracket=f.bracket, index_sides=f.index_sides,
        ))  # fmt: skip


def _changed(p, c) -> bool:
    return p.active is not None and not np.array_equal(c.active, p.active)


def _continues(problem, q: ContinuationPoint, c) -> bool:
    """Whether the corrected point c lies ahead of the corner q on q's new piece:
    the same active set, a tangent along q's and a chord forward."""
    if not np.array_equal(c.active, q.active):
        return False
    tz, tl = c.tangent
    along = problem.inner(tz, q.tz) + tl * q.tlam
    ahead = problem.inner(c.z - q.z, q.tz) + (c.lam - q.lam) * q.tlam
    return along > 0 and ahead > 0


def _switch_values(problem, active, z, lam) -> np.ndarray:
    """phi_i = multiplier (active i) or gap (inactive i): each constraint is feasible
    while phi_i >= 0 and switches where phi_i = 0 (affine in (z, lam))."""
    g, m = (np.asarray(v, float) for v in problem.constraint_values(z, lam))
    return np.where(active, m, g)


def _frozen_corner(problem, p, ds, st: _Settings, only=None):
    """The first corner after p found by following p's piece (active set frozen) one
    whole step ds: the candidate is the constraint (among ``only``, default all)
    whose value turns negative first, linearly between p and the corrected point,
    then :func:`_corner_on_piece`. Returns (corner, switching indices) or None."""
    A = p.active
    cA = correct(problem, p.z + ds * p.tz, p.lam + ds * p.tlam, A,
                 anchor=(p.z, p.lam), normal=(p.tz, p.tlam), sigma=ds,
                 update_active=False, nudge=False, chord=True,
                 **st.newton)  # fmt: skip
    if not cA.converged:
        return None
    idx = np.arange(A.size) if only is None else np.asarray(only)
    f0 = _switch_values(problem, A, p.z, p.lam)
    f1 = _switch_values(problem, A, cA.z, cA.lam)[idx]
    frac = np.where(f1 < -st.ctol, _crossing_fraction(f0[idx], f1), np.inf)
    j = int(np.argmin(frac))
    if not np.isfinite(frac[j]):
        return None
    t = float(frac[j])
    guess = (p.z + t * (cA.z - p.z), p.lam + t * (cA.lam - p.lam))
    return _corner_on_piece(problem, p, int(idx[j]), guess, f0, ds, st)


def _crossing_fraction(f0: np.ndarray, f1: np.ndarray) -> np.ndarray:
    """Where phi, linear between f0 (>= 0, feasible) and f1, reaches 0, as a fraction
    of the way (<= 1 where f1 <= 0; inf where phi does not decrease)."""
    a = np.maximum(f0, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f1 < a, a / (a - f1), np.inf)


def _corner_on_piece(problem, p, i, guess, f0, ds, st: _Settings, tries: int = 4):
    """The corner on p's piece where constraint i switches (:func:`_solve_switch`
    from ``guess``), accepted when no other constraint has switched before it: every
    phi_k(q) >= -ctol, or its crossing (linear in the way from p to q) within
    ``st.group_tol`` of q — those switch with i. Otherwise the earliest violated
    constraint is located next, up to ``tries`` solves. Returns (q, switching
    indices, i first) or None (not found, or farther than 3 ds from p)."""
    A = p.active
    for _ in range(tries):
        q = _solve_switch(problem, p, A, i, *guess, st)
        if q is None:
            return None
        fq = _switch_values(problem, A, q.z, q.lam)
        frac = np.where(fq < -st.ctol, _crossing_fraction(f0, fq), np.inf)
        frac[i] = np.inf
        if not np.any(frac < 1.0 - st.group_tol):
            if _norm(problem, q.z - p.z, q.lam - p.lam) > 3.0 * ds:
                return None
            at_q = np.abs(_crossing_fraction(f0, fq) - 1.0) <= st.group_tol
            at_q[i] = False
            return q, np.concatenate([[i], np.flatnonzero(at_q)])
        i = int(np.argmin(frac))
        t = float(frac[i])
        guess = (p.z + t * (q.z - p.z), p.lam + t * (q.lam - p.lam))
    return None


def _corner_point(problem, p, q, flip, ds):
    """The corner point at q with the new piece's active set (``flip`` switched) and
    its tangent, oriented so that the switched constraints become feasible, with
    the old piece's tangent at q (oriented along p's): (point, (t_z, t_lam)) or
    None. (Both pieces are factorized at q: the index on each side is known.)"""
    Bset = p.active.copy()
    Bset[flip] = ~Bset[flip]
    try:
        t_old = tangent(problem, q.z, q.lam, p.active, (p.tz, p.tlam))
        tB = tangent(problem, q.z, q.lam, Bset, t_old)
        tB, _ = _feasible_orientation(problem, q.z, q.lam, *tB, Bset, p.active)
    except (StepFailure, np.linalg.LinAlgError):
        return None
    seg = _norm(problem, q.z - p.z, q.lam - p.lam)
    pt = ContinuationPoint(
        q.z, q.lam, tB[0], tB[1], Bset, "corner", p.s + seg, q.iterations,
        q.residual_history[-1], ds, True,
    )  # fmt: skip
    return pt, t_old


def _first_hit(problem, p, only=None):
    """The constraint (among ``only``, default all) whose value phi (affine in
    (z, lam)) reaches 0 first along p's tangent line, and where: (index, s, the
    values phi at p), or None when none decreases."""
    A = p.active
    f0 = _switch_values(problem, A, p.z, p.lam)
    f_t = _switch_values(problem, A, p.z + p.tz, p.lam + p.tlam) - f0
    idx = np.arange(A.size) if only is None else np.asarray(only)
    if idx.size == 0:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        s_hit = np.where(f_t[idx] < 0, np.maximum(f0[idx], 0.0) / -f_t[idx], np.inf)
    j = int(np.argmin(s_hit))
    if not np.isfinite(s_hit[j]):
        return None
    return int(idx[j]), float(s_hit[j]), f0


def _locate_corner(problem, p, c, ds, st: _Settings):
    """The first corner after p on p's piece, as a point on the new piece with the
    old piece's tangent there (:func:`_corner_point`); None if it cannot be located
    (the step is then taken as it is, with an estimated corner).

    The candidate is the constraint switched in the step's result c whose value phi,
    affine in (z, lam), reaches 0 first along p's tangent line; the corner is
    located by :func:`_corner_on_piece` (one extended Newton solve with phi_j = 0 on
    p's piece, checked against every other constraint). Failing that, the piece is
    corrected one whole step first (:func:`_frozen_corner`).
    """
    hit = _first_hit(problem, p, np.flatnonzero(c.active != p.active))
    found = None
    if hit is not None and hit[1] <= 2.0 * ds:
        j, s_j, f0 = hit
        guess = (p.z + s_j * p.tz, p.lam + s_j * p.tlam)
        found = _corner_on_piece(problem, p, j, guess, f0, ds, st)
    if found is None:
        found = _frozen_corner(problem, p, ds, st)
    if found is None:
        return None
    q, flip = found
    return _corner_point(problem, p, q, flip, ds)


def _solve_switch(problem, p, A, i, z_guess, l_guess, st: _Settings):
    """The point of p's piece (active set A frozen) where constraint i switches,
    phi_i = 0, by one extended Newton solve from (z_guess, l_guess), with chord
    steps on the last factorization (corners come in runs, each close to the one
    before); None if it fails."""

    def switching(z, lam):
        return float(_switch_values(problem, A, z, lam)[i])

    q = correct(problem, z_guess, l_guess, A, anchor=(p.z, p.lam),
                normal=(p.tz, p.tlam), sigma=0.0, update_active=False, nudge=False,
                equation=switching, chord=True, **st.newton)  # fmt: skip
    return q if q.converged else None


def _cross_corner(problem, p, ds, cycle_sets, st: _Settings):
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
    corner = _corner_point(problem, p, q, flip[:1], ds)
    if corner is None:
        return None
    corner_pt = corner[0]
    c = correct(problem, q.z + ds * corner_pt.tz, q.lam + ds * corner_pt.tlam,
                corner_pt.active, anchor=(q.z, q.lam),
                normal=(corner_pt.tz, corner_pt.tlam), sigma=ds,
                bound=st.divergence_factor * ds, nudge=False,
                **st.newton)  # fmt: skip
    if not c.converged:
        return None
    return corner, c


class _Stop(Exception):
    """Ends a root search from inside its function (found, or cannot continue)."""


@dataclass
class _FoldSearch:
    """Outcome of :func:`_locate_fold`: the fold point (None when not located), the
    bracket (lam at its two ends, the last corrected points with p's sign of t_lam
    and with q's: the fold lies between them along the branch, its lam beyond
    both), their arclengths along the step, the smallest |t_lam| met, the stop
    tolerance on it, the stability index on the two sides (None when the problem
    has no ``stability_index``) and, when not located, why."""

    point: ContinuationPoint | None
    bracket: tuple[float, float]
    bracket_s: tuple[float, float]
    t_lam: float
    tol: float
    index_sides: tuple[int, int] | None = None
    reason: str = ""


def _locate_fold(problem, p, q, ds, tol, max_iter, ctol, fold_tol, s_tol=1e-6):
    """The fold between p and q: the root of phi(s) = t_lam of the corrected point at
    arclength s along p's tangent (phi(0) = p.tlam, phi(ds) ~ q.tlam, opposite
    signs), by Brent's method (``scipy.optimize.brentq``) to ``s_tol * ds`` in s or
    |t_lam| <= max(``fold_tol``, ``FOLD_REL`` max(|p.tlam|, |q.tlam|)). Near the
    fold Delta(s) is quadratic, so the s error enters Delta squared. t_lam itself
    is known only as well as the state's round-off floor allows: near a fold it
    is ~1/|Df^-1 df/dlam|, steep in the state (measured on the strip: +-1e-5
    between evaluations at one s with residuals at the floor, slopes dt_lam/ds
    ~ 70, so s is known to ~1e-7); a tighter stop only feeds Brent noise (15-26
    evaluations a fold with s_tol = 1e-8 and the absolute fold_tol alone, 5-7
    now). Each evaluation starts its corrector on the chord between the nearest
    known states on either side of its s (p, q, the corrected points; a tangent
    predictor from a point near the fold can overshoot: measured, a corrector that
    diverged to lam = -4e28 on a sharp turn before a corner), within a divergence
    bound; the step's ends are p and q at q's own arclength along p's tangent.

    The bracket's ends are corrected again (polished) too, not taken from p and
    q: near a fold a point accepted at the run's tolerance lies off the branch
    along the near-null direction, enough to give its t_lam the wrong sign; where
    polished p has q's sign the fold is behind p and is searched on [-ds, 0].

    The fold is the evaluated point of smallest |t_lam|, and it is reported
    (``point``) only when that |t_lam| is within the stop tolerance: a search
    that ends otherwise (a corrector or tangent fails, the active set changes,
    Brent runs out of evaluations or bracket) returns ``point=None`` with the
    bracket it had narrowed to and the reason. Where the problem has the optional
    ``stability_index(z, lam, active)``, the index on the two sides (at p and q)
    must also differ by one (the lowest constrained eigenvalue through zero), else
    the fold is not reported either.
    """
    from scipy.optimize import brentq

    stop_tl = max(fold_tol, FOLD_REL * max(abs(p.tlam), abs(q.tlam)))
    # q's own arclength along p's tangent (its plane; the caller's s may be the
    # chord): the search's ends are p and q exactly
    s_q = problem.inner(p.tz, q.z - p.z) + p.tlam * (q.lam - p.lam)
    if s_q > 0:
        ds = float(s_q)
    known: dict[float, tuple[np.ndarray, float]] = {0.0: (p.z, p.lam), ds: (q.z, q.lam)}
    # the bracket's ends: (s, lam) of the last points with p's sign of t_lam and
    # with q's; the best point (smallest |t_lam|)
    ends = {"lo": (0.0, p.lam), "hi": (ds, q.lam)}
    best: dict[str, Any] = {"point": None, "tl": math.inf}
    why = {"reason": ""}

    values: dict[float, float] = {}
    states: dict[float, tuple[np.ndarray, float]] = {}
    side = {"a": 0.0}

    def guess(s: float) -> tuple[np.ndarray, float]:
        """The corrector's start on the plane at s: the chord between the nearest
        known states on either side (p, q and the corrected points), else p's
        tangent line (exactly on the plane)."""
        lo = [t for t in known if t <= s]
        hi = [t for t in known if t >= s]
        if lo and hi:
            a, b = max(lo), min(hi)
            if a == b:
                return known[a]
            f = (s - a) / (b - a)
            (za, la), (zb, lb) = known[a], known[b]
            return za + f * (zb - za), la + f * (lb - la)
        return p.z + s * p.tz, p.lam + s * p.tlam

    def phi(s: float) -> float:
        if s in values:
            return values[s]
        z0, l0 = guess(s)
        c = correct(problem, z0, l0, p.active, anchor=(p.z, p.lam),
                    normal=(p.tz, p.tlam), sigma=s, tol=tol, max_iter=max_iter,
                    ctol=ctol, nudge=False, chord=True, polish=POLISH_ITER,
                    bound=10.0 * (ds + abs(s)))  # fmt: skip
        if not c.converged:
            why["reason"] = f"corrector failed at s = {s:.6g}: {c.message}"
            raise _Stop
        if not np.array_equal(c.active, p.active):
            why["reason"] = f"active set changed at s = {s:.6g}"
            raise _Stop
        try:
            tz, tl = tangent(problem, c.z, c.lam, c.active, (p.tz, p.tlam))
        except (StepFailure, np.linalg.LinAlgError) as exc:
            why["reason"] = f"tangent failed at s = {s:.6g}: {exc}"
            raise _Stop from exc
        states[s] = known[s] = (c.z, c.lam)
        ends["lo" if tl * p.tlam > 0 else "hi"] = (s, c.lam)
        if abs(tl) < best["tl"]:
            seg = _norm(problem, c.z - p.z, c.lam - p.lam)
            best["tl"] = abs(tl)
            best["point"] = ContinuationPoint(
                c.z, c.lam, tz, tl, c.active, "fold", p.s + seg, c.iterations,
                c.residual_history[-1], s,
            )  # fmt: skip
        if abs(tl) <= stop_tl:
            raise _Stop
        values[s] = tl
        return tl

    try:
        # the ends corrected again too (polished): near a fold a point accepted at
        # the run's tolerance lies off the branch along the near-null direction
        # by ~ tol/|mu_min|, enough to give its t_lam the wrong sign (measured on
        # the skinless strip: p.tlam = -1.7e-4 where p polished has +6.5e-5 and
        # lam 5.8e-8 higher); then the fold is behind p, searched on [-ds, 0]
        a, b = 0.0, ds
        if phi(0.0) * phi(ds) > 0:
            a, b = -ds, 0.0
            side["a"] = a
            if phi(a) * phi(b) > 0:
                raise ValueError("t_lam of one sign at -ds, 0 and ds")
        brentq(phi, a, b, xtol=s_tol * ds, maxiter=40)
        why["reason"] = "Brent converged in s before |t_lam| met its tolerance"
    except _Stop:
        pass
    except RuntimeError:
        why["reason"] = "Brent ran out of evaluations"
    except ValueError as exc:
        why["reason"] = f"no sign change of t_lam over the step ({exc})"
    bracket = (float(ends["lo"][1]), float(ends["hi"][1]))
    bracket_s = (float(ends["lo"][0]), float(ends["hi"][0]))
    out = _FoldSearch(None, bracket, bracket_s, float(best["tl"]), float(stop_tl))
    if best["tl"] > stop_tl:
        out.reason = why["reason"] or "no evaluation inside the step"
        return out
    index = getattr(problem, "stability_index", None)
    if callable(index):
        # before the fold: p, or the point at -ds when the fold was behind p
        zb, lb = states.get(side["a"], (p.z, p.lam)) if side["a"] else (p.z, p.lam)
        sides = (int(index(zb, lb, p.active)), int(index(q.z, q.lam, p.active)))
        out.index_sides = sides
        if min(sides) < 0 or abs(sides[0] - sides[1]) != 1:
            out.reason = (
                f"stability index {sides[0]} -> {sides[1]} across it (not a simple "
                "fold: an eigenvalue does not pass zero alone)"
            )
            return out
    out.point = best["point"]
    return out


def natural_parameter(
    problem: ContinuationProblem,
    z0: np.ndarray,
    lam_values: Sequence[float],
    *,
    active0: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 25,
    max_jump: float = math.inf,
    ctol: float = 1e-12,
) -> ContinuationResult:
    """Natural-parameter continuation: Newton at each fixed lam from the previous
    solution. Fails (status "failed") at the first lam where Newton does not converge
    or where the solution jumps by more than ``max_jump`` (another branch) — which is
    what happens at a fold. Kept for comparison; use :func:`pseudo_arclength`."""
    t0 = time.perf_counter()
    z = _check_start(problem, z0)
    lam_values = [float(v) for v in lam_values]
    if not lam_values:
        raise SolverInputError("lam_values is empty; give at least one parameter value")
    act = _initial_active(problem, z, lam_values[0], active0)
    res = ContinuationResult()
    zero = np.zeros_like(z)  # the parameter direction, for the stored tangent
    for lam in lam_values:
        c = solve_at(problem, z, lam, act, tol=tol, max_iter=max_iter, ctol=ctol)
        if not c.converged:
            res.status = "failed"
            res.message = f"Newton failed at lam={lam:.10g}: {c.message}"
            break
        jump = math.sqrt(max(problem.inner(c.z - z, c.z - z), 0.0))
        if res.points and jump > max_jump:
            res.status = "failed"
            res.message = (
                f"solution jumped by {jump:.3g} > max_jump={max_jump:g} at "
                f"lam={lam:.10g} (another branch: a fold was passed)"
            )
            break
        z, act = c.z, c.active
        res.points.append(
            ContinuationPoint(
                z,
                lam,
                zero,
                0.0,
                act,
                "regular",
                0.0,
                c.iterations,
                c.residual_history[-1],
            )
        )
    res.wall_time_s = time.perf_counter() - t0
    return res
