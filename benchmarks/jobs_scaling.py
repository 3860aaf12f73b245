"""Benchmark: wall time of a strip family with ``--jobs 1`` against ``--jobs 2``.

The same family (quick mesh, a few B, every diagram capped at the same number of
continuation steps so both runs do identical work) is solved by the command line a
user types, ``sulcus-lab solve strip --quick --B ... --max-steps K --jobs N --out
DIR``, in a fresh folder each time, alternating N = 1, 2 for ``--repeats`` rounds.
Recorded: every wall time and CPU time (and so how many cores' worth of CPU each
run got: on a shared machine that, not the code, can cap the speed-up), the ratio
t(jobs 1) / t(jobs 2) of each round and their median (2 = perfect use of two cores),
whether both runs gave the same numbers, the load average before and after (the
machine is shared), machine, versions and this script's exact command line, into
``benchmarks/results/jobs_scaling.json``.

Usage: ``python benchmarks/jobs_scaling.py [--B 1e-4 --B 1e-5 ...] [--max-steps 12]
[--repeats 2] [--out benchmarks/results/jobs_scaling.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _record import RESULTS, Run

DEFAULT_B = (1e-4, 1e-5, 1e-6, 1e-7)


def solve_command(Bs: list[float], max_steps: int, jobs: int, out: Path) -> list[str]:
    """The ``sulcus-lab solve strip`` command line of one timed run."""
    cmd = [sys.executable, "-m", "sulcus_lab", "solve", "strip", "--quick"]
    for b in Bs:
        cmd += ["--B", repr(b)]
    return cmd + [
        "--max-steps",
        str(max_steps),
        "--jobs",
        str(jobs),
        "--out",
        str(out),
        "--no-progress",
    ]


def _numbers(out: Path) -> dict[str, Any]:
    """The run's summary without wall times and parameters (for the equality check)."""
    summary = json.loads((out / "summary.json").read_text())["summary"]
    return {
        k: v for k, v in summary.items() if "wall_time" not in k and k != "parameters"
    }


def _children_cpu_s() -> float:
    """User + system CPU seconds of this process's finished children so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def timed_run(cmd: list[str], out: Path) -> dict[str, Any]:
    """Run ``cmd`` once; its wall time and the numbers it wrote."""
    load = os.getloadavg()[0]
    cpu0 = _children_cpu_s()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    cpu = _children_cpu_s() - cpu0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    return {
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        # cores' worth of CPU the run got: 2 would be both cores for --jobs 2
        "cores_used": cpu / wall,
        "load_1min_before": load,
        "numbers": _numbers(out),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--B", type=float, action="append", default=None)
    ap.add_argument("--max-steps", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS / "jobs_scaling.json")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    Bs = list(args.B or DEFAULT_B)
    rounds = []
    with tempfile.TemporaryDirectory(prefix="jobs-scaling-") as tmp:
        for r in range(args.repeats):
            row: dict[str, Any] = {}
            for jobs in (1, 2):
                out = Path(tmp) / f"round{r}-jobs{jobs}"
                cmd = solve_command(Bs, args.max_steps, jobs, out)
                row[f"jobs_{jobs}"] = timed = timed_run(cmd, out)
                print(
                    f"round {r} --jobs {jobs}: {timed['wall_time_s']:.1f} s",
                    flush=True,
                )
            same = row["jobs_1"].pop("numbers") == row["jobs_2"].pop("numbers")
            row["same_numbers"] = same
            row["ratio_jobs1_over_jobs2"] = (
                row["jobs_1"]["wall_time_s"] / row["jobs_2"]["wall_time_s"]
            )
            rounds.append(row)
    ratios = [r["ratio_jobs1_over_jobs2"] for r in rounds]
    doc = {
        "benchmark": "jobs_scaling",
        "what": "wall time of one strip family, --jobs 1 vs --jobs 2 (same work)",
        "solve_command": " ".join(solve_command(Bs, args.max_steps, 2, Path("DIR"))),
        "B": Bs,
        "max_steps": args.max_steps,
        "rounds": rounds,
        "ratio_median": statistics.median(ratios),
        "same_numbers": all(r["same_numbers"] for r in rounds),
    }
    run.write_json(args.out, doc)
    print(
        f"median ratio t(--jobs 1) / t(--jobs 2) = {doc['ratio_median']:.2f} "
        f"over {len(ratios)} round(s); same numbers: {doc['same_numbers']}; "
        f"wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
