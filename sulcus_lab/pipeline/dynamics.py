"""Sulcus growth dynamics in the lab (``sulcus-lab solve dynamics``): run the
gradient flows and analyse them.

Solve (:func:`solve_dynamics`): the strip's S-curve for one B (``--quick``'s mesh by
default, or a stored branch), then the L² gradient flows of :mod:`solver.flow` at a
fixed plate gap just past the loading fold (the sulcus nucleates and grows) and just
past the unloading corner (it shrinks to a point), each analysed
(:func:`analyse_flow`: the growth rate Λ = d(l²)/dt and its local exponent β_Λ on
15 l_r ≤ l ≤ 0.1 l_f with the √t verdict (:mod:`solver.flow.growth`), the l ∝ t^β
fit on the same window beside it, the transient, the data collapse, the energy
inequality, the endpoint against the continuation's branch). The run is written to
``traj.h5`` by :mod:`sulcus_lab.io.trajectory` and compared with a high-speed record
by :mod:`sulcus_lab.compare.dynamics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from solver.flow.growth import analyse_growth, contact_switching
from solver.flow.selfsimilar import (
    collapse,
    growth_window,
    power_law_fit,
    transient_time,
)
from solver.flow.strip_flow import (
    flow_problem_from_restart,
    loading_start,
    run_strip_flow,
    unloading_start,
)
from solver.scenes import strip
from solver.scenes.strip import StripRestart
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.io.trajectory import KINDS, DynamicsRun

#: the growth window of beta_Lambda and of the t^beta fit: l from L_LO_FACTOR * l_r
#: (past the skin transient: contact length / depth settles only by ~13 l_r) to
#: L_HI_FRACTION of the final (equilibrium) size (before the saturation, where
#: Lambda ~ (1 - l/l_f)^2 lowers any fitted exponent: with the top at 0.6 l_f even
#: exact sqrt(t) fits beta <= 0.455)
L_LO_FACTOR = 15.0
L_HI_FRACTION = 0.1


def chosen_steps(t: np.ndarray, l: np.ndarray, n: int) -> np.ndarray:
    """About ``n`` step indices to store: nearest to log-spaced times and to evenly
    spaced sulcus sizes (so the fast nucleation and the slow growth are both
    sampled), always the first and the last."""
    ta, la = np.asarray(t, float), np.asarray(l, float)
    k = {0, ta.size - 1}
    if ta.size > 2 and ta[-1] > 0:
        t1 = ta[1] if ta[1] > 0 else ta[-1] * 1e-6
        for tq in np.geomspace(t1, ta[-1], max(n // 2, 2)):
            k.add(int(np.argmin(np.abs(ta - tq))))
        lo, hi = float(np.min(la)), float(np.max(la))
        if hi > lo:
            for lq in np.linspace(lo, hi, max(n // 2, 2)):
                k.add(int(np.argmin(np.abs(la - lq))))
    return np.array(sorted(k), dtype=int)


def _size(fl: Any) -> np.ndarray:
    """The sulcus size per step: l from the flow's start, else the depth (L_s)."""
    return fl.size["l"] if "l" in fl.size else fl.size["depth"]


def _violations(d: np.ndarray, tol: float, dt: np.ndarray, size: np.ndarray
                ) -> tuple[dict[str, Any], np.ndarray]:  # fmt: skip
    """The steps whose energy-inequality defect ``d`` exceeds ``tol``: their number,
    the first ten (step index, defect, Δt, the size l after the step) and the largest
    such l (L_s), to tell a start transient from a defect in the growth window; and
    the sizes after every such step."""
    bad = np.flatnonzero(d > tol)
    after = np.array([size[i + 1] if i + 1 < len(size) else math.nan for i in bad])
    rows = [
        {"step": int(i), "defect": float(d[i]), "dt": float(dt[i]), "l": float(a)}
        for i, a in zip(bad[:10], after[:10], strict=True)
    ]
    fin = after[np.isfinite(after)]
    rec = {"n": int(bad.size), "first": rows,
           "l_max": float(fin.max()) if fin.size else None}  # fmt: skip
    return rec, after


def analyse_flow(
    fl: Any, l_lo_factor: float = L_LO_FACTOR, l_hi_fraction: float = L_HI_FRACTION
) -> dict[str, Any]:
    """Fits and checks of one strip flow (module docstring of :mod:`solver.flow`).

    Loading: on the window l_lo = ``l_lo_factor`` l_r ≤ l ≤ ``l_hi_fraction`` l_f
    (l the depth from the flow's start, l_f its final value) the growth analysis
    of :func:`solver.flow.growth.analyse_growth` (Λ = d(l²)/dt, β_Λ, c_eff, the
    friction, the √t verdict, the saturation law) and the contact switching;
    beside it the (t − t0)^β fit of l and of the contact length on the same window;
    the transient (first time l reaches l_lo); the nucleation time (fastest
    growth); the collapse of the upper-surface profiles over the window.
    Unloading: the time the self-contact vanishes (the sulcus shrinks to a point)
    and the depth left above the final smooth state then.
    """
    r = fl.flow
    t = fl.times
    d = r.column("defect")
    violations, l_violated = _violations(d, r.defect_tol, r.column("dt"), _size(fl))
    out: dict[str, Any] = {
        "kind": fl.start.kind,
        "status": r.status,
        "message": r.message,
        "n_steps": len(r.steps),
        "n_rejected": r.n_rejected,
        "n_newton": r.n_newton,
        "wall_time_s": r.wall_time_s,
        "t_end": float(t[-1]),
        "energy_monotone": bool(np.all(np.diff(r.energies) <= r.defect_tol)),
        "energy_inequality_ok": r.energy_ok,
        "max_defect": float(d.max()) if d.size else 0.0,
        "defect_tol": r.defect_tol,
        "energy_violations": violations,
        "energy_drop": float(r.energies[0] - r.energies[-1]),
        "dissipated": float(np.sum(r.column("dissipation"))),
        "endpoint": dict(fl.endpoint),
        "reference": dict(fl.reference),
        "l_r": fl.l_r,
        "overlap": dict(fl.overlap),
        "deepest_X1_max": float(np.max(fl.deepest_X1)),
    }
    if fl.start.kind == "loading":
        size = _size(fl)
        l_f = float(size[-1])
        l_lo, l_hi = l_lo_factor * fl.l_r, l_hi_fraction * l_f
        g = analyse_growth(
            t, size, l_lo=l_lo, l_hi=l_hi, energy=r.energies,
            dissipation=r.column("dissipation"), dt=r.column("dt"), l_f=l_f,
        )  # fmt: skip
        g["contact"] = contact_switching(
            fl.measures["n_active_self"], size, fl.size["contact_length"]
        )
        out["growth"] = g
        out["l_f"] = l_f
        out["l_f_over_l_r"] = l_f / fl.l_r
        fits = {}
        for name, y in (("l", size), ("contact_length", fl.size["contact_length"])):
            fits[name] = power_law_fit(t, y, l_lo, l_hi_fraction * float(y[-1]))
        fits["depth"] = fits["l"]  # the old key (depth from the flow's start)
        out["fits"] = fits
        out["transient_time"] = transient_time(t, size, l_lo)
        # the fastest growth of the depth: the nucleation when no window is fitted
        rate = np.diff(size) / np.maximum(np.diff(t), 1e-300)
        k = int(np.argmax(rate))
        out["nucleation_time"] = float(0.5 * (t[k] + t[k + 1]))
        idx = growth_window(size, l_lo, l_hi)
        c = collapse(fl.profile_X1, fl.profiles[idx], fl.profile_s, size[idx])
        out["collapse"] = {
            "steps": idx.tolist(),
            "xi": c["xi"],
            "v": c["v"],
            "spread_scaled": c["spread_scaled"],
            "spread_unscaled": c["spread_unscaled"],
        }
        lam = g.get("Lambda_plateau", math.nan)
        if idx.size >= 2 and np.isfinite(lam) and lam > 0:
            # the collapse's timing: l(t) from the window's growth law, l² = l_a² +
            # Λ_plateau (t − t_a), in place of the measured l
            t_w = t[idx]
            l_law = np.sqrt(size[idx[0]] ** 2 + lam * (t_w - t_w[0]))
            cl = collapse(fl.profile_X1, fl.profiles[idx], fl.profile_s, l_law)
            out["collapse"]["spread_scaled_law"] = cl["spread_scaled"]
            out["collapse"]["l_law_over_l"] = [
                float(np.min(l_law / size[idx])),
                float(np.max(l_law / size[idx])),
            ]
        out["energy_inequality_ok_in_window"] = not bool(
            np.any((l_violated >= l_lo) & (l_violated <= l_hi))
        )
        ov = fl.overlap
        if ov.get("stopped") or (ov.get("crossed") and ov["last_l"] >= l_lo):
            # the surface crossed itself in the window: the flow left the model
            out["status"] = "left the model"
            g["verdict"] = f"not a data point: {ov.get('message', 'overlap')}"
        elif ov.get("crossed"):
            # a crossing of the start's off-axis fold, absorbed before the window
            g["overlap_before_window"] = True
    else:
        n_self = fl.measures["n_active_self"]
        gone = np.flatnonzero(n_self == 0)
        out["vanishing_time"] = float(t[gone[0]]) if gone.size else math.nan
        h_end = fl.reference["h"]
        out["depth_above_end_at_vanishing"] = (
            float(h_end - fl.size["h"][gone[0]]) if gone.size else math.nan
        )
    return out


def solve_dynamics(
    B: float,
    *,
    W: float | None = None,
    quick: bool = True,
    kinds: tuple[str, ...] = KINDS,
    d_delta: float = 2e-3,
    eps: float = 1e-3,
    dt0: float = 1e-6,
    rate_tol: float = 0.1,
    v_stop: float = 1e-7,
    max_steps: int = 2000,
    n_states: int = 40,
    restart: StripRestart | None = None,
    events: list[dict[str, Any]] | None = None,
    progress: Callable[[int, int | None, str], None] | None = None,
) -> DynamicsRun:
    """The flows of :func:`analyse_flow` for skin stiffness ``B`` (module docstring).

    Without ``restart``/``events`` (a stored strip branch) the S-curve is traced
    first (``quick``: :func:`solver.scenes.strip.quick_mesh`, else the full mesh),
    only up to the loading fold when ``kinds`` is ("loading",).
    """
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise PipelineInputError(f"--start {bad[0]!r}: expected one of {KINDS}")
    t0 = time.perf_counter()
    W = strip.W_DEFAULT if W is None else float(W)
    branch_info: dict[str, Any] = {"source": "stored branch"}
    if restart is None:
        restart, events, branch_info = _s_curve(B, W, quick, kinds, progress)
    assert events is not None
    scene = restart.params.to_dict()
    run = DynamicsRun(B=restart.params.B, W=restart.params.W, scene=scene,
                      branch=branch_info)  # fmt: skip
    prob = flow_problem_from_restart(restart)
    folds = [e["point_index"] for e in events if e["kind"] == "fold"]
    if not folds:
        raise PipelineInputError(f"B = {run.B:g}: the branch has no loading fold")
    has_unloading = any(
        e.get("reverses") or e["kind"] == "fold"
        for e in events
        if e["point_index"] > folds[0]
    )
    for kind in kinds:
        if kind == "unloading" and not has_unloading:
            run.branch["unloading_skipped"] = "the branch has no unloading event"
            continue
        start = (
            loading_start(restart, events, d_delta=d_delta, eps=eps)
            if kind == "loading"
            else unloading_start(restart, events, d_delta=d_delta)
        )
        fl = run_strip_flow(
            prob, restart, start, dt0=dt0, rate_tol=rate_tol, max_steps=max_steps,
            v_stop=v_stop, callback=_flow_progress(kind, progress),
        )  # fmt: skip
        run.flows[kind] = fl
        run.analyses[kind] = analyse_flow(fl)
        idx = chosen_steps(fl.times, fl.size["depth"], n_states)
        pos = {s: i for i, s in enumerate(fl.flow.state_steps)}
        idx = np.array([i for i in idx if i in pos], dtype=int)
        run.stored[kind] = idx
        run.outlines[kind] = [
            prob.mp.outline(prob.full_z(fl.flow.states[pos[i]])) for i in idx
        ]
    run.wall_time_s = time.perf_counter() - t0
    return run


def _s_curve(
    B: float,
    W: float,
    quick: bool,
    kinds: tuple[str, ...],
    progress: Callable[[int, int | None, str], None] | None,
) -> tuple[StripRestart, list[dict[str, Any]], dict[str, Any]]:
    """The strip's S-curve for ``B``: its restart states, events and a record of it
    (``quick``: :func:`solver.scenes.strip.quick_mesh`, else the full mesh)."""
    mesh = strip.quick_mesh(W) if quick else {}
    # loading only: the branch up to its fold is all the flow needs (its end is
    # then checked by polishing, not against the bottom branch)
    only_loading = tuple(kinds) == ("loading",)
    br = strip.follow_strip(
        B, W=W, progress=progress, stop_at_fold=only_loading, **mesh
    )
    if br.restart is None or not br.events:
        raise PipelineInputError(
            f"--B {B:g}: the S-curve failed before its loading fold ({br.message})"
        )
    info = {
        "source": "traced",
        "status": br.status,
        "message": br.message,
        "n_points": len(br.points),
        "wall_time_s": br.wall_time_s,
    }
    return br.restart, br.events, info


def _flow_progress(
    kind: str, progress: Callable[[int, int | None, str], None] | None
) -> Callable[..., None]:
    """The flow's step callback: one progress line per time step."""

    def cb(n, step, w, act):
        if progress is not None:
            progress(n, None, f"{kind} t={step.t:.3e} dt={step.dt:.1e}")
        return None

    return cb


def summary_of(run: DynamicsRun) -> dict[str, Any]:
    """The headline numbers of a run (for stdout and summary.json)."""
    out: dict[str, Any] = {"B": run.B, "W": run.W, "wall_time_s": run.wall_time_s}
    for kind, an in run.analyses.items():
        rec = {
            k: an[k]
            for k in (
                "status",
                "n_steps",
                "n_rejected",
                "t_end",
                "energy_inequality_ok",
                "energy_monotone",
                "max_defect",
                "wall_time_s",
            )
        }
        rec["endpoint"] = an["endpoint"]
        # where the upper surface crossed itself (a fold off the symmetry line)
        rec["overlap"] = an["overlap"]
        if kind == "loading":
            g = an["growth"]
            w = g["window"]
            rec["verdict"] = g["verdict"]
            rec["beta_Lambda"] = {
                k: w.get(k) for k in ("median", "min", "max", "p10", "p90")
            }
            rec["window"] = {
                k: w.get(k)
                for k in ("l_lo", "l_hi", "window_decades", "covered_decades",
                          "band_run_decades", "n")
            }  # fmt: skip
            rec["Lambda_plateau"] = g.get("Lambda_plateau")
            rec["c_eff_median"] = g.get("c_eff_median")
            rec["friction_median"] = g.get("friction_median")
            rec["saturation_law"] = g.get("saturation")
            rec["l_f_over_l_r"] = an["l_f_over_l_r"]
            f = an["fits"]["l"]
            # the (t - t0)^beta fit on the same window, beside beta_Lambda
            rec["beta_fit_t0"] = f.get("beta")
            rec["beta_fit_t0_stderr"] = f.get("beta_stderr")
            rec["fit_l"] = {k: v for k, v in f.items() if k != "model"}
            rec["contact_switching"] = {
                k: v for k, v in g["contact"].items() if k != "contact_over_depth"
            }
            rec["transient_time"] = an["transient_time"]
            rec["nucleation_time"] = an["nucleation_time"]
            rec["collapse_spread_scaled"] = an["collapse"]["spread_scaled"]
            rec["collapse_spread_unscaled"] = an["collapse"]["spread_unscaled"]
        else:
            rec["vanishing_time"] = an["vanishing_time"]
        out[kind] = rec
    return jsonable(out)
