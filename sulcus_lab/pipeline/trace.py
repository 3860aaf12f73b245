"""Shapes ray-traced with a laser profile into caustic rasters (``sulcus-lab trace``).

Input geometry: a CSV of ``x_mm,y_mm`` rows (one closed boundary in order), or the
deformed outlines of a branches file (half sections in units of L_s, scaled to mm and
their self-contact tip cavities closed). Every state is traced onto the same pixels
(:func:`optics.render.render_raster`), the screen kept where the first state puts it.
Written: ``rasters.h5`` (every state, :func:`rasters_tree`), for a single geometry
``raster.csv`` and ``summary.json`` (:func:`write_single`), and the figures
(:func:`draw_trace_figures`).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from optics.errors import OpticsInputError
from optics.horseshoe import close_tip_cavity
from optics.render import ray_paths, render_raster
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.branches import read_branches, tracing_outline
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.progress import iter_bar


def read_geometry_csv(path: Path) -> np.ndarray:
    """Rows of ``x_mm,y_mm`` (header required) as an (m, 2) array."""
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise OpticsInputError(f"{path}: cannot read the geometry ({exc})") from exc
    if not rows:
        raise OpticsInputError(f"{path}: the geometry file is empty")
    header = [c.strip() for c in rows[0]]
    if header[:2] != ["x_mm", "y_mm"]:
        raise OpticsInputError(
            f"{path}: expected the header 'x_mm,y_mm', found {','.join(header)!r}"
        )
    pts = []
    for k, r in enumerate(rows[1:], start=2):
        try:
            pts.append((float(r[0]), float(r[1])))
        except (ValueError, IndexError) as exc:
            raise OpticsInputError(f"{path}: line {k} is not two numbers: {r}") from exc
    if len(pts) < 3:
        raise OpticsInputError(
            f"{path}: a closed boundary needs at least 3 points, found {len(pts)}"
        )
    return np.array(pts)


def outlines_to_mm(outlines_ls: list[np.ndarray], length_mm: float) -> list[np.ndarray]:
    """Scale solver outlines (half sections in units of L_s) to mm."""
    if length_mm is None or not np.isfinite(length_mm) or length_mm <= 0:
        raise OpticsInputError(
            f"--length-mm must be a positive length (L_s in mm) to scale solver "
            f"outlines, got {length_mm!r}"
        )

    # a self-contact fold is bonded: close the sub-wavelength cavity at its tip
    return [
        close_tip_cavity(np.asarray(o, dtype=float) * float(length_mm))[0]
        for o in outlines_ls
    ]


def read_branch_outlines(path: Path) -> list[np.ndarray]:
    """Deformed half-section outlines (units of L_s) of every state of every branch
    in a branches file of ``sulcus-lab solve strip``, in file order (the fine P2
    outlines where the file has them,
    :func:`sulcus_lab.io.branches.tracing_outline`)."""

    outlines = [tracing_outline(p) for b in read_branches(path) for p in b.points]
    if not outlines:
        raise OpticsInputError(f"{path}: the branches file holds no state")
    return outlines


def read_geometries(
    path: Path, length_mm: float | None, half_section: bool
) -> tuple[list[np.ndarray], bool]:
    """The geometries of a CSV (one) or a branches file (every state, in mm) and
    whether they are half sections (always, for a branches file)."""
    if path.suffix.lower() in (".h5", ".hdf5"):
        return outlines_to_mm(read_branch_outlines(path), length_mm), True
    return [read_geometry_csv(path)], bool(half_section)


def trace_states(
    geometries: list[np.ndarray],
    profile: Any,
    pixels: int,
    x_range: tuple[float, float] | None,
    progress: bool,
    **kw: Any,
) -> tuple[list[Any], np.ndarray]:
    """One :class:`optics.render.RasterResult` per geometry on ``pixels`` pixels over
    ``x_range`` (mm; default: the first state's automatic range), all on the first
    state's pixels and screen; returns the results and the pixel edges (mm)."""
    if pixels < 1:
        raise OpticsInputError(f"--pixels must be >= 1, got {pixels}")
    xr = None if x_range is None else (x_range[0], x_range[1], pixels)
    results = []
    edges = None
    for g in iter_bar(geometries, "trace", progress, unit="state"):
        if edges is None:
            r = render_raster(g, profile.x_mm, profile.intensity, x_range=xr, **kw)
            if xr is None:  # automatic range: redo it with the requested pixels
                xr = (r.x_edges_mm[0], r.x_edges_mm[-1], pixels)
                r = render_raster(g, profile.x_mm, profile.intensity, x_range=xr, **kw)
            edges = r.x_edges_mm
            # the screen stays where the first state puts it (measured once)
            kw["screen_y_mm"] = r.screen_y_mm
        else:
            r = render_raster(
                g, profile.x_mm, profile.intensity, x_edges_mm=edges, **kw
            )
        results.append(r)
    return results, edges


def rasters_tree(results: list[Any], edges: np.ndarray, method: str) -> dict:
    """The ``rasters.h5`` tree: irradiance per state and pixel, screen positions,
    flux ledgers and the irradiance of each ray family."""
    ledger_keys = list(results[0].ledger.as_dict())
    return {
        "attrs": {
            "n_states": len(results),
            "method": method,
            "description": "ray-traced caustic rasters, one row per state",
        },
        "x_edges_mm": Quantity(edges, "mm"),
        "x_centers_mm": Quantity(results[0].x_centers_mm, "mm"),
        "irradiance": Quantity(
            np.vstack([r.irradiance for r in results]), "profile intensity"
        ),
        "screen_y_mm": Quantity(np.array([r.screen_y_mm for r in results]), "mm"),
        "ledger": {
            k: Quantity(
                np.array([r.ledger.as_dict()[k] for r in results]),
                "profile intensity * mm",
            )
            for k in ledger_keys
        },
        "families": {
            fam: Quantity(
                np.vstack([r.family_irradiance[fam] for r in results]),
                "profile intensity",
            )
            for fam in results[0].family_irradiance
        },
    }


def write_single(out: Path, r: Any, wall_s: float) -> None:
    """``raster.csv`` (x_mm,irradiance) and ``summary.json`` (flux ledger, rays
    traced, wall time) of a single traced geometry."""
    with atomic_file(out / "raster.csv") as fh:
        fh.write("x_mm,irradiance\n")
        for x, v in zip(r.x_centers_mm, r.irradiance, strict=True):
            fh.write(f"{x:.12g},{v:.15g}\n")
    summary = {
        **r.ledger.as_dict(),
        "raster_power": r.raster_power,
        "rays_traced": r.n_rays,
        "leaves": r.n_leaves,
        "interface_events": r.n_events,
        "wall_time_s": wall_s,
        "trace_time_s": r.timings["trace"],
        "status": r.status,
        "message": r.message,
        "screen_y_mm": r.screen_y_mm,
    }
    with atomic_file(out / "summary.json") as fh:
        json.dump(summary, fh, indent=2)


def draw_trace_figures(
    out: Path,
    geometries: list[np.ndarray],
    profile: Any,
    results: list[Any],
    edges: np.ndarray,
    **kw: Any,
) -> None:
    """``rays.png`` (80 rays through the last state, by family) and, for several
    states, ``raster_history.png``; ``kw`` are the trace's optics (n,
    screen_distance_mm, fresnel, center_mm, half_section, fold)."""
    from sulcus_lab.figures.optics import (  # matplotlib only when drawing
        plot_history,
        plot_rays,
    )

    pick = len(geometries) - 1
    sec, scene, paths = ray_paths(
        geometries[pick], profile.x_mm, profile.intensity, n_rays=80, **kw
    )
    plot_rays(
        sec,
        scene,
        paths,
        out / "rays.png",
        raster=results[pick],
        title=f"state {pick}" if len(geometries) > 1 else "",
    )
    if len(results) > 1:
        plot_history(
            edges,
            np.vstack([r.irradiance for r in results]),
            out / "raster_history.png",
        )
