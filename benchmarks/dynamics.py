"""Sulcus growth under the L² gradient flow: the exponent β of l ∝ t^β for several B,
and the cost of a trajectory against its accuracy in Δt (chart).

Family (``--part family``): for each B the loading fold on ``--quick``'s mesh
(``follow_strip(stop_at_fold=True)``: the quick-mesh continuation beyond the fold
wanders at B ≤ 1e-10, measured), then the flow at Δ = Δ_fold − dΔ from the fold state
perturbed along its tangent (:mod:`solver.flow.strip_flow`), its end polished to an
equilibrium and its stability index; recorded per B: β of the depth (and of the
contact depth / length) with standard errors on the window 3 l_r ≤ l ≤ 0.6 l_final,
t0, the transient (time to depth 3 l_r), the collapse spread, the energy checks, the
wall time. Writes ``results/dynamics.json`` and ``results/dynamics.png``.

Speed against accuracy (``--part speed``): one B, the same flow with the step control
``rate_tol`` ∈ ``--rate-tols`` against a reference run at ``--ref-rate-tol``; errors:
max |l(t) − l_ref(t)| over the reference's times from half the nucleation time to
saturation, over l_final (dominated by the nucleation time: the rise is steep), the
same with each run's own nucleation time as origin (the growth law), the nucleation
time's relative error, and |β − β_ref|; cost = wall time, steps, Newton iterations.
Writes ``results/dynamics_speed.json`` and ``results/dynamics_speed.png``.

The √t test (issue 25), each part its own record, resumable (a partial record after
every flow; a re-run skips the flows it holds; ``--max-wall-s`` caps each flow, and a
capped flow is recorded as such with what it reached):

- ``--part review``: from the recorded quick family (``results/dynamics.json``, no
  flow run): Λ = d(l²)/dt against u = l/l_f fitted to λ(1 − u)^p on the old window
  3 l_r ≤ l ≤ 0.6 l_f, and the synthetic curve that is exactly √t at small l with
  Λ = λ(1 − u)², fitted by ``power_law_fit`` on the same windows (what the window
  alone does to β) → ``results/dynamics_review.json``.
- ``--part full``: the family on the full-mesh rule (``--full-B``, default 1e-13 …
  1e-17; each loading fold followed, located and verified by the index flip on the
  continuation a few steps past it), the flow at Δ_fold − ``--full-d-delta``; the
  growth analysis (:mod:`solver.flow.growth`) on 15 l_r ≤ l ≤ 0.1 l_f beside the
  (t − t0)^β fit on the same window → ``results/dynamics_full.json`` and
  ``results/dynamics_rates.png`` (with the control).
- ``--part folds``: the loading folds of ``--full-B`` alone (traced and verified as
  in ``--part full``, no flow) → ``results/dynamics_folds.json``.
- ``--part control``: the gradient-free control (:mod:`solver.flow.halfspace_flow`):
  a seeded crease of length ``--seed-l0`` l_r (one value, or one per strain) in a
  block compressed to each ``--control-strain`` (above the crease strain: growth,
  stopped at depth ``--control-l-stop``; below: the shrinking sulcus), for each B
  of ``--control-B``, first step ``--control-dt0`` → ``results/dynamics_control.json``
  (a mesh repeat with ``--control-alpha`` other than the rule's 0.3: ``results/
  dynamics_control_alpha<a>.json``).
- ``--part unloading``: the strip's unloading flow just past the T point at
  ``--unloading-B`` (full mesh; the whole S-curve followed) → ``results/
  dynamics_unloading.json``.

High-speed comparison (``--part sample-a``): ``compare_dynamics`` of a processed
copy of the bundled sample-a (``--folder``, processed by ``sulcus-lab process``)
against ``--traj`` (a traj.h5 of ``sulcus-lab solve dynamics``): τ, λ, residual.
Writes ``results/dynamics_sample_a.json``.

    python benchmarks/dynamics.py --part family [--B 1e-8 1e-9 1e-10 1e-11]
    python benchmarks/dynamics.py --part review
    python benchmarks/dynamics.py --part full --full-B 1e-13 1e-14 --max-wall-s 1200
    python benchmarks/dynamics.py --part folds --full-B 1e-13 1e-14
    python benchmarks/dynamics.py --part control --max-wall-s 1200
    python benchmarks/dynamics.py --part unloading --unloading-B 1e-11
    python benchmarks/dynamics.py --part speed [--speed-B 1e-8]
    python benchmarks/dynamics.py --part sample-a --traj T.h5 --folder DIR
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np
from _record import Run

from solver.flow.strip_flow import (
    flow_problem_from_restart,
    loading_start,
    run_strip_flow,
)
from solver.protocol import StepFailure
from solver.scenes import strip
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.pipeline.dynamics import analyse_flow

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def fold_branch(B: float):
    t0 = time.perf_counter()
    br = strip.follow_strip(B, stop_at_fold=True, **strip.quick_mesh())
    if not any(e["kind"] == "fold" for e in br.events):
        raise RuntimeError(f"B={B:g}: no loading fold ({br.message})")
    return br, time.perf_counter() - t0


def one_flow(br, rate_tol: float, d_delta: float, eps: float, dt0: float):
    prob = flow_problem_from_restart(br.restart)
    start = loading_start(br.restart, br.events, d_delta=d_delta, eps=eps)
    t0 = time.perf_counter()
    fl = run_strip_flow(prob, br.restart, start, dt0=dt0, rate_tol=rate_tol)
    return fl, time.perf_counter() - t0


def family(args) -> dict:
    runs = []
    for B in args.B:
        br, t_trace = fold_branch(B)
        fl, t_flow = one_flow(br, args.rate_tol, args.d_delta, args.eps, args.dt0)
        an = analyse_flow(fl)
        fits = an["fits"]
        rec = {
            "B": B,
            "l_r": fl.l_r,
            "n_unknowns": fl.n_unknowns,
            "delta_fold": fl.start.delta_event,
            "delta": fl.start.delta,
            "beta_depth": fits["depth"].get("beta"),
            "beta_depth_stderr": fits["depth"].get("beta_stderr"),
            "fit_depth": {k: v for k, v in fits["depth"].items() if k != "model"},
            "beta_contact_length": fits["contact_length"].get("beta"),
            "beta_contact_length_stderr": fits["contact_length"].get("beta_stderr"),
            "transient_time": an["transient_time"],
            "nucleation_time": an["nucleation_time"],
            "final_depth": float(fl.size["depth"][-1]),
            "final_depth_over_l_r": float(fl.size["depth"][-1] / fl.l_r),
            "collapse_spread_scaled": an["collapse"]["spread_scaled"],
            "collapse_spread_unscaled": an["collapse"]["spread_unscaled"],
            "energy_inequality_ok": an["energy_inequality_ok"],
            "energy_monotone": an["energy_monotone"],
            "max_defect": an["max_defect"],
            "end_index": an["reference"]["index"],
            "end_n_active_self": an["reference"]["n_active_self"],
            "end_polish_u_max": an["endpoint"]["u_max"],
            "status": an["status"],
            "n_steps": an["n_steps"],
            "n_rejected": an["n_rejected"],
            "wall_time_trace_s": t_trace,
            "wall_time_flow_s": t_flow,
            "load_average": list(os.getloadavg()),
            "series": {"t": fl.times, "depth": fl.size["depth"]},
        }
        runs.append(rec)
        # a partial record after every B (a long family survives an interruption)
        partial = args.out / "dynamics.partial.json"
        args.out.mkdir(parents=True, exist_ok=True)
        with atomic_file(partial) as fh:
            json.dump(jsonable({"complete": False, "runs": runs}), fh)
        print(
            f"B={B:.0e}: beta={rec['beta_depth']} ± {rec['beta_depth_stderr']}, "
            f"n={fits['depth']['n']}, transient={rec['transient_time']}, "
            f"flow {t_flow:.0f} s",
            flush=True,
        )
    return {"runs": runs}


def speed(args) -> dict:
    br, _ = fold_branch(args.speed_B)
    ref, t_ref = one_flow(br, args.ref_rate_tol, args.d_delta, args.eps, args.dt0)
    an_ref = analyse_flow(ref)
    f_ref = an_ref["fits"]["depth"]
    t_r, l_r = ref.times, ref.size["depth"]
    lf = float(l_r[-1])
    t_lo = an_ref["nucleation_time"] * 0.5
    t_sat = float(t_r[int(np.argmax(l_r >= 0.99 * lf))])
    m = (t_r >= t_lo) & (t_r <= t_sat)
    pts = []
    for rt in args.rate_tols:
        fl, wall = one_flow(br, rt, args.d_delta, args.eps, args.dt0)
        an = analyse_flow(fl)
        l_i = np.interp(t_r[m], fl.times, fl.size["depth"])
        err = float(np.max(np.abs(l_i - l_r[m])) / lf)
        # the growth after nucleation, each run's own nucleation time as origin
        tn, tn_ref = an["nucleation_time"], an_ref["nucleation_time"]
        s_ref = t_r[m] - tn_ref
        ok = s_ref >= 0
        l_al = np.interp(tn + s_ref[ok], fl.times, fl.size["depth"])
        err_al = float(np.max(np.abs(l_al - l_r[m][ok])) / lf)
        b = an["fits"]["depth"].get("beta")
        pts.append({
            "rate_tol": rt,
            "wall_time_s": wall,
            "n_steps": an["n_steps"],
            "n_newton": an["n_newton"],
            "n_rejected": an["n_rejected"],
            "depth_error_rel": err,
            "aligned_depth_error_rel": err_al,
            "nucleation_time_error_rel": abs(tn - tn_ref) / tn_ref,
            "beta": b,
            "beta_error": None if b is None or f_ref.get("beta") is None
            else abs(b - f_ref["beta"]),
            "nucleation_time": an["nucleation_time"],
            "load_average": list(os.getloadavg()),
        })  # fmt: skip
        print(f"rate_tol={rt}: err={err:.3e}, steps={an['n_steps']}, {wall:.0f} s")
    return {
        "B": args.speed_B,
        "reference": {
            "rate_tol": args.ref_rate_tol,
            "wall_time_s": t_ref,
            "n_steps": an_ref["n_steps"],
            "beta": f_ref.get("beta"),
            "beta_stderr": f_ref.get("beta_stderr"),
            "nucleation_time": an_ref["nucleation_time"],
            "t_range_of_error": [t_lo, t_sat],
        },
        "points": pts,
        "error": "max |l(t) - l_ref(t)| / l_final over the reference's times from half "
        "the nucleation time to 99 % saturation (l = sulcus depth); aligned: the same "
        "with each run's own nucleation time (fastest depth growth) as time origin; "
        "nucleation time error relative to the reference's",
    }


def sample_a(args) -> dict:
    from sulcus_lab.compare.dynamics import compare_dynamics

    if args.traj is None or args.folder is None:
        raise SystemExit("--part sample-a needs --traj and --folder")
    s = compare_dynamics(args.folder, args.traj, n_rays=args.n_rays)
    keep = (
        "experiment",
        "trajectory",
        "time_scale_fit",
        "time_scale_fit_mean_width",
        "lambda",
        "plateau_widths",
        "beta_depth",
        "beta_depth_stderr",
        "limits",
    )
    return {k: s[k] for k in keep}


def plot_family(path: Path, rec: dict) -> None:
    from sulcus_lab.figures.dynamics import plot_growth_family

    runs = [
        {
            "B": r["B"],
            "t": r["series"]["t"],
            "depth": r["series"]["depth"],
            "fit": r["fit_depth"],
            "l_r": r["l_r"],
            "transient_time": r["transient_time"]
            if r["transient_time"] is not None
            else np.nan,
        }
        for r in rec["runs"]
    ]
    plot_growth_family(path, runs)


def plot_speed(path: Path, rec: dict) -> None:
    from sulcus_lab.figures.dynamics import plot_speed_accuracy

    plot_speed_accuracy(path, rec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--part",
        choices=(
            "family",
            "speed",
            "sample-a",
            "review",
            "full",
            "folds",
            "control",
            "unloading",
            "collapse",
        ),
        required=True,
    )
    ap.add_argument("--full-B", type=float, nargs="+",
                    default=[1e-13, 1e-14, 1e-15, 1e-16, 1e-17])  # fmt: skip
    ap.add_argument("--full-d-delta", type=float, default=5e-4)
    ap.add_argument("--full-alpha", type=float, default=0.3)
    ap.add_argument("--flow-tol-rel", type=float, default=FLOW_TOL_REL,
                    help="full: each step's Newton tolerance relative to its "
                    "driving force (not the default: a record of its own)")  # fmt: skip
    ap.add_argument("--redo-B", type=float, nargs="+", default=None,
                    help="full: run these B again even where recorded")  # fmt: skip
    ap.add_argument("--max-wall-s", type=float, default=1800.0)
    ap.add_argument("--max-steps", type=int, default=4000)
    ap.add_argument("--control-B", type=float, nargs="+", default=[1e-9])
    ap.add_argument("--control-strain", type=float, nargs="+", default=[0.42, 0.33])
    ap.add_argument("--seed-l0", type=float, nargs="+", default=[20.0])
    ap.add_argument("--control-l-stop", type=float, default=0.3)
    ap.add_argument("--seed-ramp-steps", type=int, default=4)
    ap.add_argument("--control-alpha", type=float, default=0.3)
    ap.add_argument("--control-dt0", type=float, default=1e-7)
    ap.add_argument("--unloading-B", type=float, default=1e-11)
    ap.add_argument("--traj", type=Path, default=None)
    ap.add_argument("--folder", type=Path, default=None)
    ap.add_argument("--n-rays", type=int, default=2048)
    ap.add_argument("--B", type=float, nargs="+", default=[1e-8, 1e-9, 1e-10, 1e-11])
    ap.add_argument("--speed-B", type=float, default=1e-8)
    ap.add_argument("--rate-tols", type=float, nargs="+", default=[0.4, 0.2, 0.1, 0.05])
    ap.add_argument("--ref-rate-tol", type=float, default=0.025)
    ap.add_argument("--rate-tol", type=float, default=0.1)
    ap.add_argument("--d-delta", type=float, default=2e-3)
    ap.add_argument("--eps", type=float, default=EPS_DEFAULT)
    ap.add_argument("--dt0", type=float, default=1e-6)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    if len(args.seed_l0) not in (1, len(args.control_strain)):
        ap.error(
            f"--seed-l0: expected 1 or {len(args.control_strain)} values (one per "
            f"--control-strain), got {len(args.seed_l0)}"
        )
    run = Run.start(__file__, argv)
    if args.part in NEW_PARTS:
        return new_part(run, args)
    body = {"family": family, "speed": speed, "sample-a": sample_a}[args.part](args)
    record = {
        "mesh": "quick (strip.quick_mesh)",
        "flow": {
            "d_delta": args.d_delta,
            "eps": args.eps,
            "dt0": args.dt0,
            "rate_tol": args.rate_tol,
            "scheme": "backward Euler, L2 metric (consistent P2 mass)",
            "time_unit": "eta L_s^2/mu0",
        },  # fmt: skip
        **body,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    name = {"family": "dynamics", "speed": "dynamics_speed"}.get(
        args.part, "dynamics_sample_a"
    )
    run.write_json(args.out / f"{name}.json", jsonable(record))
    (args.out / "dynamics.partial.json").unlink(missing_ok=True)
    if args.part == "family":
        plot_family(args.out / "dynamics.png", record)
    elif args.part == "speed":
        plot_speed(args.out / "dynamics_speed.png", record)
    print(f"wrote {args.out / (name + '.json')}")
    return 0


# ---------------------------------------------------------------- the sqrt(t) test

NOT_DATA = ("left the model", "failed")  # run statuses that are no data points
FLOW_TOL_REL = 1e-6  # gradient_flow's default: the step tolerance / driving force
EPS_DEFAULT = 1e-3  # the start's kick along the fold's critical mode (--eps)
NEW_PARTS = ("review", "full", "folds", "control", "unloading", "collapse")
FULL_LO_FACTOR, FULL_HI_FRACTION = 15.0, 0.1


def _synthetic(lam: float, l_f: float, l_start: float, p: float = 2.0, n: int = 400):
    """l(t) with d(l²)/dt = lam (1 − l/l_f)^p from l_start (exact √t at small l),
    sampled at n log-spaced times up to 99.5 % of l_f."""
    from scipy.integrate import solve_ivp

    def rhs(_t, y):
        return [lam * max(1.0 - y[0] / l_f, 0.0) ** p / (2.0 * y[0])]

    def full(_t, y):
        return y[0] - 0.995 * l_f

    full.terminal = True
    t_end = 50.0 * l_f**2 / lam
    sol = solve_ivp(
        rhs,
        [0.0, t_end],
        [l_start],
        events=full,
        dense_output=True,
        rtol=1e-10,
        atol=1e-14 * l_f,
    )
    ts = np.geomspace(max(sol.t[1], 1e-12 * t_end), sol.t[-1], n)
    return ts, sol.sol(ts)[0]


def review(args) -> dict:
    from solver.flow.growth import growth_rates, saturation_fit
    from solver.flow.selfsimilar import power_law_fit

    src = json.loads((args.out / "dynamics.json").read_text())
    rows = []
    for r in src["runs"]:
        t = np.asarray(r["series"]["t"], float)
        l = np.asarray(r["series"]["depth"], float)
        lr, lf = r["l_r"], float(l[-1])
        g = growth_rates(t, l)
        sat = saturation_fit(g["l"], g["Lambda"], lf, 3.0 * lr, u_max=0.6)
        lam = sat.get("lam", math.nan)
        ts, ls = _synthetic(lam, lf, 1e-3 * lr)
        syn = power_law_fit(ts, ls, 3.0 * lr, 0.6 * lf)
        ts2, ls2 = _synthetic(lam, lf, 1e-6 * lf)
        syn_best = power_law_fit(ts2, ls2, 1e-4 * lf, 0.6 * lf)
        f = r["fit_depth"]
        rows.append(
            {
                "B": r["B"],
                "l_r": lr,
                "l_f": lf,
                "l_f_over_l_r": lf / lr,
                "n_unknowns": r["n_unknowns"],
                "end_n_active_self": r["end_n_active_self"],
                "beta_measured": f.get("beta"),
                "beta_t0_zero": f.get("beta_t0_zero"),
                "n_window": f.get("n"),
                "window_l_ratio": f["l_hi"] / f["l_lo"],
                "t0": f.get("t0"),
                "Lambda_law": {
                    k: sat.get(k) for k in ("lam", "p", "rms_log_residual", "n")
                },
                "Lambda_max": float(np.nanmax(g["Lambda"])),
                "beta_synthetic": syn.get("beta"),
                "beta_synthetic_t0_zero": syn.get("beta_t0_zero"),
                "beta_synthetic_from_1e-4_l_f": syn_best.get("beta"),
                "beta_synthetic_from_1e-4_l_f_t0_zero": syn_best.get("beta_t0_zero"),
            }
        )
        print(
            f"B={r['B']:.0e}: measured {f.get('beta'):.3f}, synthetic "
            f"{syn.get('beta'):.3f}, Lambda ~ {lam:.3f}(1-u)^{sat.get('p'):.2f}"
        )
    lf = np.array([x["l_f"] for x in rows])
    typical = np.median(lf)
    odd = [x["B"] for x in rows if x["l_f"] > 1.5 * typical]
    return {
        "source": "results/dynamics.json (quick mesh, recorded series)",
        "window": "3 l_r <= l <= 0.6 l_f (the recorded fits' window)",
        "synthetic": "d(l^2)/dt = lam (1 - l/l_f)^2, lam fitted per B, from 1e-3 l_r; "
        "fitted by power_law_fit on the same window; beta_synthetic_from_1e-4_l_f: "
        "the same curve on 1e-4 l_f <= l <= 0.6 l_f (the most a 0.6 l_f top allows)",
        "runs": rows,
        "off_family": odd,
        "off_family_note": "runs whose final depth is > 1.5x the median l_f: another "
        "end state on the quick mesh (fewer self-contact nodes, larger Lambda), not "
        "a point of the growth law",
    }


def _verify_fold(br, max_steps: int = 15) -> dict:
    """The loading fold located, index 0 on the branch before it and >= 1 on the
    pendant branch past it (:func:`strip.resume_strip` from the fold point,
    ``max_steps`` continuation steps: the corners at the fold take several). The
    located fold point is one end of the search's bracket, on either side of the
    fold (its index and the event's ``index_sides`` are recorded), so it is not
    counted among the points before it: at B = 1e-14 it is the end past the fold,
    index 1, which made "index up to it" 1 and the flip unverified."""
    folds = [e for e in br.events if e["kind"] == "fold"]
    iL = int(folds[0]["point_index"])
    before = [int(p.index) for p in br.points[:iL]]
    more = strip.resume_strip(br.restart, iL, max_steps=max_steps, max_wall_s=600.0)
    after = [int(p.index) for p in more.points[1:]]
    return {
        "point_index": iL,
        "delta_fold": float(br.restart.delta[iL]),
        "detail": folds[0].get("detail", ""),
        "index_before_max": max(before) if before else None,
        "index_at_fold_point": int(br.points[iL].index),
        "index_sides": folds[0].get("index_sides"),
        "index_after": after,
        "resume_message": more.message,
        "flips": bool(before and max(before) == 0 and after and max(after) >= 1),
    }


def _growth_record(an: dict, fl) -> dict:
    g = an["growth"]
    keep = {k: v for k, v in g.items() if k not in ("series", "contact")}
    keep["contact"] = {
        k: v for k, v in g["contact"].items() if k != "contact_over_depth"
    }
    s = dict(g["series"])
    s["contact_over_depth"] = g["contact"]["contact_over_depth"][1:]
    return {"growth": keep, "series": s}


def _raw(fl, l) -> dict:
    """The flow's own series (kept in the partial record before the analysis, so
    that a failed analysis loses no flow)."""
    r = fl.flow
    return {
        "t": fl.times,
        "l": l,
        "energy": r.energies,
        "dissipation": r.column("dissipation"),
        "dt": r.column("dt"),
        "contact_length": fl.size["contact_length"],
        "n_active_self": fl.measures["n_active_self"],
    }


def _partial(args, name: str, body: dict) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out / f"{name}.partial.json") as fh:
        json.dump(jsonable({"complete": False, **body}), fh)


def _resume(args, name: str) -> list[dict]:
    """The runs recorded so far: the partial record of an interrupted run, else
    the finished record (a re-run with more B or strains adds to it)."""
    for p in (args.out / f"{name}.partial.json", args.out / f"{name}.json"):
        if p.exists():
            return json.loads(p.read_text()).get("runs", [])
    return []


def _full_mesh_fold_branch(args, B: float):
    """The full-mesh branch up to its loading fold at ``B`` and its wall time (s)."""
    t0 = time.perf_counter()
    br = strip.follow_strip(
        B, stop_at_fold=True, alpha=args.full_alpha, max_wall_s=args.max_wall_s
    )
    return br, time.perf_counter() - t0


def _full_name(args) -> str:
    """The full family's record: ``dynamics_full`` on the full-mesh rule's α = 0.3,
    else a mesh of its own, ``dynamics_full_alpha<a>``."""
    a, tr = args.full_alpha, args.flow_tol_rel
    name = "dynamics_full" if a == 0.3 else f"dynamics_full_alpha{a:g}"
    name = name if tr == FLOW_TOL_REL else f"{name}_tolrel{tr:g}"
    return name + _eps_suffix(args)


def _eps_suffix(args) -> str:
    """The records of a start kicked by another ε along the fold's critical mode
    (``--eps``, default 1e-3) carry ``_eps<ε>``."""
    return "" if args.eps == EPS_DEFAULT else f"_eps{args.eps:g}"


def full_family(args) -> dict:
    name = _full_name(args)
    redo = set(args.redo_B or [])
    runs = [r for r in _resume(args, name) if r["B"] not in redo]
    done = {r["B"] for r in runs}
    for B in args.full_B:
        if B in done:
            continue
        br, t_trace = _full_mesh_fold_branch(args, B)
        if not any(e["kind"] == "fold" for e in br.events):
            runs.append(
                {
                    "B": B,
                    "status": "no fold",
                    "message": br.message,
                    "wall_time_trace_s": t_trace,
                }
            )
            _partial(args, name, {"runs": runs})
            continue
        ver = _verify_fold(br)
        prob = flow_problem_from_restart(br.restart)
        start = loading_start(
            br.restart, br.events, d_delta=args.full_d_delta, eps=args.eps
        )
        t1 = time.perf_counter()
        try:
            fl = run_strip_flow(
                prob,
                br.restart,
                start,
                dt0=args.dt0,
                rate_tol=args.rate_tol,
                max_steps=args.max_steps,
                max_wall_s=args.max_wall_s,
                tol_rel=args.flow_tol_rel,
            )
        except StepFailure as exc:
            runs.append(
                {
                    "B": B,
                    "status": "failed",
                    "message": str(exc),
                    "fold": ver,
                    "wall_time_trace_s": t_trace,
                }
            )
            _partial(args, name, {"runs": runs})
            continue
        t_flow = time.perf_counter() - t1
        _partial(args, name, {"runs": runs, "raw": _raw(fl, fl.size["l"])})
        an = analyse_flow(fl, FULL_LO_FACTOR, FULL_HI_FRACTION)
        f = an["fits"]["l"]
        rec = {
            "B": B,
            "l_r": fl.l_r,
            "n_unknowns": fl.n_unknowns,
            "alpha": args.full_alpha,
            "fold": ver,
            "delta": fl.start.delta,
            "d_delta": fl.start.d_delta,
            "newton_tol": prob.newton_tol(),
            "status": an["status"],
            "message": an["message"],
            "n_steps": an["n_steps"],
            "n_rejected": an["n_rejected"],
            "l_f": an["l_f"],
            "l_f_over_l_r": an["l_f_over_l_r"],
            "saturated": an["status"] == "equilibrium",
            "fit_t0": {k: v for k, v in f.items() if k != "model"},
            "collapse_spread_scaled": an["collapse"]["spread_scaled"],
            "collapse_spread_unscaled": an["collapse"]["spread_unscaled"],
            "collapse_spread_scaled_law": an["collapse"].get("spread_scaled_law"),
            "collapse_l_law_over_l": an["collapse"].get("l_law_over_l"),
            # the window's mean collapsed profile (v1, v2 against ξ = X1/l), for the
            # collapse across B
            "collapse_mean": {
                "xi": an["collapse"]["xi"],
                "v": np.mean(an["collapse"]["v"], axis=0)
                if len(an["collapse"]["v"])
                else [],
            },
            "energy_inequality_ok": an["energy_inequality_ok"],
            "energy_inequality_ok_in_window": an.get("energy_inequality_ok_in_window"),
            "energy_violations": an["energy_violations"],
            "end_index": an["reference"]["index"],
            "end_n_active_self": an["reference"]["n_active_self"],
            "overlap": an["overlap"],
            "deepest_X1_max": an["deepest_X1_max"],
            "wall_time_trace_s": t_trace,
            "wall_time_flow_s": t_flow,
            "load_average": list(os.getloadavg()),
            **_growth_record(an, fl),
        }
        runs.append(rec)
        _partial(args, name, {"runs": runs})
        w = rec["growth"]["window"]
        print(
            f"B={B:.0e}: {rec['status']}, l_f/l_r={rec['l_f_over_l_r']:.0f}, "
            f"beta_Lambda median {w.get('median')}, window "
            f"{w['covered_decades']:.2f} dec, verdict {rec['growth']['verdict']}, "
            f"flow {t_flow:.0f} s",
            flush=True,
        )
    return {
        "window": f"{FULL_LO_FACTOR:g} l_r <= l <= {FULL_HI_FRACTION:g} l_f",
        "mesh": "full-mesh rule (strip_mesh: h_min = l_r/10, alpha r)",
        "runs": runs,
    }


def folds(args) -> dict:
    """The loading fold of each ``--full-B`` on the full-mesh rule, traced as the
    full family traces it and verified by the index flip (:func:`_verify_fold`),
    without the flow (the full record's folds at B = 1e-13 and 1e-14 were recorded
    before the verification resumed the continuation past the fold)."""
    runs = _resume(args, "dynamics_folds")
    done = {r["B"] for r in runs}
    for B in args.full_B:
        if B in done:
            continue
        br, t_trace = _full_mesh_fold_branch(args, B)
        rec = {"B": B, "n_unknowns": br.n_unknowns, "wall_time_trace_s": t_trace}
        if not any(e["kind"] == "fold" for e in br.events):
            rec.update(status="no fold", message=br.message)
        else:
            t1 = time.perf_counter()
            rec.update(status="fold", fold=_verify_fold(br))
            rec["wall_time_verify_s"] = time.perf_counter() - t1
        rec["load_average"] = list(os.getloadavg())
        runs.append(rec)
        _partial(args, "dynamics_folds", {"runs": runs})
        f = rec.get("fold", {})
        print(
            f"B={B:.0e}: {rec['status']}, index before {f.get('index_before_max')}, "
            f"after {f.get('index_after')}, flips {f.get('flips')}",
            flush=True,
        )
    return {
        "mesh": "full-mesh rule (strip_mesh: h_min = l_r/10, alpha r)",
        "alpha": args.full_alpha,
        "runs": runs,
    }


def _control_name(args) -> str:
    """The control's record: ``dynamics_control``, or with ``--control-alpha``
    other than the rule's 0.3 a mesh repeat of its own,
    ``dynamics_control_alpha<a>``."""
    a = args.control_alpha
    return "dynamics_control" if a == 0.3 else f"dynamics_control_alpha{a:g}"


def control(args) -> dict:
    from solver.flow.growth import analyse_growth, contact_switching
    from solver.flow.halfspace_flow import (
        block_flow_problem,
        run_block_flow,
        seed_crease,
    )
    from solver.flow.selfsimilar import power_law_fit

    # a failed flow is run again (the code may have changed since); the rest kept
    runs = [r for r in _resume(args, _control_name(args)) if r["status"] != "failed"]
    done = {(r["B"], r["strain"]) for r in runs}
    seeds = list(args.seed_l0)
    if len(seeds) == 1:
        seeds = seeds * len(args.control_strain)
    cases = [
        (B, eps, seed)
        for eps, seed in zip(args.control_strain, seeds, strict=True)
        for B in args.control_B
    ]
    for B, eps, seed in cases:
        if (B, eps) in done:
            continue
        l_r = B ** (1.0 / 3.0)
        L0 = seed * l_r
        lam = 1.0 - eps
        prob = block_flow_problem(B, seed_mouth=L0, alpha=args.control_alpha)
        t0 = time.perf_counter()
        try:
            w0, a0 = seed_crease(prob, lam, L0, ramp_steps=args.seed_ramp_steps)
        except StepFailure as exc:
            runs.append({"B": B, "strain": eps, "seed_L0": L0, "status": "failed",
                         "message": str(exc), "n_unknowns": prob.size})  # fmt: skip
            _partial(args, _control_name(args), {"runs": runs})
            print(f"control eps={eps}, B={B:.0e}: seed failed: {exc}", flush=True)
            continue
        t_seed = time.perf_counter() - t0
        fl = run_block_flow(
            prob,
            lam,
            w0,
            a0,
            L0=L0,
            l_stop=args.control_l_stop,
            dt0=args.control_dt0,
            rate_tol=args.rate_tol,
            max_steps=args.max_steps,
            max_wall_s=args.max_wall_s,
            v_stop=1e-9,
        )
        t_flow = time.perf_counter() - t0 - t_seed
        r = fl.flow
        l = fl.size["depth"]
        shrinking = bool(l[-1] < l[0])
        l_lo, l_hi = FULL_LO_FACTOR * l_r, 0.1 * fl.block
        if shrinking:
            l_lo, l_hi = 3.0 * l_r, float(l[0])
        _partial(args, _control_name(args), {"runs": runs, "raw": _raw(fl, l)})
        g = analyse_growth(
            fl.times,
            l,
            l_lo=l_lo,
            l_hi=l_hi,
            energy=r.energies,
            dissipation=r.column("dissipation"),
            dt=r.column("dt"),
            shrinking=shrinking,
        )
        g["contact"] = contact_switching(
            fl.measures["n_active_self"], l, fl.size["contact_length"]
        )
        # the fit beside beta_Lambda, from the first step (the seed sits at t = 0)
        fit = None if shrinking else power_law_fit(fl.times[1:], l[1:], l_lo, l_hi)
        rec = {
            "B": B,
            "strain": eps,
            "stretch": lam,
            "l_r": l_r,
            "seed_L0": L0,
            "block": fl.block,
            "n_unknowns": fl.n_unknowns,
            "shrinking": shrinking,
            "status": r.status,
            "message": r.message,
            "n_steps": len(r.steps),
            "n_rejected": r.n_rejected,
            "l_start": float(l[0]),
            "l_end": float(l[-1]),
            "t_end": float(fl.times[-1]),
            "energy_inequality_ok": r.energy_ok,
            "fit_t0": None
            if fit is None
            else {k: v for k, v in fit.items() if k != "model"},
            "wall_time_seed_s": t_seed,
            "wall_time_flow_s": t_flow,
            "load_average": list(os.getloadavg()),
            **_growth_record({"growth": g}, fl),
        }
        runs.append(rec)
        _partial(args, _control_name(args), {"runs": runs})
        w = g["window"]
        print(
            f"control eps={eps}: {r.status} ({r.message}), l {l[0]:.3g} -> "
            f"{l[-1]:.3g}, beta_Lambda median {w.get('median')}, "
            f"{w['covered_decades']:.2f} dec, {g['verdict']}, {t_flow:.0f} s",
            flush=True,
        )
    return {
        "scene": "block [0,1]^2 (lengths in the block side), uniform compression, "
        "skin and self-contact, seeded crease (solver.flow.halfspace_flow)",
        "mesh_alpha": args.control_alpha,
        "runs": runs,
    }


def unloading(args) -> dict:
    from solver.flow.growth import analyse_growth, contact_switching
    from solver.flow.strip_flow import unloading_start

    B = args.unloading_B
    t0 = time.perf_counter()
    br = strip.follow_strip(B, max_wall_s=args.max_wall_s, stop_past_unloading=0.002)
    t_trace = time.perf_counter() - t0
    prob = flow_problem_from_restart(br.restart)
    start = unloading_start(br.restart, br.events, d_delta=args.full_d_delta)
    t1 = time.perf_counter()
    fl = run_strip_flow(
        prob,
        br.restart,
        start,
        dt0=args.dt0,
        rate_tol=args.rate_tol,
        max_steps=args.max_steps,
        max_wall_s=args.max_wall_s,
    )
    t_flow = time.perf_counter() - t1
    r = fl.flow
    n_self = fl.measures["n_active_self"]
    gone = np.flatnonzero(n_self == 0)
    k = int(gone[0]) if gone.size else len(n_self)
    # L = depth above the end state while the self-contact lasts
    L = (fl.reference["h"] - fl.size["h"])[:k]
    t = fl.times[:k]
    l_r = fl.l_r
    g = analyse_growth(
        t,
        L,
        l_lo=3.0 * l_r,
        l_hi=float(L[0]),
        energy=r.energies[:k],
        dissipation=r.column("dissipation")[: k - 1],
        dt=r.column("dt")[: k - 1],
        shrinking=True,
    )
    g["contact"] = contact_switching(n_self[:k], L, fl.size["contact_length"][:k])
    t_v = float(fl.times[k]) if gone.size else math.nan
    return {
        "B": B,
        "l_r": l_r,
        "n_unknowns": fl.n_unknowns,
        "delta_event": start.delta_event,
        "delta": start.delta,
        "status": r.status,
        "message": r.message,
        "n_steps": len(r.steps),
        "vanishing_time": t_v,
        "L_start": float(L[0]) if L.size else None,
        "energy_inequality_ok": r.energy_ok,
        "wall_time_trace_s": t_trace,
        "wall_time_flow_s": t_flow,
        "series_t0_minus_t": (t_v - t).tolist() if gone.size else None,
        "series_L": L.tolist(),
        **_growth_record({"growth": g}, fl),
    }


def _full_mesh_records(args) -> list[tuple[str, float]]:
    """(record name, α) of the full family's records at this ``--eps``: the rule's
    ``dynamics_full`` (α = 0.3) first, then its mesh repeats
    ``dynamics_full_alpha<a>`` (finished or partial), finest last."""
    sfx = _eps_suffix(args)
    found = {f"dynamics_full{sfx}": 0.3}
    for p in args.out.glob("dynamics_full_alpha*.json"):
        name = p.name.removesuffix(".json").removesuffix(".partial")
        if "_tolrel" in name:  # a tolerance repeat, not a mesh repeat
            continue
        if sfx and not name.endswith(sfx) or not sfx and "_eps" in name:
            continue  # another start
        found[name] = float(name.removesuffix(sfx).removeprefix("dynamics_full_alpha"))
    return sorted(found.items(), key=lambda kv: -kv[1])


def collapse_across_B(args) -> dict:
    """The collapse across B: each valid full-family run's window-mean collapsed
    profile v(ξ) = (x − x_s)/l against ξ = X1/l (``collapse_mean`` of
    ``dynamics_full*.json``; runs that left the model are not data points), their
    spread across B per component (the RMS deviation from the mean over B, over
    the max |mean|: the within-B ``collapse_spread_scaled``'s definition) and the
    largest pairwise difference; chart ``dynamics_collapse.png`` (and the growth-rate
    chart ``dynamics_rates.png`` redrawn from the same records)."""
    from sulcus_lab.figures.dynamics import plot_collapse_across_B

    curves, xi = [], None
    meshes = _full_mesh_records(args)
    for name, mesh in ((n, f"α={a:g}") for n, a in meshes):
        p = args.out / f"{name}.json"
        if not p.exists():
            continue
        for r in json.loads(p.read_text()).get("runs", []):
            cm = r.get("collapse_mean")
            if r.get("status") in NOT_DATA or not cm or not len(cm["v"]):
                continue
            xi = np.asarray(cm["xi"], float)
            curves.append(
                {
                    "label": f"B={r['B']:.0e}, {mesh}",
                    "B": r["B"],
                    "mesh": mesh,
                    "source": f"{name}.json",
                    "v": np.asarray(cm["v"], float),
                    "within_B_spread_scaled": r.get("collapse_spread_scaled"),
                    "within_B_spread_scaled_law": r.get("collapse_spread_scaled_law"),
                }
            )
    if len(curves) < 2:
        raise SystemExit("collapse: fewer than two valid full-family runs recorded")
    V = np.stack([c["v"] for c in curves])  # (k, n_grid, 2)
    mean = V.mean(axis=0)
    spread, pair_max = [], []
    for c in range(2):
        s = float(np.max(np.abs(mean[:, c])))
        spread.append(float(np.sqrt(np.mean((V[:, :, c] - mean[:, c]) ** 2)) / s))
        d = np.abs(V[:, None, :, c] - V[None, :, :, c]).max(axis=2)
        pair_max.append(float(d.max() / s))
    plot_collapse_across_B(
        args.out / f"dynamics_collapse{_eps_suffix(args)}.png", xi, curves, spread
    )
    return {
        "definition": "v = (x - x_s)/l against xi = X1/l, mean over each run's growth "
        "window; spread = RMS over B and xi of v - mean_B(v) over max|mean_B(v)| per "
        "component (x1, x2); pair_max = the largest |v_a - v_b| over max|mean|",
        "xi": xi,
        "runs": [
            {k: v for k, v in c.items() if k != "v"} | {"v": c["v"]} for c in curves
        ],
        "spread_across_B": spread,
        "pair_max_across_B": pair_max,
    }


def rates_chart(args) -> None:
    from sulcus_lab.figures.dynamics import plot_growth_rates

    runs = []
    names = []
    for name, a in _full_mesh_records(args):
        names.append((name, False, "" if a == 0.3 else f", α={a:g}"))
    names.append(("dynamics_control", True, ""))
    for name, control_, mesh in names:
        p = args.out / f"{name}.json"
        if not p.exists():
            p = args.out / f"{name}.partial.json"
        if not p.exists():
            continue
        for r in json.loads(p.read_text()).get("runs", []):
            if "series" not in r or r.get("shrinking"):
                continue
            if r.get("status") in NOT_DATA:
                continue
            g = r["growth"]
            label = (
                f"control ε={r['strain']:g}, B={r['B']:.0e}"
                if control_
                else f"B={r['B']:.0e}{mesh}"
            )
            runs.append(
                {
                    "label": label,
                    "l_r": r["l_r"],
                    "l_f": None if control_ else r["l_f"],
                    "Lambda_plateau": g.get("Lambda_plateau_by_l")
                    or g.get("Lambda_plateau"),
                    "l_lo": g["window"]["l_lo"],
                    "l_hi": g["window"]["l_hi"],
                    "series": r["series"],
                    "control": control_,
                }
            )
    if runs:
        plot_growth_rates(args.out / f"dynamics_rates{_eps_suffix(args)}.png", runs)


def new_part(run, args) -> int:
    body = {
        "review": review,
        "full": full_family,
        "folds": folds,
        "control": control,
        "unloading": unloading,
        "collapse": collapse_across_B,
    }[args.part](args)
    name = {
        "control": _control_name,
        "full": _full_name,
        "collapse": lambda a: f"dynamics_collapse{_eps_suffix(a)}",
    }.get(args.part, lambda a: f"dynamics_{a.part}")(args)
    record = {
        "benchmark": name,
        "flow": {
            "dt0": args.dt0,
            "rate_tol": args.rate_tol,
            "eps": args.eps,
            "max_wall_s_per_flow": args.max_wall_s,
            "max_steps": args.max_steps,
            "scheme": "backward Euler, L2 metric (consistent P2 mass)",
            "time_unit": "eta L_s^2/mu0",
        },
        **body,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / f"{name}.json", jsonable(record))
    (args.out / f"{name}.partial.json").unlink(missing_ok=True)
    if args.part in ("full", "control", "collapse"):
        rates_chart(args)
    print(f"wrote {args.out / (name + '.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
