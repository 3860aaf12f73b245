"""Rough continuation: pseudo-arclength fused with the active-set method (SI sec. C).

The driver (:func:`pseudo_arclength`, settings :class:`ArclengthSettings`); the
corrector is :mod:`.corrector`, corners :mod:`.corners`, folds :mod:`.folds`.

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
            forward direction of the underlying curve. First (``cross_corner``):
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
            located by Brent's method on the arclength (``locate_fold``). A fold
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
from collections.abc import Callable

import numpy as np

from solver.allocator import keep_freed_memory
from solver.errors import SolverInputError
from solver.newton import newton
from solver.protocol import ContinuationProblem, StepFailure, has_constraints

from .corners import (
    corner_on_piece,
    corner_point,
    cross_corner,
    estimated_corner_lam,
    first_hit,
    locate_corner,
)
from .corrector import FixedParameter
from .folds import locate_fold
from .records import ContinuationPoint, ContinuationResult, Event
from .settings import ArclengthSettings
from .tangent import active_key, feasible_orientation, state_norm, tangent

__all__ = ["pseudo_arclength"]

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


def pseudo_arclength(
    problem: ContinuationProblem,
    z0: np.ndarray,
    lam0: float,
    settings: ArclengthSettings | None = None,
    *,
    active0: np.ndarray | None = None,
    direction: float | tuple[np.ndarray, float] = -1.0,
    callback: Callable[[ContinuationPoint], str | None] | None = None,
    progress: Callable[[int, int | None, str], None] | None = None,
) -> ContinuationResult:
    """Follow the curve f(z, lam; A) = 0 from (z0, lam0) by rough continuation.

    Parameters
    ----------
    problem : the protocol of :mod:`solver.protocol`.
    z0, lam0 : start (corrected at fixed lam0 first unless
        ``settings.correct_start`` is False).
    settings : the run's step control, tolerances and corner/fold handling
        (default ``ArclengthSettings()``).
    active0 : initial active set (default: none active).
    direction : sign of dlam/ds at the start, or a tangent (t_z, t_lam) to orient by
        (to resume from a stored point).
    callback : called with every accepted point; a returned string stops the run with
        that message (status "stopped").
    progress : ``(done, total, message)`` after every step.

    Returns
    -------
    ContinuationResult; never raises for numerical failure (status "failed").
    """
    t_start = time.perf_counter()
    keep_freed_memory()
    st = ArclengthSettings() if settings is None else settings
    if not isinstance(st, ArclengthSettings):
        raise SolverInputError(
            f"settings must be an ArclengthSettings, got {type(st).__name__}"
        )
    z0 = checked_start(problem, z0)
    res = ContinuationResult()
    try:
        p = _start_point(problem, z0, lam0, active0, direction, st)
    except _StartFailure as exc:
        res.status, res.message = "failed", str(exc)
        res.wall_time_s = time.perf_counter() - t_start
        return res
    res.points.append(p)
    if callback is not None and (msg := callback(p)):
        res.status, res.message = "stopped", msg
        return res
    _Run(problem, res, st, callback).follow(p, progress)
    res.wall_time_s = time.perf_counter() - t_start
    return res


class _StartFailure(Exception):
    """The start point or its tangent could not be computed."""


def checked_start(problem, z0) -> np.ndarray:
    """z0 as a 1-D float state, after checking that the problem has the protocol's
    methods."""
    for name in ("residual", "jacobian_solve", "dres_dparam", "inner"):
        if not callable(getattr(problem, name, None)):
            raise SolverInputError(
                f"problem lacks the protocol method `{name}` (see solver.protocol)"
            )
    z0 = np.asarray(z0, dtype=float)
    if z0.ndim != 1:
        raise SolverInputError(f"z0 must be a 1-D state vector, got shape {z0.shape}")
    return z0


def initial_active(problem, z0, lam0, active0):
    """The start's active set: ``active0`` checked, none active by default, None for
    a problem without constraints."""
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


def _start_point(problem, z0, lam0, active0, direction, st: ArclengthSettings):
    """The corrected start point with its oriented tangent."""
    act0 = initial_active(problem, z0, lam0, active0)
    lam0 = float(lam0)
    its, rn = 0, [0.0]
    if st.correct_start:
        c = newton(problem, z0, FixedParameter(lam0, act0, ctol=st.ctol), tol=st.tol,
                   max_iter=st.max_iter)  # fmt: skip
        if not c.success:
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


def _rejected_step_factor(history, kappa_target) -> float:
    """The factor of a step whose corrector failed: clip(sqrt(kappa_target /
    kappa), 1/8, 1/2) with kappa the first iteration's residual ratio, the step
    control's rule (:func:`_next_step`) on the rejected step, so a corrector that
    ran off at once (measured on the full-mesh B = 1e-11 strip: residual ratios
    of 60-200 in the first iteration, four halvings in a row before a step
    converged) is cut by 8, one that stalled (ratio 0.5) by 3; 1/2 where the
    history has no ratio."""
    if len(history) < 2 or not history[0] > 0 or not math.isfinite(history[1]):
        return 0.5
    kappa = history[1] / history[0]
    return min(max(math.sqrt(kappa_target / kappa), 0.125), 0.5) if kappa > 0 else 0.5


class _Run:
    """The steps of one continuation run: predict and correct, cross or locate the
    corners, orient the tangents, detect and locate the folds, record the events."""

    def __init__(
        self, problem, res: ContinuationResult, st: ArclengthSettings, callback
    ):
        self.problem, self.res, self.st, self.callback = problem, res, st, callback
        self.stop_msg: str | None = None
        # active sets met in the current run of located corners (no regular point
        # between them): a corner that would return to one is not taken (a cycle)
        self.run_sets: set[bytes] = set()
        # (point, switch solves that failed from it): see corners.corner_on_piece
        self._failed: tuple[object, set] = (None, set())
        self.cut = 0.5  # the factor of a rejected step (set where it is rejected)

    def failed_from(self, p: ContinuationPoint) -> set:
        """The (constraint, guess) switch solves that failed from p (a new set when
        p is not the point of the last ones)."""
        if self._failed[0] is not p:
            self._failed = (p, set())
        return self._failed[1]

    def accept(self, pt: ContinuationPoint) -> None:
        self.res.points.append(pt)
        if self.callback is not None:
            self.stop_msg = self.callback(pt) or self.stop_msg

    def event(self, kind, lam, index, detail="", reverses=False) -> None:
        self.res.events.append(Event(kind, float(lam), index, detail, bool(reverses)))

    def follow(self, p: ContinuationPoint, progress) -> None:
        """The steps from the start point p until a lam bound, max_steps, the
        callback's stop or a step that fails below ds_min (status and message set
        in ``res``)."""
        res, st = self.res, self.st
        ds = st.ds
        n_steps = 0
        while True:
            if n_steps >= st.max_steps:
                res.status = "stopped"
                res.message = f"max_steps={st.max_steps} reached at lam={p.lam:.10g}"
                return
            n_steps += 1
            self.cut = 0.5
            step = self.step(p, ds)
            if step is None:  # rejected: shorter (_rejected_step_factor)
                ds *= self.cut
                if ds < st.ds_min:
                    res.status = "failed"
                    res.message = (
                        f"step failed below ds_min={st.ds_min:g} at lam={p.lam:.10g} "
                        f"(point {len(res.points) - 1}): {res.steps[-1][2]}"
                    )
                    return
                continue
            p, c, kinked, crossed = step
            if c is None:  # a located corner, the step after it taken next
                n_steps -= 1  # a corner is not a step (each is a distinct active set)
                if progress is not None:
                    progress(n_steps, st.max_steps,
                             f"lam={p.lam:.6g} ds={ds:.2e} (corner)")  # fmt: skip
                if self.stop_msg:
                    res.status, res.message = "stopped", self.stop_msg
                    return
                continue
            p, lam_out = self.finish(p, c, ds, crossed, st.lam_min, st.lam_max)
            if progress is not None:
                progress(n_steps, st.max_steps, f"lam={p.lam:.6g} ds={ds:.2e}")
            if lam_out:
                res.status = "complete"
                res.message = f"reached lam={p.lam:.10g}"
                return
            if self.stop_msg:
                res.status, res.message = "stopped", self.stop_msg
                return
            ds = _next_step(ds, c.contraction, kinked, st.kappa_target, st.ds_min,
                            st.ds_max)  # fmt: skip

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
        if c.success:
            self._tangent_into(c, base)
        if not c.success:
            self.res.steps.append((ds, False, c.message))
            self.cut = _rejected_step_factor(c.residual_history, self.st.kappa_target)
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
            self._index_now(c)  # c's factorization is gone once the corner is found
            found = locate_corner(self.problem, p, c, ds, self.st,
                                  failed=self.failed_from(p))  # fmt: skip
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
            self.run_sets.add(active_key(p.active))
        return self.st.corners == "locate" and _changed(p, c) and not c.nudged

    def _new_in_run(self, p, q) -> bool:
        """Whether the corner q (reached from p) may be taken: not onto an active
        set met before in this run of corners (a cycle), and the run shorter than
        ``MAX_CORNER_RUN`` (then the next step is taken as it is); records it. A
        run is the corners met at one place: one farther than ``RUN_SPAN`` times
        the last step from p starts a new run (a contact zone closing node by
        node is a long sequence of corners, each a distinct place)."""
        if state_norm(self.problem, q.z - p.z, q.lam - p.lam) > RUN_SPAN * max(
            p.step, 1e-300
        ):
            self.run_sets = {active_key(p.active)}
        k = active_key(q.active)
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
            self.run_sets.add(active_key(p.active))
        hit = first_hit(problem, p)
        if hit is None or not hit[1] <= ds:
            return None
        j, s_j, f0 = hit
        guess = (p.z + s_j * p.tz, p.lam + s_j * p.tlam)
        found = corner_on_piece(problem, p, j, guess, f0, ds, st,
                                failed=self.failed_from(p))  # fmt: skip
        if found is None:
            return None
        q, flip = found
        if state_norm(problem, q.z - p.z, q.lam - p.lam) > AHEAD_REACH * ds:
            return None
        corner = corner_point(problem, p, q, flip, ds)
        if corner is None or not self._new_in_run(p, corner[0]):
            return None
        self._accept_corner(p, *corner, "located ahead")
        self.res.steps.append((ds, True, "to the corner ahead"))
        return corner[0]

    def _predict_correct(self, p, ds):
        """The corrector from the predictor p + ds t on the hyperplane through it;
        where the active set cycles, the corner is stepped over (``cross_corner``)
        or, failing that, the SI's nudge inside the corrector."""
        st, problem = self.st, self.problem
        kw = dict(anchor=(p.z, p.lam), normal=(p.tz, p.tlam), sigma=ds,
                  bound=st.divergence_factor * ds)  # fmt: skip
        pred = (p.z + ds * p.tz, p.lam + ds * p.tlam)
        first = st.corrector(nudge=False, cycle_repeats=st.cycle_repeats, chord=True,
                             chord_after=1)  # fmt: skip
        c = first.solve(problem, *pred, p.active, **kw)
        if c.success or not c.cycle_sets or not st.nudge:
            return c, p, None
        crossed = cross_corner(problem, p, ds, c.cycle_sets, st)
        if crossed is not None:
            corner, c = crossed
            return c, corner[0], corner
        if c.message.startswith("active set cycles"):
            # SI sec. C as written: nudge inside the corrector along a chord guess
            # (only after a detected cycle: without one the nudging corrector
            # repeats the failed one exactly)
            c = st.corrector(nudge=True, nudge_fraction=st.nudge_fraction).solve(
                problem, *pred, p.active, ref_active=p.active,
                ref_tangent=(p.tz, p.tlam), **kw,
            )  # fmt: skip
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
                    tang, score = feasible_orientation(
                        problem, c.z, c.lam, *tang, c.active, base.active
                    )
                    if score == 0.0:
                        tang = tangent(problem, c.z, c.lam, c.active, chord)
        except (StepFailure, np.linalg.LinAlgError) as exc:
            c.status, c.message = "failed", f"tangent failed: {exc}"
            return
        c.tangent = tang

    def _accept_corner(self, p, q, t_old, how: str) -> None:
        """Accept the corner q reached from p along p's piece, whose tangent at q is
        ``t_old``: a fold on that piece between p and q (dlam/ds changes sign) is
        located and recorded first; the corner reverses when the two pieces'
        tangents at q point to opposite sides in lam."""
        if t_old[1] * p.tlam < 0:
            self._index_now(q)
            self._fold_before_corner(p, q, t_old)
        i_sw = np.flatnonzero(q.active != p.active)
        self.event("corner", q.lam, len(self.res.points),
                   f"switch {i_sw.tolist()}, {how}", q.tlam * t_old[1] < 0)  # fmt: skip
        self.accept(q)

    def _index_now(self, q) -> None:
        """Ask for q's stability index and its upper bound (where the problem
        counts them) while the factorization made at q for its tangent is the
        current one: a fold search or a corner's location comes before q (a point,
        or a corrected step's end) is accepted, and a problem that keeps its last
        answers (the strip's) then gives them to its record without factorizing q
        again."""
        index = getattr(self.problem, "stability_index", None)
        if callable(index):
            idx = index(q.z, q.lam, q.active)
            upper = getattr(self.problem, "index_upper_bound", None)
            if callable(upper):
                upper(q.z, q.lam, q.active, idx)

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
            e = newton(problem, c.z, FixedParameter(bnd, c.active, ctol=st.ctol),
                       tol=st.tol, max_iter=st.max_iter)  # fmt: skip
            if e.success:
                try:
                    tz, tl = tangent(problem, e.z, e.lam, e.active, (tz, tl))
                    c = e
                except (StepFailure, np.linalg.LinAlgError):
                    pass
        seg = state_norm(problem, c.z - p.z, c.lam - p.lam)
        corner = _changed(p, c)
        reverses = (tl * p.tlam) < 0
        label = "end" if lam_out else ("corner" if corner else "regular")
        new = ContinuationPoint(
            c.z, c.lam, tz, tl, c.active, label, p.s + seg, c.iterations,
            c.residual_history[-1], ds, c.nudged or crossed,
        )  # fmt: skip
        if reverses and not corner and not c.nudged:
            self._index_now(new)
            self._fold(p, new, seg)
        self.run_sets.clear()
        if corner:
            lam_c, detail = estimated_corner_lam(problem, p, c.z, c.lam, c.active)
            if c.nudged:
                detail += ", nudged"
            if st.corners == "locate":
                detail += ", estimated (not located)"
            self.event("corner", lam_c, len(self.res.points), detail, reverses)
        self.accept(new)
        return new, lam_out

    def _fold(self, p, q, s: float, where: str = "") -> None:
        """Record the fold between p and q (q at arclength s along p's tangent, its
        t_lam of the other sign): located by
        :func:`~solver.continuation.folds.locate_fold` when ``locate_folds`` (the
        fold point accepted, its |t_lam| within the search's stop tolerance and,
        where the problem counts it, the stability index one apart on the two
        sides), else "fold not located" at the mid lam of the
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
        f = locate_fold(self.problem, p, q, s, st.tol, st.max_iter, st.ctol,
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
