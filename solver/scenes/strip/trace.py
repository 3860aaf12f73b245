"""Tracing one S-curve (:func:`trace_strip`), resuming and joining stored branches,
and the family driver :func:`solve`."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from solver.branch import Branch, StatePoint
from solver.continuation import ContinuationPoint, ContinuationResult, pseudo_arclength
from solver.errors import SolverInputError
from solver.protocol import StepFailure

from .analysis import analyse_branch, sample_branches
from .branch import StripBranch
from .horseshoe import bend_into_horseshoe
from .mesh import W_DEFAULT, quick_mesh, strip_mesh
from .problem import StripProblem
from .result import StripResult


def _label(p: ContinuationPoint) -> str:
    return p.label if p.label in ("fold", "corner") else "regular"


def trace_strip(
    B: float,
    *,
    W: float = W_DEFAULT,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
    theta_end: float = 0.45 * math.pi,
    ds: float = 0.05,
    ds_max: float = 1.0,
    max_steps: int = 600,
    max_wall_s: float = 1800.0,
    overshoot: float = 0.5,
    keep_restart: bool = True,
    progress: Callable[[int, int | None, str], None] | None = None,
    start: tuple[np.ndarray, float, np.ndarray, tuple[np.ndarray, float]] | None = None,
    seen_before: dict[str, float | None] | None = None,
    linear_solver: str | None = None,
    stop_at_fold: bool = False,
) -> StripBranch:
    """One S-curve for skin stiffness B (loading path of :mod:`solver.scenes.strip`).

    ``start = (w, Delta, active, (t_w, t_Delta))`` resumes from a stored point
    instead of bending the flat strip (see :func:`resume_strip`); ``seen_before``
    the loading fold / unloading Delta already passed (for the stop rule).

    The run stops (status "complete") once, after the unloading (reversing) event,
    Delta has decreased below the loading fold's Delta by ``overshoot`` times the
    width of the hysteresis interval; "stopped" on ``max_steps``/``max_wall_s``;
    "failed" with the reason otherwise. Every computed point is kept.
    ``stop_at_fold``: stop at the located loading fold (status "stopped", message
    "loading fold reached"; for convergence studies of the fold alone).
    """
    if not (np.isfinite(B) and 0 < B < 1e-2):
        raise SolverInputError(f"B: expected a skin stiffness in (0, 1e-2), got {B!r}")
    t0 = time.perf_counter()
    prob = StripProblem(
        strip_mesh(B, W=W, h_min_factor=h_min_factor, alpha=alpha, h_max=h_max),
        B,
        element=element,
        kappa=kappa,
        linear_solver=linear_solver,
    )
    branch = StripBranch(B=B, aspect_ratio=1.0 / W, n_unknowns=prob.size)
    states: list[tuple] = []
    direction: float | tuple[np.ndarray, float] = -1.0
    if start is not None:
        w, delta0, act, direction = start
        w = np.asarray(w, dtype=float)
        if w.shape != (prob.size,):
            raise SolverInputError(
                f"start: state of shape {w.shape} does not fit this mesh "
                f"({prob.size} unknowns); resume with the stored scene parameters"
            )
        act = np.asarray(act, dtype=bool)
        direction = (np.asarray(direction[0], float), float(direction[1]))
    else:
        try:
            w, delta0, act, _ = bend_into_horseshoe(prob, theta_end=theta_end)
        except StepFailure as exc:
            branch.status, branch.message = "failed", str(exc)
            branch.wall_time_s = time.perf_counter() - t0
            return branch
    seen = {"fold": None, "unload": None, "prev_tl": None}
    if seen_before:
        seen.update(seen_before)

    def on_point(p: ContinuationPoint) -> str | None:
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
                f"B={B:.0e} Delta={p.lam:.5f} strain0={m['strain_x0']:.3f}",
            )
        if time.perf_counter() - t0 > max_wall_s:
            return f"max_wall_s={max_wall_s:g} reached at Delta={p.lam:.6g}"
        if seen["fold"] is None and p.label == "fold":
            seen["fold"] = p.lam
            if stop_at_fold:
                return "loading fold reached"
        if (
            seen["fold"] is not None
            and seen["unload"] is None
            and seen["prev_tl"] is not None
            and seen["prev_tl"] > 0 > p.tlam
        ):
            seen["unload"] = p.lam
        seen["prev_tl"] = p.tlam
        if seen["unload"] is not None:
            width = seen["unload"] - seen["fold"]
            if p.lam < seen["fold"] - overshoot * abs(width):
                return "done"
        return None

    res = pseudo_arclength(
        prob,
        w,
        delta0,
        active0=act,
        direction=direction,
        ds=ds,
        ds_min=1e-7,
        ds_max=ds_max,
        lam_min=0.02,
        max_steps=max_steps,
        tol=1e-9,
        max_iter=15,
        callback=on_point,
    )
    branch.samples = None
    _finish(
        branch,
        res,
        states,
        prob,
        B,
        W,
        element,
        kappa,
        h_min_factor,
        alpha,
        h_max,
        theta_end,
        keep_restart,
    )
    try:
        branch.samples = sample_branches(prob, branch, states)
    except (StepFailure, IndexError, ValueError) as exc:
        branch.message += f"; barrier sampling failed: {exc}"
    branch.wall_time_s = time.perf_counter() - t0
    branch.stats = {
        "linear_solver": prob.linear_solver,
        "n_factorizations": prob.n_factorizations,
        "n_analyses": prob.kkt.fact.n_analyses,
        "n_points": len(branch.points),
        "n_steps": len(res.steps),
        "n_rejected": res.n_rejected,
        "index_from": dict(prob.index_counts),
    }
    return branch


def _finish(
    branch,
    res: ContinuationResult,
    states,
    prob,
    B,
    W,
    element,
    kappa,
    h_min_factor,
    alpha,
    h_max,
    theta_end,
    keep_restart,
) -> None:
    if res.status == "stopped" and res.message == "done":
        branch.status, branch.message = (
            "complete",
            (
                "traversed the S-curve: loading fold, unloading event, back below the "
                "loading fold"
            ),
        )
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
        }
        for e in res.events
    ]
    if keep_restart and states:
        branch.restart = {
            "w": np.array([s[0] for s in states]),
            "delta": np.array([s[1] for s in states]),
            "tangent_w": np.array([s[2] for s in states], dtype=np.float32),
            "tangent_delta": np.array([s[3] for s in states]),
            "active": np.array([s[4] for s in states]),
            "scene": "strip",
            "B": B,
            "W": W,
            "element": element,
            "kappa": kappa,
            "h_min_factor": h_min_factor,
            "alpha": alpha,
            "h_max": math.nan if h_max is None else float(h_max),
            "theta_end": theta_end,
            "n_unknowns": prob.size,
        }


def _stored_h_max(restart: dict[str, Any]) -> float | None:
    """The restart record's h_max (NaN or absent: the default rule)."""
    h = float(restart.get("h_max", math.nan))
    return h if math.isfinite(h) else None


def _seen(branch: Branch) -> dict[str, float | None]:
    """Loading fold / unloading Delta already passed on ``branch`` (stop rule)."""
    an = analyse_branch(branch)
    out: dict[str, float | None] = {"fold": None, "unload": None, "prev_tl": None}
    if an["loading_fold"]:
        out["fold"] = an["loading_fold"]["Delta"]
    if an["unloading"]:
        out["unload"] = an["unloading"]["Delta"]
    r = getattr(branch, "restart", None)
    if r is not None and len(r["tangent_delta"]):
        out["prev_tl"] = float(r["tangent_delta"][-1])
    return out


def resume_strip(
    restart: dict[str, Any],
    index: int,
    *,
    reverse: bool = False,
    prior: Branch | None = None,
    **options: Any,
) -> StripBranch:
    """Continue a stored branch from its point ``index`` (``branch.restart`` as
    written by :mod:`sulcus_lab.branch_io`), along the stored tangent (or against
    it with ``reverse``), with the stored scene parameters.

    With ``prior`` (the stored branch itself, resumed from its last point) the
    result is the whole branch: prior points, then the new ones (events, restart
    arrays and wall time joined), and the stop rule knows the folds already passed.
    """
    n = len(restart["delta"])
    if not -n <= index < n:
        raise SolverInputError(
            f"index: expected a point index in [0, {n}), got {index}"
        )
    sign = -1.0 if reverse else 1.0
    start = (
        restart["w"][index],
        float(restart["delta"][index]),
        restart["active"][index],
        (
            sign * np.asarray(restart["tangent_w"][index], float),
            sign * float(restart["tangent_delta"][index]),
        ),
    )
    params = {
        k: restart[k]
        for k in ("W", "element", "kappa", "h_min_factor", "alpha", "theta_end")
        if k in restart
    }
    if _stored_h_max(restart) is not None:
        params["h_max"] = _stored_h_max(restart)
    params.update(options)
    if prior is not None:
        params.setdefault("seen_before", _seen(prior))
    more = trace_strip(float(restart["B"]), start=start, **params)
    if prior is None:
        return more
    return join_branches(prior, more, index)


def join_branches(first: Branch, more: StripBranch, index: int) -> StripBranch:
    """``first`` up to its point ``index`` followed by ``more`` (which starts at that
    point, so its first point is dropped)."""
    k = (index % len(first.points)) + 1
    out = StripBranch(
        B=first.B,
        aspect_ratio=first.aspect_ratio,
        points=list(first.points[:k]) + list(more.points[1:]),
        status=more.status,
        message=more.message + " (resumed)",
        wall_time_s=first.wall_time_s + more.wall_time_s,
        n_unknowns=more.n_unknowns,
    )
    ev = [e for e in getattr(first, "events", []) if e["point_index"] < k]
    for e in more.events:
        if e["point_index"] >= 1:
            ev.append({**e, "point_index": e["point_index"] - 1 + k})
    out.events = ev
    r1, r2 = getattr(first, "restart", None), more.restart
    if r1 is not None and r2 is not None:
        out.restart = dict(r2)
        for key in ("w", "delta", "tangent_w", "tangent_delta", "active"):
            out.restart[key] = np.concatenate(
                [np.asarray(r1[key])[:k], np.asarray(r2[key])[1:]]
            )
    out.samples = more.samples
    if out.samples is None and r1 is not None and out.restart is not None:
        prob = StripProblem(
            strip_mesh(
                out.B,
                W=float(out.restart.get("W", W_DEFAULT)),
                h_min_factor=float(out.restart["h_min_factor"]),
                alpha=float(out.restart["alpha"]),
                h_max=_stored_h_max(out.restart),
            ),
            out.B,
            element=str(out.restart["element"]),
            kappa=float(out.restart["kappa"]),
        )
        states = list(
            zip(
                out.restart["w"],
                out.restart["delta"],
                out.restart["tangent_w"],
                out.restart["tangent_delta"],
                out.restart["active"],
                strict=True,
            )
        )
        try:
            out.samples = sample_branches(prob, out, states)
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
    B : one value or a sequence (mu0 L_s^3), each in (0, 1e-2).
    quick : the coarse mesh of :func:`quick_mesh` (h_min = l_r/1.5) for a fast look.
    element : mixed pair (:mod:`solver.elements`).
    options : passed to :func:`trace_strip` (h_min_factor, alpha, theta_end, ...).
    progress : ``(done, total, message)`` callback.
    """
    Bs = [float(B)] if np.isscalar(B) else [float(b) for b in B]
    if not Bs:
        raise SolverInputError("B: give at least one skin stiffness, e.g. 1e-7")
    for b in Bs:
        if not (np.isfinite(b) and 0 < b < 1e-2):
            raise SolverInputError(f"B: expected values in (0, 1e-2), got {b!r}")
    opts = dict(options)
    if quick:
        for k, v in quick_mesh(float(opts.get("W", W_DEFAULT))).items():
            opts.setdefault(k, v)
    t0 = time.perf_counter()
    branches = [
        trace_strip(b, element=element, progress=progress, **opts)
        for b in sorted(Bs, reverse=True)
    ]
    params = {
        "B": Bs,
        "element": element,
        "quick": quick,
        **{k: v for k, v in opts.items() if np.isscalar(v)},
    }
    return StripResult(branches, params, time.perf_counter() - t0)
