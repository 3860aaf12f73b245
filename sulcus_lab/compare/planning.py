"""Planning a caustic camera: how wide the model's light gets on the screen, against
the camera's field, and what screen distance keeps all of it in view
(``sulcus-lab plan``).

The states of a diagram's stable smooth and sulcus branches between the lowest gap
the protocol reaches and the gap where the sulcus vanishes are ray-traced at the
folder's screen distance D (the project's tracer, as ``compare`` does it: laser
profile, refractive index, screen placed below the least compressed state; the
sulcus states thinned to one per 0.1 mm of gap). The pattern's extent from the
sheet centre c is, for a sulcus state, that of its shadow's two bright flanks (their
maxima, :func:`analysis.shadow.light_features` against the least compressed smooth
state; the shadow's width between their half levels is reported too), and for a
smooth state (or a flank beyond the traced screen) the half-width that holds
``coverage`` of its power,

    e = max(|x_lo - c|, |x_hi - c|),   P(x < x_lo) = P(x > x_hi) = (1 - coverage)/2.
 Beyond the slab the rays are straight lines, so each extent is affine in D,
``e(D) = e0 + s D``: it is traced again at a second distance ``D2`` to give
``e0, s`` per state, and the screen distance that keeps the widest pattern inside
the camera's half-field ``h`` (the smaller of its two sides about c) is

    D* = min over states of (h - e0) / s      (s > 0),

checked by a third trace at ``D*`` (its widest extent is reported beside ``h``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analysis.config import load_experiment
from analysis.shadow import light_features
from optics.horseshoe import close_tip_cavity
from optics.render import render_history
from sulcus_lab.compare.comparison import trace_settings
from sulcus_lab.compare.diagram import branch_data, check_slab
from sulcus_lab.compare.mapping import SMOOTH, SULCUS
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.branches import tracing_outline
from sulcus_lab.io.hdf5 import read_h5

#: fraction of a smooth state's power its extent holds (2 sigma of a Gaussian band)
COVERAGE = 0.95
#: sulcus states kept: one per this much gap (mm)
GAP_BIN_MM = 0.1
#: traced screen half-width, in camera half-fields (wide enough for the flanks)
SCREEN_FACTOR = 4.0


@dataclass(frozen=True)
class PatternExtent:
    """The light of each traced state at one screen distance (mm)."""

    screen_distance_mm: float
    gap_mm: np.ndarray
    branch: np.ndarray
    extent_mm: np.ndarray
    shadow_width_mm: np.ndarray
    shadow_lower_bound: np.ndarray


def camera_field_mm(camera: Any) -> tuple[float, float]:
    """Screen x (mm) of the raster line's two ends, from the axis along the line."""
    (u0, v0), (u1, v1) = camera.raster_line_px
    e = np.array([u1 - u0, v1 - v0], float)
    e /= np.linalg.norm(e)
    au, av = camera.axis_px
    ends = sorted(
        float(np.dot([u - au, v - av], e)) * camera.mm_per_px
        for u, v in ((u0, v0), (u1, v1))
    )
    return ends[0], ends[1]


def extent(x_mm: np.ndarray, irradiance: np.ndarray, centre_mm: float) -> float:
    """Half-width about ``centre_mm`` holding ``COVERAGE`` of a raster's power."""
    p = np.clip(np.asarray(irradiance, float), 0, None)
    cum = np.cumsum(p)
    if not cum[-1] > 0:
        return float("nan")
    tail = 0.5 * (1 - COVERAGE) * cum[-1]
    lo = x_mm[int(np.searchsorted(cum, tail))]
    hi = x_mm[min(int(np.searchsorted(cum, cum[-1] - tail)), x_mm.size - 1)]
    return float(max(abs(lo - centre_mm), abs(hi - centre_mm)))


def trace_extents(
    geoms: list[np.ndarray],
    labels: np.ndarray,
    gaps: np.ndarray,
    trace: dict[str, Any],
    screen_distance_mm: float,
    half_screen_mm: float,
) -> PatternExtent:
    """Trace ``geoms`` (least compressed first) at one screen distance over
    ``centre +- half_screen_mm`` and measure every state's light."""
    c = float(trace["center_mm"])
    n_px = max(int(np.ceil(2 * half_screen_mm / trace["pixel_mm"])), 16)
    rh = render_history(
        geoms,
        trace["profile"].x_mm,
        trace["profile"].intensity,
        n=trace["n"],
        screen_distance_mm=screen_distance_mm,
        x_edges_mm=np.linspace(c - half_screen_mm, c + half_screen_mm, n_px + 1),
        n_rays=trace["n_rays"],
        blur_mm=trace["pixel_mm"],
        center_mm=c,
        half_section=True,
    )
    x, irr = rh.x_centers_mm, rh.irradiance
    ext = np.array([extent(x, row, c) for row in irr])
    width = np.full(len(geoms), np.nan)
    bound = np.zeros(len(geoms), bool)
    for k in np.flatnonzero(labels == "sulcus"):
        f = light_features(irr[k], x, irr[0])
        if f["dark_centre"]:
            width[k], bound[k] = f["width_mm"], bool(f["width_lower_bound"])
            peaks = np.array([f["left_peak_mm"], f["right_peak_mm"]], float)
            if np.all(np.isfinite(peaks)):
                ext[k] = float(np.max(np.abs(peaks - c)))
    return PatternExtent(screen_distance_mm, gaps, labels, ext, width, bound)


def plan_camera(
    exp_dir: str | os.PathLike[str],
    sim: str | os.PathLike[str],
    *,
    min_gap_mm: float | None = None,
    B: float | None = None,
    n_rays: int = 1024,
    second_distance_factor: float = 1.5,
) -> dict[str, Any]:
    """The predicted pattern's extent and shadow against the folder's camera field,
    and the screen distance keeping it in view (module docstring).

    ``min_gap_mm``: the lowest gap the protocol reaches (default: the processed
    steps' lowest gap, else the loading fold: the shadow just after it).
    """
    exp_dir = Path(exp_dir)
    exp = load_experiment(exp_dir)
    if exp.camera is None or exp.laser is None:
        raise PipelineInputError(
            f"{exp_dir / 'experiment.toml'}: [camera] and [laser] are needed to plan "
            "the caustic camera"
        )
    L = exp.sample.length_mm
    branch = check_slab(Path(sim), L, exp.sample.thickness_mm, B)
    bd = branch_data(branch)
    fold, vanish = bd.loading_fold_delta * L, bd.vanishing_delta * L
    lowest = min_gap_mm if min_gap_mm is not None else _lowest_gap(exp_dir, fold)
    ids, labels_a, gaps_a = _planned_states(bd, L, lowest, fold, vanish)
    geoms = [close_tip_cavity(tracing_outline(branch.points[i]) * L)[0] for i in ids]
    trace = trace_settings(exp, exp_dir, n_rays, 0.0)
    trace["pixel_mm"] = exp.camera.mm_per_px
    lo, hi = camera_field_mm(exp.camera)
    c = float(exp.laser.center_mm)
    half_field = min(c - lo, hi - c)
    d1 = float(exp.camera.screen_distance_mm)
    d2 = second_distance_factor * d1
    e1 = trace_extents(geoms, labels_a, gaps_a, trace, d1, SCREEN_FACTOR * half_field)
    e2 = trace_extents(
        geoms,
        labels_a,
        gaps_a,
        trace,
        d2,
        SCREEN_FACTOR * half_field * second_distance_factor,
    )
    slope = (e2.extent_mm - e1.extent_mm) / (d2 - d1)
    e0 = e1.extent_mm - slope * d1
    growing = slope > 0
    d_star = float(np.min((half_field - e0[growing]) / slope[growing]))
    check = trace_extents(
        geoms, labels_a, gaps_a, trace, max(d_star, 1.0), 2.0 * half_field
    )
    widest = int(np.nanargmax(e1.extent_mm))
    sul = labels_a == SULCUS
    w = np.where(sul, e1.shadow_width_mm, np.nan)
    k_form = int(np.flatnonzero(sul)[np.argmin(np.abs(gaps_a[sul] - lowest))])
    return {
        "experiment": exp.name,
        "simulation": str(sim),
        "B": branch.B,
        "screen_distance_mm": d1,
        "camera_field_mm": [lo, hi],
        "half_field_mm": half_field,
        "lowest_gap_mm": lowest,
        "loading_fold_gap_mm": fold,
        "vanishing_gap_mm": vanish,
        "n_states": len(geoms),
        "widest_extent_mm": float(e1.extent_mm[widest]),
        "widest_extent_gap_mm": float(gaps_a[widest]),
        "widest_extent_branch": str(labels_a[widest]),
        "pattern_in_view": bool(np.nanmax(e1.extent_mm) <= half_field),
        "shadow_width_at_lowest_gap_mm": _none(w[k_form]),
        "shadow_width_lower_bound": bool(e1.shadow_lower_bound[k_form]),
        "shadow_width_range_mm": [_none(np.nanmin(w)), _none(np.nanmax(w))],
        "shadow_in_view_from_gap_mm": _in_view_from(e1, half_field),
        "screen_distance_for_full_view_mm": d_star,
        "widest_extent_at_that_distance_mm": float(np.nanmax(check.extent_mm)),
        "coverage": COVERAGE,
    }


def _planned_states(
    bd: Any, L: float, lowest: float, fold: float, vanish: float
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The states to trace, least compressed first: the smooth branch's reference
    and fold states, and one sulcus state per :data:`GAP_BIN_MM` between the lowest
    gap and the vanishing (gaps in mm); their point ids, branch labels and gaps."""
    ids, labels, gaps = [], [], []
    for label in (SMOOTH, SULCUS):
        d, _, _, pts = bd.curve(label)
        g = d * L
        keep = (g >= min(lowest, fold) - 1e-9) & (g <= vanish + 0.5)
        if label == SULCUS:
            keep &= g >= lowest - 1e-9
        if not keep.any():  # the state nearest to the lowest gap
            keep = np.abs(g - lowest) == np.abs(g - lowest).min()
        idx = np.flatnonzero(keep)
        if label == SULCUS:  # one state per gap bin (the lowest of each)
            bins = np.floor((g[idx] - g[idx].min()) / GAP_BIN_MM + 1e-9)
            idx = idx[np.unique(bins, return_index=True)[1]]
        else:  # the least compressed (the reference) and the fold's
            idx = np.unique([idx[np.argmin(g[idx])], idx[np.argmax(g[idx])]])
        keep = np.isin(np.arange(g.size), idx)
        ids += list(pts[keep])
        labels += [label] * int(keep.sum())
        gaps += list(g[keep])
    order = np.argsort(-np.asarray(gaps), kind="stable")  # least compressed first
    ids = [ids[k] for k in order]
    labels_a, gaps_a = np.asarray(labels)[order], np.asarray(gaps)[order]
    return ids, labels_a, gaps_a


def _none(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)


def _in_view_from(e: PatternExtent, half_field: float) -> float | None:
    """The lowest gap from which every sulcus state above it (up to the vanishing)
    keeps its light inside the field."""
    sul = np.flatnonzero(e.branch == "sulcus")
    order = sul[np.argsort(-e.gap_mm[sul])]
    ok = None
    for k in order:
        if e.extent_mm[k] > half_field:
            break
        ok = float(e.gap_mm[k])
    return ok


def _lowest_gap(exp_dir: Path, fold_mm: float) -> float:
    """The processed steps' lowest gap, else the loading fold's gap."""
    results = exp_dir / "processed" / "results.h5"
    if results.is_file():
        try:
            return float(np.min(read_h5(results)["force"]["steps"]["gap_mm"]))
        except (KeyError, ValueError):
            pass
    return fold_mm


def plan_lines(plan: dict[str, Any]) -> list[str]:
    """What ``sulcus-lab plan`` prints."""
    lo, hi = plan["camera_field_mm"]
    w = plan["shadow_width_at_lowest_gap_mm"]
    wl = ">= " if plan["shadow_width_lower_bound"] else ""
    lines = [
        f"{plan['experiment']}: B = {plan['B']:g}, screen at "
        f"{plan['screen_distance_mm']:g} mm, camera field {lo:.1f} .. {hi:.1f} mm "
        f"(half-field {plan['half_field_mm']:.1f} mm)",
        f"predicted light: widest {plan['widest_extent_mm']:.1f} mm from the sheet "
        f"centre ({plan['widest_extent_branch']} state at "
        f"{plan['widest_extent_gap_mm']:.2f} mm; a sulcus state's flank maxima, "
        f"{100 * plan['coverage']:g} % of a smooth band's power), "
        + ("all in view" if plan["pattern_in_view"] else "beyond the camera's field"),
        "shadow at the lowest gap "
        f"({plan['lowest_gap_mm']:.2f} mm): "
        + ("none" if w is None else f"{wl}{w:.1f} mm wide")
        + "; sulcus light in view from "
        + (
            "no gap"
            if plan["shadow_in_view_from_gap_mm"] is None
            else f"{plan['shadow_in_view_from_gap_mm']:.2f} mm up"
        ),
        "screen distance keeping the whole pattern in view: "
        f"{plan['screen_distance_for_full_view_mm']:.0f} mm (traced there: widest "
        f"{plan['widest_extent_at_that_distance_mm']:.1f} mm)",
    ]
    return lines
