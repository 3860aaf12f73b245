"""Benchmark: how well ``process`` + ``fit-force`` recover a digital twin's truth.

N randomized twins (``sulcus_lab.synth.make_twin(randomize=True, quick=True)``: other
labs' cameras, codecs, bit depths, noise, tilts, force rates, dropped rows) are
written and processed (``sulcus_lab.process.process_folder``). With ``--misalign
both`` (the default) every seed is also run as a misaligned lab
(``misalign=True``: the laser sheet up to 1 mm off the slab's axis, so one caustic
flank is bright and one dim, and the raster line up to 5 degrees off the screen's
axis); the rates are reported for all twins and per alignment. For every twin the
benchmark records the error of every recovered quantity against ``truth.json``:

- per cycle: the sulcus event time (s) and gap (in steps), missed and false events;
- per cycle: the caustic formation and vanishing gaps (in steps);
- the high-speed nucleation frame (frames);
- the bead scar width at the centre, ``w_measured / w_true - 1``;
- the force fit ``force_N = scale * f(gap) + offset_N`` of the processed compression
  branch (``sulcus_lab.measured.force.measured_force``) against the truth's model
  curve: ``(scale - scale_true) / scale_err`` and the same for the offset;
- the processing wall time (s).

A stage that raises is recorded as a failure of that stage (its message is kept) and
the others still run, so one broken analysis does not hide the rest. Recovery rates
are the fractions within the tolerances of issue 7 (``TOLERANCES``). Results go to
``benchmarks/results/twin_recovery.json`` with machine and versions, and the chart
``benchmarks/results/twin_recovery.png`` (error distributions, and each twin's worst
normalised error against its processing time on log-log axes).

With ``--traced`` the twins are made from the bundled B = 1e-11 diagram
(``sulcus_lab/data/strip-1e-11``): every caustic and high-speed frame draws the light
the project's tracer computes for the state of the slab (issue 23,
:mod:`sulcus_lab.synth.traced`). Each seed's randomized lab is run with its own
caustic camera and with sample-a's (+-21 mm) and sample-b's (+-41 mm), at screen
distances of 110, 150 and 200 mm; results go to ``twin_recovery_traced.json`` and
``.png``, with the recovery rates per camera and per screen distance and the number
of cycles whose formation and vanishing came out of order.

Usage: ``python benchmarks/twin_recovery.py [--quick] [--count N] [--jobs 2]
[--seed S] [--misalign both|no|only] [--traced]`` (default 30 seeds, ``--quick`` 6;
with ``--traced`` default 4 seeds, ``--quick`` 2).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from _record import RESULTS, Run, save_figure

from analysis.errors import ExperimentError
from sulcus_lab.compare.forcefit import fit_force
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.measured.force import measured_force
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.pipeline.stage import Stage, StageOutput
from sulcus_lab.pipeline.stages import STAGES
from sulcus_lab.synth.twin import make_twin

NAME = "twin_recovery"
NAME_TRACED = "twin_recovery_traced"
DIAGRAM = (
    Path(__file__).resolve().parents[1] / "sulcus_lab/data/strip-1e-11/branches.h5"
)
#: the caustic cameras of the traced twins: the lab's own (None) and the samples'
TRACED_CAMERAS: dict[str, dict | None] = {
    "lab": None,
    "sample-a": {},  # CameraModel's defaults: 280 px of 0.15 mm (+-21 mm)
    "sample-b": {
        "width_px": 640,
        "height_px": 240,
        "mm_per_px": 0.13,
        "axis_px": (320.0, 120.0),
        "line_half_length_px": 310.0,
    },
}
TRACED_SCREENS_MM = (110.0, 150.0, 200.0)

#: Tolerances of issue 7 and brief H, in the units of each error.
TOLERANCES: dict[str, float] = {
    "event_time_s": 1.0,  # |t_found - t_true| (s)
    "event_gap_steps": 1.0,  # |gap_found - gap_true| / step_mm
    "formation_steps": 1.0,
    "vanishing_steps": 1.0,
    "nucleation_frames": 2.0,
    "scar_width_rel": 0.10,
    "scale_z": 2.0,  # |scale - scale_true| / scale_err
    "offset_z": 2.0,
}


def _compression(results: dict) -> dict:
    """The processed compression branch (loading dwells before each cycle's event)."""
    gap, force, std = measured_force(results=results).compression_branch()
    return {"gap_mm": gap, "force_N": force, "std_N": std}


def guarded(stage: Stage) -> Stage:
    """``stage`` with its input errors turned into a skip that names the failure
    (``"FAILED: <error>"``), so the later stages still run."""

    def run(ctx: Any) -> StageOutput:
        try:
            return stage.run(ctx)
        except (ExperimentError, PipelineInputError, OSError, ValueError) as exc:
            return StageOutput.skip(f"FAILED: {type(exc).__name__}: {exc}")

    return Stage(stage.name, run, stage.description)


def _centre_width(beads_truth: dict) -> float:
    z = np.asarray(beads_truth["z_mm"], float)
    w = np.asarray(beads_truth["width_mm"], float)
    return float(w[np.argmin(np.abs(z))])


def recovery_errors(truth: dict, summary: dict, results: dict | None) -> dict:
    """Signed errors of every recovered quantity of one processed twin.

    Parameters
    ----------
    truth : the twin's ``truth.json``.
    summary : ``processed/summary.json`` of its folder.
    results : ``processed/results.h5`` read with :func:`sulcus_lab.h5io.read_h5`
        (None when processing failed before writing it).

    Returns
    -------
    dict with lists ``event_time_s`` (s), ``event_gap_steps``, ``formation_steps``,
    ``vanishing_steps`` (gap errors divided by ``step_mm``), scalars
    ``nucleation_frames``, ``scar_width_rel`` (``w / w_true - 1``), ``scale_z``,
    ``offset_z`` (fit error over its standard error; None when not measurable),
    counts ``missed_events``, ``false_events``, ``missed_caustic``,
    ``false_caustic``, and ``failures`` {stage: message}.
    """
    step = float(truth["params"]["step_mm"])
    out: dict[str, Any] = {
        "event_time_s": [],
        "event_gap_steps": [],
        "formation_steps": [],
        "vanishing_steps": [],
        "missed_events": 0,
        "false_events": 0,
        "missed_caustic": 0,
        "false_caustic": 0,
        "nucleation_frames": None,
        "scar_width_rel": None,
        "scale_z": None,
        "offset_z": None,
        "failures": {
            k: v
            for k, v in summary.get("skipped", {}).items()
            if str(v).startswith("FAILED")
        },
    }
    got = {int(c["index"]): c for c in summary.get("cycles", [])}
    # a run that failed as a whole measured nothing: no missed events either
    ran = results is not None or bool(got)
    for want in truth["summary"]["cycles"] if ran else []:
        g = got.get(int(want["index"]), {})
        ev_w, ev_g = want["sulcus_event"], g.get("sulcus_event")
        if ev_w is not None and ev_g is None:
            out["missed_events"] += 1
        elif ev_w is None and ev_g is not None:
            out["false_events"] += 1
        elif ev_w is not None:
            out["event_time_s"].append(ev_g["time_s"] - ev_w["time_s"])
            out["event_gap_steps"].append((ev_g["gap_mm"] - ev_w["gap_mm"]) / step)
        ca_w, ca_g = want["caustic"], g.get("caustic")
        if "caustic" in out["failures"]:
            continue
        if ca_w is not None and ca_g is None:
            out["missed_caustic"] += 1
        elif ca_w is None and ca_g is not None:
            out["false_caustic"] += 1
        elif ca_w is not None:
            for key, name in (
                ("formation_gap_mm", "formation_steps"),
                ("vanishing_gap_mm", "vanishing_steps"),
            ):
                if ca_w[key] is None or ca_g.get(key) is None:
                    if (ca_w[key] is None) != (ca_g.get(key) is None):
                        out[name].append(math.inf)
                    continue
                out[name].append((ca_g[key] - ca_w[key]) / step)
    hs_w, hs_g = truth.get("highspeed"), summary.get("highspeed")
    if hs_w is not None and hs_g is not None:
        k = hs_g.get("nucleation_frame")
        out["nucleation_frames"] = (
            math.inf if k is None else float(k - hs_w["nucleation_frame"])
        )
    b_w, b_g = truth.get("beads"), summary.get("beads")
    if b_w is not None and b_g is not None:
        w = b_g.get("center_width_mm")
        out["scar_width_rel"] = (
            math.inf if w is None else float(w / _centre_width(b_w) - 1)
        )
    if results is not None and "force" in results:
        fm = truth["force_model"]
        pts = _compression(results)
        try:
            r = fit_force(
                pts["gap_mm"], pts["force_N"], pts["std_N"], fm["gap_mm"], fm["f"]
            )
        except PipelineInputError as exc:
            out["failures"]["fit_force"] = f"FAILED: {exc}"
        else:
            out["scale_z"] = float((r.scale - fm["scale_N"]) / r.scale_err)
            out["offset_z"] = float((r.offset_N - fm["offset_N"]) / r.offset_err_N)
            out["fit_n_points"] = int(r.n_points)
            out["fit_chi2_red"] = float(r.chi2_red)
    return out


def lab_id(truth: dict) -> str:
    """Readable id of a twin's lab: seed, codec or PNG bit depth, tilt, force rate,
    and for a misaligned lab its laser offset and raster-line tilt."""
    p = truth["params"]
    cam = p["camera"]
    rec = f"png{cam['bit_depth']}" if cam["bit_depth"] == 16 else cam["codec"].lower()
    out = (
        f"seed{truth['seed']}-{rec}-{cam['channel']}-tilt{cam['tilt_deg']:+.0f}"
        f"-{p['rate_hz']:g}Hz"
    )
    offset = p["caustic"].get("laser_offset_mm", 0.0)
    line = cam.get("line_tilt_deg", 0.0)
    if offset or line:
        out += f"-laser{offset:+.2f}mm-line{line:+.1f}deg"
    return out


def run_twin(job: tuple[int, bool], workdir: str) -> dict:
    """Write, process and score one randomized twin, ``job = (seed, misaligned)``
    (one job of the pool)."""
    seed, misalign = job
    folder = Path(workdir) / f"twin_{seed:05d}{'_misaligned' if misalign else ''}"
    t0 = time.perf_counter()
    truth = make_twin(folder, seed=seed, randomize=True, quick=True, misalign=misalign)
    t1 = time.perf_counter()
    record: dict[str, Any] = {
        "seed": seed,
        "misaligned": misalign,
        "lab": lab_id(truth),
        "synth_s": t1 - t0,
    }
    p = truth["params"]
    record["lab_params"] = {
        "codec": p["camera"]["codec"],
        "bit_depth": p["camera"]["bit_depth"],
        "channel": p["camera"]["channel"],
        "gamma": p["camera"]["gamma"],
        "tilt_deg": p["camera"]["tilt_deg"],
        "rate_hz": p["rate_hz"],
        "noise_N": p["noise_N"],
        "step_mm": p["step_mm"],
        "n_cycles": p["n_cycles"],
        "drop_fraction": p["drop_fraction"],
        "gzip_force": p["gzip_force"],
        "laser_offset_mm": p["caustic"].get("laser_offset_mm", 0.0),
        "line_tilt_deg": p["camera"].get("line_tilt_deg", 0.0),
        "sheet_half_width_screen_mm": p["caustic"]["sheet_half_width_mm"]
        * p["caustic"]["magnification"],
    }
    return score(folder, truth, record, t1)


def run_traced_twin(job: tuple[int, str, float], workdir: str) -> dict:
    """Write, process and score one twin of the bundled diagram, ``job = (seed,
    camera, screen_mm)``: the seed's randomized lab with ``camera`` (see
    ``TRACED_CAMERAS``) and the screen at ``screen_mm``."""
    import dataclasses

    from sulcus_lab.synth.sim import sim_from_branches
    from sulcus_lab.synth.twin import SynthParams
    from sulcus_lab.synth.video import CameraModel

    seed, camera, screen = job
    folder = Path(workdir) / f"traced_{seed:05d}_{camera}_{screen:g}"
    lab = SynthParams.random(np.random.default_rng(seed), quick=True)
    spec = TRACED_CAMERAS[camera]
    if spec is not None:
        cam = CameraModel(**spec)
        cam = dataclasses.replace(
            cam, codec=lab.camera.codec, gamma=lab.camera.gamma, channel="luminance"
        )
        lab = dataclasses.replace(lab, camera=cam)
    lab = dataclasses.replace(lab, screen_distance_mm=screen, write_beads=False)
    t0 = time.perf_counter()
    truth = make_twin(
        folder, sim=sim_from_branches(DIAGRAM, 36.0), params=lab, seed=seed
    )
    t1 = time.perf_counter()
    cam = truth["params"]["camera"]
    record: dict[str, Any] = {
        "seed": seed,
        "misaligned": False,
        "camera": camera,
        "screen_distance_mm": screen,
        "half_field_mm": cam["line_half_length_px"] * cam["mm_per_px"],
        "lab": f"{lab_id(truth)}-{camera}-D{screen:g}",
        "synth_s": t1 - t0,
        "lab_params": {
            "codec": cam["codec"],
            "bit_depth": cam["bit_depth"],
            "step_mm": truth["params"]["step_mm"],
            "n_cycles": truth["params"]["n_cycles"],
        },
    }
    return score(folder, truth, record, t1)


def score(folder: Path, truth: dict, record: dict, t1: float) -> dict:
    """Process ``folder`` with every stage guarded and add its errors to
    ``record`` (and, for the caustic, the cycles whose vanishing is not after the
    formation)."""
    # same names replace the stages: process runs exactly its own stages, guarded
    stages = [guarded(s) for s in STAGES]
    try:
        res = process_folder(
            folder, progress=False, say=lambda m: None, extra_stages=stages
        )
    except Exception as exc:  # the whole run failed: record why, keep going
        record["process_s"] = time.perf_counter() - t1
        record["errors"] = recovery_errors(truth, {"cycles": []}, None)
        record["errors"]["failures"]["process"] = (
            f"FAILED: {type(exc).__name__}: {exc} "
            f"[{traceback.extract_tb(exc.__traceback__)[-1].filename.split('/')[-1]}:"
            f"{traceback.extract_tb(exc.__traceback__)[-1].lineno}]"
        )
        return record
    record["process_s"] = res.elapsed_s
    results = read_h5(res.out_dir / "results.h5")
    record["errors"] = recovery_errors(truth, res.summary, results)
    out_of_order = 0
    for c in res.summary.get("cycles", []):
        ca = c.get("caustic") or {}
        v, f = ca.get("vanishing_frame"), ca.get("formation_frame")
        out_of_order += int(v is not None and f is not None and v <= f)
    record["caustic_out_of_order"] = out_of_order
    record["caustic_force_disagreements"] = sum(
        not ((c.get("caustic") or {}).get("force_check") or {"agrees": True})["agrees"]
        for c in res.summary.get("cycles", [])
    )
    return record


def _within(errors: list[dict], key: str) -> tuple[int, int]:
    """(number within tolerance, number measured) of one quantity over the twins."""
    tol = TOLERANCES[key]
    vals = []
    for e in errors:
        v = e[key]
        if v is None:
            continue
        vals.extend(v if isinstance(v, list) else [v])
    return sum(abs(v) <= tol + 1e-9 for v in vals), len(vals)


def rates(records: list[dict]) -> dict:
    """Recovery rates: per quantity the fraction of measured values within tolerance,
    plus missed/false detections and failed runs."""
    errs = [r["errors"] for r in records]
    out: dict[str, Any] = {}
    for key in TOLERANCES:
        k, n = _within(errs, key)
        out[key] = {"within": k, "n": n, "rate": (k / n) if n else None}
    for key in ("missed_events", "false_events", "missed_caustic", "false_caustic"):
        out[key] = int(sum(e[key] for e in errs))
    failures: dict[str, int] = {}
    for e in errs:
        for stage in e["failures"]:
            failures[stage] = failures.get(stage, 0) + 1
    out["failed_stages"] = failures
    return out


def chart(records: list[dict], path: Path) -> None:
    """Error distributions (normalised by their tolerance) and, log-log, each twin's
    worst normalised error against its processing time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    errs = [r["errors"] for r in records]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 4.8))
    keys = list(TOLERANCES)
    data = []
    for key in keys:
        vals = []
        for e in errs:
            v = e[key]
            if v is None:
                continue
            vals.extend(v if isinstance(v, list) else [v])
        vals = np.abs(np.asarray(vals, float)) / TOLERANCES[key]
        data.append(np.clip(vals[np.isfinite(vals)], 1e-3, None))
    ax0.boxplot(
        [d if d.size else np.array([np.nan]) for d in data],
        whis=(0, 100),
        showfliers=False,
    )
    for i, d in enumerate(data):
        jitter = np.random.default_rng(i).uniform(-0.15, 0.15, d.size)
        ax0.plot(i + 1 + jitter, d, ".", ms=4, alpha=0.6)
    summary = rates(records)
    for i, key in enumerate(keys):
        k, n = summary[key]["within"], summary[key]["n"]
        ax0.annotate(
            f"{k}/{n}",
            (i + 1, 1.0),
            xytext=(0, 4),
            textcoords="offset points",
            ha="center",
            fontsize=8,
        )
    ax0.set_xticks(range(1, len(keys) + 1), keys, rotation=35, ha="right")
    ax0.set_yscale("log")
    ax0.axhline(1.0, color="r", lw=1, ls="--", label="tolerance")
    ax0.set_ylabel("|error| / tolerance (0 drawn at 1e-3; undetected left out)")
    ax0.set_title(f"recovery errors over {len(records)} randomized twins")
    ax0.legend()
    worst, times = [], []
    for r in records:
        e = r["errors"]
        norm = []
        for key in keys:
            v = e[key]
            if v is None:
                continue
            norm.extend(
                abs(x) / TOLERANCES[key] for x in (v if isinstance(v, list) else [v])
            )
        if norm and np.isfinite(max(norm)):
            worst.append(max(max(norm), 1e-3))
            times.append(r["process_s"])
    ax1.loglog(times, worst, "o")
    ax1.axhline(1.0, color="r", lw=1, ls="--")
    ax1.set_xlabel("process wall time (s)")
    ax1.set_ylabel("worst |error| / tolerance of the twin")
    ax1.set_title("per twin: worst error vs processing time")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _finite_json(x: Any) -> Any:
    """JSON-safe copy: non-finite floats (an undetected quantity) as strings."""
    if isinstance(x, dict):
        return {str(k): _finite_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_json(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else str(float(x))
    if isinstance(x, np.integer):
        return int(x)
    return x


def _nonfinite_back(d: dict) -> dict:
    """Inverse of :func:`_finite_json` for the error values ("inf" -> inf)."""

    def back(v: Any) -> Any:
        if isinstance(v, str) and v in ("inf", "-inf", "nan"):
            return float(v)
        if isinstance(v, list):
            return [back(x) for x in v]
        return v

    return {k: back(v) for k, v in d.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 twins")
    ap.add_argument("--count", type=int, default=None, help="number of twins (30)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel processes (2)")
    ap.add_argument("--seed", type=int, default=1000, help="first seed (1000)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    ap.add_argument(
        "--misalign",
        choices=("both", "no", "only"),
        default="both",
        help="run each seed aligned, misaligned (laser offset, tilted raster line) or"
        " both (default both)",
    )
    ap.add_argument(
        "--replot", action="store_true", help="redraw the chart from the results json"
    )
    ap.add_argument(
        "--traced",
        action="store_true",
        help="twins of the bundled B = 1e-11 diagram drawing the traced light (issue "
        "23), over cameras and screen distances",
    )
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    if args.traced and not args.replot:
        return main_traced(args, run)
    if args.replot:
        doc = json.loads(
            (args.out / f"{NAME}.json").read_text(),
            object_hook=_nonfinite_back,
        )
        chart(doc["twins"], args.out / f"{NAME}.png")
        return 0
    n = args.count if args.count is not None else (6 if args.quick else 30)
    seeds = list(range(args.seed, args.seed + n))
    variants = {"both": (False, True), "no": (False,), "only": (True,)}[args.misalign]
    jobs = [(s, m) for m in variants for s in seeds]
    t0 = time.perf_counter()
    from tqdm import tqdm

    with tempfile.TemporaryDirectory(prefix="twin_recovery_") as work:
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as pool:
                futs = [pool.submit(run_twin, j, work) for j in jobs]
                records = [f.result() for f in tqdm(futs, desc="twins")]
        else:
            records = [run_twin(j, work) for j in tqdm(jobs, desc="twins")]
    wall = time.perf_counter() - t0
    summary = rates(records)
    by_record: dict[str, list[dict]] = {}
    for r in records:
        lp = r["lab_params"]
        key = "png16" if lp["bit_depth"] == 16 else str(lp["codec"])
        by_record.setdefault(key, []).append(r)
    per_record = {k: rates(v) for k, v in sorted(by_record.items())}
    by_alignment: dict[str, list[dict]] = {}
    for r in records:
        key = "misaligned" if r["misaligned"] else "aligned"
        by_alignment.setdefault(key, []).append(r)
    per_alignment = {k: rates(v) for k, v in sorted(by_alignment.items())}
    proc = np.array([r["process_s"] for r in records])
    doc = {
        "benchmark": NAME,
        "n_twins": len(records),
        "seeds": seeds,
        "misalign": args.misalign,
        "jobs": args.jobs,
        "tolerances": TOLERANCES,
        "recovery": summary,
        "recovery_by_record": per_record,
        "recovery_by_alignment": per_alignment,
        "process_s": {
            "median": float(np.median(proc)),
            "min": float(proc.min()),
            "max": float(proc.max()),
        },
        "wall_s": wall,
        "twins": records,
    }
    run.write_json(args.out / f"{NAME}.json", _finite_json(doc), default=str)
    chart(records, args.out / f"{NAME}.png")
    for key, v in summary.items():
        print(f"{key}: {v}")
    for rec, rs in (*per_record.items(), *per_alignment.items()):
        caustic = ("missed_caustic", "false_caustic")
        print(
            rec, {k: v for k, v in rs.items() if k.endswith("_steps") or k in caustic}
        )
    print(
        f"{len(records)} twins in {wall:.0f} s; process median {np.median(proc):.1f} s"
    )
    return 0


def main_traced(args: argparse.Namespace, run: Run) -> int:
    """``--traced``: the twins of the bundled diagram (module docstring)."""
    n = args.count if args.count is not None else (2 if args.quick else 4)
    seeds = list(range(args.seed, args.seed + n))
    jobs = [(s, c, d) for s in seeds for c in TRACED_CAMERAS for d in TRACED_SCREENS_MM]
    t0 = time.perf_counter()
    from tqdm import tqdm

    with tempfile.TemporaryDirectory(prefix="twin_recovery_traced_") as work:
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as pool:
                futs = [pool.submit(run_traced_twin, j, work) for j in jobs]
                records = [f.result() for f in tqdm(futs, desc="traced twins")]
        else:
            records = [run_traced_twin(j, work) for j in tqdm(jobs, desc="twins")]
    wall = time.perf_counter() - t0

    def grouped(key: str) -> dict:
        groups: dict[str, list[dict]] = {}
        for r in records:
            groups.setdefault(str(r[key]), []).append(r)
        return {k: rates(v) for k, v in sorted(groups.items())}

    proc = np.array([r["process_s"] for r in records])
    doc = {
        "benchmark": NAME_TRACED,
        "diagram": "sulcus_lab/data/strip-1e-11/branches.h5",
        "n_twins": len(records),
        "seeds": seeds,
        "cameras": {k: v for k, v in TRACED_CAMERAS.items()},
        "screen_distances_mm": list(TRACED_SCREENS_MM),
        "jobs": args.jobs,
        "tolerances": TOLERANCES,
        "recovery": rates(records),
        "recovery_by_camera": grouped("camera"),
        "recovery_by_screen_mm": grouped("screen_distance_mm"),
        "caustic_out_of_order": int(sum(r["caustic_out_of_order"] for r in records)),
        "caustic_force_disagreements": int(
            sum(r["caustic_force_disagreements"] for r in records)
        ),
        "half_field_mm": {
            "min": float(min(r["half_field_mm"] for r in records)),
            "max": float(max(r["half_field_mm"] for r in records)),
        },
        "process_s": {"median": float(np.median(proc)), "max": float(proc.max())},
        "wall_s": wall,
        "twins": records,
    }
    run.write_json(args.out / f"{NAME_TRACED}.json", _finite_json(doc), default=str)
    chart(records, args.out / f"{NAME_TRACED}.png")
    for key in ("formation_steps", "vanishing_steps", "nucleation_frames"):
        print(key, doc["recovery"][key])
    for group in ("recovery_by_camera", "recovery_by_screen_mm"):
        for k, v in doc[group].items():
            print(group, k, {q: v[q]["rate"] for q in ("formation_steps",
                  "vanishing_steps", "nucleation_frames")})  # fmt: skip
    print(
        f"out of order {doc['caustic_out_of_order']}, force disagreements "
        f"{doc['caustic_force_disagreements']}; {len(records)} twins in {wall:.0f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
