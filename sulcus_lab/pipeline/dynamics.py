"""Sulcus growth dynamics in the lab: run the gradient flows, write ``traj.h5``, and
compare the simulated shadow growth with the high-speed record.

Solve (:func:`solve_dynamics`): the strip's S-curve for one B (``--quick``'s mesh by
default, or a stored branch), then the L² gradient flows of :mod:`solver.flow` at a
fixed plate gap just past the loading fold (the sulcus nucleates and grows) and just
past the unloading corner (it shrinks to a point), each analysed
(:func:`analyse_flow`: the growth rate Λ = d(l²)/dt and its local exponent β_Λ on
15 l_r ≤ l ≤ 0.1 l_f with the √t verdict (:mod:`solver.flow.growth`), the l ∝ t^β
fit on the same window beside it, the transient, the data collapse, the energy
inequality, the endpoint against the continuation's branch).

File (:func:`write_trajectory`, format ``sulcus-lab-dynamics/1``): per flow a group
with the step table (t, Δt, energy, dissipation, energy-inequality defect, velocity),
the sulcus size against t, the states at chosen times (continuation states w, active
sets and deformed outlines, enough to ray-trace them), the upper-surface profiles and
the fits; root attributes say the units: lengths L_s, energies μ0 L_s² (whole slab,
per unit depth), time η L_s²/μ0 (η the drag coefficient of η ∂x/∂t = ∇·S).

Compare (:func:`compare_dynamics`): the stored states of the loading flow ray-traced
with the folder's laser, refractive index and screen (:func:`sulcus_lab.compare.
render_states`, whole screen), the shadow width per state, and the one time scale τ
(seconds per model time unit, τ = η L_s²/μ0) fitted so that the simulated width at
model time t0_sim + (t − t_onset)/τ matches the measured shadow width (its extent
along the raster line in each high-speed frame) after the measured onset, each width
divided by its own plateau (the fit is of the growth's time course; the two plateau
widths are reported beside it, their ratio is not fitted). 2D against
3D: the model is the mid-length cross-section of a sulcus infinitely long in z; the
record's sulcus nucleates at a point and spreads along its length, so the measured
width at a section grows while the sulcus is still lengthening — only the width (not
the length or area) has a counterpart, and its early frames mix both.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from solver.scenes.strip import StripRestart
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import Quantity, read_h5, write_h5

FORMAT = "sulcus-lab-dynamics/1"
TIME_UNIT = "eta L_s^2/mu0"
KINDS = ("loading", "unloading")
#: the growth window of beta_Lambda and of the t^beta fit: l from L_LO_FACTOR * l_r
#: (past the skin transient: contact length / depth settles only by ~13 l_r) to
#: L_HI_FRACTION of the final (equilibrium) size (before the saturation, where
#: Lambda ~ (1 - l/l_f)^2 lowers any fitted exponent: with the top at 0.6 l_f even
#: exact sqrt(t) fits beta <= 0.455)
L_LO_FACTOR = 15.0
L_HI_FRACTION = 0.1


# ---------------------------------------------------------------- solve


@dataclass
class DynamicsRun:
    """Flows of one B: ``flows[kind]`` (:class:`solver.flow.strip_flow.StripFlow`),
    ``analyses[kind]`` (:func:`analyse_flow`), ``stored[kind]`` the indices of the
    steps whose states go to the file, ``outlines[kind]`` their deformed outlines."""

    B: float
    W: float
    scene: dict[str, Any]
    branch: dict[str, Any]
    flows: dict[str, Any] = field(default_factory=dict)
    analyses: dict[str, dict[str, Any]] = field(default_factory=dict)
    stored: dict[str, np.ndarray] = field(default_factory=dict)
    outlines: dict[str, list[np.ndarray]] = field(default_factory=dict)
    wall_time_s: float = 0.0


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
    from solver.flow.selfsimilar import (
        collapse,
        growth_window,
        power_law_fit,
        transient_time,
    )

    r = fl.flow
    t = fl.times
    d = r.column("defect")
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
        "energy_drop": float(r.energies[0] - r.energies[-1]),
        "dissipated": float(np.sum(r.column("dissipation"))),
        "endpoint": dict(fl.endpoint),
        "reference": dict(fl.reference),
        "l_r": fl.l_r,
    }
    if fl.start.kind == "loading":
        from solver.flow.growth import analyse_growth, contact_switching

        size = fl.size["l"] if "l" in fl.size else fl.size["depth"]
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
    from solver.flow.strip_flow import (
        flow_problem_from_restart,
        loading_start,
        run_strip_flow,
        unloading_start,
    )
    from solver.scenes import strip

    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise PipelineInputError(f"--start {bad[0]!r}: expected one of {KINDS}")
    t0 = time.perf_counter()
    W = strip.W_DEFAULT if W is None else float(W)
    branch_info: dict[str, Any] = {"source": "stored branch"}
    if restart is None:
        mesh = strip.quick_mesh(W) if quick else {}
        # loading only: the branch up to its fold is all the flow needs (its end is
        # then checked by polishing, not against the bottom branch)
        only_loading = tuple(kinds) == ("loading",)
        br = strip.trace_strip(
            B, W=W, progress=progress, stop_at_fold=only_loading, **mesh
        )
        if br.restart is None or not br.events:
            raise PipelineInputError(
                f"--B {B:g}: the S-curve failed before its loading fold ({br.message})"
            )
        restart, events = br.restart, br.events
        branch_info = {
            "source": "traced",
            "status": br.status,
            "message": br.message,
            "n_points": len(br.points),
            "wall_time_s": br.wall_time_s,
        }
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
        make = loading_start if kind == "loading" else unloading_start
        start = (
            make(restart, events, d_delta=d_delta, eps=eps)
            if kind == "loading"
            else make(restart, events, d_delta=d_delta)
        )

        def cb(n, step, w, act, kind=kind):
            if progress is not None:
                progress(n, None, f"{kind} t={step.t:.3e} dt={step.dt:.1e}")
            return None

        fl = run_strip_flow(
            prob, restart, start, dt0=dt0, rate_tol=rate_tol, max_steps=max_steps,
            v_stop=v_stop, callback=cb,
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


# ---------------------------------------------------------------- file


def _padded(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    n = max(a.shape[0] for a in arrays)
    out = np.full((len(arrays), n, 2), np.nan)
    for i, a in enumerate(arrays):
        out[i, : a.shape[0]] = a
    return out, np.array([a.shape[0] for a in arrays])


def _jsonable(obj: Any) -> Any:
    from sulcus_lab.io.jsonable import jsonable

    return jsonable(obj)


def _kind_tree(run: DynamicsRun, kind: str) -> dict[str, Any]:
    fl = run.flows[kind]
    an = run.analyses[kind]
    r = fl.flow
    idx = run.stored[kind]
    pos = {s: i for i, s in enumerate(r.state_steps)}
    t = fl.times
    outline, n_out = _padded(run.outlines[kind])
    scalars = {k: v for k, v in an.items() if k not in ("collapse", "growth")}
    if "growth" in an:
        scalars["growth"] = {
            k: v for k, v in an["growth"].items() if k not in ("series", "contact")
        }
        scalars["growth"]["contact"] = {
            k: v for k, v in an["growth"]["contact"].items()
            if k != "contact_over_depth"
        }  # fmt: skip
    tree: dict[str, Any] = {
        "attrs": {
            "NX_class": "NXentry",
            "kind": kind,
            "delta": fl.start.delta,
            "delta_event": fl.start.delta_event,
            "d_delta": fl.start.d_delta,
            "eps": fl.start.eps,
            "analysis": _jsonable(scalars),
        },
        "steps": {
            "attrs": {"NX_class": "NXdata", "signal": "energy", "axes": ("t",)},
            "t": Quantity(t, TIME_UNIT),
            "dt": Quantity(np.r_[0.0, r.column("dt")], TIME_UNIT),
            "energy": Quantity(r.energies, "mu0 L_s^2", "energy (whole slab)"),
            "dissipation": Quantity(
                np.r_[0.0, r.column("dissipation")],
                "mu0 L_s^2",
                "|x_n+1 - x_n|^2_M / dt per step",
            ),
            "defect": Quantity(
                np.r_[0.0, r.column("defect")],
                "mu0 L_s^2",
                "E_n+1 + |dx|^2_M/(2 dt) - E_n (<= 0)",
            ),
            "velocity": Quantity(
                np.r_[np.nan, r.column("velocity")], f"L_s^2 / ({TIME_UNIT})"
            ),
            "newton_iterations": np.r_[0, r.column("iterations")].astype(int),
        },
        "size": {
            "attrs": {"NX_class": "NXdata", "signal": "depth", "axes": ("t",)},
            "t": Quantity(t, TIME_UNIT),
            **{k: Quantity(v, "L_s") for k, v in fl.size.items()},
            "plate_force": Quantity(fl.measures["plate_force"], "mu0 L_s"),
            "n_active_self": fl.measures["n_active_self"].astype(int),
        },
        "states": {
            "attrs": {"NX_class": "NXcollection"},
            "step": idx,
            "t": Quantity(t[idx], TIME_UNIT),
            "depth": Quantity(fl.size["depth"][idx], "L_s"),
            "w": np.array([r.states[pos[i]] for i in idx]),
            "active": np.array([r.actives[pos[i]] for i in idx]).astype(np.int8),
            "outline": Quantity(outline, "L_s", "deformed outline (x1, x2)"),
            "outline_n": n_out,
        },
        "profiles": {
            "attrs": {"NX_class": "NXcollection"},
            "X1": Quantity(fl.profile_X1, "L_s", "reference abscissa on Gamma"),
            "x": Quantity(fl.profiles, "L_s", "upper-surface positions per step"),
            "x_s": Quantity(fl.profile_s, "L_s", "fold state x_s(Delta*)"),
        },
    }  # fmt: skip
    if "growth" in an:
        g = an["growth"]["series"]
        tree["growth"] = {
            "attrs": {
                "NX_class": "NXdata",
                "signal": "Lambda",
                "axes": ("l",),
                "note": "per step n -> n+1 at l = (l_n + l_n+1)/2 "
                "(solver.flow.growth)",
            },
            "l": Quantity(g["l"], "L_s", "sulcus depth from the flow's start"),
            "t": Quantity(g["t"], TIME_UNIT),
            "Lambda": Quantity(g["Lambda"], f"L_s^2 / ({TIME_UNIT})", "d(l^2)/dt"),
            "beta_Lambda": Quantity(
                g["beta_Lambda"], "1", "1 / (2 - dln Lambda / dln l)"
            ),
            "c_eff": Quantity(g["c_eff"], "mu0", "-E'(l) / (2 l)"),
            "friction": Quantity(
                g["friction"], f"mu0 ({TIME_UNIT})", "D / (l^2 ldot^2)"
            ),
            "contact_length": Quantity(fl.size["contact_length"], "L_s"),
            "contact_over_depth": Quantity(
                an["growth"]["contact"]["contact_over_depth"], "1",
                "contact length / depth per step (index 0 = start)",
            ),
        }  # fmt: skip
    if "collapse" in an:
        c = an["collapse"]
        tree["collapse"] = {
            "attrs": {
                "NX_class": "NXcollection",
                "spread_scaled": list(c["spread_scaled"]),
                "spread_unscaled": list(c["spread_unscaled"]),
            },
            "steps": np.asarray(c["steps"], dtype=int),
            "xi": Quantity(c["xi"], "1", "X1 / l"),
            "v": Quantity(c["v"], "1", "(x - x_s) / l"),
        }
    return tree


def write_trajectory(
    path: str | os.PathLike[str], run: DynamicsRun, prov: dict[str, Any]
) -> Path:
    """Write ``run`` to ``path`` (atomically; layout in the module docstring)."""
    tree: dict[str, Any] = {
        "attrs": {
            "format": FORMAT,
            "B": run.B,
            "W": run.W,
            "aspect_ratio": 1.0 / run.W,
            "l_r": run.B ** (1.0 / 3.0),
            "length_unit": "L_s",
            "energy_unit": "mu0 L_s^2 (whole slab, per unit depth)",
            "time_unit": TIME_UNIT,
            "law": "L2 gradient flow: <dx/dt, v>_L2 = -dE[v] under J = 1 and contact",
            "metric": "consistent P2 mass matrix on the free displacement dofs",
            "scheme": "backward Euler, one Newton/active-set minimisation per step",
            "scene": _jsonable(run.scene),
            "branch": _jsonable(run.branch),
            "kinds": tuple(run.flows),
            "wall_time_s": run.wall_time_s,
        }
    }
    for kind in run.flows:
        tree[kind] = _kind_tree(run, kind)
    path = Path(path)
    write_h5(path, tree, prov)
    return path


def read_trajectory(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a ``traj.h5`` of ``sulcus-lab solve dynamics``; anything else raises a
    one-line :class:`PipelineInputError` naming the file and what was expected."""
    expected = "a traj.h5 file of `sulcus-lab solve dynamics`"
    data = read_h5(path, expected)
    fmt = data["attrs"].get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode()
    if fmt != FORMAT:
        raise PipelineInputError(
            f"{os.fspath(path)}: format {fmt!r}, expected {FORMAT!r} ({expected})"
        )
    for kind in KINDS:
        if kind in data:
            a = data[kind]["attrs"].get("analysis")
            data[kind]["analysis"] = json.loads(a) if isinstance(a, str) else a
    return data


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
    return _jsonable(out)


# ---------------------------------------------------------------- compare


def measured_widths(results: dict[str, Any], source: str) -> dict[str, Any]:
    """Per high-speed frame: time (s), whether a shadow is there, its extent along
    the raster line (mm; outline extent + one pixel, as the length is counted) and
    its mean width area/length (mm); the onset time the analysis fitted."""
    try:
        hs = results["highspeed"]
        fr = hs["frames"]
        t = np.asarray(fr["time_s"], float)
        has = np.asarray(fr["has_shadow"], bool)
        area = np.asarray(fr["area_mm2"], float)
        length = np.asarray(fr["length_mm"], float)
        onset = float(hs["nucleation_time_s"])
        px = float(hs["attrs"]["mm_per_px"])
    except KeyError as exc:
        raise PipelineInputError(
            f"{source}: no high-speed analysis (highspeed/{exc.args[0]}); the folder "
            "needs a [highspeed] record, see processed/summary.json"
        ) from None
    width = np.full(t.size, np.nan)
    outlines = hs.get("outlines", {})
    for k in range(t.size):
        o = outlines.get(f"frame_{k:05d}")
        if has[k] and o is not None:
            width[k] = float(np.ptp(np.asarray(o["outline_mm"])[:, 0])) + px
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_w = np.where(has & (length > 0), area / length, np.nan)
    return {
        "time_s": t,
        "has_shadow": has,
        "width_mm": width,
        "mean_width_mm": mean_w,
        "onset_s": onset,
        "mm_per_px": px,
    }


def fit_time_scale(
    t_meas: np.ndarray,
    w_meas: np.ndarray,
    t_model: np.ndarray,
    w_model: np.ndarray,
) -> dict[str, Any]:
    """The time scale τ (s per model time unit) minimising
    S(τ) = Σ (w_meas,i − w_model(t_i / τ))² (widths in any one unit; compare_dynamics
    passes each over its plateau), t_i the measured times after the onset
    and t_model the model times after its nucleation (w_model linear in between,
    0 before its first shadow, its last value after its end). A 1-D fit: a log grid
    over τ then a bounded Brent refinement; the standard error from the curvature,
    σ_τ² = 2 s² / S''(τ), s² = S/(n − 1). Returns τ, its error, the rms residual and
    the residuals."""
    from scipy.optimize import minimize_scalar

    tm = np.asarray(t_meas, float)
    wm = np.asarray(w_meas, float)
    ok = np.isfinite(tm) & np.isfinite(wm) & (tm >= 0)
    tm, wm = tm[ok], wm[ok]
    tmod = np.asarray(t_model, float)
    wmod = np.nan_to_num(np.asarray(w_model, float), nan=0.0)
    o = np.argsort(tmod)
    tmod, wmod = tmod[o], wmod[o]
    out: dict[str, Any] = {"n": int(tm.size), "ok": False}
    if tm.size < 3 or tmod.size < 2 or not np.any(wmod > 0):
        out["note"] = "needs >= 3 measured frames after the onset and a model shadow"
        return out

    def S(log_tau: float) -> float:
        pred = np.interp(tm / math.exp(log_tau), tmod, wmod, left=0.0)
        return float(np.sum((wm - pred) ** 2))

    span_m = max(float(tm.max()), 1e-12)
    lo = math.log(span_m / max(tmod.max(), 1e-300)) - 8.0
    hi = math.log(span_m / max(tmod[tmod > 0].min(), 1e-300)) + 2.0
    grid = np.linspace(lo, hi, 400)
    vals = np.array([S(g) for g in grid])
    j = int(np.argmin(vals))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
    res = minimize_scalar(S, bounds=(a, b), method="bounded",
                          options={"xatol": 1e-10})  # fmt: skip
    lt = float(res.x)
    tau = math.exp(lt)
    s_min = S(lt)
    n = tm.size
    s2 = s_min / max(n - 1, 1)
    # curvature in tau (not log tau), central difference
    h = 1e-3 * tau

    def S_tau(x: float) -> float:
        return S(math.log(x))

    d2 = (S_tau(tau + h) - 2 * s_min + S_tau(tau - h)) / h**2
    err = math.sqrt(2 * s2 / d2) if d2 > 0 else math.nan
    pred = np.interp(tm / tau, tmod, wmod, left=0.0)
    out.update(
        ok=True,
        tau_s=tau,
        tau_stderr_s=err,
        rms_residual_mm=float(np.sqrt(s_min / n)),
        t_s=tm.tolist(),
        measured_mm=wm.tolist(),
        fitted_mm=pred.tolist(),
        residual_mm=(wm - pred).tolist(),
        grid_log_tau=grid.tolist(),
        grid_S=vals.tolist(),
    )
    return out


def compare_dynamics(
    exp_dir: str | os.PathLike[str],
    traj: str | os.PathLike[str],
    *,
    n_rays: int = 1024,
    blur_mm: float | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    pdf: bool = False,
    progress: Callable[[int, int], None] | None = None,
    full_screen_factor: float = 4.0,
) -> dict[str, Any]:
    """Simulated shadow width along the loading flow against the high-speed record
    (module docstring). Writes ``dynamics_comparison.json`` and
    ``dynamics_comparison.png`` into ``out_dir`` (default ``DIR/processed/compare``)
    atomically and returns the summary."""
    from analysis.config import load_experiment
    from optics.horseshoe import close_tip_cavity
    from sulcus_lab.compare.caustics import shadow_history
    from sulcus_lab.compare.comparison import (
        default_out,
        full_screen_edges,
        measured_history,
        pixel_edges,
        render_states,
        trace_settings,
    )
    from sulcus_lab.compare.mapping import check_aspect_ratio
    from sulcus_lab.figures.dynamics import plot_dynamics_comparison
    from sulcus_lab.io.atomic import atomic_file
    from sulcus_lab.io.provenance import provenance

    t_start = time.perf_counter()
    exp_dir = Path(exp_dir)
    traj = Path(traj)
    data = read_trajectory(traj)
    if "loading" not in data:
        raise PipelineInputError(f"{traj}: no loading flow (group 'loading')")
    exp = load_experiment(exp_dir)
    L = exp.sample.length_mm
    check_aspect_ratio(
        float(data["attrs"]["aspect_ratio"]), L, exp.sample.thickness_mm, str(traj)
    )
    if exp.laser is None or exp.camera is None:
        raise PipelineInputError(
            f"{exp_dir / 'experiment.toml'}: [laser] and [camera] are needed to "
            "ray-trace the simulated shadow"
        )
    results_h5 = exp_dir / "processed" / "results.h5"
    hist = measured_history(results_h5)
    meas = measured_widths(read_h5(results_h5), str(results_h5))

    g = data["loading"]
    an = g["analysis"]
    st = g["states"]
    outlines = [
        np.asarray(o[:n], float) * L
        for o, n in zip(st["outline"], st["outline_n"], strict=True)
    ]
    geoms = [close_tip_cavity(o)[0] for o in outlines]
    edges, dx = pixel_edges(np.asarray(hist["x_mm"], float))
    full_edges = full_screen_edges(edges, exp.laser.center_mm, full_screen_factor)
    trace = trace_settings(exp, exp_dir, n_rays, dx if blur_mm is None else blur_mm)
    order = list(range(len(geoms)))
    rasters, x_full, _ = render_states(
        geoms, order, np.arange(len(geoms)), full_edges, trace, progress
    )
    gap = np.full(len(geoms), float(g["attrs"]["delta"]) * L)
    sh = shadow_history(x_full, rasters, gap)
    w_sim = np.asarray(sh.width_mm, float)
    t_sim = np.asarray(st["t"], float)
    fit_depth = an["fits"]["depth"]
    growth = an.get("growth", {})
    t0_sim = (
        float(fit_depth["t0"]) if fit_depth.get("ok") else float(an["nucleation_time"])
    )
    # after the nucleation; a state where the detector misses the shadow between
    # two that show it is dropped (not read as width 0)
    seen = np.isfinite(w_sim)
    first = int(np.argmax(seen)) if seen.any() else w_sim.size
    keep = (t_sim >= t0_sim) & (seen | (np.arange(w_sim.size) < first))
    t_rel_sim = np.r_[0.0, t_sim[keep] - t0_sim]
    w_rel_sim = np.r_[0.0, np.nan_to_num(w_sim[keep], nan=0.0)]
    t_rel_meas = meas["time_s"] - meas["onset_s"]
    # the growth's time course, not its amplitude: each width over its plateau (the
    # 2D section and the 3D record's widths need not agree, see "limits"; the
    # plateaus are reported). Measured plateau: median over the last third of the
    # frames with a shadow; simulated: the last stored state's width.
    sim_plateau = float(w_rel_sim[-1]) if w_rel_sim[-1] > 0 else math.nan
    fits, plateaus = {}, {"simulated_mm": sim_plateau}
    for name in ("width_mm", "mean_width_mm"):
        wm = np.asarray(meas[name], float)
        seen = np.flatnonzero(np.isfinite(wm))
        plateau = (
            float(np.median(wm[seen[-max(len(seen) // 3, 1) :]]))
            if seen.size
            else math.nan
        )
        plateaus[f"measured_{name}"] = plateau
        f_n = fit_time_scale(
            t_rel_meas, wm / plateau, t_rel_sim, w_rel_sim / sim_plateau
        )
        if f_n.get("ok"):
            f_n["rms_residual_mm"] = f_n.pop("rms_residual_mm") * plateau
            f_n["rms_residual_relative"] = f_n["rms_residual_mm"] / plateau
            for key in ("measured_mm", "fitted_mm", "residual_mm"):
                f_n[key] = (np.asarray(f_n[key]) * plateau).tolist()
        f_n["normalized_by_plateaus"] = True
        f_n["n_growth_frames"] = int(
            np.count_nonzero((t_rel_meas >= 0) & (wm > 0) & (wm < 0.9 * plateau))
        )
        fits[name] = f_n
    f = fits["width_mm"]
    lam_model = growth.get("Lambda_plateau", fit_depth.get("lam_at_half"))
    lam = None
    if f.get("ok") and lam_model is not None:
        # l^2 = lambda_model (t - t0) in L_s^2 per model time unit; tau s per unit
        lam = {
            "lambda_mm2_per_s": lam_model * L**2 / f["tau_s"],
            "lambda_stderr_mm2_per_s": lam_model * L**2 * f["tau_stderr_s"]
            / f["tau_s"] ** 2,
            "lambda_model": lam_model,
            "note": "lambda = the median of Lambda = d(l^2)/dt on the growth window "
            "(the sqrt(lambda t) law's constant only where the verdict is sqrt(t))",
        }  # fmt: skip
    summary = {
        "format": "sulcus-lab-dynamics-comparison/1",
        "experiment": exp.name,
        "trajectory": {"file": str(traj), "B": float(data["attrs"]["B"])},
        "model_time_unit": TIME_UNIT,
        "time_scale_fit": {k: v for k, v in f.items() if not k.startswith("grid")},
        "time_scale_fit_mean_width": {
            k: v for k, v in fits["mean_width_mm"].items() if not k.startswith("grid")
        },
        "lambda": lam,
        "plateau_widths": plateaus,
        "beta_depth": fit_depth.get("beta"),
        "beta_depth_stderr": fit_depth.get("beta_stderr"),
        "verdict": growth.get("verdict"),
        "simulated": {
            "t_model": t_sim.tolist(),
            "t_model_nucleation": t0_sim,
            "width_mm": [None if not np.isfinite(v) else float(v) for v in w_sim],
            "depth_L_s": np.asarray(st["depth"], float).tolist(),
            "n_rays": n_rays,
            "screen_mm": [float(full_edges[0]), float(full_edges[-1])],
        },
        "measured": {
            "time_s": meas["time_s"].tolist(),
            "onset_s": meas["onset_s"],
            "width_mm": [
                None if not np.isfinite(v) else float(v) for v in meas["width_mm"]
            ],
            "mean_width_mm": [
                None if not np.isfinite(v) else float(v) for v in meas["mean_width_mm"]
            ],
            "mm_per_px": meas["mm_per_px"],
        },  # fmt: skip
        "limits": (
            "2D plane-strain cross-section against a 3D record: the model's sulcus is "
            "infinitely long and grows in depth only; the recorded one nucleates at a "
            "point and spreads along its length, so its width at a section mixes "
            "depth growth and lengthening; the shadow width saturates at a few "
            "pixels, so few frames constrain tau"
        ),
    }
    out = Path(out_dir) if out_dir is not None else default_out(exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = plot_dynamics_comparison(out / "dynamics_comparison.png", summary, pdf=pdf)
    summary["figures"] = [str(p) for p in figs]
    summary["elapsed_s"] = time.perf_counter() - t_start
    prov = provenance(
        parameters={"n_rays": n_rays, "blur_mm": blur_mm},
        inputs=[traj, results_h5],
    )
    with atomic_file(out / "dynamics_comparison.json") as fh:
        json.dump(_jsonable({"summary": summary, "provenance": prov}), fh, indent=1)
    return summary
