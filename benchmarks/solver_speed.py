"""Benchmark: the strip diagram's cost and answers per linear solver and per mesh.

    python benchmarks/solver_speed.py [--quick] [--out DIR]

One run measures, on the same meshes and with the same continuation code:

* the baseline — SuperLU with SciPy's default settings (COLAMD ordering, partial
  pivoting; the solver option ``superlu-colamd``, this project's former solver) —
  against the symmetric-indefinite LDLᵀ backends (``pardiso``: oneMKL PARDISO;
  ``superlu``: SuperLU in symmetric mode), full mesh (h_min = l_r/10) at B = 1e-7
  and 1e-11: wall and CPU time, factorizations per point, peak memory, how the
  stability index was decided, and the diagram difference to the baseline (fold Δ
  and strain, the event list);
* the speed-accuracy chart: the loading-fold strain's difference from the finest
  mesh against wall time per diagram, one point per mesh (quick, l_r/3, l_r/5,
  l_r/10, l_r/20) and per linear solver, at B = 1e-11.

Each case runs in its own subprocess (its peak resident memory is its own), with
the machine's speed measured just before and after it (``machine_speed_ms``: a fixed
SciPy workload; the shared machine's speed drifts by up to 3x within an hour), and
the comparison gives the speed-up both as measured and at equal machine speed.
``--quick``: B = 1e-7 only, quick mesh and l_r/3, all three solvers (a few minutes);
written to ``solver_speed_quick.json``/``.png``. Results record the exact command
line, machine and versions.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _record import Run, load_average, machine_speed_ms, save_figure

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("superlu-colamd", "pardiso", "superlu")
BASELINE = "superlu-colamd"
EVENT_TOL = 1e-6  # events are the same: kinds, reversal flags, Delta within this


def run_case(B: float, solver: str, mesh: str) -> dict:
    """One diagram (in this process): timings, counts and answers."""
    from solver.allocator import keep_freed_memory
    from solver.scenes import strip

    keep_freed_memory()  # as the run will: the speed workload sees the same heap
    opts = strip.quick_mesh() if mesh == "quick" else {"h_min_factor": float(mesh)}
    speed_before = machine_speed_ms()
    t0, c0 = time.perf_counter(), time.process_time()
    br = strip.trace_strip(B, linear_solver=solver, keep_restart=False, **opts)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    speed_after = machine_speed_ms()
    an = strip.analyse_branch(br)
    st = br.stats
    idx = st["index_from"]
    n_idx = max(sum(idx.values()), 1)
    return {
        "B": B,
        "solver": solver,
        "mesh": mesh,
        "unknowns": br.n_unknowns,
        "status": br.status,
        "message": br.message,
        "wall_s": wall,
        "cpu_s": cpu,
        "machine_speed_ms": [speed_before, speed_after],
        "points": len(br.points),
        "factorizations": st["n_factorizations"],
        "factorizations_per_point": st["n_factorizations"] / max(len(br.points), 1),
        "analyses": st["n_analyses"],
        "rejected_steps": st["n_rejected"],
        "index_from": idx,
        "index_decided_by_inertia": idx["inertia"] / n_idx,
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "load_average_at_end": load_average(),
        "estimated_corners": sum(
            "estimated" in str(e.get("detail", "")) for e in br.events
        ),
        "loading_fold": an["loading_fold"],
        "unloading": an["unloading"],
        "events": [
            {"kind": e["kind"], "Delta": e["Delta"], "reverses": bool(e["reverses"])}
            for e in br.events
        ],
    }


def _subprocess_case(B: float, solver: str, mesh: str) -> dict:
    cmd = [sys.executable, __file__, "--case", repr(B), solver, mesh]
    print("  running", " ".join(cmd[2:]), flush=True)
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        return {"B": B, "solver": solver, "mesh": mesh, "error": out.stderr[-2000:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _speed_normalized(base: dict, r: dict) -> float | None:
    """The wall-time ratio base / r with each time divided by the machine-speed
    workload's time around it (``machine_speed_ms``, mean of before and after)."""
    try:
        sb = float(np.mean(base["machine_speed_ms"]))
        sr = float(np.mean(r["machine_speed_ms"]))
        return (base["wall_s"] / sb) / (r["wall_s"] / sr)
    except (KeyError, TypeError, ZeroDivisionError):
        return None


def diagram_difference(a: dict, b: dict) -> dict:
    """Differences of case b from case a: fold Δ and strain, events."""
    fa, fb = a.get("loading_fold"), b.get("loading_fold")
    ea, eb = a.get("events", []), b.get("events", [])
    same_kinds = [(e["kind"], e["reverses"]) for e in ea] == [
        (e["kind"], e["reverses"]) for e in eb
    ]
    d_ev = (
        max((abs(x["Delta"] - y["Delta"]) for x, y in zip(ea, eb, strict=True)),
            default=0.0)
        if same_kinds
        else None
    )  # fmt: skip
    ua, ub = a.get("unloading") or {}, b.get("unloading") or {}
    return {
        "fold_Delta": None if not (fa and fb) else fb["Delta"] - fa["Delta"],
        "fold_strain": None if not (fa and fb) else fb["strain_X0"] - fa["strain_X0"],
        "same_event_kinds": same_kinds,
        "same_events": bool(same_kinds and d_ev is not None and d_ev <= EVENT_TOL),
        "n_events": [len(ea), len(eb)],
        "max_event_Delta_difference": d_ev,
        "unloading_Delta": (None if not (ua and ub) else ub["Delta"] - ua["Delta"]),
    }


def _chart(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in record["ladder"] if r.get("loading_fold")]
    ref = record["reference"]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    markers = {"pardiso": "o", "superlu": "s", "superlu-colamd": "^"}
    for solver in SOLVERS:
        rr = [r for r in rows if r["solver"] == solver]
        if not rr:
            continue
        err = [max(abs(r["loading_fold"]["strain_X0"] - ref), 1e-9) for r in rr]
        ax.loglog([r["wall_s"] for r in rr], err, markers[solver], label=solver)
        for r, e in zip(rr, err, strict=True):
            ax.annotate(str(r["mesh"]), (r["wall_s"], e), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")  # fmt: skip
    ax.set_xlabel("wall time per diagram (s)")
    ax.set_ylabel("|fold strain − finest mesh| (floored at 1e-9)")
    ax.set_title(f"strip, B = {record['chart_B']:g}: speed against accuracy")
    ax.legend(title="linear solver (label: mesh)")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="B = 1e-7, coarse meshes")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--case", nargs=3, metavar=("B", "SOLVER", "MESH"),
                    help=argparse.SUPPRESS)  # fmt: skip
    args = ap.parse_args(argv)
    if args.case:
        B, solver, mesh = args.case
        print(json.dumps(run_case(float(B), solver, mesh), default=float))
        return 0
    from solver.linsolve import available_backends

    run = Run.start(__file__, argv)
    solvers = [s for s in SOLVERS if s in available_backends()]
    if args.quick:
        comparisons = [(1e-7, "3")]
        chart_B, meshes, ref_mesh = 1e-7, ["quick", "3"], "3"
    else:
        comparisons = [(1e-7, "10"), (1e-11, "10")]
        chart_B, meshes, ref_mesh = 1e-11, ["quick", "3", "5", "10", "20"], "20"
    cases: dict[tuple, dict] = {}

    def case(B, solver, mesh):
        key = (B, solver, mesh)
        if key not in cases:
            cases[key] = _subprocess_case(B, solver, mesh)
        return cases[key]

    comparison = []
    for B, mesh in comparisons:
        base = case(B, BASELINE, mesh)
        for solver in solvers:
            r = case(B, solver, mesh)
            comparison.append(
                {
                    "B": B,
                    "mesh": mesh,
                    "solver": solver,
                    "wall_s": r.get("wall_s"),
                    "speedup_vs_baseline": (
                        base["wall_s"] / r["wall_s"] if "wall_s" in r else None
                    ),
                    "cpu_ratio_vs_baseline": (
                        base["cpu_s"] / r["cpu_s"] if "cpu_s" in r else None
                    ),
                    "speedup_at_equal_machine_speed": _speed_normalized(base, r),
                    "difference_from_baseline": diagram_difference(base, r),
                }
            )
    ladder = [case(chart_B, "pardiso", m) for m in meshes]
    ladder += [case(chart_B, s, "quick") for s in solvers if s != "pardiso"]
    ladder += [case(chart_B, s, c[1]) for c in comparisons if c[0] == chart_B
               for s in solvers]  # fmt: skip
    ladder = list({(r["solver"], r["mesh"]): r for r in ladder}.values())
    ref_case = case(chart_B, "pardiso", ref_mesh)
    ref = (ref_case.get("loading_fold") or {}).get("strain_X0", np.nan)
    record = {
        "benchmark": "solver_speed",
        "mode": "quick" if args.quick else "full",
        "baseline": BASELINE,
        "comparison": comparison,
        "chart_B": chart_B,
        "reference_mesh": ref_mesh,
        "reference": ref,
        "ladder": ladder,
        "cases": list(cases.values()),
        "note": (
            "one run per case on a shared 2-core machine; ratios are measured in "
            "this run (the baseline and the new solver on the same meshes)"
        ),
    }
    name = "solver_speed_quick" if args.quick else "solver_speed"
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / f"{name}.json", record, indent=2)
    _chart(record, args.out / f"{name}.png")
    for c in comparison:
        d = c["difference_from_baseline"]
        print(
            f"B={c['B']:g} {c['solver']:>15}: wall {c['wall_s']:.1f} s, "
            f"speed-up {c['speedup_vs_baseline']:.2f}x, fold dDelta {d['fold_Delta']}, "
            f"d strain {d['fold_strain']}, same events {d['same_events']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
