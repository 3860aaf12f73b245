"""The Newton/active-set corrector of continuation, also the fixed-parameter solver of
every problem of the protocol (:mod:`solver.protocol`).

Newton on  f(z, lam; A) = 0,  e(z, lam) = 0, with e the hyperplane
<n, w - w_k> - sigma (or another affine scalar equation). The bordered system is
solved by two solves of the plain tangent, Df a = -f, Df b = df/dlam:

    dlam = (-e - e_lin(a)) / (e_lin(0, 1) - e_lin(b)),   dz = a - dlam b,

with e_lin the change of e along a direction. After every Newton update the active
set is updated (gap < -ctol added, multiplier < -ctol dropped). Where the active set
cycles, the nudge (SI sec. C) moves the iterate and the hyperplane along a chord
guess. The residual is sqrt(|f|^2 + e^2) in the problem's norm.

A fixed-parameter solve is the hyperplane n = (0, 1), sigma = 0 (the strategy
:class:`FixedParameter` of :func:`solver.newton.newton`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from solver.errors import SolverInputError
from solver.newton import NewtonResult
from solver.protocol import ContinuationProblem, StepFailure

from .tangent import (
    active_key,
    chord_guess,
    residual_norm2,
    solve2,
    solve2_recent,
    state_norm,
    updated_active,
)

__all__ = ["CHORD_RATE", "Corrector", "FixedParameter"]

# a chord step (Corrector(chord=True)) is kept as one when it reduces the residual
# to at most this fraction (Newton's own steps contract quadratically; a chord that
# contracts less is no cheaper than a factorization)
CHORD_RATE = 0.1
# with Anderson mixing (Corrector(anderson=m)) a chord step that reduces the residual
# less than CHORD_RATE but to at most this fraction is followed by more chord steps
# (at most m + 1 such steps on one factorization: depth m is exact on a linear map
# with m slow modes after m + 2 steps): the mixing removes the slow modes that made
# it slow, at a solve each, where a factorization costs 5-10 solves
ANDERSON_RATE = 0.7
# a mixed chord step longer than this many times the raw one is not taken (the raw
# step is): measured on the full-mesh B = 1e-11 strip diagram, 16 of the 22 mixed
# steps that long raised the residual (and were undone for a factorization),
# against 19 of the 363 shorter ones
ANDERSON_MAX_STRETCH = 2.0
# Corrector(basin_growth=...) applies to Newton steps from a residual below this
# many times the tolerance: there Newton converges quadratically if it converges
BASIN_TOL_FACTOR = 1e5


@dataclass(frozen=True)
class Corrector:
    """Newton/active-set corrector on f = 0 and <normal, w - anchor> = sigma.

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
    Newton's. Consecutive chord steps on one factorization solve Df a = -f only:
    Df b = df/dlam is the previous step's where df/dlam is unchanged (it depends
    on the active set alone in the contact problems).

    ``anderson``: chord steps on one factorization and one active set are a fixed
    map x -> x + d(x); with ``anderson = m`` > 0 each is mixed with the m before
    it (Anderson acceleration, type II: the step d - (ΔX + ΔD) γ with γ the
    least-squares fit of d by the differences ΔD of the earlier steps, ΔX those
    of the iterates, in the problem's norm; a mixed step longer than
    ``ANDERSON_MAX_STRETCH`` times d is replaced by d). The chord iteration's
    slow modes — the few directions in which the Jacobian changed since it was
    factorized — are what the mixing removes; up to m + 1 chord steps that
    contract by less than ``CHORD_RATE`` but to ``ANDERSON_RATE`` are then kept
    before a factorization. Measured on the full-mesh B = 1e-11 strip diagram:
    a corner's switch solve went from two chord steps and a factorization (158
    of them) to three or four mixed chord steps (63 factorizations left).

    ``max_residual_growth``: a Newton step (on the Jacobian at its iterate, no
    active-set change) that raised the residual this many times fails the
    corrector at once (a rejected step): further iterations from outside Newton's
    basin only grow it (measured on the strip: none of 300 correctors that did
    this converged). None: no such test.

    ``basin_growth``: the same, with this (smaller) factor, for a Newton step
    from a residual within ``BASIN_TOL_FACTOR`` times ``tol`` (above ``tol``):
    so close to a solution Newton contracts quadratically where it converges, and
    one that raises the residual there has no solution near it on the hyperplane
    (a step too long for the branch's curvature: measured on the full-mesh B =
    1e-11 strip diagram, 12 correctors whose Newton step raised a residual of
    1e-7 to 6e-5 by 1.1-60 times all failed, 9 of them 2-4 iterations later as
    stalled or diverging; the one that converged after a rise started at 1.6e-2).
    None: no such test.

    ``polish``: after converging, up to this many more iterations, each kept while
    it lowers the residual (the best iterate is returned): toward the round-off
    floor, where the point must be known better than the tolerance says (the fold
    search, whose t_lam, and so the fold's place along the branch, moves with the
    state's error ~ |J^-1| tol; measured: the strain at the loading fold moved by
    1.6e-5 between two runs that differed only in how equally exact linear algebra
    reached tol).

    ``nudge``, ``nudge_fraction``, ``max_nudges``, ``cycle_repeats``: an active set
    met more than ``cycle_repeats`` times is a cycle; with ``nudge`` the iterate is
    then moved by ``nudge_fraction`` |sigma| along a chord guess (at most
    ``max_nudges`` times), else the solve fails. ``update_active=False`` keeps the
    active set fixed (the smooth piece through a corner).
    """

    tol: float = 1e-10
    max_iter: int = 12
    ctol: float = 1e-12
    nudge: bool = True
    nudge_fraction: float = 0.1
    max_nudges: int = 20
    cycle_repeats: int = 2
    update_active: bool = True
    stall_factor: float | None = 0.5
    chord: bool = False
    chord_after: int = 0
    polish: int = 0
    anderson: int = 0
    max_residual_growth: float | None = None
    basin_growth: float | None = None

    def solve(
        self,
        problem: ContinuationProblem,
        z_init: np.ndarray,
        lam_init: float,
        active: np.ndarray | None,
        *,
        anchor: tuple[np.ndarray, float],
        normal: tuple[np.ndarray, float],
        sigma: float,
        bound: float = math.inf,
        equation: Callable[[np.ndarray, float], float] | None = None,
        ref_active: np.ndarray | None = None,
        ref_tangent: tuple[np.ndarray, float] | None = None,
    ) -> NewtonResult:
        """The corrected point from (z_init, lam_init) with active set ``active``.

        ``equation`` replaces the hyperplane by another AFFINE scalar equation
        e(z, lam) = 0 (e.g. a switching constraint's gap or multiplier at a
        corner, which are affine in the state): the bordered step uses its exact
        directional values, e(z + v, lam) - e(z, lam) and e(z, lam + 1) - e(z, lam);
        no nudge with it. ``bound`` is the largest allowed |w - anchor|
        (divergence guard). ``ref_active`` and ``ref_tangent`` (the previous
        point's active set and tangent) orient the tangents used for the chord
        guess of the nudge. Never raises for a failed solve: returns status
        "failed" with the reason.
        """
        run = _Iteration(self, problem, z_init, lam_init, active, anchor, normal,
                         sigma, equation, ref_active, ref_tangent)  # fmt: skip
        return run.run(bound)


@dataclass(frozen=True)
class FixedParameter:
    """The method of :func:`solver.newton.newton` for a problem of the continuation
    protocol (:mod:`solver.protocol`): the Newton/active-set corrector at the fixed
    parameter ``lam`` (hyperplane normal (0, 1), sigma = 0, no nudge) from the
    active set ``active``; ``tol`` there bounds sqrt(|f|^2 + (lam - lam0)^2) in the
    problem's norm. ``ctol``, ``update_active``, ``chord``, ``polish`` and
    ``anderson`` are those of :class:`Corrector`; no stall test by default
    (``stall_factor`` None: a fixed-parameter solve may start far). Statuses
    "converged", "failed"."""

    default_max_iter: ClassVar[int] = 12

    lam: float
    active: np.ndarray | None = None
    ctol: float = 1e-12
    update_active: bool = True
    stall_factor: float | None = None
    chord: bool = False
    polish: int = 0
    anderson: int = 0

    def run(
        self, problem: ContinuationProblem, z0: np.ndarray, tol: float, max_iter: int
    ) -> NewtonResult:
        """The corrector's solve from z0 (see :func:`solver.newton.newton`)."""
        c = Corrector(tol=tol, max_iter=max_iter, ctol=self.ctol, nudge=False,
                      update_active=self.update_active,
                      stall_factor=self.stall_factor, chord=self.chord,
                      polish=self.polish, anderson=self.anderson)  # fmt: skip
        return c.solve(problem, z0, self.lam, self.active, anchor=(z0, self.lam),
                       normal=(np.zeros_like(z0), 1.0), sigma=0.0)  # fmt: skip


class _Done(Exception):
    """The corrector has its result (raised from any part of an iteration)."""

    def __init__(self, result: NewtonResult) -> None:
        super().__init__(result.status)
        self.result = result


class _Iteration:
    """The state of one :meth:`Corrector.solve`: the iterate, the hyperplane (moved
    by a nudge), the residual and step histories, the active sets met, the chord
    step on trial and the best converged iterate of a polish."""

    def __init__(self, c: Corrector, problem, z_init, lam_init, active, anchor,
                 normal, sigma, equation, ref_active, ref_tangent):  # fmt: skip
        self.c, self.problem = c, problem
        self.z = np.array(z_init, dtype=float)
        self.lam = float(lam_init)
        self.act = None if active is None else np.array(active, dtype=bool)
        self.za, self.la = anchor
        self.nz, self.nl = normal
        self.sigma = sigma
        self.equation = equation
        self.ref_active, self.ref_tangent = ref_active, ref_tangent
        self.nudge = c.nudge and equation is None
        self.hist: list[float] = []
        self.steps: list[float] = []
        self.seen: dict[bytes, int] = {}
        self.cycle_sets: dict[bytes, np.ndarray] = {}
        self.nudging = False
        self.n_nudges = 0
        self.n_changes = 0
        self.nudge_step = c.nudge_fraction * max(abs(sigma), 1e-12)
        if self.act is not None:
            self.seen[active_key(self.act)] = 1
        self.last_change = -1
        self.can_chord = c.chord and callable(getattr(problem, "solve_recent", None))
        self.chord_ok = self.can_chord
        self.best: tuple | None = None  # (z, lam, act, rn) of the best converged
        self.n_polish = 0
        self.chord_from: tuple | None = None  # (z, lam, f, g, rn) before a chord
        # Anderson mixing of consecutive chord steps on one factorization and one
        # active set: [(z, lam, dz, dlam)] of the raw chord steps, newest last
        self.aa: list[tuple] = []
        self.aa_slow = 0  # slow chord steps kept for the mixing (see evaluate)
        self.newton_rn: float | None = None  # residual before the last Newton step
        self.b_of: tuple | None = None  # (active, df/dlam, b) of the last solve

    # ------------------------------------------------------------ the equation
    def eq_value(self, zz, ll) -> float:
        if self.equation is not None:
            return float(self.equation(zz, ll))
        p = self.problem
        return p.inner(self.nz, zz - self.za) + self.nl * (ll - self.la) - self.sigma

    def eq_lin(self, vz, vl) -> float:
        """Change of the (affine) equation along (vz, vl)."""
        if self.equation is not None:
            e = self.equation
            return float(e(self.z + vz, self.lam + vl)) - float(e(self.z, self.lam))
        return self.problem.inner(self.nz, vz) + self.nl * vl

    # ------------------------------------------------------------ outcomes
    def result(self, ok: bool, msg: str, it: int, kappa: float) -> NewtonResult:
        return NewtonResult(
            z=self.z, lam=self.lam, active=self.act,
            status="converged" if ok else "failed", message=msg, iterations=it,
            residual_history=self.hist, contraction=kappa, nudged=self.nudging,
            active_changes=self.n_changes,
            cycle_sets=[] if ok else list(self.cycle_sets.values()),
        )  # fmt: skip

    def fail(self, msg: str, it: int) -> _Done:
        return _Done(self.result(False, msg, it, math.nan))

    # ------------------------------------------------------------ the loop
    def run(self, bound: float) -> NewtonResult:
        c = self.c
        try:
            for it in range(c.max_iter + 1):
                try:
                    self.active_set(it)
                    f, g, rn = self.evaluate(it)
                    if it == c.max_iter:
                        break
                    dz, dl = self.direction(it, f, g, rn)
                except StepFailure as exc:
                    raise self.fail(f"problem could not solve: {exc}", it) from None
                except (np.linalg.LinAlgError, FloatingPointError,
                        ArithmeticError) as exc:  # fmt: skip
                    raise self.fail(f"linear algebra failure: {exc}", it) from None
                self.advance(dz, dl, bound, it)
            raise self.fail(
                f"no convergence in {c.max_iter} iterations (residual "
                f"{self.hist[-1]:.3e}) at lam={self.lam:.10g}",
                c.max_iter,
            )
        except _Done as done:
            return done.result

    def active_set(self, it: int) -> None:
        """The active-set update; a set met more than ``cycle_repeats`` times is a
        cycle: a failure without nudge, else the nudge."""
        c = self.c
        if self.act is None or not c.update_active:
            return
        new = updated_active(self.problem, self.z, self.lam, self.act, c.ctol)
        if np.array_equal(new, self.act):
            return
        self.n_changes += 1
        self.last_change = it
        self.steps.clear()
        self.aa.clear()
        self.aa_slow = 0
        k = active_key(new)
        self.seen[k] = self.seen.get(k, 0) + 1
        self.cycle_sets[k] = new
        self.cycle_sets.setdefault(active_key(self.act), self.act)
        if self.seen[k] > c.cycle_repeats:
            if not self.nudge:
                self.act = new
                raise self.fail(
                    "active set cycles (no nudge allowed) after "
                    f"{self.n_changes} changes at lam={self.lam:.10g}",
                    it,
                )
            if self.n_nudges >= c.max_nudges:
                self.act = new
                raise self.fail(
                    f"active set still cycles after {self.n_nudges} nudges "
                    f"at lam={self.lam:.10g}",
                    it,
                )
            self.nudge_forward(k)
        self.act = new

    def nudge_forward(self, k: bytes) -> None:
        """Move the iterate and the hyperplane forward along the chord guess."""
        if not self.nudging:
            self.nz, self.nl = chord_guess(
                self.problem, self.z, self.lam, list(self.cycle_sets.values()),
                self.ref_active, self.ref_tangent,
            )  # fmt: skip
            self.nudging = True
            self.seen = {k: 1}
        self.b_of = None  # the chord guess's tangents factorized elsewhere
        self.z = self.z + self.nudge_step * self.nz
        self.lam = self.lam + self.nudge_step * self.nl
        self.sigma = self.sigma + self.nudge_step
        self.n_nudges += 1

    def evaluate(self, it: int):
        """The residual (f, e, rn) at the iterate; a chord step judged (kept, or
        undone); the stall and the convergence (with polish) decided."""
        problem = self.problem
        f = np.asarray(problem.residual(self.z, self.lam, self.act), dtype=float)
        if f.shape != self.z.shape:
            raise SolverInputError(
                "The return value of `residual` has wrong shape: expected "
                f"{self.z.shape}, actual {f.shape}."
            )
        g = self.eq_value(self.z, self.lam)
        rn = math.sqrt(max(residual_norm2(problem, f), 0.0) + g * g)
        redo = False
        if self.chord_from is not None:
            rn0 = self.chord_from[4]
            if self.last_change == it:  # judged against another active set: kept
                pass
            elif not rn < rn0:  # includes a non-finite residual: undone
                self.z, self.lam, f, g, rn = self.chord_from
                self.steps.pop()
                self.chord_ok, redo = False, True
                self.aa.clear()
            elif rn > CHORD_RATE * rn0:
                if self.aa_slow <= self.c.anderson and rn <= ANDERSON_RATE * rn0:
                    self.aa_slow += 1  # the mixing gets another chord step
                else:
                    self.chord_ok = False
            self.chord_from = None
        if not math.isfinite(rn):
            raise self.fail(f"non-finite residual at lam={self.lam:.10g}", it)
        if not redo:
            self.hist.append(rn)
        self.check_diverging(it, rn)
        self.check_stall(it, rn)
        self.check_converged(it, rn)
        return f, g, rn

    def check_diverging(self, it: int, rn: float) -> None:
        """A Newton step (on the Jacobian at its iterate, same active set) that
        raised the residual ``max_residual_growth``-fold: outside Newton's basin, a
        rejected step (the further iterations only grow it)."""
        c = self.c
        r0 = self.newton_rn
        limit = c.max_residual_growth
        if (
            c.basin_growth is not None
            and r0 is not None
            and c.tol < r0 <= BASIN_TOL_FACTOR * c.tol
        ):
            limit = c.basin_growth if limit is None else min(limit, c.basin_growth)
        if (
            limit is not None
            and r0 is not None
            and self.last_change != it
            and rn > limit * r0
        ):
            raise self.fail(
                f"corrector diverging at iteration {it} (a Newton step raised the "
                f"residual from {self.newton_rn:.3e} to {rn:.3e}) at "
                f"lam={self.lam:.10g}",
                it,
            )
        self.newton_rn = None

    def check_stall(self, it: int, rn: float) -> None:
        c, hist = self.c, self.hist
        if (
            c.stall_factor is not None
            and it >= 5
            and self.last_change < it - 2
            and rn > c.tol
            and rn > c.stall_factor * hist[-3]
        ):
            raise self.fail(
                f"corrector stalled at iteration {it} (residual {rn:.3e} after "
                f"{hist[-3]:.3e}) at lam={self.lam:.10g}",
                it,
            )

    def check_converged(self, it: int, rn: float) -> None:
        """Converged at tol, or after the polish (the best iterate returned)."""
        c = self.c
        if not (rn <= c.tol or self.best is not None):
            return
        improved = self.best is None or rn < self.best[3]
        if improved:
            self.best = (self.z, self.lam, self.act, rn)
        if not (improved and self.n_polish < c.polish and it < c.max_iter):
            kappa = 0.0
            if len(self.steps) >= 2 and self.steps[0] > 0:
                kappa = self.steps[1] / self.steps[0]
            self.z, self.lam, self.act = self.best[0], self.best[1], self.best[2]
            raise _Done(self.result(True, "converged", it, kappa))
        self.n_polish += 1

    def direction(self, it: int, f, g, rn):
        """The bordered Newton step (dz, dlam): on the last factorization (a chord
        step) where allowed, else on a new one."""
        c, problem = self.c, self.problem
        z, lam, act = self.z, self.lam, self.act
        flam = np.asarray(problem.dres_dparam(z, lam, act), dtype=float)
        sol = None
        if self.chord_ok and it >= c.chord_after:
            sol = solve2_recent(problem, z, lam, act, f, flam, self.known_b(act, flam))
        if sol is None:
            a, b = solve2(problem, z, lam, act, f, flam)
            self.newton_rn = rn
            self.chord_ok = self.can_chord  # chord steps with this factorization next
            self.aa.clear()
            self.aa_slow = 0
        else:
            a, b = sol
            self.chord_from = (z, lam, f, g, rn)
        # Df b = df/dlam on this factorization: df/dlam depends on the active set
        # only (where it is the same array, the chord steps after reuse b)
        self.b_of = (active_key(act), flam, b)
        den = self.eq_lin(np.zeros_like(z), 1.0) - self.eq_lin(b, 0.0)
        if den == 0.0 or not math.isfinite(den):
            raise self.fail("singular bordered system", it)
        dl = (-g - self.eq_lin(a, 0.0)) / den
        dz = a - dl * b
        if sol is not None and self.c.anderson:
            return self.mixed(z, lam, dz, dl)
        return dz, dl

    def known_b(self, act, flam) -> np.ndarray | None:
        """b = Df^-1 df/dlam of the last solve in this corrector, when it was on the
        factorization a chord step uses now (no nudge since, which factorizes) for
        the same active set and the same df/dlam; else None."""
        if self.b_of is None:
            return None
        key, flam0, b = self.b_of
        return b if key == active_key(act) and np.array_equal(flam, flam0) else None

    def mixed(self, z, lam, dz, dl):
        """The chord step (dz, dl) at (z, lam) mixed with the earlier chord steps on
        the same factorization (Anderson's type II, depth ``anderson``): with
        ΔX_i, ΔD_i the differences of consecutive iterates and of their chord
        steps, γ = argmin |d - ΔD γ| (the problem's norm) and the step
        d - (ΔX + ΔD) γ. The chord iteration x + d(x) is a fixed map while the
        factorization and the active set stay; its slowest modes (the Jacobian's
        change since the factorization) are what the mixing removes."""
        aa = self.aa
        aa.append((z, lam, dz, dl))
        if len(aa) > self.c.anderson + 1:
            del aa[0]
        if len(aa) < 2:
            return dz, dl
        inner = self.problem.inner
        dX = [(aa[i + 1][0] - aa[i][0], aa[i + 1][1] - aa[i][1])
              for i in range(len(aa) - 1)]  # fmt: skip
        dD = [(aa[i + 1][2] - aa[i][2], aa[i + 1][3] - aa[i][3])
              for i in range(len(aa) - 1)]  # fmt: skip
        k = len(dD)
        G = np.empty((k, k))
        r = np.empty(k)
        for i in range(k):
            r[i] = inner(dD[i][0], dz) + dD[i][1] * dl
            for j in range(i, k):
                G[i, j] = G[j, i] = inner(dD[i][0], dD[j][0]) + dD[i][1] * dD[j][1]
        try:
            gam = np.linalg.lstsq(G, r, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            return dz, dl
        mz, ml = dz, dl
        for i in range(k):
            mz = mz - gam[i] * (dX[i][0] + dD[i][0])
            ml = ml - gam[i] * (dX[i][1] + dD[i][1])
        p = self.problem
        if state_norm(p, mz, ml) > ANDERSON_MAX_STRETCH * state_norm(p, dz, dl):
            return dz, dl  # an extrapolation that far is not trusted
        return mz, float(ml)

    def advance(self, dz, dl, bound: float, it: int) -> None:
        """The step taken; one beyond ``bound`` from the anchor is a divergence (a
        chord step out of bounds is undone instead)."""
        problem = self.problem
        self.steps.append(state_norm(problem, dz, dl))
        self.z = self.z + dz
        self.lam = self.lam + dl
        if not state_norm(problem, self.z - self.za, self.lam - self.la) > bound:
            return
        if self.chord_from is not None:  # a chord step out of bounds: undone
            self.z, self.lam = self.chord_from[0], self.chord_from[1]
            self.steps.pop()
            self.chord_ok, self.chord_from = False, None
            return
        raise self.fail(
            f"corrector diverged (|w - w_k| > {bound:.3g}) at lam={self.lam:.10g}", it
        )
