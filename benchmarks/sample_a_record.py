"""Record: the pipeline's answers on the bundled sample-a, for docs/results.md.

    python benchmarks/sample_a_record.py [--out DIR]

Runs, on a temporary copy of ``sulcus_lab/data/sample-a`` and through the CLI:

* ``sulcus-lab process`` (its wall time, the events, caustic gaps, nucleation frame
  and bead scar width of ``processed/summary.json``);
* ``sulcus-lab fit-force`` with the truth's model curve (``tests/data/
  sample-a.truth.json``: ``force_model.gap_mm``, ``f``), scaled and absolute errors;
* ``sulcus-lab compare`` with the bundled full-mesh B = 1e-11 diagram (the paper's
  comparison, ``sulcus_lab/data/strip-1e-11/branches.h5``): force fit, NCC (overall,
  by phase, on the steps without and with a measured shadow), measured and simulated
  formation/vanishing gaps, shadow width against gap (measured vs whole screen).

The truth's values and the sample's dimensions are copied beside them, so the doc's
comparisons are computed from this one record. Writes ``sample_a.json`` with the exact
command line, machine and versions (well under a minute on an idle 2-core machine).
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
import tomllib
from pathlib import Path

import numpy as np
from _record import RESULTS, ROOT, Run

SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
DIAGRAM = ROOT / "sulcus_lab" / "data" / "strip-1e-11" / "branches.h5"
TRUTH = ROOT / "tests" / "data" / "sample-a.truth.json"


def sulcus_lab(*args: str) -> float:
    """Run ``sulcus-lab -q ARGS`` in a subprocess (raising if it fails); wall time."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "sulcus_lab", "-q", *args], check=True)
    return time.perf_counter() - t0


def write_model_curve(truth: dict, path: Path) -> None:
    """The truth's loading-branch model curve as a ``gap_mm,force`` CSV."""
    fm = truth["force_model"]
    rows = "".join(f"{g!r},{f!r}\n" for g, f in zip(fm["gap_mm"], fm["f"], strict=True))
    path.write_text("gap_mm,force\n" + rows)


def truth_values(truth: dict) -> dict:
    """The truth's headline values: events and caustic gaps per cycle, nucleation
    frame, bead scar width at the centre (z = 0) and the force model's scale."""
    beads = truth["beads"]
    return {
        "cycles": truth["summary"]["cycles"],
        "nucleation_frame": truth["highspeed"]["nucleation_frame"],
        "center_width_mm": float(np.interp(0.0, beads["z_mm"], beads["width_mm"])),
        "force_scale_N": truth["force_model"]["scale_N"],
        "force_offset_N": truth["force_model"]["offset_N"],
    }


def ncc_split(caustic_match: dict) -> dict:
    """Mean NCC over the steps without and with a measured shadow (between a
    measured formation step and its vanishing step)."""
    ncc = np.asarray(caustic_match["ncc"], dtype=float)
    shadow = np.zeros(ncc.size, dtype=bool)
    for ev in caustic_match["measured_events"]:
        shadow[ev["formation_step"] : ev["vanishing_step"]] = True
    return {
        "ncc_mean_without_shadow": float(np.nanmean(ncc[~shadow])),
        "ncc_mean_with_shadow": float(np.nanmean(ncc[shadow])),
        "n_steps": int(ncc.size),
        "n_steps_with_shadow": int(shadow.sum()),
    }


def diagram_events(summary_path: Path, length_mm: float) -> dict:
    """Loading fold and unloading corner of the bundled diagram, Δ and in mm."""
    s = json.loads(summary_path.read_text())["summary"]
    fold, corner = s["folds"][0]["Delta"], s["corners"][0]["Delta"]
    return {
        "parameters": s["parameters"],
        "B": s["B"][0],
        "fold_Delta": fold,
        "corner_Delta": corner,
        "fold_gap_mm": fold * length_mm,
        "corner_gap_mm": corner * length_mm,
    }


def _history_summary(hist: dict) -> dict:
    """The Fig. 4 numbers of ``comparison.json`` without the per-step arrays:
    NCC by phase, the events per cycle, and the shadow-width ranges and ratio."""
    sw = hist.get("shadow_width", {}) or {}
    out = {k: hist.get(k) for k in ("ncc_mean_by_phase", "camera_field_mm",
                                     "full_screen_mm", "fold_jump_gap_mm",
                                     "sulcus_end_gap_mm", "cycles")}  # fmt: skip
    for key in ("measured_mm", "simulated_full_screen_mm"):
        vals = [v for v in sw.get(key) or [] if v is not None and np.isfinite(v)]
        if vals:
            out[f"shadow_{key}_range"] = [float(min(vals)), float(max(vals))]
    out["shadow_width_median_ratio"] = sw.get("median_ratio_simulated_over_measured")
    out["n_steps_beyond_camera_field"] = sw.get("n_steps_simulated_beyond_field")
    return out


def run(work: Path) -> dict:
    """Process, fit and compare in ``work``; the record without provenance."""
    exp = work / "sample-a"
    shutil.copytree(SAMPLE, exp)
    truth = json.loads(TRUTH.read_text())
    write_model_curve(truth, work / "curve.csv")
    process_s = sulcus_lab("process", str(exp))
    load = list(os.getloadavg())
    summary = json.loads((exp / "processed" / "summary.json").read_text())
    fits = {}
    for errors in ("scaled", "absolute"):
        out = work / f"fit-{errors}"
        sulcus_lab(
            "fit-force",
            str(exp),
            "--model",
            str(work / "curve.csv"),
            "--errors",
            errors,
            "--out",
            str(out),
        )
        fit = json.loads((out / "force_fit.json").read_text())["force_fit"]
        fits[errors] = {k: v for k, v in fit.items() if not isinstance(v, list)}
    compare_s = sulcus_lab("compare", str(exp), "--sim", str(DIAGRAM))
    comp = json.loads((exp / "processed" / "compare" / "comparison.json").read_text())
    sample = tomllib.loads((SAMPLE / "experiment.toml").read_text())["sample"]
    cm = comp["caustic_match"]
    return {
        "process": {
            "wall_s": process_s,
            "load_average_after": load,
            "cycles": summary["cycles"],
            "highspeed": summary["highspeed"],
            "beads": summary["beads"],
        },
        "truth": truth_values(truth),
        "sample": sample,
        "fit_force": fits,
        "compare": {
            "wall_s": compare_s,
            "simulation": {k: v for k, v in comp["simulation"].items() if k != "file"},
            "force_fit": comp["force_fit"],
            "ncc_mean": cm["ncc_mean"],
            **ncc_split(cm),
            "formation_gap_diff_mm": cm["formation_gap_diff_mm"],
            "vanishing_gap_diff_mm": cm["vanishing_gap_diff_mm"],
            "caustic_history": _history_summary(comp.get("caustic_history", {})),
            "diagram": diagram_events(
                DIAGRAM.with_name("summary.json"), sample["length_mm"]
            ),
        },
    }


def main(argv: list[str] | None = None) -> int:
    """Run the sample and write ``sample_a.json`` atomically."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    recording = Run.start(__file__, argv)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        body = run(Path(tmp))
    record = {
        "benchmark": "sample_a",
        **body,
        "total_wall_s": time.perf_counter() - t0,
        "note": "one run of each command on a shared 2-core machine",
    }
    path = recording.write_json(args.out / "sample_a.json", record)
    print(f"wrote {path} in {record['total_wall_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
