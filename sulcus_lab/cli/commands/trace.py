"""``sulcus-lab trace``: ray-trace shapes with a laser profile into caustic rasters.

Input geometry: a CSV of ``x_mm,y_mm`` rows (one closed boundary in order; with
``--half-section`` the solver's half outline, mirrored about x = 0), or a branches.h5
file whose deformed outlines (half sections in units of L_s) are scaled by
``--length-mm``. Outputs in ``--out DIR``: ``rasters.h5`` (every state), figures, and
for a single geometry ``raster.csv`` (``x_mm,irradiance``) and ``summary.json`` (flux
ledger, rays traced, wall time).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from optics.errors import OpticsInputError
from sulcus_lab.io.atomic import atomic_file

DEFAULT_RAYS = 4096


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--geometry",
        required=True,
        type=Path,
        help="x_mm,y_mm CSV of one closed boundary, or branches.h5",
    )
    parser.add_argument(
        "--profile",
        required=True,
        type=Path,
        help="laser_profile.csv (x_mm,intensity; x from the sheet centre)",
    )
    parser.add_argument(
        "--screen-distance-mm",
        required=True,
        type=float,
        help="screen distance below the lowest point of the geometry on the sheet axis",
    )
    parser.add_argument(
        "--n",
        type=float,
        default=1.41,
        help="refractive index of the sample (default 1.41)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--fresnel",
        choices=["s", "p", "unpolarized"],
        default=None,
        help="Fresnel weighting (default: off)",
    )
    parser.add_argument(
        "--n-rays",
        type=int,
        default=DEFAULT_RAYS,
        help=f"rays in the fan (default {DEFAULT_RAYS})",
    )
    parser.add_argument(
        "--x-range",
        type=float,
        nargs=2,
        metavar=("XMIN", "XMAX"),
        default=None,
        help="screen range in mm (default: every hit of the first state)",
    )
    parser.add_argument(
        "--pixels",
        type=int,
        default=512,
        help="camera pixels across the range (default 512)",
    )
    parser.add_argument(
        "--blur-mm",
        type=float,
        default=0.0,
        help="Gaussian blur of the raster, standard deviation (mm)",
    )
    parser.add_argument(
        "--center-mm", type=float, default=0.0, help="sheet centre x (mm, default 0)"
    )
    parser.add_argument(
        "--half-section",
        action="store_true",
        help="the CSV is a half outline in x >= 0 to mirror about x=0",
    )
    parser.add_argument(
        "--fold",
        choices=["bonded", "slit"],
        default="bonded",
        help="closed self-contact fold: bonded (default) or air slit",
    )
    parser.add_argument(
        "--length-mm",
        type=float,
        default=None,
        help="L_s in mm: scale of branches.h5 outlines (required for .h5 input)",
    )
    parser.add_argument(
        "--method",
        choices=["pairs", "histogram"],
        default="pairs",
        help="irradiance estimate (default pairs)",
    )
    parser.add_argument(
        "--max-interactions",
        type=int,
        default=64,
        help="bounce cap per ray (default 64)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")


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
    from optics.horseshoe import close_tip_cavity

    # a self-contact fold is bonded: close the sub-wavelength cavity at its tip
    return [
        close_tip_cavity(np.asarray(o, dtype=float) * float(length_mm))[0]
        for o in outlines_ls
    ]


def read_branch_outlines(path: Path) -> list[np.ndarray]:
    """Deformed half-section outlines (units of L_s) of every state of every branch
    in a branches file of ``sulcus-lab solve strip``, in file order."""
    from sulcus_lab.io.branches import read_branches

    outlines = [p.outline for b in read_branches(path) for p in b.points]
    if not outlines:
        raise OpticsInputError(f"{path}: the branches file holds no state")
    return outlines


def run(args: argparse.Namespace) -> int:
    from optics.render import ray_paths, render_raster
    from optics.source import read_profile
    from sulcus_lab.io.hdf5 import Quantity, write_h5
    from sulcus_lab.io.provenance import provenance
    from sulcus_lab.progress import iter_bar

    t0 = time.perf_counter()
    profile = read_profile(args.profile)
    geom = Path(args.geometry)
    if geom.suffix.lower() in (".h5", ".hdf5"):
        geometries = outlines_to_mm(read_branch_outlines(geom), args.length_mm)
        half = True
    else:
        geometries = [read_geometry_csv(geom)]
        half = bool(args.half_section)
    if args.pixels < 1:
        raise OpticsInputError(f"--pixels must be >= 1, got {args.pixels}")
    x_range = None
    if args.x_range is not None:
        x_range = (args.x_range[0], args.x_range[1], args.pixels)
    kw = dict(
        n=args.n,
        screen_distance_mm=args.screen_distance_mm,
        n_rays=args.n_rays,
        fresnel=args.fresnel,
        blur_mm=args.blur_mm,
        center_mm=args.center_mm,
        half_section=half,
        fold=args.fold,
        method=args.method,
        max_interactions=args.max_interactions,
    )
    results = []
    edges = None
    for g in iter_bar(geometries, "trace", len(geometries) > 1, unit="state"):
        if edges is None:
            r = render_raster(g, profile.x_mm, profile.intensity, x_range=x_range, **kw)
            if x_range is None:  # automatic range: redo it with the requested pixels
                x_range = (r.x_edges_mm[0], r.x_edges_mm[-1], args.pixels)
                r = render_raster(
                    g, profile.x_mm, profile.intensity, x_range=x_range, **kw
                )
            edges = r.x_edges_mm
            # the screen stays where the first state puts it (measured once)
            kw["screen_y_mm"] = r.screen_y_mm
        else:
            r = render_raster(
                g, profile.x_mm, profile.intensity, x_edges_mm=edges, **kw
            )
        results.append(r)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = {
        k: (str(v) if isinstance(v, Path) else v)
        for k, v in vars(args).items()
        if not k.startswith("_")
    }
    prov = provenance(params, [args.profile, args.geometry])
    ledger_keys = list(results[0].ledger.as_dict())
    tree = {
        "attrs": {
            "n_states": len(results),
            "method": args.method,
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
    write_h5(out / "rasters.h5", tree, prov)
    wall = time.perf_counter() - t0
    if len(results) == 1:
        r = results[0]
        with atomic_file(out / "raster.csv") as fh:
            fh.write("x_mm,irradiance\n")
            for x, v in zip(r.x_centers_mm, r.irradiance, strict=True):
                fh.write(f"{x:.12g},{v:.15g}\n")
        summary = {
            **{k: r.ledger.as_dict()[k] for k in ledger_keys},
            "raster_power": r.raster_power,
            "rays_traced": r.n_rays,
            "leaves": r.n_leaves,
            "interface_events": r.n_events,
            "wall_time_s": wall,
            "trace_time_s": r.timings["trace"],
            "status": r.status,
            "message": r.message,
            "screen_y_mm": r.screen_y_mm,
        }
        with atomic_file(out / "summary.json") as fh:
            json.dump(summary, fh, indent=2)
    if not args.no_figures:
        from sulcus_lab.figures.optics import plot_history, plot_rays

        pick = len(geometries) - 1
        sec, scene, paths = ray_paths(
            geometries[pick],
            profile.x_mm,
            profile.intensity,
            n=args.n,
            screen_distance_mm=args.screen_distance_mm,
            n_rays=80,
            fresnel=args.fresnel,
            center_mm=args.center_mm,
            half_section=half,
            fold=args.fold,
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
    bad = [i for i, r in enumerate(results) if r.status != "ok"]
    from sulcus_lab.log import logger

    for i in bad:
        logger("trace").warning("warning: state %d: %s", i, results[i].message)
    print(
        f"traced {len(results)} state(s), {args.n_rays} rays each, in {wall:.2f} s "
        f"-> {out}"
    )
    return 0
