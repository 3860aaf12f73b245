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
by hand). ``--quick``: B = 1e-7 and 1e-8 on the quick mesh, into ``*_quick`` files.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FAMILY = ("1e-07", "1e-08", "1e-09", "1e-10", "1e-11", "1e-12")
FIGURES = ("fig2a_h_delta.png", "fig2b_strains.png", "fig2c_barrier.png",
           "strip_force.png")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="B = 1e-7, 1e-8, quick mesh")
    ap.add_argument("--jobs", type=int, default=2, help="parallel diagrams")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    from sulcus_lab.io.atomic import atomic_file
    from sulcus_lab.io.provenance import machine, versions

    Bs = FAMILY[:2] if args.quick else FAMILY
    suffix = "_quick" if args.quick else ""
    exe = str(Path(sys.executable).with_name("sulcus-lab"))
    if not Path(exe).exists():
        exe = shutil.which("sulcus-lab") or "sulcus-lab"
    with tempfile.TemporaryDirectory(prefix="strip-family-") as tmp:
        sim = Path(tmp) / "family"
        solve = [exe, "solve", "strip", *[a for b in Bs for a in ("--B", b)],
                 "--jobs", str(args.jobs), "--no-restart", "--no-progress",
                 "--out", str(sim)]  # fmt: skip
        if args.quick:
            solve.append("--quick")
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        p = subprocess.run(solve, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stdout[-3000:], p.stderr[-3000:], file=sys.stderr)
            return 1
        figs = subprocess.run([exe, "figures", str(sim)], capture_output=True,
                              text=True)  # fmt: skip
        summary = json.loads((sim / "summary.json").read_text())
        catalog = json.loads((sim / "catalog.json").read_text())
        args.out.mkdir(parents=True, exist_ok=True)
        for name in FIGURES:
            src = sim / name
            if src.exists():
                dst = args.out / f"strip_{name.removesuffix('.png')}{suffix}.png"
                shutil.copyfile(src, dst)
    s = summary.get("summary", summary)
    record = {
        "benchmark": "strip_family",
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "solve_command": " ".join(["sulcus-lab", *solve[1:-2], "--out", "TMP"]),
        "jobs": args.jobs,
        "family_wall_s": wall,
        "per_B_wall_s": dict(
            zip(s.get("B", []), s.get("wall_time_per_B_s", []), strict=False)
        ),  # fmt: skip
        "sum_of_per_B_wall_s": float(sum(s.get("wall_time_per_B_s", []))),
        "unknowns": s.get("unknowns"),
        "status": s.get("status"),
        "catalog": catalog,
        "figures_returncode": figs.returncode,
        "load_average_before": list(load0),
        "load_average_after": list(os.getloadavg()),
        "machine": machine(),
        "versions": versions(),
    }
    with atomic_file(args.out / f"strip_family{suffix}.json") as fh:
        json.dump(record, fh, indent=2, default=float)
    with atomic_file(args.out / f"strip_family_summary{suffix}.json") as fh:
        json.dump({"summary": s, "provenance": summary.get("provenance"),
                   "command": record["solve_command"]}, fh, indent=2,
                  default=float)  # fmt: skip
    print(f"family of {len(Bs)} B with --jobs {args.jobs}: {wall:.0f} s "
          f"(sum of diagrams {record['sum_of_per_B_wall_s']:.0f} s)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
