"""Sulcus growth under the L² gradient flow: the exponent β of l ∝ t^β for several B,
and the cost of a trajectory against its accuracy in Δt (chart).

Family (``--part family``): for each B the loading fold on ``--quick``'s mesh
(``trace_strip(stop_at_fold=True)``: the quick-mesh continuation beyond the fold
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

High-speed comparison (``--part sample-a``): ``compare_dynamics`` of a processed
copy of the bundled sample-a (``--folder``, processed by ``sulcus-lab process``)
against ``--traj`` (a traj.h5 of ``sulcus-lab solve dynamics``): τ, λ, residual.
Writes ``results/dynamics_sample_a.json``.

    python benchmarks/dynamics.py --part family [--B 1e-8 1e-9 1e-10 1e-11]
    python benchmarks/dynamics.py --part speed [--speed-B 1e-8]
    python benchmarks/dynamics.py --part sample-a --traj T.h5 --folder DIR
"""

from __future__ import annotations

import argparse
import json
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
from solver.scenes import strip
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.pipeline.dynamics import analyse_flow

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def fold_branch(B: float):
    t0 = time.perf_counter()
    br = strip.trace_strip(B, stop_at_fold=True, **strip.quick_mesh())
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
            "beta_contact_depth": fits["contact_depth"].get("beta"),
            "beta_contact_depth_stderr": fits["contact_depth"].get("beta_stderr"),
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
    from sulcus_lab.pipeline.dynamics import compare_dynamics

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
    ap.add_argument("--part", choices=("family", "speed", "sample-a"), required=True)
    ap.add_argument("--traj", type=Path, default=None)
    ap.add_argument("--folder", type=Path, default=None)
    ap.add_argument("--n-rays", type=int, default=2048)
    ap.add_argument("--B", type=float, nargs="+", default=[1e-8, 1e-9, 1e-10, 1e-11])
    ap.add_argument("--speed-B", type=float, default=1e-8)
    ap.add_argument("--rate-tols", type=float, nargs="+", default=[0.4, 0.2, 0.1, 0.05])
    ap.add_argument("--ref-rate-tol", type=float, default=0.025)
    ap.add_argument("--rate-tol", type=float, default=0.1)
    ap.add_argument("--d-delta", type=float, default=2e-3)
    ap.add_argument("--eps", type=float, default=1e-3)
    ap.add_argument("--dt0", type=float, default=1e-6)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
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


if __name__ == "__main__":
    raise SystemExit(main())
