"""Benchmark: the Biot block and the half-space crease ladder with the former linear
solver and with the symmetric-indefinite LDLᵀ, in one run.

    python benchmarks/solver_speed_scenes.py [--quick] [--out DIR]

Biot (nx = 16, p2p1-aug): the critical stretch by bisection on the KKT inertia;
half-space: the crease-strain ladder of ``benchmarks/halfspace.py`` (its quick ladder
with ``--quick``). Each runs in a subprocess with ``SULCUS_LINEAR_SOLVER`` set to
``superlu-colamd`` (SuperLU with SciPy's defaults: the former Newton solver; the
inertia then comes from the former congruence + RCM SuperLU method) and to
``pardiso`` (:mod:`solver.linsolve`). Records the wall times, their ratio and the
answers of both, with the exact command line, machine and versions, in
``solver_speed_scenes.json`` (``_quick`` with ``--quick``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _record import RESULTS, Run

SOLVERS = ("superlu-colamd", "pardiso")


def run_scene(scene: str, quick: bool) -> dict:
    """One scene solve in this process: wall time and the headline answer."""
    t0 = time.perf_counter()
    if scene == "biot":
        from solver.scenes import biot

        r = biot.solve(nx=8 if quick else 16)
        out = {"critical_stretch": r.critical_stretch, "error": r.error,
               "unknowns": r.n_unknowns}  # fmt: skip
    else:
        from halfspace import FULL, QUICK  # the sibling benchmark's ladders

        from solver.scenes import halfspace

        s = halfspace.solve(**(QUICK if quick else FULL)).summary()
        out = {"crease_strain": s["crease_strain"],
               "crease_strain_error": s["crease_strain_error"]}  # fmt: skip
    out["wall_s"] = time.perf_counter() - t0
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Biot nx = 8, quick ladder")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    ap.add_argument("--scene", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.scene:
        print(json.dumps(run_scene(args.scene, args.quick), default=float))
        return 0
    run = Run.start(__file__, argv)
    from solver.linsolve import available_backends

    rows = []
    for scene in ("biot", "halfspace"):
        res = {}
        for solver in SOLVERS:
            if solver not in available_backends():
                continue
            cmd = [sys.executable, __file__, "--scene", scene]
            cmd += ["--quick"] if args.quick else []
            env = {**os.environ, "SULCUS_LINEAR_SOLVER": solver}
            print("  running", scene, solver, flush=True)
            p = subprocess.run(cmd, capture_output=True, text=True, env=env)
            if p.returncode != 0:
                res[solver] = {"error": p.stderr[-2000:]}
                continue
            res[solver] = json.loads(p.stdout.strip().splitlines()[-1])
        old, new = res.get(SOLVERS[0], {}), res.get(SOLVERS[1], {})
        ratio = (
            old["wall_s"] / new["wall_s"] if "wall_s" in old and "wall_s" in new
            else None
        )  # fmt: skip
        rows.append({"scene": scene, "runs": res, "speedup": ratio})
        print(f"{scene}: {json.dumps(res, default=float)} speed-up {ratio}")
    record = {
        "benchmark": "solver_speed_scenes",
        "mode": "quick" if args.quick else "full",
        "rows": rows,
        "note": "one run each, in one session, on a shared 2-core machine",
    }
    name = "solver_speed_scenes_quick" if args.quick else "solver_speed_scenes"
    run.write_json(args.out / f"{name}.json", record, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
