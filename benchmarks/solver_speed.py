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

``--part ladder [--ref-commit C]``: the B = 1e-11 PARDISO diagram on every mesh
(quick, l_r/3, 5, 10, 20), this tree's and commit C's alternating, and their
speed-against-accuracy chart (``solver_speed_ladder.json``/``.png``). ``--part
threads``: PARDISO factorizations and solves of the full-mesh KKT matrix with 1
and 2 MKL threads in alternation (``solver_speed_threads.json``).

``--part precision --ref-commit C``: how well the diagram's events are determined
by the correctors' tolerance: the B = 1e-11 full-mesh PARDISO diagram of this tree
and of commit C, each at the strip's NEWTON_TOL (1e-9) and ten times below, and
the events' largest Δ differences between the four (``solver_speed_precision.json``):
a difference between two codes at one tolerance is within what the tolerance
determines when it is no larger than one code's own between the two tolerances.

``--part profile [--ref-commit C] [--repeats N]``: the B = 1e-11 full-mesh PARDISO
diagram's wall time by phase (:class:`PhaseTimer`: PARDISO analysis, factorization
and solves, the bulk/skin/KKT assembly, low-rank updates, and on whose behalf —
step corrector, tangent, corner and fold location, recording a point), written to
``solver_speed_profile.json``/``.png``; with ``--ref-commit`` the solver of commit C
(extracted by ``git archive`` into a temporary folder, first on PYTHONPATH) runs
alternately with this tree's, and the record compares the two: speed-up as
measured and at equal machine speed, and the diagram difference (fold Δ, events).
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
#: issue 29's measurement of the code then on main (commit, wall s of the B = 1e-11
#: full-mesh diagram): a profile against that commit gives this tree's time in
#: the issue's units (its 44 s times the measured ratio)
ISSUE_29_REF = ("9762432", 44.0)


def _follow(strip_module):
    """The strip's diagram function of the solver being timed: ``follow_strip``,
    or ``trace_strip`` in a --ref-commit older than the rename (issue 26)."""
    fn = getattr(strip_module, "follow_strip", None)
    return fn if fn is not None else strip_module.trace_strip


def run_case(B: float, solver: str, mesh: str) -> dict:
    """One diagram (in this process): timings, counts and answers."""
    from solver.allocator import keep_freed_memory
    from solver.scenes import strip

    keep_freed_memory()  # as the run will: the speed workload sees the same heap
    opts = strip.quick_mesh() if mesh == "quick" else {"h_min_factor": float(mesh)}
    speed_before = machine_speed_ms()
    t0, c0 = time.perf_counter(), time.process_time()
    br = _follow(strip)(B, linear_solver=solver, keep_restart=False, **opts)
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


def _code_env(code: Path | None) -> dict[str, str]:
    """This process's environment, with the folder ``code`` (holding another
    commit's ``solver`` package) first on PYTHONPATH when given."""
    import os

    env = dict(os.environ)
    if code is not None:
        env["PYTHONPATH"] = os.pathsep.join(
            [str(code)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
        )
    return env


def _json_subprocess(flags: list[str], code: Path | None, what: dict) -> dict:
    """This script with the hidden ``flags`` (one case) in a subprocess, with the
    solver of ``code`` (a folder holding a ``solver`` package, first on PYTHONPATH)
    or this tree's: the JSON line it prints last, or ``what`` with the error."""
    cmd = [sys.executable, __file__, *flags]
    print("  running", " ".join(flags), "with", code or "this tree", flush=True)
    out = subprocess.run(
        cmd, capture_output=True, text=True, check=False, env=_code_env(code)
    )
    if out.returncode != 0:
        return {**what, "error": out.stderr[-2000:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _subprocess_case(
    B: float, solver: str, mesh: str, code: Path | None = None
) -> dict:
    return _json_subprocess(["--case", repr(B), solver, mesh], code,
                            {"B": B, "solver": solver, "mesh": mesh})  # fmt: skip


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
    unlocated = [
        sum(e["kind"] == "fold" and e["reverses"] for e in ev) for ev in (ea, eb)
    ]  # a fold event "reverses" when not located
    return {
        "unlocated_folds": unlocated,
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


# ------------------------------------------------------------ profile by phase

#: (module prefix, attribute path, phase, kind). Leaves are where the time is
#: spent (PARDISO, assembly); contexts say on whose behalf (the outermost context
#: on the call stack owns a leaf's time). Names missing from a tree (another
#: commit: before and after the continuation package) are skipped.
PHASES = (
    ("solver.linsolve", "PardisoLDLT.analyse_upper", "symbolic analysis", "leaf"),
    ("solver.linsolve", "PardisoLDLT.factor_upper", "factorization", "leaf"),
    ("solver.linsolve", "PardisoLDLT.solve", "solves", "leaf"),
    ("solver.mixed", "MixedProblem.gradient", "assembly: bulk gradient", "leaf"),
    ("solver.mixed", "MixedProblem.hessian_data", "assembly: bulk Hessian", "leaf"),
    ("solver.skin", "SkinOnState.gradient", "assembly: skin gradient", "leaf"),
    ("solver.mixed", "MixedProblem.hessian_parts", "assembly: bulk Hessian", "leaf"),
    ("solver.mixed", "MixedProblem.hessian_half_parts", "assembly: bulk Hessian",
     "leaf"),
    ("solver.kkt", "FixedKKT.data", "assembly: KKT values", "leaf"),
    ("solver.kkt", "FixedKKT.data_parts", "assembly: KKT values", "leaf"),
    ("solver.kkt", "FixedKKT.data_parts_upper", "assembly: KKT values", "leaf"),
    ("solver.kkt", "_LowRank.build", "low-rank updates", "leaf"),
    ("solver.continuation", "_Run._corner_ahead", "corner location", "context"),
    ("solver.continuation", "_locate_corner", "corner location", "context"),
    ("solver.continuation", "_cross_corner", "corner location", "context"),
    ("solver.continuation", "locate_corner", "corner location", "context"),
    ("solver.continuation", "cross_corner", "corner location", "context"),
    ("solver.continuation", "_Run._accept_corner", "corner location", "context"),
    ("solver.continuation", "_Run._fold", "fold location", "context"),
    ("solver.continuation", "_Run._fold_before_corner", "fold location", "context"),
    ("solver.continuation", "_Run._predict_correct", "step corrector", "context"),
    ("solver.continuation", "_Run._tangent_into", "step tangent", "context"),
    ("solver.continuation", "_Run.accept", "record point (measures, index)",
     "context"),
)  # fmt: skip
OTHER = "continuation and Python overhead"


class PhaseTimer:
    """Wall time by (context, leaf) phase from wrappers around the functions of
    :data:`PHASES`: a leaf's time excludes the wrapped calls inside it; the
    context is the outermost one on the stack ("top level" when none)."""

    def __init__(self) -> None:
        self.table: dict[tuple[str, str], float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[list] = []  # [name, kind, child_time]

    def wrap(self, fn, name: str, kind: str):
        import functools

        @functools.wraps(fn)
        def timed(*a, **k):
            frame = [name, kind, 0.0]
            self._stack.append(frame)
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                self._stack.pop()
                ctx = next((f[0] for f in self._stack + [frame]
                            if f[1] == "context"), "top level")  # fmt: skip
                leaf = name if kind == "leaf" else "own Python"
                key = (ctx, leaf)
                self.table[key] = self.table.get(key, 0.0) + dt - frame[2]
                self.calls[name] = self.calls.get(name, 0) + 1
                if self._stack:
                    self._stack[-1][2] += dt

        return timed

    def install(self) -> list[str]:
        """Wrap every function of :data:`PHASES` found in the loaded modules
        (each class or module attribute once); returns the ones not found."""
        missing = []
        for prefix, path, name, kind in PHASES:
            head, _, meth = path.rpartition(".")
            found = False
            seen: set[int] = set()
            for mname, mod in list(sys.modules.items()):
                if mod is None or not (
                    mname == prefix or mname.startswith(prefix + ".")
                ):
                    continue
                owner = getattr(mod, head, None) if head else mod
                if owner is None or id(owner) in seen:
                    continue
                fn = getattr(owner, meth, None)
                if fn is None or getattr(fn, "_phase_wrapped", False):
                    found = found or fn is not None
                    continue
                seen.add(id(owner))
                w = self.wrap(fn, name, kind)
                w._phase_wrapped = True
                setattr(owner, meth, w)
                found = True
            if not found:
                missing.append(path)
        return missing

    def summary(self, total: float) -> dict:
        by_leaf: dict[str, float] = {}
        by_ctx: dict[str, float] = {}
        for (ctx, leaf), t in self.table.items():
            by_leaf[leaf] = by_leaf.get(leaf, 0.0) + t
            by_ctx[ctx] = by_ctx.get(ctx, 0.0) + t
        rest = total - sum(self.table.values())
        by_leaf[OTHER] = by_leaf.pop("own Python", 0.0) + rest
        by_ctx["top level"] = by_ctx.get("top level", 0.0) + rest
        return {
            "wall_s": total,
            "by_phase_s": dict(sorted(by_leaf.items(), key=lambda kv: -kv[1])),
            "by_context_s": dict(sorted(by_ctx.items(), key=lambda kv: -kv[1])),
            "by_context_and_phase_s": [
                {"context": c, "phase": p, "s": t}
                for (c, p), t in sorted(self.table.items(), key=lambda kv: -kv[1])
            ],
            "calls": self.calls,
        }


def run_profile_case(B: float, mesh: str) -> dict:
    """The diagram of :func:`run_case` (PARDISO) with :class:`PhaseTimer`'s
    wrappers: the same answers, plus the wall time by phase."""
    import solver.continuation  # noqa: F401  (load the modules to wrap)
    import solver.kkt  # noqa: F401
    import solver.linsolve  # noqa: F401
    import solver.mixed  # noqa: F401
    import solver.skin  # noqa: F401
    from solver.allocator import keep_freed_memory
    from solver.scenes import strip

    keep_freed_memory()
    timer = PhaseTimer()
    missing = timer.install()
    opts = strip.quick_mesh() if mesh == "quick" else {"h_min_factor": float(mesh)}
    speed_before = machine_speed_ms()
    load_before = load_average()
    t0, c0 = time.perf_counter(), time.process_time()
    br = _follow(strip)(B, linear_solver="pardiso", keep_restart=False, **opts)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    speed_after = machine_speed_ms()
    an = strip.analyse_branch(br)
    st = br.stats
    return {
        "B": B,
        "solver": "pardiso",
        "mesh": mesh,
        "unknowns": br.n_unknowns,
        "status": br.status,
        "wall_s": wall,
        "cpu_s": cpu,
        "machine_speed_ms": [speed_before, speed_after],
        "load_average": [load_before, load_average()],
        "points": len(br.points),
        "factorizations": st["n_factorizations"],
        "analyses": st["n_analyses"],
        "profile": timer.summary(wall),
        "not_wrapped": missing,
        "loading_fold": an["loading_fold"],
        "unloading": an["unloading"],
        "events": [
            {"kind": e["kind"], "Delta": e["Delta"], "reverses": bool(e["reverses"])}
            for e in br.events
        ],
    }


def _ref_tree(commit: str, into: Path) -> Path:
    """The ``solver`` package of ``commit`` extracted (``git archive``) into
    ``into``, for a before/after in one run (the tree's own files untouched)."""
    full = subprocess.run(
        ["git", "rev-parse", "--verify", commit + "^{commit}"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )  # fmt: skip
    sha = full.stdout.strip()
    arch = subprocess.run(["git", "archive", sha, "solver"], cwd=ROOT,
                          capture_output=True, check=True)  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(into)], input=arch.stdout, check=True)
    return into


def _profile_subprocess(B: float, mesh: str, code: Path | None) -> dict:
    """:func:`run_profile_case` in a subprocess (:func:`_json_subprocess`)."""
    return _json_subprocess(["--profile-case", repr(B), mesh], code,
                            {"B": B, "mesh": mesh})  # fmt: skip


def _mean_phases(rows: list[dict]) -> dict[str, float]:
    keys = {k for r in rows for k in r["profile"]["by_phase_s"]}
    return {
        k: float(np.mean([r["profile"]["by_phase_s"].get(k, 0.0) for r in rows]))
        for k in sorted(keys)
    }


def _mean_contexts(rows: list[dict]) -> dict[str, float]:
    keys = {k for r in rows for k in r["profile"]["by_context_s"]}
    return {
        k: float(np.mean([r["profile"]["by_context_s"].get(k, 0.0) for r in rows]))
        for k in sorted(keys)
    }


def _profile_chart(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [(g, record["phases_mean_s"][g]) for g in ("ref", "new")
              if g in record["phases_mean_s"]]  # fmt: skip
    phases = list(groups[-1][1])
    fig, ax = plt.subplots(figsize=(7.0, 1.2 + 0.9 * len(groups)))
    for row, (_g, ph) in enumerate(groups):
        left = 0.0
        for i, k in enumerate(phases):
            v = ph.get(k, 0.0)
            ax.barh(row, v, left=left, color=plt.cm.tab20(i % 20),
                    label=k if row == len(groups) - 1 else None)  # fmt: skip
            left += v
    labels = {"ref": f"before ({(record.get('ref_commit') or '')[:8]})", "new": "after"}
    ax.set_yticks(range(len(groups)), [labels[g] for g, _ in groups])
    ax.set_xlabel("wall time (s, mean of the runs, shared machine)")
    ax.set_title(f"strip B = {record['B']:g}, h_min = l_r/{record['mesh']}: by phase")
    ax.legend(fontsize=6, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.35))
    fig.tight_layout()
    save_figure(fig, path, dpi=120, bbox_inches="tight")


def profile_main(args, run: Run) -> int:
    """``--part profile``: the B = 1e-11 full-mesh diagram by phase (this tree,
    and ``--ref-commit``'s solver alternating with it), its answers compared."""
    import tempfile

    B, mesh = 1e-11, "10"
    runs: dict[str, list[dict]] = {"new": []}
    with tempfile.TemporaryDirectory() as tmp:
        ref = None
        if args.ref_commit:
            ref = _ref_tree(args.ref_commit, Path(tmp))
            runs["ref"] = []
        for _ in range(max(args.repeats, 1)):
            if ref is not None:
                runs["ref"].append(_profile_subprocess(B, mesh, ref))
            runs["new"].append(_profile_subprocess(B, mesh, None))
    bad = [r for rr in runs.values() for r in rr if "error" in r]
    if bad:
        print(bad[0]["error"], file=sys.stderr)
        return 1
    record = {
        "benchmark": "solver_speed_profile",
        "B": B,
        "mesh": mesh,
        "ref_commit": args.ref_commit,
        "runs": runs,
        "wall_s": {g: [r["wall_s"] for r in rr] for g, rr in runs.items()},
        "phases_mean_s": {g: _mean_phases(rr) for g, rr in runs.items()},
        "note": (
            "wall time by phase from wrappers (PhaseTimer); leaves exclude the "
            "wrapped calls inside them; one process on a shared 2-core machine"
        ),
    }
    ph = record["phases_mean_s"]
    ctx = {g: _mean_contexts(rr) for g, rr in runs.items()}
    record["contexts_mean_s"] = ctx
    record["phase_table"] = [
        {"phase": k, "new_s": ph["new"].get(k, 0.0),
         "ref_s": ph["ref"].get(k) if "ref" in ph else None}
        for k in sorted(ph["new"], key=lambda k: -ph["new"][k])
    ]  # fmt: skip
    record["context_table"] = [
        {"context": k, "new_s": ctx["new"].get(k, 0.0),
         "ref_s": ctx["ref"].get(k) if "ref" in ctx else None}
        for k in sorted(ctx["new"], key=lambda k: -ctx["new"][k])
    ]  # fmt: skip
    if "ref" in runs:
        a, b = runs["ref"], runs["new"]
        diffs = [diagram_difference(x, y) for x, y in zip(a, b, strict=True)]
        record["comparison"] = {
            "speedup_measured": float(np.mean([r["wall_s"] for r in a])
                                      / np.mean([r["wall_s"] for r in b])),
            "speedup_at_equal_machine_speed": float(np.mean(
                [_speed_normalized(x, y) for x in a for y in b])),
            "difference_from_ref": diffs,
            "wall_s_mean": {g: float(np.mean([r["wall_s"] for r in rr]))
                            for g, rr in runs.items()},
            "machine_speed_ms_mean": {
                g: float(np.mean([r["machine_speed_ms"] for r in rr]))
                for g, rr in runs.items()
            },
            "same_events_all": all(d["same_events"] for d in diffs),
            "max_abs_fold_Delta_difference": max(abs(d["fold_Delta"]) for d in diffs),
            "max_event_Delta_difference": max(
                d["max_event_Delta_difference"] for d in diffs
            ),
            "new_wall_s_at_ref_machine_speed": [
                y["wall_s"] * float(np.mean(x["machine_speed_ms"]))
                / float(np.mean(y["machine_speed_ms"]))
                for x, y in zip(a, b, strict=True)
            ],
            "factorizations_mean": {g: float(np.mean([r["factorizations"]
                                                      for r in rr]))
                                    for g, rr in runs.items()},
        }  # fmt: skip
        c = record["comparison"]
        if str(args.ref_commit).startswith(ISSUE_29_REF[0]):
            c["new_wall_s_in_issue_29_units"] = (
                ISSUE_29_REF[1] * c["wall_s_mean"]["new"] / c["wall_s_mean"]["ref"]
            )
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / "solver_speed_profile.json", record, indent=1)
    _profile_chart(record, args.out / "solver_speed_profile.png")
    for g, ph in record["phases_mean_s"].items():
        print(g, "wall", record["wall_s"][g])
        for k, v in sorted(ph.items(), key=lambda kv: -kv[1]):
            print(f"   {k:40s} {v:7.2f} s")
    if "comparison" in record:
        c = record["comparison"]
        print("speed-up", c["speedup_measured"], "at equal machine speed",
              c["speedup_at_equal_machine_speed"])  # fmt: skip
        for d in c["difference_from_ref"]:
            print("  fold dDelta", d["fold_Delta"], "same events", d["same_events"],
                  "max event dDelta", d["max_event_Delta_difference"])  # fmt: skip
    return 0


# ------------------------------------------------------- PARDISO thread count


def run_threads_case(rounds: int, reps: int) -> dict:
    """PARDISO numeric factorizations and solves of the strip's full-mesh KKT
    matrix (B = 1e-11, at the horseshoe start state), with oneMKL set to 1 and to
    2 threads in alternation (``rounds`` rounds of ``reps`` calls each): ms per
    factorization and per solve, with the load average around each round."""
    from solver.allocator import keep_freed_memory
    from solver.linsolve import _pardiso_fn
    from solver.scenes.strip import StripParams
    from solver.scenes.strip.horseshoe import bend_into_horseshoe

    keep_freed_memory()
    prob = StripParams(B=1e-11, linear_solver="pardiso").problem()
    w, lam, act, _ = bend_into_horseshoe(prob)
    prob.factorize_at(w, lam, act)  # the analysis, once
    from pypardiso.pardiso_wrapper import PyPardisoSolver

    mkl = PyPardisoSolver().libmkl
    values = prob._kkt_values(w, np.asarray(act, dtype=bool))
    rhs = np.random.default_rng(0).standard_normal(prob.size)
    out: dict[str, list] = {"1": [], "2": []}
    assert _pardiso_fn() is not None
    for _ in range(rounds):
        for nt in (1, 2):
            mkl.MKL_Set_Num_Threads(nt)
            load0 = load_average()[0]
            tf, ts = [], []
            for _ in range(reps):
                t0 = time.perf_counter()
                prob.kkt.factor(values)
                tf.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                prob.kkt.solve(act, rhs)
                ts.append(time.perf_counter() - t0)
            out[str(nt)].append({
                "factor_ms_median": 1e3 * float(np.median(tf)),
                "factor_ms_min": 1e3 * float(np.min(tf)),
                "solve_ms_median": 1e3 * float(np.median(ts)),
                "solve_ms_min": 1e3 * float(np.min(ts)),
                "load_1min": [load0, load_average()[0]],
            })  # fmt: skip
    mkl.MKL_Set_Num_Threads(1)
    return {"unknowns": prob.size, "rounds": rounds, "reps": reps, "threads": out}


def threads_main(args, run: Run) -> int:
    """``--part threads``: :func:`run_threads_case` in a subprocess, recorded."""
    cmd = [sys.executable, __file__, "--threads-case", "6", "20"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        print(out.stderr[-2000:], file=sys.stderr)
        return 1
    case = json.loads(out.stdout.strip().splitlines()[-1])
    summary = {
        nt: {
            k: float(np.median([r[k] for r in rows]))
            for k in ("factor_ms_median", "solve_ms_median")
        }
        for nt, rows in case["threads"].items()
    }
    record = {
        "benchmark": "solver_speed_threads",
        "B": 1e-11,
        "mesh": "10",
        "case": case,
        "median_over_rounds": summary,
        "factor_ratio_2_over_1": summary["2"]["factor_ms_median"]
        / summary["1"]["factor_ms_median"],
        "solve_ratio_2_over_1": summary["2"]["solve_ms_median"]
        / summary["1"]["solve_ms_median"],
        "note": (
            "oneMKL PARDISO with 1 and 2 OpenMP threads in alternation in one "
            "process on the shared 2-core machine; the default stays 1 thread "
            "unless MKL_NUM_THREADS is set"
        ),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / "solver_speed_threads.json", record, indent=1)
    print(json.dumps(summary), "factor 2/1:", record["factor_ratio_2_over_1"])
    return 0


# ------------------------------------------------- speed against accuracy, PARDISO

LADDER_MESHES = ("quick", "3", "5", "10", "20")


def _ladder_chart(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    styles = {"ref": ("^", f"before ({(record.get('ref_commit') or '')[:8]})"),
              "new": ("o", "after (this tree)")}  # fmt: skip
    for g, rows in record["ladder"].items():
        ref = record["reference"][g]
        rr = [r for r in rows if r.get("loading_fold")]
        err = [max(abs(r["loading_fold"]["strain_X0"] - ref), 1e-9) for r in rr]
        t = [r["wall_s_at_first_machine_speed"] for r in rr]
        ax.loglog(t, err, styles[g][0], label=styles[g][1])
        for r, x, e in zip(rr, t, err, strict=True):
            ax.annotate(str(r["mesh"]), (x, e), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
    ax.set_xlabel("wall time per diagram (s, at the run's first machine speed)")
    ax.set_ylabel("|fold strain − finest mesh| (floored at 1e-9)")
    ax.set_title(f"strip, B = {record['B']:g}, PARDISO: speed against accuracy")
    ax.legend(title="code (label: mesh l_r/…)")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def ladder_main(args, run: Run) -> int:
    """``--part ladder``: the B = 1e-11 PARDISO diagram on every mesh of
    :data:`LADDER_MESHES`, this tree's (and ``--ref-commit``'s, alternating), the
    speed-against-accuracy chart of the two redrawn; wall times are also given at
    equal machine speed (scaled to the first case's ``machine_speed_ms``)."""
    import tempfile

    B = 1e-11
    groups = {"new": None}
    ladder: dict[str, list[dict]] = {"new": []}
    with tempfile.TemporaryDirectory() as tmp:
        if args.ref_commit:
            groups = {"ref": _ref_tree(args.ref_commit, Path(tmp)), "new": None}
            ladder = {"ref": [], "new": []}
        for mesh in LADDER_MESHES:
            for g, code in groups.items():
                ladder[g].append(_subprocess_case(B, "pardiso", mesh, code))
    bad = [r for rr in ladder.values() for r in rr if "error" in r]
    if bad:
        print(bad[0]["error"], file=sys.stderr)
        return 1
    s0 = float(np.mean(next(iter(ladder.values()))[0]["machine_speed_ms"]))
    for rr in ladder.values():
        for r in rr:
            r["wall_s_at_first_machine_speed"] = (
                r["wall_s"] * s0 / float(np.mean(r["machine_speed_ms"]))
            )
    reference = {
        g: next(r for r in rr if r["mesh"] == LADDER_MESHES[-1])["loading_fold"][
            "strain_X0"
        ]
        for g, rr in ladder.items()
    }
    rows = []
    for i, mesh in enumerate(LADDER_MESHES):
        new = ladder["new"][i]
        row = {
            "mesh": mesh,
            "unknowns": new["unknowns"],
            "new_wall_s": new["wall_s"],
            "new_points": new["points"],
            "new_factorizations": new["factorizations"],
            "new_fold_strain_error": new["loading_fold"]["strain_X0"]
            - reference["new"],
        }
        if "ref" in ladder:
            old = ladder["ref"][i]
            d = diagram_difference(old, new)
            row.update({
                "ref_wall_s": old["wall_s"],
                "speedup_measured": old["wall_s"] / new["wall_s"],
                "speedup_at_equal_machine_speed": _speed_normalized(old, new),
                "fold_Delta_difference": d["fold_Delta"],
                "max_event_Delta_difference": d["max_event_Delta_difference"],
                "same_events": d["same_events"],
                "ref_unlocated_folds": d["unlocated_folds"][0],
                "new_unlocated_folds": d["unlocated_folds"][1],
            })  # fmt: skip
        rows.append(row)
    record = {
        "benchmark": "solver_speed_ladder",
        "B": B,
        "solver": "pardiso",
        "ref_commit": args.ref_commit,
        "reference_mesh": LADDER_MESHES[-1],
        "reference": reference,
        "rows": rows,
        "ladder": ladder,
        "note": (
            "one run per case and code, alternating, one process on a shared 2-core "
            "machine; wall_s_at_first_machine_speed scales each wall time by the "
            "machine_speed_ms around it"
        ),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / "solver_speed_ladder.json", record, indent=1)
    _ladder_chart(record, args.out / "solver_speed_ladder.png")
    for r in rows:
        print(json.dumps(r, default=float))
    return 0


def run_precision_case(tol: float) -> dict:
    """:func:`run_case` (PARDISO, full mesh, B = 1e-11) with the strip's corrector
    tolerance ``StripProblem.NEWTON_TOL`` set to ``tol``."""
    from solver.scenes.strip import StripProblem

    StripProblem.NEWTON_TOL = tol
    out = run_case(1e-11, "pardiso", "10")
    out["newton_tol"] = tol
    return out


def precision_main(args, run: Run) -> int:
    """``--part precision``: the events of this tree and of ``--ref-commit`` at two
    corrector tolerances, and their differences (module docstring)."""
    import tempfile

    if not args.ref_commit:
        print("--part precision needs --ref-commit", file=sys.stderr)
        return 2
    tols = (1e-9, 1e-10)
    rows: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        ref = _ref_tree(args.ref_commit, Path(tmp))
        for tol in tols:
            for g, code in (("ref", ref), ("new", None)):
                r = _json_subprocess(["--precision-case", repr(tol)], code, {})
                if "error" in r:
                    print(r["error"], file=sys.stderr)
                    return 1
                rows[f"{g}@{tol:g}"] = r
    pairs = [(f"ref@{tols[0]:g}", f"ref@{tols[1]:g}"),
             (f"new@{tols[0]:g}", f"new@{tols[1]:g}"),
             (f"ref@{tols[0]:g}", f"new@{tols[0]:g}"),
             (f"ref@{tols[1]:g}", f"new@{tols[1]:g}")]  # fmt: skip
    diffs = []
    for a, b in pairs:
        d = diagram_difference(rows[a], rows[b])
        ea, eb = rows[a]["events"], rows[b]["events"]
        dd = ([abs(x["Delta"] - y["Delta"]) for x, y in zip(ea, eb, strict=True)]
              if d["same_event_kinds"] else [])  # fmt: skip
        d.update(a=a, b=b, n_events_differing_over_1e_8=int(sum(x > 1e-8 for x in dd)),
                 max_fold_event_Delta_difference=max(
                     (v for v, e in zip(dd, ea, strict=True) if e["kind"] == "fold"),
                     default=None))  # fmt: skip
        diffs.append(d)
    record = {
        "benchmark": "solver_speed_precision",
        "B": 1e-11,
        "mesh": "10",
        "ref_commit": args.ref_commit,
        "tolerances": list(tols),
        "runs": {k: {kk: v[kk] for kk in ("wall_s", "factorizations", "points",
                                         "loading_fold", "unloading", "events")}
                 for k, v in rows.items()},  # fmt: skip
        "differences": diffs,
        "note": ("one run per code and tolerance on a shared 2-core machine; "
                 "Delta differences are between events of the same index"),
    }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    run.write_json(args.out / "solver_speed_precision.json", record, indent=1)
    for d in diffs:
        print(d["a"], "vs", d["b"], "same kinds", d["same_event_kinds"],
              "max event dDelta", d["max_event_Delta_difference"], "over 1e-8",
              d["n_events_differing_over_1e_8"], "fold", d["fold_Delta"])  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="B = 1e-7, coarse meshes")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--part", default="all",
                    choices=("all", "profile", "threads", "ladder", "precision"),
                    help="all: solvers and meshes (default); profile: the B = 1e-11 "
                    "full-mesh diagram's wall time by phase; threads: PARDISO with "
                    "1 and 2 MKL threads; ladder: PARDISO speed against accuracy "
                    "over the meshes; precision: the events at two corrector "
                    "tolerances, this tree against --ref-commit")  # fmt: skip
    ap.add_argument(
        "--ref-commit",
        help="profile: also run this commit's solver "
        "(the before of a before/after), alternating with this tree's",
    )
    ap.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="profile: runs of each code (alternating)",
    )
    ap.add_argument("--case", nargs=3, metavar=("B", "SOLVER", "MESH"),
                    help=argparse.SUPPRESS)  # fmt: skip
    ap.add_argument("--threads-case", nargs=2, type=int, help=argparse.SUPPRESS)
    ap.add_argument("--profile-case", nargs=2, metavar=("B", "MESH"),
                    help=argparse.SUPPRESS)  # fmt: skip
    ap.add_argument("--precision-case", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.precision_case:
        print(json.dumps(run_precision_case(args.precision_case), default=float))
        return 0
    if args.case:
        B, solver, mesh = args.case
        print(json.dumps(run_case(float(B), solver, mesh), default=float))
        return 0
    if args.profile_case:
        B, mesh = args.profile_case
        print(json.dumps(run_profile_case(float(B), mesh), default=float))
        return 0
    if args.threads_case:
        print(json.dumps(run_threads_case(*args.threads_case), default=float))
        return 0
    if args.part == "ladder":
        return ladder_main(args, Run.start(__file__, argv))
    if args.part == "threads":
        return threads_main(args, Run.start(__file__, argv))
    if args.part == "profile":
        return profile_main(args, Run.start(__file__, argv))
    if args.part == "precision":
        return precision_main(args, Run.start(__file__, argv))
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
