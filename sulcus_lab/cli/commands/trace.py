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
import time
from pathlib import Path

from sulcus_lab.cli.options import count, number, positive

DEFAULT_RAYS = 4096


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``trace`` (over 80 lines: one ``add_argument`` per option)."""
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
        type=positive("a distance (mm)"),
        help="screen distance below the lowest point of the geometry on the sheet axis",
    )
    parser.add_argument(
        "--n",
        type=number(1, None, what="a refractive index"),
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
        type=count(1),
        default=DEFAULT_RAYS,
        help=f"rays in the fan (default {DEFAULT_RAYS})",
    )
    parser.add_argument(
        "--x-range",
        type=number(what="a screen x (mm)"),
        nargs=2,
        metavar=("XMIN", "XMAX"),
        default=None,
        help="screen range in mm (default: every hit of the first state)",
    )
    parser.add_argument(
        "--pixels",
        type=count(1),
        default=512,
        help="camera pixels across the range (default 512)",
    )
    parser.add_argument(
        "--blur-mm",
        type=number(0, None, what="a blur (mm)"),
        default=0.0,
        help="Gaussian blur of the raster, standard deviation (mm)",
    )
    parser.add_argument(
        "--center-mm",
        type=number(what="a sheet centre (mm)"),
        default=0.0,
        help="sheet centre x (mm, default 0)",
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
        type=positive("a length (mm)"),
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
        type=count(1),
        default=64,
        help="bounce cap per ray (default 64)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")


def run(args: argparse.Namespace) -> int:
    from optics.source import read_profile
    from sulcus_lab.io.hdf5 import write_h5
    from sulcus_lab.io.provenance import provenance
    from sulcus_lab.log import logger
    from sulcus_lab.pipeline.trace import (
        draw_trace_figures,
        rasters_tree,
        read_geometries,
        trace_states,
        write_single,
    )

    t0 = time.perf_counter()
    profile = read_profile(args.profile)
    geometries, half = read_geometries(
        Path(args.geometry), args.length_mm, args.half_section
    )
    optics = dict(
        n=args.n,
        screen_distance_mm=args.screen_distance_mm,
        fresnel=args.fresnel,
        center_mm=args.center_mm,
        half_section=half,
        fold=args.fold,
    )
    results, edges = trace_states(
        geometries,
        profile,
        args.pixels,
        args.x_range,
        len(geometries) > 1,
        n_rays=args.n_rays,
        blur_mm=args.blur_mm,
        method=args.method,
        max_interactions=args.max_interactions,
        **optics,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = {
        k: (str(v) if isinstance(v, Path) else v)
        for k, v in vars(args).items()
        if not k.startswith("_")
    }
    prov = provenance(params, [args.profile, args.geometry])
    write_h5(out / "rasters.h5", rasters_tree(results, edges, args.method), prov)
    wall = time.perf_counter() - t0
    if len(results) == 1:
        write_single(out, results[0], wall)
    if not args.no_figures:
        draw_trace_figures(out, geometries, profile, results, edges, **optics)
    for i, r in enumerate(results):
        if r.status != "ok":
            logger("trace").warning("warning: state %d: %s", i, r.message)
    print(
        f"traced {len(results)} state(s), {args.n_rays} rays each, in {wall:.2f} s "
        f"-> {out}"
    )
    return 0
