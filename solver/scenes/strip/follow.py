"""Tracing one S-curve (:func:`follow_strip`, step 3 of the loading path of
:mod:`solver.scenes.strip`), resuming and joining stored branches, and the family
driver :func:`solve`."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from solver.branch import StatePoint
from solver.continuation import (
    ArclengthSettings,
    ContinuationPoint,
    ContinuationResult,
    pseudo_arclength,
)
from solver.errors import SolverInputError
from solver.protocol import StepFailure

from .analysis import analyse_branch, resample_branch, sample_branches
from .branch import Start, StripBranch, StripRestart
from .horseshoe import bend_into_horseshoe
from .mesh import W_DEFAULT, quick_mesh
from .params import StripParams
from .problem import StripProblem
from .result import StripResult

Progress = Callable[[int, "int | None", str], None]

COMPLETE = (
    "traversed the S-curve: loading fold, unloading event, back below the loading fold"
)


def follow_strip(
    params: StripParams | float,
    *,
    max_steps: int = 600,
    max_wall_s: float = 1800.0,
    keep_restart: bool = True,
    progress: Progress | None = None,
    start: Start | None = None,
    seen_before: Mapping[str, float | None] | None = None,
    stop_at_fold: bool = False,
    stop_past_unloading: float | None = None,
    **scene: Any,
) -> StripBranch:
    """One S-curve for the scene ``params`` (a :class:`StripParams`, or a skin
    stiffness B with the scene parameters as keywords ``scene``, e.g.
    ``follow_strip(1e-7, **quick_mesh())``), along the loading path of
    :mod:`solver.scenes.strip`.

    ``start = (w, Delta, active, (t_w, t_Delta))`` resumes from a stored point
    instead of bending the flat strip (see :func:`resume_strip`); ``seen_before``
    the loading fold / unloading Delta already passed (for the stop rule).

    The run stops (status "complete") once, after the unloading (reversing) event,
    Delta has decreased below the loading fold's Delta by ``overshoot`` times the
    width of the hysteresis interval; "stopped" on ``max_steps``/``max_wall_s``;
    "failed" with the reason otherwise. Every computed point is kept.
    ``stop_at_fold``: stop at the located loading fold (status "stopped", message
    "loading fold reached"; for convergence studies of the fold alone).
    ``stop_past_unloading``: stop (status "stopped", "past the unloading event") once
    Delta has fallen this far below the largest Delta met after the turn (for studies
    of the T point alone).
    ``keep_restart``: attach the :class:`StripRestart` record (states of every
    point and ``params``) so the branch can be resumed from its file alone.
    """
    params = StripParams.of(params, **scene)
    t0 = time.perf_counter()
    prob = params.problem()
    branch = StripBranch(B=params.B, aspect_ratio=1.0 / params.W, n_unknowns=prob.size)
    try:
        w, delta0, act, direction = _starting_point(prob, params, start)
    except StepFailure as exc:
        branch.status, branch.message = "failed", str(exc)
        branch.wall_time_s = time.perf_counter() - t0
        return branch
    states: list[tuple] = []
    record = _recorder(prob, branch, states, progress)
    stop = _StopRule(
        params.overshoot,
        stop_at_fold,
        stop_past_unloading,
        max_wall_s,
        t0,
        **(seen_before or {}),
    )

    def on_point(p: ContinuationPoint) -> str | None:
        record(p)
        return stop(p)

    settings = ArclengthSettings(
        ds=params.ds,
        ds_min=1e-7,
        ds_max=params.ds_max,
        lam_min=0.02,
        max_steps=max_steps,
        tol=prob.newton_tol(),
        max_iter=15,
        corners=params.corners,
    )
    res = pseudo_arclength(
        prob, w, delta0, settings, active0=act, direction=direction, callback=on_point
    )
    _finish(branch, res, states, params if keep_restart else None)
    try:
        branch.samples = sample_branches(prob, branch, states)
    except (StepFailure, IndexError, ValueError) as exc:
        branch.message += f"; barrier sampling failed: {exc}"
    branch.wall_time_s = time.perf_counter() - t0
    branch.stats = _run_stats(prob, res, len(branch.points))
    return branch


def _starting_point(
    prob: StripProblem, params: StripParams, start: Start | None
) -> tuple[np.ndarray, float, np.ndarray, float | tuple[np.ndarray, float]]:
    """(w, Delta, active, direction) to continue from: ``start`` (checked against
    the mesh) or the horseshoe of steps 1-2, continued toward smaller Delta."""
    if start is None:
        w, delta0, act, _ = bend_into_horseshoe(prob, theta_end=params.theta_end)
        return w, delta0, act, -1.0
    w, delta0, act, (t_w, t_delta) = start
    w = np.asarray(w, dtype=float)
    if w.shape != (prob.size,):
        raise SolverInputError(
            f"start: state of shape {w.shape} does not fit this mesh "
            f"({prob.size} unknowns); resume with the stored scene parameters"
        )
    direction = (np.asarray(t_w, float), float(t_delta))
    return w, delta0, np.asarray(act, dtype=bool), direction


def _label(p: ContinuationPoint) -> str:
    return p.label if p.label in ("fold", "corner") else "regular"


def _recorder(
    prob: StripProblem,
    branch: StripBranch,
    states: list[tuple],
    progress: Progress | None,
) -> Callable[[ContinuationPoint], None]:
    """A callback appending each continuation point to ``branch`` (observables,
    stability index and its upper bound, plate-force slope) and its state
    (w, Delta, t_w, t_Delta, active) to ``states``."""

    def record(p: ContinuationPoint) -> None:
        m = prob.measures(p.z, p.lam, p.active)
        idx = prob.stability_index(p.z, p.lam, p.active)
        upper, n_weak = prob.index_upper_bound(p.z, p.lam, p.active, idx)
        branch.points.append(
            StatePoint(
                index=idx,
                index_upper=upper,
                n_weak=n_weak,
                plate_force_slope=prob.plate_force_slope(p.tz, p.tlam),
                label=_label(p),
                **m,
            )
        )
        states.append((p.z, p.lam, p.tz, p.tlam, p.active))
        if progress is not None:
            progress(
                len(branch.points),
                None,
                f"B={branch.B:.0e} Delta={p.lam:.5f} strain0={m['strain_x0']:.3f}",
            )

    return record


@dataclass
class _StopRule:
    """When a run ends (checked after every point): the wall-time cap (not at the
    run's first point, its start, so that every run, a resumed one too, adds at
    least one point and re-runs of a capped job finish however slow its set-up);
    the loading fold with ``stop_at_fold``; or, once the unloading event (dDelta/ds
    turning from + to - after the loading fold) has been passed, Delta below the
    loading fold by ``overshoot`` times the hysteresis width; with
    ``stop_past_unloading``, Delta that far below the largest Delta since the
    unloading event. ``fold``,
    ``unload`` and ``prev_tl`` (the last t_Delta) carry over from a resumed
    branch."""

    overshoot: float
    stop_at_fold: bool
    stop_past_unloading: float | None
    max_wall_s: float
    t0: float
    fold: float | None = None
    unload: float | None = None
    prev_tl: float | None = None
    top: float = -math.inf
    n_points: int = 0

    def __call__(self, p: ContinuationPoint) -> str | None:
        self.n_points += 1
        if self.n_points > 1 and time.perf_counter() - self.t0 > self.max_wall_s:
            return f"max_wall_s={self.max_wall_s:g} reached at Delta={p.lam:.6g}"
        if self.fold is None and p.label == "fold":
            self.fold = p.lam
            if self.stop_at_fold:
                return "loading fold reached"
        if self.fold is None and self.prev_tl is not None and self.prev_tl < 0 < p.tlam:
            # dDelta/ds turned without a located fold point ("fold not located"):
            # the stop rule goes on from here, the analysis reports no fold
            self.fold = p.lam
            if self.stop_at_fold:
                return "loading fold passed, not located"
        if (
            self.fold is not None
            and self.unload is None
            and self.prev_tl is not None
            and self.prev_tl > 0 > p.tlam
        ):
            self.unload = p.lam
        self.prev_tl = p.tlam
        if self.unload is not None:
            self.top = max(self.top, p.lam)
            if (
                self.stop_past_unloading is not None
                and p.lam < self.top - self.stop_past_unloading
            ):
                return "past the unloading event"
            width = self.unload - self.fold
            if p.lam < self.fold - self.overshoot * abs(width):
                return "done"
        return None


def _finish(
    branch: StripBranch,
    res: ContinuationResult,
    states: list[tuple],
    restart_params: StripParams | None,
) -> None:
    """Status, message and events of ``branch`` from the continuation result, and
    its restart record when ``restart_params`` is given."""
    if res.status == "stopped" and res.message == "done":
        branch.status, branch.message = "complete", COMPLETE
    else:
        branch.status = "failed" if res.status == "failed" else "stopped"
        branch.message = res.message
    branch.events = [
        {
            "kind": e.kind,
            "Delta": e.lam,
            "point_index": e.point_index,
            "detail": e.detail,
            "reverses": e.reverses,
            **(
                {
                    "located": e.located,
                    "t_Delta": e.t_lam,
                    "t_Delta_tol": e.t_lam_tol,
                    "bracket_Delta": None if e.bracket is None else list(e.bracket),
                    "index_sides": None
                    if e.index_sides is None
                    else list(e.index_sides),
                }
                if e.kind == "fold"
                else {}
            ),
        }
        for e in res.events
    ]
    if restart_params is not None and states:
        branch.restart = StripRestart.from_states(restart_params, states)


def _run_stats(prob: StripProblem, res: ContinuationResult, n_points: int) -> dict:
    """Linear-solver and step counts of one run (``StripBranch.stats``)."""
    return {
        "linear_solver": prob.linear_solver,
        "n_factorizations": prob.n_factorizations,
        "n_analyses": prob.kkt.fact.n_analyses,
        "n_points": n_points,
        "n_steps": len(res.steps),
        "n_rejected": res.n_rejected,
        "index_from": dict(prob.index_counts),
    }


def _seen(branch: StripBranch) -> dict[str, float | None]:
    """Loading fold / unloading Delta already passed on ``branch`` (stop rule)."""
    an = analyse_branch(branch)
    out: dict[str, float | None] = {"fold": None, "unload": None, "prev_tl": None}
    if an["loading_fold"]:
        out["fold"] = an["loading_fold"]["Delta"]
    if an["unloading"]:
        out["unload"] = an["unloading"]["Delta"]
    if branch.restart is not None and branch.restart.n_points:
        out["prev_tl"] = float(branch.restart.tangent_delta[-1])
    return out


def _restart_of(source: StripBranch | StripRestart | Mapping[str, Any]) -> StripRestart:
    """The restart record of a branch, a record, or a record's plain dict."""
    if isinstance(source, StripRestart):
        return source
    if isinstance(source, StripBranch):
        if source.restart is None:
            raise SolverInputError(
                f"restart: the branch B={source.B:g} has no restart record (it was "
                "computed with keep_restart=False); compute it again"
            )
        return source.restart
    return StripRestart.from_dict(source)


def resume_strip(
    source: StripBranch | StripRestart | Mapping[str, Any],
    index: int,
    *,
    reverse: bool = False,
    prior: StripBranch | None = None,
    **options: Any,
) -> StripBranch:
    """Continue a stored branch from its point ``index``, along the stored tangent
    (or against it with ``reverse``), with the scene parameters of its restart
    record: ``source`` is the branch as read by :mod:`sulcus_lab.io.branches`, or its
    :class:`StripRestart` (or that record's plain dict). ``options``: run caps of
    :func:`follow_strip`, or scene parameters that override the stored ones.

    With ``prior`` (the stored branch itself, resumed from its last point) the
    result is the whole branch: prior points, then the new ones (events, restart
    arrays and wall time joined), and the stop rule knows the folds already passed.
    """
    restart = _restart_of(source)
    start = restart.start(index, reverse)
    if prior is not None:
        options.setdefault("seen_before", _seen(prior))
    more = follow_strip(restart.params, start=start, **options)
    if prior is None:
        return more
    return join_branches(prior, more, index)


def _joined_events(first: list[dict], more: list[dict], k: int) -> list[dict]:
    """Events of the first ``k`` points, then ``more``'s after its first point
    (renumbered to follow them)."""
    ev = [e for e in first if e["point_index"] < k]
    for e in more:
        if e["point_index"] >= 1:
            ev.append({**e, "point_index": e["point_index"] - 1 + k})
    return ev


def join_branches(first: StripBranch, more: StripBranch, index: int) -> StripBranch:
    """``first`` up to its point ``index`` followed by ``more`` (which starts at that
    point, so its first point is dropped). Without samples from ``more``, the joined
    branch's are computed again from its joined states."""
    k = (index % len(first.points)) + 1
    out = StripBranch(
        B=first.B,
        aspect_ratio=first.aspect_ratio,
        points=list(first.points[:k]) + list(more.points[1:]),
        status=more.status,
        message=more.message + " (resumed)",
        wall_time_s=first.wall_time_s + more.wall_time_s,
        n_unknowns=more.n_unknowns,
        events=_joined_events(first.events, more.events, k),
        samples=more.samples,
    )
    if first.restart is not None and more.restart is not None:
        out.restart = first.restart.joined(more.restart, k)
    if out.samples is None and out.restart is not None:
        try:
            out.samples = resample_branch(out)
        except (StepFailure, IndexError, ValueError):
            out.samples = None
    return out


def solve(
    B: float | Sequence[float] = 1e-7,
    *,
    quick: bool = False,
    element: str = "p2p1-aug",
    progress: Callable[[int, int | None, str], None] | None = None,
    **options: Any,
) -> StripResult:
    """Bifurcation diagrams of the bent strip for each skin stiffness B.

    Parameters
    ----------
    B : one value or a sequence (mu0 L_s^3), each in [0, 1e-2) (0: the skinless
        strip, its mesh from ``h_min``, default ``params.SKINLESS_H_MIN``).
    quick : the coarse mesh of :func:`quick_mesh` (h_min = l_r/1.5) for a fast look.
    element : mixed pair (:mod:`solver.elements`).
    options : passed to :func:`follow_strip` (h_min_factor, alpha, theta_end, ...).
    progress : ``(done, total, message)`` callback.
    """
    Bs = [float(B)] if np.isscalar(B) else [float(b) for b in B]
    if not Bs:
        raise SolverInputError("B: give at least one skin stiffness, e.g. 1e-7")
    for b in Bs:
        if not (np.isfinite(b) and 0 <= b < 1e-2):
            raise SolverInputError(f"B: expected values in [0, 1e-2), got {b!r}")
    opts = dict(options)
    if quick:
        for k, v in quick_mesh(float(opts.get("W", W_DEFAULT))).items():
            opts.setdefault(k, v)
    t0 = time.perf_counter()
    branches = [
        follow_strip(b, element=element, progress=progress, **opts)
        for b in sorted(Bs, reverse=True)
    ]
    params = {
        "B": Bs,
        "element": element,
        "quick": quick,
        **{k: v for k, v in opts.items() if np.isscalar(v)},
    }
    return StripResult(branches, params, time.perf_counter() - t0)
