"""Twin recovery in a lab's own formats: the same twins written as TIFF stacks, TIFF
folders and Phantom .cine (video) and as Instron and ZwickRoell exports (force), each
processed and compared with its AVI/CSV twin and with the truth.

For each seed a randomized quick lab is drawn once (``SynthParams.random(seed,
quick=True)``: cameras, codec, bit depth, noise, protocol), then written in every
format with the same seed, so the rendered frames and samples are the same and only
the container differs. An AVI twin stores its frames through its codec (MJPG or XVID
are lossy, FFV1 is not), the other containers store them exactly, so a lossy codec's
effect on the results is measured too. Per twin and format:

- ``same_as_avi_csv``: the summary's cycles (events, caustic gaps) equal to the
  AVI/CSV twin's, to 1e-9 relative;
- ``events_as_truth``: each cycle's event gap and caustic formation / vanishing gaps
  equal to the truth's (the plate gaps are discrete steps, so equality is the test,
  to 1e-6 mm: a gap read in inches and converted differs from the decimal millimetre
  value in its last bits), and the event time within 3 of its standard errors.

    python benchmarks/formats_recovery.py [--seeds 0 1 2] [--max-wall-s 3000]

Writes ``benchmarks/results/formats_recovery.json``; rerunning resumes from the
twins already done (``--work``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
from _record import RESULTS, Run

from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.synth.twin import SynthParams, make_twin

FORMATS = (
    ("avi", "csv"),
    ("tiff", "csv"),
    ("tiff-folder", "csv"),
    ("cine", "csv"),
    ("avi", "instron"),
    ("avi", "zwick"),
)


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def _same_gap(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return abs(a - b) <= 1e-6


def _as_truth(cycles: list[dict], truth: dict) -> tuple[bool, list[str]]:
    notes = []
    want = truth["summary"]["cycles"]
    if len(cycles) != len(want):
        return False, [f"{len(cycles)} cycles, truth {len(want)}"]
    for c, t in zip(cycles, want, strict=True):
        ev, tev = c["sulcus_event"], t["sulcus_event"]
        if (ev is None) != (tev is None):
            notes.append(f"cycle {c['index']}: event {ev is not None}, truth {tev}")
            continue
        if ev is not None:
            if not _same_gap(ev["gap_mm"], tev["gap_mm"]):
                notes.append(
                    f"cycle {c['index']}: gap {ev['gap_mm']} vs {tev['gap_mm']}"
                )
            z = (ev["time_s"] - tev["time_s"]) / max(ev["time_err_s"], 1e-12)
            if abs(z) > 3:
                notes.append(f"cycle {c['index']}: time off by {z:+.1f} sigma")
        ca, tca = c.get("caustic") or {}, t.get("caustic") or {}
        for k in ("formation_gap_mm", "vanishing_gap_mm"):
            if not _same_gap(ca.get(k), tca.get(k)):
                notes.append(f"cycle {c['index']}: {k} {ca.get(k)} vs {tca.get(k)}")
    return not notes, notes


def main(argv: list[str] | None = None) -> int:
    run = Run.start(__file__, argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--work", type=Path, default=Path("/tmp/sulcus-formats-recovery"))
    ap.add_argument("--max-wall-s", type=float, default=3000.0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    stopped = False
    for seed in args.seeds:
        lab = SynthParams.random(np.random.default_rng(seed), quick=True)
        ref = None
        for video, force in FORMATS:
            if time.perf_counter() - t0 > args.max_wall_s:
                stopped = True
                break
            folder = args.work / f"seed{seed}" / f"{video}-{force}"
            done = folder / "processed" / "summary.json"
            p = dataclasses.replace(lab, video_format=video, force_format=force)
            truth_path = folder.with_name(folder.name + ".truth.json")
            if not (done.is_file() and truth_path.is_file()):
                make_twin(folder, params=p, seed=seed)
                t1 = time.perf_counter()
                process_folder(folder, progress=False, say=lambda m: None)
                wall = time.perf_counter() - t1
            else:
                wall = None
            truth = json.loads(truth_path.read_text())
            summary = json.loads(done.read_text())
            if (video, force) == ("avi", "csv"):
                ref = summary
            ok_truth, notes = _as_truth(summary["cycles"], truth)
            rows.append(
                {
                    "seed": seed,
                    "video_format": video,
                    "force_format": force,
                    "codec": lab.camera.codec,
                    "bit_depth": lab.camera.bit_depth,
                    "n_cycles": len(summary["cycles"]),
                    "same_as_avi_csv": None
                    if ref is None
                    else _close(summary["cycles"], ref["cycles"]),
                    "events_as_truth": ok_truth,
                    "truth_notes": notes,
                    "process_wall_s": wall,
                }
            )
            print(json.dumps(rows[-1]), flush=True)
        if stopped:
            break
    by_format = {}
    for video, force in FORMATS:
        sel = [
            r for r in rows if (r["video_format"], r["force_format"]) == (video, force)
        ]
        by_format[f"{video}/{force}"] = {
            "twins": len(sel),
            "same_as_avi_csv": sum(bool(r["same_as_avi_csv"]) for r in sel),
            "events_as_truth": sum(r["events_as_truth"] for r in sel),
        }
    record = {
        "benchmark": "formats_recovery",
        "seeds": args.seeds,
        "stopped_at_max_wall": stopped,
        "by_format": by_format,
        "twins": rows,
    }
    run.write_json(args.out / "formats_recovery.json", record)
    print(json.dumps(by_format, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
