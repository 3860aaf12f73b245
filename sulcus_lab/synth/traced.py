"""Digital twin, optics from the model: the light of a branches file's states as the
project's own ray tracer computes it (what ``sulcus-lab trace`` draws).

Every frame of a twin made from a diagram shows the ray-traced screen irradiance of
the state the slab is in: at plate gap g (mm) the stable state of its branch
(smooth, or sulcus between a formation and its vanishing) nearest in
``Delta = g / L_s``, the same choice as :func:`sulcus_lab.compare.mapping.map_steps`
makes for ``compare``. The states are traced by :func:`optics.render.render_history`
exactly as :func:`sulcus_lab.compare.comparison.trace_mapped_states` does: the
deformed outlines in mm (self-contact tip cavity closed), mirrored about the axis,
refractive index n, the screen ``screen_distance_mm`` below the least compressed
state's lowest point (kept for every state), the laser sheet's profile
``I0(x - c)`` with ``c`` its centre, a Gaussian blur of one camera pixel, and the
pixels covering the camera's field (pitch half a camera pixel).

So the smooth branch's broadening band, the precursor's dark centre before the fold
and the sulcus's field-wide shadow with its bright flanks (outside a narrow camera's
view) are the model's own, not an imitation (:mod:`sulcus_lab.synth.caustic`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optics.horseshoe import close_tip_cavity
from optics.render import render_history
from sulcus_lab.compare.diagram import branch_data, read_diagram
from sulcus_lab.compare.mapping import SMOOTH, SULCUS, gap_mm_to_delta
from sulcus_lab.io.branches import tracing_outline

#: rays per traced state (as ``compare``'s default)
N_RAYS = 2048


def state_ids(
    gap_mm: np.ndarray, sulcus: np.ndarray, bd: object, length_mm: float
) -> np.ndarray:
    """Per frame the id of the stable state of its branch (``sulcus`` per frame)
    nearest in Delta to its gap (into ``bd``'s arrays, a
    :class:`sulcus_lab.compare.mapping.BranchData`)."""
    d = gap_mm_to_delta(np.asarray(gap_mm, float), length_mm)
    out = np.empty(d.size, dtype=int)
    curves = {lab: bd.curve(lab) for lab in (SMOOTH, SULCUS)}
    for k, (dk, s) in enumerate(zip(d, np.asarray(sulcus, bool), strict=True)):
        cd, _, _, ids = curves[SULCUS if s else SMOOTH]
        out[k] = int(ids[np.argmin(np.abs(cd - dk))])
    return out


def traced_rasters(
    branches_file: str | Path,
    length_mm: float,
    gap_mm: np.ndarray,
    sulcus: np.ndarray,
    *,
    profile_x_mm: np.ndarray,
    profile_intensity: np.ndarray,
    refractive_index: float,
    screen_distance_mm: float,
    x_range_mm: tuple[float, float],
    pixel_mm: float,
    blur_mm: float,
    center_mm: float = 0.0,
    n_rays: int = N_RAYS,
) -> dict:
    """The traced irradiance of the states a twin's frames visit.

    Parameters
    ----------
    branches_file : a branches file of ``sulcus-lab solve strip`` (its smallest B).
    length_mm : L_s (mm), the scale of its outlines.
    gap_mm, sulcus : per frame the plate gap (mm) and whether the slab is on the
        sulcus branch.
    profile_x_mm, profile_intensity : the laser sheet's profile (x from its centre).
    refractive_index, screen_distance_mm : the sample's n and the screen distance.
    x_range_mm, pixel_mm : screen range covered (mm) and the traced pixels' pitch.
    blur_mm : Gaussian blur (standard deviation, mm) of the rasters.
    center_mm : the sheet's centre on the slab (mm).

    Returns
    -------
    dict
        ``x_mm`` (m,), ``gap_mm`` (k,), ``branch`` (k,) of "smooth"/"sulcus",
        ``irradiance`` (k, m) and ``state`` (k,) ids, one row per distinct state;
        the form :class:`sulcus_lab.synth.sim.SimCurves` ``rasters`` takes.
    """
    branch = read_diagram(Path(branches_file))
    bd = branch_data(branch)
    ids = state_ids(gap_mm, sulcus, bd, length_mm)
    unique = np.unique(ids)
    # the least compressed state first: it fixes the screen (as `compare` does)
    unique = unique[np.argsort(-bd.delta[unique], kind="stable")]
    geoms = [
        close_tip_cavity(tracing_outline(branch.points[i]) * length_mm)[0]
        for i in unique
    ]
    lo, hi = x_range_mm
    n_px = max(int(np.ceil((hi - lo) / pixel_mm)), 3)
    rh = render_history(
        geoms,
        np.asarray(profile_x_mm, float),
        np.asarray(profile_intensity, float),
        n=refractive_index,
        screen_distance_mm=screen_distance_mm,
        x_edges_mm=np.linspace(lo, hi, n_px + 1),
        n_rays=n_rays,
        blur_mm=blur_mm,
        center_mm=center_mm,
        half_section=True,
    )
    return {
        "x_mm": np.asarray(rh.x_centers_mm, float),
        "gap_mm": bd.delta[unique] * length_mm,
        "branch": np.asarray(bd.branch[unique]).astype(str),
        "irradiance": np.asarray(rh.irradiance, float),
        "state": unique,
    }
