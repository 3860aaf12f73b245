"""Fold location: where dlam/ds changes sign between two points with one active set.

The fold is the root of phi(s) = t_lam of the corrected point at arclength s along
the first point's tangent (Brent's method on s). Near the fold Delta(s) is quadratic,
so the s error enters Delta squared; t_lam is known only to the state's round-off,
so the search stops where |t_lam| <= max(fold_tol, FOLD_REL max(|t_lam| at the
ends)). Where the problem counts the stability index, it must differ by one on the
two sides (an eigenvalue passes zero alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from solver.protocol import StepFailure

from .corrector import Corrector
from .records import ContinuationPoint
from .tangent import state_norm, tangent

__all__ = ["FOLD_REL", "POLISH_ITER", "FoldSearch", "locate_fold"]

# the fold search's correctors go on, after converging, for up to POLISH_ITER
# more iterations toward the residual's round-off floor (Corrector(polish=...))
POLISH_ITER = 2
# the fold search stops where |t_lam| is this fraction of its bracket's ends
# (locate_fold): below, t_lam is the state's round-off, not the fold's
FOLD_REL = 1e-4


class _Stop(Exception):
    """Ends a root search from inside its function (found, or cannot continue)."""


@dataclass
class FoldSearch:
    """Outcome of :func:`locate_fold`: the fold point (None when not located), the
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


def locate_fold(problem, p, q, ds, tol, max_iter, ctol, fold_tol, s_tol=1e-6):
    """The fold between p and q: the root of phi(s) = t_lam of the corrected point at
    arclength s along p's tangent (phi(0) = p.tlam, phi(ds) ~ q.tlam, opposite
    signs), by Brent's method (``scipy.optimize.brentq``) to ``s_tol * ds`` in s or
    |t_lam| <= max(``fold_tol``, ``FOLD_REL`` max(|p.tlam|, |q.tlam|)). t_lam itself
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
    the fold is not reported either. The evaluations' correctors take plain chord
    steps (no mixing: the polish toward the round-off floor is Newton's) and, where
    one fails from the chord guess, start again from the nearest known state's
    tangent line (:meth:`_Search.correct`).
    """
    search = _Search(problem, p, q, ds, tol, max_iter, ctol, fold_tol)
    search.bracketed_root(s_tol)
    return search.outcome()


class _Search:
    """One :func:`locate_fold`: the evaluations of phi(s) with the known states, the
    bracket's ends and the best point."""

    def __init__(self, problem, p, q, ds, tol, max_iter, ctol, fold_tol):
        self.problem, self.p, self.q = problem, p, q
        self.corrector = Corrector(tol=tol, max_iter=max_iter, ctol=ctol, nudge=False,
                                   chord=True, polish=POLISH_ITER)  # fmt: skip
        self.stop_tl = max(fold_tol, FOLD_REL * max(abs(p.tlam), abs(q.tlam)))
        # q's own arclength along p's tangent (its plane; the caller's s may be the
        # chord): the search's ends are p and q exactly
        s_q = problem.inner(p.tz, q.z - p.z) + p.tlam * (q.lam - p.lam)
        if s_q > 0:
            ds = float(s_q)
        self.ds = ds
        self.known: dict[float, tuple[np.ndarray, float]] = {
            0.0: (p.z, p.lam), ds: (q.z, q.lam),
        }  # fmt: skip
        # the unit tangents at the known states (the fallback start, tangent_guess)
        self.tangents: dict[float, tuple[np.ndarray, float]] = {
            0.0: (p.tz, p.tlam), ds: (q.tz, q.tlam),
        }  # fmt: skip
        # the bracket's ends: (s, lam) of the last points with p's sign of t_lam and
        # with q's; the best point (smallest |t_lam|)
        self.ends = {"lo": (0.0, p.lam), "hi": (ds, q.lam)}
        self.best_point: ContinuationPoint | None = None
        self.best_tl = math.inf
        self.reason = ""
        self.values: dict[float, float] = {}
        self.states: dict[float, tuple[np.ndarray, float]] = {}
        # the stability index of the corrected ends (s = 0, ds, -ds), read from the
        # factorization made there for their tangent (the index on the fold's
        # sides, without factorizing p and q again)
        self.indices: dict[float, int] = {}
        self.side_a = 0.0

    def guess(self, s: float) -> tuple[np.ndarray, float]:
        """The corrector's start on the plane at s: the chord between the nearest
        known states on either side (p, q and the corrected points), else p's
        tangent line (exactly on the plane)."""
        known, p = self.known, self.p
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

    def tangent_guess(self, s: float) -> tuple[np.ndarray, float] | None:
        """The fallback start on the plane at s: the tangent line of the known state
        nearest s, followed to the plane (<t_p, w - p> = s); None where that line
        runs along the plane."""
        p = self.p
        a = min(self.tangents, key=lambda t: abs(t - s))
        (za, la), (tz, tl) = self.known[a], self.tangents[a]
        along = self.problem.inner(p.tz, tz) + p.tlam * tl
        if abs(along) < 1e-12:
            return None
        h = (s - a) / along
        return za + h * tz, la + h * tl

    def correct(self, s: float):
        """The corrector on the plane at s from the chord guess, and where that
        fails from the nearest known state's tangent line (near a fold the chord
        cuts across the bend; the tangent line is tried second because it can
        overshoot a sharp turn). The first success, else the chord's failure."""
        problem, p = self.problem, self.p
        first = None
        for guess in (self.guess, self.tangent_guess):
            start = guess(s)
            if start is None:
                continue
            z0, l0 = start
            c = self.corrector.solve(problem, z0, l0, p.active, anchor=(p.z, p.lam),
                                     normal=(p.tz, p.tlam), sigma=s,
                                     bound=10.0 * (self.ds + abs(s)))  # fmt: skip
            if c.success:
                return c
            first = first or c
        return first

    def phi(self, s: float) -> float:
        """t_lam of the corrected point at s (raises _Stop when found or failed)."""
        if s in self.values:
            return self.values[s]
        problem, p = self.problem, self.p
        c = self.correct(s)
        if not c.success:
            self.reason = f"corrector failed at s = {s:.6g}: {c.message}"
            raise _Stop
        if not np.array_equal(c.active, p.active):
            self.reason = f"active set changed at s = {s:.6g}"
            raise _Stop
        try:
            tz, tl = tangent(problem, c.z, c.lam, c.active, (p.tz, p.tlam))
        except (StepFailure, np.linalg.LinAlgError) as exc:
            self.reason = f"tangent failed at s = {s:.6g}: {exc}"
            raise _Stop from exc
        self.states[s] = self.known[s] = (c.z, c.lam)
        self.tangents[s] = (tz, tl)
        index = getattr(problem, "stability_index", None)
        if callable(index) and s in (0.0, self.ds, -self.ds):
            self.indices[s] = int(index(c.z, c.lam, c.active))
        self.ends["lo" if tl * p.tlam > 0 else "hi"] = (s, c.lam)
        if abs(tl) < self.best_tl:
            seg = state_norm(problem, c.z - p.z, c.lam - p.lam)
            self.best_tl = abs(tl)
            self.best_point = ContinuationPoint(
                c.z, c.lam, tz, tl, c.active, "fold", p.s + seg, c.iterations,
                c.residual_history[-1], s,
            )  # fmt: skip
        if abs(tl) <= self.stop_tl:
            raise _Stop
        self.values[s] = tl
        return tl

    def bracketed_root(self, s_tol: float) -> None:
        """Brent on [0, ds], or on [-ds, 0] where polished p has q's sign."""
        ds, phi = self.ds, self.phi
        try:
            # the ends corrected again too (polished): near a fold a point accepted
            # at the run's tolerance lies off the branch along the near-null
            # direction by ~ tol/|mu_min|, enough to give its t_lam the wrong sign
            # (measured on the skinless strip: p.tlam = -1.7e-4 where p polished
            # has +6.5e-5 and lam 5.8e-8 higher); then the fold is behind p,
            # searched on [-ds, 0]
            a, b = 0.0, ds
            if phi(0.0) * phi(ds) > 0:
                a, b = -ds, 0.0
                self.side_a = a
                if phi(a) * phi(b) > 0:
                    raise ValueError("t_lam of one sign at -ds, 0 and ds")
            brentq(phi, a, b, xtol=s_tol * ds, maxiter=40)
            self.reason = "Brent converged in s before |t_lam| met its tolerance"
        except _Stop:
            pass
        except RuntimeError:
            self.reason = "Brent ran out of evaluations"
        except ValueError as exc:
            self.reason = f"no sign change of t_lam over the step ({exc})"

    def outcome(self) -> FoldSearch:
        """The search's result, the fold point only when within the stop tolerance
        and, where the problem counts it, with the index one apart on its sides."""
        p, q, ends = self.p, self.q, self.ends
        bracket = (float(ends["lo"][1]), float(ends["hi"][1]))
        bracket_s = (float(ends["lo"][0]), float(ends["hi"][0]))
        out = FoldSearch(None, bracket, bracket_s, float(self.best_tl),
                         float(self.stop_tl))  # fmt: skip
        if self.best_tl > self.stop_tl:
            out.reason = self.reason or "no evaluation inside the step"
            return out
        index = getattr(self.problem, "stability_index", None)
        if callable(index):
            # before the fold: p, or the point at -ds when the fold was behind p;
            # after it q: each as corrected by the search (its index read where
            # its tangent was factorized), else as given
            a = self.side_a
            before = self.indices.get(a)
            if before is None:
                zb, lb = self.states.get(a, (p.z, p.lam)) if a else (p.z, p.lam)
                before = int(index(zb, lb, p.active))
            after = self.indices.get(self.ds)
            if after is None:
                after = int(index(q.z, q.lam, p.active))
            sides = (before, after)
            out.index_sides = sides
            if min(sides) < 0 or abs(sides[0] - sides[1]) != 1:
                out.reason = (
                    f"stability index {sides[0]} -> {sides[1]} across it (not a "
                    "simple fold: an eigenvalue does not pass zero alone)"
                )
                return out
        out.point = self.best_point
        return out
