"""The speed-vs-accuracy benchmarks run one after another (``sulcus-lab bench``).

Each ``benchmarks/<name>.py`` writes ``benchmarks/results/<name>.json`` and
``<name>.png`` (error of its headline quantity against wall time, one point per
resolution, with machine and versions). :func:`run_benchmarks` runs the chosen ones in
subprocesses and writes ``report.md`` linking every chart. ``quick`` passes
``--quick`` to each and keeps the recorded full results: the quick outputs go to
``benchmarks/results/quick/`` and the files they replaced are put back
(:func:`keep_recorded`).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.provenance import machine, versions
from sulcus_lab.log import logger

BENCHMARKS = (
    "solver_core",
    "solver_speed",
    "solver_speed_scenes",
    "halfspace",
    "continuation",
    "critical_strains",
    "optics_speed",
    "video",
    "twin_recovery",
)


def benchmarks_dir() -> Path:
    """The repository's ``benchmarks/`` folder (present in a source checkout)."""
    here = Path(__file__).resolve().parents[2] / "benchmarks"
    if not here.is_dir():
        raise PipelineInputError(
            f"benchmarks folder not found at {here}: `bench` runs from a source "
            "checkout installed with `pip install -e .`"
        )
    return here


def run_benchmarks(names: Sequence[str], quick: bool = False) -> tuple[Path, list[str]]:
    """Run ``names`` (default: every benchmark present) and write ``report.md``;
    returns its path and the names that failed."""
    root = benchmarks_dir()
    names = list(names) or [n for n in BENCHMARKS if (root / f"{n}.py").exists()]
    unknown = [n for n in names if not (root / f"{n}.py").exists()]
    if unknown:
        have = sorted(p.stem for p in root.glob("*.py"))
        raise PipelineInputError(
            f"unknown benchmark(s) {unknown}: expected one of {have}"
        )
    results = root / "results"
    results.mkdir(exist_ok=True)
    snapshot = {p: p.read_bytes() for p in results.glob("*") if p.is_file()}
    report_dir = results / "quick" if quick else results
    report_dir.mkdir(exist_ok=True)
    lines = [
        "# Speed against accuracy",
        "",
        f"Machine: `{json.dumps(machine())}`",
        "",
        f"Versions: `{json.dumps(versions())}`",
        "",
    ]
    failed = []
    for i, name in enumerate(names, 1):
        cmd = [sys.executable, str(root / f"{name}.py")] + (
            ["--quick"] if quick else []
        )
        logger("bench").info("[%d/%d] %s", i, len(names), " ".join(cmd))
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=root.parent)
        wall = time.perf_counter() - t0
        status = "ok" if proc.returncode == 0 else f"failed (exit {proc.returncode})"
        if proc.returncode:
            failed.append(name)
        if quick:
            keep_recorded(results, snapshot, report_dir)
        lines += [f"## {name}", "", f"{status}, {wall:.1f} s", ""]
        for png in sorted(report_dir.glob(f"{name}*.png")):
            lines += [f"![{png.stem}]({png.name})", ""]
        for js in sorted(report_dir.glob(f"{name}*.json")):
            lines += [f"Numbers: [{js.name}]({js.name})", ""]
    with atomic_file(report_dir / "report.md") as fh:
        fh.write("\n".join(lines))
    return report_dir / "report.md", failed


def keep_recorded(results: Path, snapshot: dict[Path, bytes], quick: Path) -> None:
    """Move what a quick run wrote into ``quick`` and restore the recorded files."""
    for p in results.glob("*"):
        if not p.is_file() or p.name == "report.md":
            continue
        old = snapshot.get(p)
        if old is None or p.read_bytes() != old:
            p.replace(quick / p.name)
            if old is not None:
                p.write_bytes(old)
