"""The whole pipeline on the bundled default, into one folder with a report.

1. Process copies of the bundled experiment folders (force log, caustic record,
   high-speed record, bead image) — :func:`sulcus_lab.pipeline.process.process_folder`:
   sample-b (three cycles, a camera field of +-41 mm, records that follow the
   model's optics) and, as the second example, sample-a.
2. Compute the bent strip's bifurcation diagram for one skin stiffness on a coarse mesh
   (:func:`solver.scenes.strip.solve`), or, with ``quick``, load the diagram bundled
   with the package (computed by the same solver; its provenance is in the file).
3. Draw Fig. 2 (h–Δ diagram, strains, barrier, plate force).
4. Ray-trace the states that each experiment's loading steps visit and compare them
   with the measured raster history; fit the simulated compression force curve to the
   measured one (:func:`sulcus_lab.compare.comparison.compare_folder`): Fig. 4 on
   sample-b, then on sample-a.
5. Rays through a sulcus state, coloured by path family (the SI ray-tracing figure).
6. The solver checks with exact or literature answers: Biot's critical stretch and the
   half-space crease strain (coarse versions; the converged studies are benchmarks).
7. ``report.md`` indexing every figure and headline number.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

from analysis.config import load_experiment
from optics.horseshoe import close_tip_cavity
from optics.render import ray_paths, render_raster
from optics.source import read_profile
from solver.scenes import biot, halfspace, strip
from solver.stability import is_stable
from sulcus_lab.compare.comparison import compare_folder
from sulcus_lab.io.branches import read_branches, write_branches
from sulcus_lab.io.output_path import check_replaceable, write_marker
from sulcus_lab.io.provenance import provenance
from sulcus_lab.log import logger
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.pipeline.report import Report
from sulcus_lab.progress import progress_bar
from sulcus_lab.report.html import write_reports

#: The marker kind of a demo's output folder (the only kind ``demo`` replaces).
DEMO_KIND = "demo"

#: Fig. 4's experiment, and the second example
SAMPLE = "sample-b"
SECOND_SAMPLE = "sample-a"
SAMPLES = (SAMPLE, SECOND_SAMPLE)
BUNDLED_BRANCHES = "strip-demo/branches.h5"
#: The paper's comparison (Fig. 4) uses B = 1e-11: a full-mesh diagram of the
#: 36 x 4 mm sample is bundled (its command and commit are in its provenance).
COMPARISON_BRANCHES = "strip-1e-11/branches.h5"
COMPARISON_COMMAND = "sulcus-lab solve strip --B 1e-11 --no-restart --out DIR"
DEMO_B = 1e-7
#: Largest arclength step: dense enough along the smooth branch for the force model
#: (the fit interpolates the computed points; the default steps are coarse far from
#: the fold).
DEMO_DS_MAX = 0.1


def data_path(name: str) -> Path:
    """A file or folder bundled in ``sulcus_lab/data``."""
    return Path(str(resources.files("sulcus_lab") / "data" / name))


def run_demo(
    out: Path,
    *,
    quick: bool = False,
    progress: bool = True,
    say: Callable[[str], None] | None = None,
) -> Path:
    """Run the demo into ``out`` and return the report's path; the step lines go to
    ``say`` (default: the ``sulcus_lab.demo`` logger)."""
    if say is None:
        say = logger("demo").info
    t_start = time.perf_counter()
    out = Path(out)
    # the demo writes several folders into ``out`` and replaces its own copies of
    # the samples: only into a new or empty folder or a previous demo's
    check_replaceable(out, option="--out", kind=DEMO_KIND)
    out.mkdir(parents=True, exist_ok=True)
    write_marker(out, kind=DEMO_KIND)
    report = Report(
        "sulcus-lab demo",
        out,
        intro=(
            "Everything below was computed by `sulcus-lab demo"
            + (" --quick" if quick else "")
            + "` on the bundled sample experiment. Lengths in mm unless marked "
            "L_s (the slab length); forces in N."
        ),
    )
    timings: dict[str, float] = {}

    def timed(key: str, step: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        value = step()
        timings[key] = time.perf_counter() - t0
        return value

    exp_dirs = [out / name for name in SAMPLES]
    exp_dir = exp_dirs[0]
    say(f"[1/6] processing the experiment folders {', '.join(map(str, exp_dirs))}")
    timed(
        "process_s",
        lambda: [_experiment(d, report, progress) for d in exp_dirs],
    )
    sim_dir = out / "strip"
    if quick:
        say(f"[2/6] loading the bundled strip diagram {BUNDLED_BRANCHES}")
    else:
        say(f"[2/6] solving the strip diagram for B = {DEMO_B:g} (coarse mesh)")
    origin = timed("strip_s", lambda: _strip_diagram(sim_dir, quick, progress))
    say("[3/6] drawing the bifurcation figures")
    _strip_figures(sim_dir, origin, report)
    _recorded_family_section(out, report)
    say("[4/6] ray-tracing the visited states and comparing with the experiment")
    timed(
        "compare_s",
        lambda: [_comparison(d, report, progress) for d in exp_dirs],
    )
    say("[5/6] rays through a sulcus state")
    _rays_section(exp_dir, sim_dir, out, report)
    say("[6/6] solver checks (Biot, half-space), coarse")
    timed("solver_checks_s", lambda: _solver_checks_section(quick, report))
    timings["total_s"] = time.perf_counter() - t_start
    report.add("Timings (s)", "", [], {k: round(v, 2) for k, v in timings.items()})
    path = report.write()

    pages = write_reports(exp_dirs)  # each sample's report.html and their index
    say(f"wrote {path} and {pages[-1]} in {timings['total_s']:.1f} s")
    return path


def _experiment_numbers(summary: dict[str, Any], name: str) -> dict[str, Any]:
    """The report's numbers of a processed folder ``name``: each cycle's sulcus event
    and caustic formation / vanishing (and what the light showed: the sulcus, and
    the precursor when seen), the high-speed nucleation, the bead scar width."""
    numbers: dict[str, Any] = {}
    for c in summary.get("cycles", []):
        ev = c.get("sulcus_event") or {}
        ca = c.get("caustic") or {}
        key = f"{name} cycle {c['index']}"
        numbers[f"{key}: sulcus event time (s), gap (mm), jump (N)"] = (
            f"{ev.get('time_s', float('nan')):.3f}, {ev.get('gap_mm')}, "
            f"{ev.get('force_jump_N', float('nan')):.4f}"
            if ev
            else "none"
        )
        numbers[f"{key}: caustic formation / vanishing gap (mm)"] = (
            f"{ca.get('formation_gap_mm')} / {ca.get('vanishing_gap_mm')}"
            if ca
            else "none"
        )
        if ca:
            check = ca.get("force_check") or {}
            numbers[f"{key}: caustic seen, formation − force event (steps)"] = (
                f"{ca.get('seen')}, {check.get('formation_minus_force_steps')}"
            )
    hs = summary.get("highspeed") or {}
    if hs:
        numbers[f"{name} high-speed nucleation frame, time (s)"] = (
            f"{hs.get('nucleation_frame')}, {hs.get('nucleation_time_s')}"
        )
    bd = summary.get("beads") or {}
    if bd:
        numbers[f"{name} bead scar width at its centre (mm)"] = bd.get(
            "center_width_mm"
        )
    return numbers


def _experiment(exp_dir: Path, report: Report, progress: bool) -> None:
    """Step 1: process a fresh copy of the bundled sample ``exp_dir.name`` into
    ``exp_dir``."""
    name = exp_dir.name
    if exp_dir.exists():
        shutil.rmtree(exp_dir)
    shutil.copytree(data_path(name), exp_dir)
    processed = process_folder(exp_dir, progress=progress)
    report.add(
        f"The experiment {name}: force log, caustic record, high-speed record, beads",
        "Force–gap loops with error bars (window std), force around each "
        "sulcification event with plate moves marked, the measured raster history "
        "with formation and vanishing marked (Fig. 4 left), shadow outlines of the "
        "nucleating sulcus every 20 ms, and the bead scar's width along the sulcus.",
        sorted((exp_dir / "processed").glob("*.png")),
        _experiment_numbers(processed.summary, name),
    )
    for m in processed.messages:
        if "skipped" in m:
            report.note(m)


def _strip_diagram(sim_dir: Path, quick: bool, progress: bool) -> str:
    """Step 2: the strip diagram into ``sim_dir`` (bundled with ``quick``, else
    solved now on the coarse mesh); returns where it came from."""
    sim_dir.mkdir(exist_ok=True)
    if quick:
        src = data_path(BUNDLED_BRANCHES)
        shutil.copy(src, sim_dir / "branches.h5")
        summ = src.with_name("summary.json")
        if summ.exists():
            shutil.copy(summ, sim_dir / "summary.json")
        return (
            "bundled (computed by `sulcus-lab solve strip --B 1e-7 --quick "
            "--ds-max 0.1`)"
        )
    with progress_bar("solve strip", enabled=progress) as bar:
        res = strip.solve(B=[DEMO_B], quick=True, ds_max=DEMO_DS_MAX, progress=bar)
    prov = provenance(
        parameters={
            "scene": "strip",
            "B": [DEMO_B],
            "quick": True,
            "ds_max": DEMO_DS_MAX,
        }
    )
    write_branches(sim_dir / "branches.h5", res.branches, provenance=prov)
    with open(sim_dir / "summary.json", "w") as fh:
        json.dump({"summary": res.summary(), "provenance": prov}, fh, default=float)
    return "computed now"


def _strip_figures(sim_dir: Path, origin: str, report: Report) -> None:
    """Step 3: Fig. 2 of the diagram and its headline numbers."""
    from sulcus_lab.figures.strip import (
        figures as strip_figures,  # matplotlib only when drawing
    )

    strip_figs = [Path(p) for p in strip_figures(sim_dir)]
    sim_summary = {}
    if (sim_dir / "summary.json").exists():
        sim_summary = json.loads((sim_dir / "summary.json").read_text()).get(
            "summary", {}
        )
    snum: dict[str, Any] = {"diagram": origin}
    for key in (
        "loading_fold_strain",
        "unloading_max_strain_free",
        "unloading_strain_X0_smooth",
        "unknowns",
        "wall_time_s",
    ):
        if key in sim_summary:
            snum[key] = sim_summary[key]
    report.add(
        f"The bent strip (B = {DEMO_B:g}, coarse mesh): Fig. 2",
        "Minimum height h of the inner surface against the plate separation Δ "
        "(stable solid, unstable dotted), the compressive surface strain at the "
        "folds, the energy barrier between the folds and the plate force. One coarse B "
        "only: the B → 0 limits (Biot 45.6 %, T point 35.4 %) need the family of B "
        "(`sulcus-lab solve strip --B 1e-7 --B 1e-8 ...`).",
        strip_figs,
        snum,
    )


def _recorded_family_section(out: Path, report: Report) -> None:
    """The B family's figures as recorded by ``benchmarks/continuation.py`` (in a
    source checkout; nothing otherwise)."""
    recorded = _recorded_family(out)
    if recorded:
        report.add(
            "The B family, B = 1e-7 … 1e-12 (recorded by benchmarks/strip_family.py)",
            "Not recomputed by the demo (the six diagrams take minutes to an hour on "
            "2 cores): the figures recorded in benchmarks/results by `python "
            "benchmarks/strip_family.py --jobs 2` (its provenance and numbers are in "
            "strip_family.json and strip_family_summary.json there)."
            + _family_limits_sentence(),
            recorded,
        )


#: What the comparison section says about Fig. 4 and the force fit.
COMPARISON_TEXT = (
    "The simulation is the bundled full-mesh diagram for B = 1e-11 (the paper's "
    f"value) of this 36 × 4 mm sample, made by `{COMPARISON_COMMAND}`; for "
    "another slab make its own with `sulcus-lab solve strip --experiment "
    "EXPERIMENT_DIR --out DIR` and compare with `sulcus-lab compare "
    "EXPERIMENT_DIR --sim DIR/branches.h5`. No parameter is fitted to the "
    "caustics. "
    "Fig. 4 panels, steps top to bottom: the plate gap (loading fold and end of "
    "the sulcus branch marked); the measured raster history; the ray-traced one "
    "in the camera field for the states the loading steps visit (one-way "
    "hysteresis), with the folder's laser profile, screen distance, refractive "
    "index and camera pixels; the same on the whole screen (the shadow's true "
    "extent); the normalized cross-correlation per step with its mean before, "
    "during and after the sulcus. All histories share one intensity scale. "
    "Force: the simulated compression branch (cubic Hermite between computed "
    "points) fitted to the measured one by weighted linear least squares "
    "(scale and offset)."
)


def _comparison(exp_dir: Path, report: Report, progress: bool) -> None:
    """Step 4: a processed sample against the bundled B = 1e-11 diagram."""
    with progress_bar("ray-tracing states", enabled=progress) as bar:
        comp = compare_folder(
            exp_dir,
            data_path(COMPARISON_BRANCHES),
            progress=lambda i, n: bar(i, n, ""),
        )
    ff = comp.summary["force_fit"]
    cm = comp.summary["caustic_match"]
    name = exp_dir.name
    report.add(
        f"Simulated against measured, {name} (Fig. 4 and the SI force figure)",
        COMPARISON_TEXT if name == SAMPLE else "As above, on the second example.",
        comp.figures,
        {
            f"{name} force scale (N per unit of mu0 L_s)": (
                f"{ff['scale']:.2f} ± {ff['scale_err']:.2f}"
            ),
            f"{name} force offset (N)": (
                f"{ff['offset_N']:.4f} ± {ff['offset_err_N']:.4f}"
            ),
            f"{name} chi2_red, points": f"{ff['chi2_red']:.2f}, {ff['n_points']}",
            f"{name} mean NCC": cm["ncc_mean"],
            f"{name} NCC before / during / after the sulcus": _ncc_by_phase(
                comp.summary
            ),
            f"{name} formation gap, measured − simulated (mm)": cm[
                "formation_gap_diff_mm"
            ],
            f"{name} vanishing gap, measured − simulated (mm)": cm[
                "vanishing_gap_diff_mm"
            ],
        },
    )


def _rays_section(exp_dir: Path, sim_dir: Path, out: Path, report: Report) -> None:
    """Step 5: rays through the most compressed sulcus state, by path family."""
    rays_png = _rays_figure(exp_dir, sim_dir / "branches.h5", out / "rays.png")
    if rays_png is not None:
        report.add(
            "Rays through the most compressed sulcus state (SI ray-tracing figure)",
            "Rays coloured by path family: through the sulcus, through the curved "
            "bottom, through the leg ends, trapped (whispering gallery).",
            [rays_png],
        )


def _solver_checks_section(quick: bool, report: Report) -> None:
    """Step 6: Biot's critical stretch and the half-space crease strain (coarse)."""
    report.add(
        "Solver checks against exact and literature numbers (coarse)",
        "Biot's critical stretch of a compressed half-space (exact: λ = 0.5436890, "
        "strain 0.456311) and the zero-energy crease strain of the scale-free "
        "half-space problem (literature 0.354). The converged studies with their "
        "error-vs-time charts are in benchmarks/results.",
        [],
        _solver_checks(quick),
    )


def _ncc_by_phase(summary: dict[str, Any]) -> str:
    """'before / during / after' mean NCC of ``comparison.json``, or a dash."""
    ph = (summary.get("caustic_history") or {}).get("ncc_mean_by_phase") or {}
    vals = [ph.get(k) for k in ("before_sulcus", "during_sulcus", "after_sulcus")]
    return " / ".join("—" if v is None else f"{v:.2f}" for v in vals)


def _benchmark_results() -> Path:
    """``benchmarks/results`` of a source checkout (absent in an installed package)."""
    return Path(__file__).resolve().parents[2] / "benchmarks" / "results"


def _family_limits_sentence() -> str:
    """The B → 0 limits as recorded in ``strip_family_summary.json`` (the limit ± its
    standard error and the target), or nothing when the record is absent."""
    path = _benchmark_results() / "strip_family_summary.json"
    if not path.is_file():
        return ""
    rec = json.loads(path.read_text())["summary"]
    parts = []
    for key, what, target in (
        ("biot_limit", "Loading-fold strain", "Biot"),
        ("t_point_limit", "unloading-corner strain", "T point"),
    ):
        lim = rec.get(key) or {}
        if lim.get("limit") is None:
            continue
        parts.append(
            f"{what} → {lim['limit']:.4f} ± {lim['stderr']:.4f} "
            f"({target} {lim['target']:.4g})"
        )
    return (" Recorded limits as B → 0: " + ", ".join(parts) + ".") if parts else ""


def _recorded_family(out: Path) -> list[Path]:
    """Copies of the recorded B-family figures of a source checkout (none in an
    installed package without the benchmarks folder)."""
    results = _benchmark_results()
    names = ("fig2a_h_delta", "fig2b_strains", "fig2c_barrier", "strip_force")
    found = [results / f"strip_{n}.png" for n in names]
    if not all(f.exists() for f in found):
        return []
    dest = out / "strip-family"
    dest.mkdir(exist_ok=True)
    copies = []
    for f in found:
        shutil.copy(f, dest / f.name)
        copies.append(dest / f.name)
    return copies


def _rays_figure(exp_dir: Path, branches_h5: Path, path: Path) -> Path | None:
    from sulcus_lab.figures.optics import plot_rays  # matplotlib only when drawing

    exp = load_experiment(exp_dir)
    branch = min(read_branches(branches_h5), key=lambda b: b.B)
    sulcus = [
        p for p in branch.points
        if p.n_active_self > 0 and is_stable(p.index, p.index_upper)
    ]  # fmt: skip
    if not sulcus:
        return None
    state = min(sulcus, key=lambda p: p.delta)
    geom, _ = close_tip_cavity(state.outline * exp.sample.length_mm)
    profile = read_profile(exp_dir / exp.laser.profile_file)
    kw = dict(
        n=exp.sample.refractive_index,
        screen_distance_mm=exp.camera.screen_distance_mm,
        center_mm=exp.laser.center_mm,
        half_section=True,
    )
    sec, scene, paths = ray_paths(
        geom, profile.x_mm, profile.intensity, n_rays=80, **kw
    )
    raster = render_raster(geom, profile.x_mm, profile.intensity, n_rays=2048, **kw)
    plot_rays(
        sec,
        scene,
        paths,
        path,
        raster=raster,
        title=f"B = {branch.B:g}, Δ = {state.delta:.4f} L_s (sulcus branch)",
    )
    return path


def _solver_checks(quick: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    b = biot.solve(refine=2).summary()
    out["Biot critical stretch (coarse)"] = b.get("critical_stretch")
    out["Biot critical strain error vs 0.456311"] = (
        None
        if b.get("critical_strain") is None
        else b["critical_strain"] - 0.45631098730
    )
    if not quick:
        h = halfspace.solve(**halfspace.QUICK).summary()
        out["half-space crease strain (coarse)"] = h.get("crease_strain")
        out["half-space crease strain error bar"] = h.get("crease_strain_error")
    return out
