"""Simulated against measured: the caustic raster history (Fig. 4) and the force fit.

The experiment folder must have been processed (``DIR/processed/results.h5``). The
simulation is a branches file of the strip scene (:mod:`sulcus_lab.io.branches`); one
branch (one B) is used. Steps:

1. Map each measured step's plate gap to a computed state following the one-way
   hysteresis (:func:`sulcus_lab.compare.mapping.map_steps`): the smooth branch until
   the loading fold, the self-contacting (sulcus) branch back to where it ends.
2. Ray-trace each mapped state's deformed cross-section (outline ×
   ``sample.length_mm``) with the folder's measured laser profile, refractive index,
   screen distance and camera pixels (:func:`optics.render.render_history`).
3. Compare the two histories step by step (normalized cross-correlation,
   :func:`sulcus_lab.compare.caustics.compare_caustics`); the simulated formation and
   vanishing are the mapping's (the jump at the loading fold, the end of the sulcus
   branch), never a detector that needs both flanks inside the camera field. The
   simulated history is traced on the whole screen too (the shadow's true extent,
   its width against the gap): the paper's Fig. 4 (``caustic_comparison.png``) and
   its numbers (``comparison.json``'s ``caustic_history``).
4. Fit ``force_N = scale · F_model(gap) + offset_N`` to the measured compression branch,
   with ``F_model`` the simulated plate force of the stable smooth branch
   (:func:`sulcus_lab.compare.forcefit.fit_force`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from analysis.config import load_experiment
from analysis.folder import inventory
from optics.horseshoe import close_tip_cavity
from optics.render import render_history
from optics.source import read_profile
from solver.branch import Branch
from sulcus_lab.compare.caustics import (
    CausticMatch,
    Fig4Data,
    compare_caustics,
    fig4_record,
    mapped_events,
    shadow_history,
    sheet_normalized,
    with_simulated_events,
)
from sulcus_lab.compare.diagram import (
    branch_data,
    check_slab,
    model_curves,
    smooth_force_model,
)
from sulcus_lab.compare.force_model import ForceModel
from sulcus_lab.compare.forcefit import fit_force
from sulcus_lab.compare.mapping import BranchData, map_steps
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.branches import tracing_outline
from sulcus_lab.io.hdf5 import Quantity, read_h5, write_h5
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.io.output_path import check_not_input
from sulcus_lab.io.provenance import provenance
from sulcus_lab.log import RunLog, logger
from sulcus_lab.measured.force import measured_force
from sulcus_lab.measured.layout import COMPARE_DIR, PROCESSED_DIR


@dataclass
class Comparison:
    """What :func:`compare_folder` computed (see ``comparison.json``)."""

    summary: dict[str, Any]
    measured: np.ndarray
    measured_x_mm: np.ndarray
    simulated: np.ndarray
    simulated_x_mm: np.ndarray
    step_gap_mm: np.ndarray
    step_cycle: np.ndarray
    state_branch: np.ndarray
    state_point: np.ndarray
    figures: list[Path]
    elapsed_s: float


#: half-width of the full-screen trace in camera half-widths
FULL_SCREEN_FACTOR = 4.0


def full_screen_edges(
    camera_edges_mm: np.ndarray, center_mm: float, factor: float
) -> np.ndarray:
    """Pixel edges of the whole screen: ``center_mm ± factor * h`` with ``h`` the
    camera field's largest distance from ``center_mm`` (mm), pixels twice the
    camera's pitch."""
    pitch = 2.0 * float(np.median(np.diff(camera_edges_mm)))
    half = factor * float(np.max(np.abs(camera_edges_mm - center_mm)))
    n = max(int(np.ceil(2 * half / pitch)), 3)
    return np.linspace(center_mm - half, center_mm + half, n + 1)


def render_states(
    geoms: list[np.ndarray],
    order: list[int],
    inverse: np.ndarray,
    edges_mm: np.ndarray,
    trace: dict[str, Any],
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, Any]:
    """Ray-trace the distinct states in ``order`` (the first fixes the screen) onto
    the pixels ``edges_mm`` and return one raster per step (``inverse`` maps steps
    to states), the pixel centres (mm) and the :class:`optics.render.RasterHistory`.
    ``trace`` holds the folder's ``profile``, ``n``, ``screen_distance_mm``,
    ``n_rays``, ``blur_mm`` and ``center_mm``."""
    rh = render_history(
        [geoms[k] for k in order],
        trace["profile"].x_mm,
        trace["profile"].intensity,
        n=trace["n"],
        screen_distance_mm=trace["screen_distance_mm"],
        x_edges_mm=edges_mm,
        n_rays=trace["n_rays"],
        blur_mm=trace["blur_mm"],
        center_mm=trace["center_mm"],
        half_section=True,
        progress=progress,
    )
    rasters = np.empty_like(rh.irradiance)
    rasters[order] = rh.irradiance
    return rasters[inverse], rh.x_centers_mm, rh


def fig4_data(
    measured: np.ndarray,
    simulated: np.ndarray,
    x_mm: np.ndarray,
    full: np.ndarray | None,
    full_x_mm: np.ndarray | None,
    gap_mm: np.ndarray,
    cycle: np.ndarray,
    match: CausticMatch,
    bd: BranchData,
    length_mm: float,
) -> tuple[Fig4Data, dict]:
    """The figure's data (histories on one scale, events measured / simulated (the
    mapping's, see :func:`sulcus_lab.compare.caustics.with_simulated_events`) /
    full-screen, out-of-field steps) and its record for ``comparison.json``."""
    m_norm, _ = sheet_normalized(measured)
    s_norm, s_peak = sheet_normalized(simulated)
    m_shadow = shadow_history(x_mm, measured, gap_mm, cycle)
    full_shadow = beyond = None
    full_events: list = []
    if full is not None and full_x_mm is not None:
        full_shadow = shadow_history(full_x_mm, full, gap_mm, cycle)
        full_events = full_shadow.events
        beyond = full_shadow.beyond(float(x_mm[0]), float(x_mm[-1]))
    fig = Fig4Data(
        measured=m_norm,
        simulated=s_norm,
        x_mm=x_mm,
        gap_mm=gap_mm,
        cycle=cycle,
        ncc=match.ncc,
        full=None if full is None else full / s_peak,
        full_x_mm=full_x_mm,
        measured_events=match.measured_events,
        mapped_events=match.simulated_events,
        full_events=full_events,
        beyond_field=beyond,
        fold_gap_mm=bd.loading_fold_delta * length_mm,
        sulcus_end_gap_mm=bd.vanishing_delta * length_mm,
    )
    return fig, fig4_record(fig, m_shadow, full_shadow)


def pixel_edges(x_mm: np.ndarray) -> tuple[np.ndarray, float]:
    """Bin edges (mm) of a raster's pixel centres ``x_mm`` and the pixel pitch."""
    dx = float(np.median(np.diff(x_mm)))
    return np.r_[x_mm - 0.5 * dx, x_mm[-1] + 0.5 * dx], dx


def trace_settings(exp, exp_dir: Path, n_rays: int, blur_mm: float) -> dict:
    """The ray tracer's settings for an experiment: its laser profile, the sample's
    refractive index, the screen distance, rays per state, camera blur (mm), beam
    centre (mm)."""
    return {
        "profile": read_profile(Path(exp_dir) / exp.laser.profile_file),
        "n": exp.sample.refractive_index,
        "screen_distance_mm": exp.camera.screen_distance_mm,
        "n_rays": n_rays,
        "blur_mm": blur_mm,
        "center_mm": exp.laser.center_mm,
    }


def default_out(exp_dir: str | os.PathLike[str]) -> Path:
    """Where ``compare`` and ``fit-force`` write: ``DIR/processed/compare`` (a re-run
    of ``process`` keeps it)."""
    return Path(exp_dir) / PROCESSED_DIR / COMPARE_DIR


def measured_history(results_h5: Path) -> dict[str, np.ndarray]:
    """The measured raster history of a processed folder (rows = steps): ``image``,
    ``x_mm`` and ``gap_mm`` (float), ``cycle`` (int)."""
    if not results_h5.exists():
        raise PipelineInputError(
            f"{results_h5} does not exist: run `sulcus-lab process "
            f"{results_h5.parent.parent}` first"
        )
    data = read_h5(results_h5)
    try:
        h = data["caustic"]["history"]
        out = {
            "image": np.asarray(h["image"]),
            "x_mm": np.asarray(h["x_mm"]).astype(float),
            "gap_mm": np.asarray(h["gap_mm"]).astype(float),
            "cycle": np.asarray(h["cycle"]).astype(int),
        }
    except KeyError as exc:
        raise PipelineInputError(
            f"{results_h5}: no caustic raster history (caustic/history/{exc.args[0]}); "
            "the folder needs a caustic record and a force log, see the skipped "
            "stages in processed/summary.json"
        ) from exc
    return out


@dataclass(frozen=True)
class TracedStates:
    """The mapped states ray-traced onto the camera's pixels (``simulated``, one row
    per step) and, unless not asked for, onto the whole screen (``full``,
    ``full_x_mm``)."""

    simulated: np.ndarray
    x_mm: np.ndarray
    full: np.ndarray | None
    full_x_mm: np.ndarray | None
    n_states: int
    wall_time_s: float
    widest_tip_cavity_closed_mm: float


@dataclass(frozen=True)
class ForceComparison:
    """The simulated compression branch fitted to the measured one."""

    fit: Any  # sulcus_lab.compare.forcefit.ForceFitResult
    model: ForceModel
    loops: list[dict]
    fitted_gap_mm: np.ndarray
    unloading_gap_mm: np.ndarray
    unloading_f: np.ndarray


#: the force-fit fields that ``comparison.json`` keeps
SUMMARY_FIT_KEYS = (
    "scale",
    "scale_err",
    "offset_N",
    "offset_err_N",
    "chi2_red",
    "n_points",
    "status",
    "message",
    "model_method",
    "model_note",
)


def trace_mapped_states(
    exp: Any,
    exp_dir: Path,
    branch: Branch,
    point: np.ndarray,
    x_mm: np.ndarray,
    *,
    n_rays: int,
    blur_mm: float | None,
    full_screen_factor: float,
    progress: Callable[[int, int], None] | None = None,
) -> TracedStates:
    """Ray-trace each distinct mapped state (``point``: branch point per step) with
    the folder's laser profile, refractive index and screen distance onto the
    camera's pixels ``x_mm`` (blur default: one pixel), and onto the whole screen
    (``full_screen_factor`` camera half-widths; 0: not traced)."""

    if exp.laser is None or exp.camera is None:
        raise PipelineInputError(
            f"{exp_dir / 'experiment.toml'}: [laser] and [camera] are needed to "
            "ray-trace the simulated caustics"
        )
    L = exp.sample.length_mm
    edges, dx = pixel_edges(x_mm)
    unique_ids, inverse = np.unique(point, return_inverse=True)
    closed = [
        close_tip_cavity(tracing_outline(branch.points[i]) * L) for i in unique_ids
    ]
    geoms = [g for g, _ in closed]
    # the screen stays where the first (least compressed) state puts it, as measured
    first = int(np.argmax([branch.points[i].delta for i in unique_ids]))
    order = [first, *[k for k in range(len(geoms)) if k != first]]
    trace = trace_settings(exp, exp_dir, n_rays, dx if blur_mm is None else blur_mm)
    simulated, _, rh = render_states(geoms, order, inverse, edges, trace, progress)
    full = full_x = None
    if full_screen_factor > 0:
        full_edges = full_screen_edges(edges, exp.laser.center_mm, full_screen_factor)
        full, full_x, _ = render_states(geoms, order, inverse, full_edges, trace)
    return TracedStates(
        simulated=simulated,
        x_mm=x_mm,
        full=full,
        full_x_mm=full_x,
        n_states=len(geoms),
        wall_time_s=rh.wall_time_s,
        widest_tip_cavity_closed_mm=max(w for _, w in closed),
    )


def match_histories(
    hist: dict[str, np.ndarray],
    traced: TracedStates,
    smap: Any,
    bd: BranchData,
    length_mm: float,
) -> tuple[CausticMatch, Fig4Data, dict]:
    """Step-by-step NCC of the measured and simulated histories, with the simulated
    events the mapping's (the branch jump at the loading fold and the end of the
    sulcus branch: a detector in the camera field misses a shadow whose flanks lie
    outside it), and the Fig. 4 data and record."""
    gap, cycle, x = hist["gap_mm"], hist["cycle"], traced.x_mm
    match = compare_caustics(hist["image"], x, traced.simulated, x, gap, cycle)
    match = with_simulated_events(
        match,
        mapped_events(smap.formation_steps, smap.vanishing_steps, gap, cycle),
        "the mapping (jump at the loading fold, end of the sulcus branch)",
    )
    fig4, record = fig4_data(
        hist["image"],
        traced.simulated,
        x,
        traced.full,
        traced.full_x_mm,
        gap,
        cycle,
        match,
        bd,
        length_mm,
    )
    return match, fig4, record


def fit_simulated_force(
    bd: BranchData, length_mm: float, source: str, results: dict[str, Any]
) -> ForceComparison:
    """Fit the stable smooth branch's force (the compression model) to the measured
    compression branch stored by ``process``, inside the model's gap range."""
    _, _, unl_gap, unl_f = model_curves(bd, length_mm, source)
    model = smooth_force_model(bd, length_mm, source)
    measured = measured_force(results=results)
    g, f, s = measured.compression_branch()
    inside = (g >= model.gap_mm.min()) & (g <= model.gap_mm.max())
    fit = fit_force(
        g[inside],
        f[inside],
        s[inside],
        model.gap_mm,
        model.f,
        model_slope_per_mm=model.slope_given,
    )
    return ForceComparison(fit, model, measured.loops(), g[inside], unl_gap, unl_f)


def draw_comparison(
    out: Path,
    fig4: Fig4Data,
    fig4_rec: dict,
    force: ForceComparison,
    title: str,
    pdf: bool,
) -> list[Path]:
    """Fig. 4 (``caustic_comparison.png``), the shadow width against the gap and the
    force fit of the simulated compression branch, into ``out``."""
    from sulcus_lab.figures.compare import (  # matplotlib only when drawing
        plot_fig4,
        plot_force_fit,
        plot_shadow_width,
    )

    dense_gap, dense_f = force.model.dense()
    out.mkdir(parents=True, exist_ok=True)
    figures: list[Path] = []
    figures += plot_fig4(out / "caustic_comparison.png", fig4, pdf=pdf)
    figures += plot_shadow_width(out / "shadow_width.png", fig4_rec, pdf=pdf)
    figures += plot_force_fit(
        out / "force_fit_simulation.png",
        force.loops,
        force.fit.scale,
        force.fit.offset_N,
        dense_gap,
        dense_f,
        fitted_gap_mm=force.fitted_gap_mm,
        unloading_gap_mm=force.unloading_gap_mm,
        unloading_f=force.unloading_f,
        title=title,
        pdf=pdf,
    )
    return figures


def comparison_summary(
    exp_name: str,
    sim: Path,
    branch: Branch,
    match: CausticMatch,
    fig4_rec: dict,
    smap: Any,
    traced: TracedStates,
    force: ForceComparison,
    n_rays: int,
    figures: list[Path],
) -> dict[str, Any]:
    """The fields of ``comparison.json`` (without its provenance)."""
    fit = force.fit.as_dict()
    return {
        "format": "sulcus-lab-comparison/1",
        "experiment": exp_name,
        "simulation": {"file": str(sim), "B": branch.B, "n_points": len(branch.points)},
        "force_fit": {k: fit[k] for k in SUMMARY_FIT_KEYS},
        "caustic_match": match.as_dict(),
        "caustic_history": fig4_rec,
        "mapping": {
            "formation_steps": smap.formation_steps,
            "vanishing_steps": smap.vanishing_steps,
            "status": smap.status,
            "message": smap.message,
        },
        "raytrace": {
            "n_rays": n_rays,
            "n_states": traced.n_states,
            "wall_time_s": traced.wall_time_s,
            "widest_tip_cavity_closed_mm": traced.widest_tip_cavity_closed_mm,
        },
        "figures": [p.name for p in figures],
    }


def comparison_tree(
    hist: dict[str, np.ndarray],
    traced: TracedStates,
    smap: Any,
    match: CausticMatch,
    force: ForceComparison,
) -> dict[str, Any]:
    """The groups of ``comparison.h5``: both histories, the full-screen trace (empty
    when not traced), the steps with their NCC and the force fit."""
    full = traced.full if traced.full is not None else np.zeros((0, 0))
    full_x = traced.full_x_mm if traced.full_x_mm is not None else np.zeros(0)
    x = traced.x_mm
    return {
        "measured": {
            "image": Quantity(hist["image"], "profile intensity"),
            "x_mm": Quantity(x, "mm"),
        },
        "simulated": {
            "image": Quantity(traced.simulated, "laser intensity"),
            "x_mm": Quantity(x, "mm"),
            "state_point": Quantity(smap.point, "1"),
            "state_branch": smap.branch,
        },
        "simulated_full_screen": {
            "image": Quantity(full, "laser intensity"),
            "x_mm": Quantity(full_x, "mm"),
        },
        "steps": {
            "gap_mm": Quantity(hist["gap_mm"], "mm"),
            "cycle": Quantity(hist["cycle"], "1"),
            "ncc": Quantity(match.ncc, "1"),
        },
        "force_fit": {
            "residuals_N": Quantity(np.asarray(force.fit.residuals_N), "N"),
            "gap_mm": Quantity(force.fitted_gap_mm, "mm"),
            "model_gap_mm": Quantity(force.model.gap_mm, "mm"),
            "model_f": Quantity(force.model.f, "mu0 L_s"),
        },
    }


#: Relative difference of the diagram's B from the sample's own above which
#: ``compare`` warns (B enters through l_r = B^(1/3): 1 % in B is 0.3 % in l_r).
SKIN_B_RTOL = 0.01


def warn_skin_mismatch(exp: Any, diagram_B: float, sim: Path) -> str | None:
    """Warn (WARNING, so it reaches the summary's ``warnings``) when the diagram was
    computed for another skin stiffness than the sample's own ``[sample] skin_B`` or
    ``regularization_length_mm`` (B = (l_r/L_s)^3, dimensionless); returns the line
    (None when they agree or the sample gives neither)."""
    s = exp.sample
    if s.skin_B is not None:
        own, source = float(s.skin_B), f"skin_B = {s.skin_B:g}"
    elif s.regularization_length_mm is not None:
        own = (s.regularization_length_mm / s.length_mm) ** 3
        source = f"regularization_length_mm = {s.regularization_length_mm:g}"
    else:
        return None
    if abs(diagram_B - own) <= SKIN_B_RTOL * max(abs(own), abs(diagram_B)):
        return None
    line = (
        f"compare: {sim} was computed for B = {diagram_B:g} but the sample's [sample] "
        f"{source} gives B = {own:g}: the simulated events and caustics are those "
        "of another skin (solve the strip for this sample: sulcus-lab solve strip "
        "--experiment DIR)"
    )
    logger("compare").warning(line)
    return line


def compare_folder(
    exp_dir: str | os.PathLike[str],
    sim: str | os.PathLike[str],
    *,
    B: float | None = None,
    n_rays: int = 2048,
    blur_mm: float | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    pdf: bool = False,
    progress: Callable[[int, int], None] | None = None,
    full_screen_factor: float = FULL_SCREEN_FACTOR,
) -> Comparison:
    """Compare an experiment folder with a simulation and write the comparison.

    Writes ``comparison.h5``, ``comparison.json`` and the figures into ``out_dir``
    (default ``exp_dir/processed/compare``, see :func:`default_out`), each file
    atomically. ``blur_mm`` defaults to one
    camera pixel (the measured raster's own resolution). The simulated history is
    also traced on the whole screen, ``full_screen_factor`` times the camera field's
    half-width about the sheet centre (pixels twice the camera's), so that the
    shadow's true extent and the simulated events are read where both of its flanks
    lie (``full_screen_factor = 0``: not traced).
    """
    t0 = time.perf_counter()
    exp_dir, sim = Path(exp_dir), Path(sim)
    exp = load_experiment(exp_dir)
    out = Path(out_dir) if out_dir is not None else default_out(exp_dir)
    inputs = [*map(Path, inventory(exp_dir, exp).present().values()), sim]
    check_not_input(out, inputs, container=exp_dir)
    runlog = RunLog("compare")
    with runlog.capture() as warnings:
        return _compare(
            exp, exp_dir, sim, out, B, n_rays, blur_mm, pdf, progress,
            full_screen_factor, warnings, t0,
        )  # fmt: skip


def _compare(
    exp: Any,
    exp_dir: Path,
    sim: Path,
    out: Path,
    B: float | None,
    n_rays: int,
    blur_mm: float | None,
    pdf: bool,
    progress: Callable[[int, int], None] | None,
    full_screen_factor: float,
    warnings: list[str],
    t0: float,
) -> Comparison:
    """The body of :func:`compare_folder`, run while its warnings are collected."""
    L = exp.sample.length_mm
    branch = check_slab(sim, L, exp.sample.thickness_mm, B)
    warn_skin_mismatch(exp, branch.B, sim)
    bd = branch_data(branch)
    results_h5 = exp_dir / "processed" / "results.h5"
    hist = measured_history(results_h5)
    smap = map_steps(hist["gap_mm"], bd, L)
    traced = trace_mapped_states(
        exp,
        exp_dir,
        branch,
        smap.point,
        hist["x_mm"],
        n_rays=n_rays,
        blur_mm=blur_mm,
        full_screen_factor=full_screen_factor,
        progress=progress,
    )
    match, fig4, fig4_rec = match_histories(hist, traced, smap, bd, L)
    fig4 = replace(fig4, title=f"{exp.name} against B = {branch.B:g} ({sim.name})")
    force = fit_simulated_force(bd, L, str(sim), read_h5(results_h5))
    figures = draw_comparison(
        out,
        fig4,
        fig4_rec,
        force,
        f"{exp.name}: fit of the simulated compression branch (B = {branch.B:g})",
        pdf,
    )
    summary = comparison_summary(
        exp.name, sim, branch, match, fig4_rec, smap, traced, force, n_rays, figures
    )
    summary["warnings"] = list(warnings)
    prov = provenance(
        parameters={"B": branch.B, "n_rays": n_rays, "blur_mm": blur_mm},
        inputs=[sim, results_h5],
    )
    write_h5(
        out / "comparison.h5",
        comparison_tree(hist, traced, smap, match, force),
        provenance=prov,
    )
    with atomic_file(out / "comparison.json") as fh:
        json.dump(jsonable({**summary, "provenance": prov}), fh, indent=1)
    return Comparison(
        summary=summary,
        measured=hist["image"],
        measured_x_mm=hist["x_mm"],
        simulated=traced.simulated,
        simulated_x_mm=hist["x_mm"],
        step_gap_mm=hist["gap_mm"],
        step_cycle=hist["cycle"],
        state_branch=smap.branch,
        state_point=smap.point,
        figures=figures,
        elapsed_s=time.perf_counter() - t0,
    )
