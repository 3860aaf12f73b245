"""Benchmark and record: the six-B family of strip diagrams through the CLI, its wall
time with ``--jobs N``, and Fig. 2 of the family.

    python benchmarks/strip_family.py [--quick] [--jobs 2] [--out DIR]

Runs ``sulcus-lab solve strip --B 1e-7 ... --B 1e-12 --jobs N --no-restart`` (full
mesh, h_min = l_r/10) into a temporary folder, then ``sulcus-lab figures`` on it, and
records the family's wall time (whole command, the goal being 5 minutes with
``--jobs 2`` on 2 cores), each diagram's own wall time, points and unknowns, and the
solver's summary, in ``strip_family.json`` with the exact command lines, machine and
versions; the family's summary is also written as ``strip_family_summary.json`` and
Fig. 2 as ``strip_fig2a_h_delta.png``, ``strip_fig2b_strains.png``,
``strip_fig2c_barrier.png`` and ``strip_strip_force.png`` (so none of these is made
by hand; the run fails, writing nothing, if the figures cannot be drawn).
``--quick``: B = 1e-7 and 1e-8 on the quick mesh, into ``*_quick`` files.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _record import RESULTS, Run, load_average, write_json

from sulcus_lab.io.atomic import atomic_path

FAMILY = ("1e-07", "1e-08", "1e-09", "1e-10", "1e-11", "1e-12")
FIGURES = ("fig2a_h_delta.png", "fig2b_strains.png", "fig2c_barrier.png",
           "strip_force.png")  # fmt: skip


def sulcus_lab_exe() -> str:
    """The ``sulcus-lab`` console script beside this Python, else the one on PATH."""
    exe = Path(sys.executable).with_name("sulcus-lab")
    return str(exe) if exe.exists() else shutil.which("sulcus-lab") or "sulcus-lab"


def solve_command(exe: str, Bs: tuple[str, ...], jobs: int, quick: bool,
                  out: Path) -> list[str]:  # fmt: skip
    """``sulcus-lab solve strip --B ... --jobs N --no-restart`` into ``out``."""
    cmd = [exe, "solve", "strip", *[a for b in Bs for a in ("--B", b)],
           "--jobs", str(jobs), "--no-restart", "--no-progress",
           "--out", str(out)]  # fmt: skip
    return [*cmd, "--quick"] if quick else cmd


def figure_name(name: str, suffix: str) -> str:
    """The record's name of one of ``sulcus-lab figures``' files:
    ``fig2a_h_delta.png`` -> ``strip_fig2a_h_delta{suffix}.png``."""
    return f"strip_{name.removesuffix('.png')}{suffix}.png"


def copy_figures(sim: Path, out: Path, suffix: str) -> list[Path]:
    """Copy the Fig. 2 files of ``sim`` into ``out`` (atomically, under
    :func:`figure_name`); raises FileNotFoundError naming a missing one."""
    missing = [n for n in FIGURES if not (sim / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{sim}: `sulcus-lab figures` did not write {missing}")
    copies = []
    for name in FIGURES:
        with atomic_path(out / figure_name(name, suffix)) as tmp:
            shutil.copyfile(sim / name, tmp)
        copies.append(out / figure_name(name, suffix))
    return copies


def family_record(sim: Path, solve: list[str], wall_s: float, jobs: int,
                  load_before: list[float]) -> dict[str, Any]:  # fmt: skip
    """The benchmark's fields from a solve folder (``summary.json``,
    ``catalog.json``): wall times, unknowns, status and the catalog."""
    summary = json.loads((sim / "summary.json").read_text())
    s = summary.get("summary", summary)
    return {
        "benchmark": "strip_family",
        "solve_command": " ".join(["sulcus-lab", *solve[1:]]).replace(str(sim), "TMP"),
        "jobs": jobs,
        "family_wall_s": wall_s,
        "per_B_wall_s": dict(
            zip(s.get("B", []), s.get("wall_time_per_B_s", []), strict=False)
        ),  # fmt: skip
        "sum_of_per_B_wall_s": float(sum(s.get("wall_time_per_B_s", []))),
        "unknowns": s.get("unknowns"),
        "status": s.get("status"),
        "catalog": json.loads((sim / "catalog.json").read_text()),
        "load_average_before": load_before,
    }


def summary_record(sim: Path, solve_command: str) -> dict[str, Any]:
    """``strip_family_summary.json``'s fields: the solver's summary of the family
    and its provenance (with the solve's own command line)."""
    summary = json.loads((sim / "summary.json").read_text())
    return {"benchmark": "strip_family_summary",
            "summary": summary.get("summary", summary),
            "solve_provenance": summary.get("provenance"),
            "solve_command": solve_command}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="B = 1e-7, 1e-8, quick mesh")
    ap.add_argument("--jobs", type=int, default=2, help="parallel diagrams")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    Bs = FAMILY[:2] if args.quick else FAMILY
    suffix = "_quick" if args.quick else ""
    exe = sulcus_lab_exe()
    with tempfile.TemporaryDirectory(prefix="strip-family-") as tmp:
        sim = Path(tmp) / "family"
        solve = solve_command(exe, Bs, args.jobs, args.quick, sim)
        load0 = load_average()
        t0 = time.perf_counter()
        p = subprocess.run(solve, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stdout[-3000:], p.stderr[-3000:], file=sys.stderr)
            return 1
        figs = subprocess.run([exe, "figures", str(sim)], capture_output=True,
                              text=True)  # fmt: skip
        if figs.returncode != 0:
            print(figs.stdout[-3000:], figs.stderr[-3000:], file=sys.stderr)
            return 1
        record = family_record(sim, solve, wall, args.jobs, load0)
        summary = summary_record(sim, record["solve_command"])
        copy_figures(sim, args.out, suffix)
    run.write_json(args.out / f"strip_family{suffix}.json", record, indent=2)
    summary = {**summary, **run.provenance()}
    write_json(args.out / f"strip_family_summary{suffix}.json", summary, indent=2)
    print(f"family of {len(Bs)} B with --jobs {args.jobs}: {wall:.0f} s "
          f"(sum of diagrams {record['sum_of_per_B_wall_s']:.0f} s)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
