"""``sulcus-lab synth [--sim branches.h5|truth.json] --out DIR [--seed N] [...]``.

Writes a digital-twin experiment folder DIR and ``DIR.truth.json`` beside it (see
:mod:`sulcus_lab.synth.twin`). Without ``--sim`` the twin uses its analytic stand-in for
a strip simulation (:func:`sulcus_lab.synth.twin.default_sim`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from pathlib import Path

import numpy as np

from sulcus_lab.cli.options import count, number, positive
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs.executor import add_executor_arguments, spec_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``synth`` (over 80 lines: one ``add_argument`` per option)."""
    parser.add_argument("--out", type=Path, required=True, help="folder to write")
    parser.add_argument(
        "--sim",
        type=Path,
        default=None,
        help="simulation: a branches .h5 (smooth and sulcus branches) or a JSON with "
        "force_model {gap_mm, f, f_sulcus[, fold_gap_mm, vanishing_gap_mm]}, e.g. a "
        "truth file",
    )
    parser.add_argument(
        "--seed", type=count(0, "a seed"), default=0, help="random seed (default 0)"
    )
    parser.add_argument(
        "--randomize",
        action="store_true",
        help="draw the lab itself (cameras, noise, tilt, rates, codec, bit depth, "
        "protocol) from the seed",
    )
    parser.add_argument(
        "--quick", action="store_true", help="short dwells and a 20 Hz force log"
    )
    parser.add_argument(
        "--fold-gap-mm",
        type=positive("a gap (mm)"),
        default=None,
        help="plate gap (mm) of the loading fold, where the sulcus forms (default: "
        "the JSON's force_model.fold_gap_mm; required for a JSON without it)",
    )
    parser.add_argument(
        "--vanishing-gap-mm",
        type=positive("a gap (mm)"),
        default=None,
        help="plate gap (mm) where the sulcus vanishes on unloading (default: the "
        "JSON's value, else where f_sulcus rejoins f)",
    )
    parser.add_argument(
        "--length-mm",
        type=positive("a length (mm)"),
        default=36.0,
        help="slab length L_s in mm, the scale of a branches .h5 simulation",
    )
    parser.add_argument(
        "--cycles", type=count(1), default=None, help="number of cycles"
    )
    parser.add_argument(
        "--codec",
        choices=("MJPG", "FFV1"),
        default=None,
        help="video codec of the caustic record (default: the lab's)",
    )
    parser.add_argument(
        "--bit-depth",
        type=int,
        choices=(8, 16),
        default=None,
        help="camera bit depth; 16 writes a PNG sequence (default: the lab's)",
    )
    parser.add_argument(
        "--laser-offset-mm",
        type=number(what="an offset (mm)"),
        default=None,
        help="laser sheet centre minus the fold's shadow centre on the screen (mm; "
        "one caustic flank bright, one dim); default 0, or drawn with --misalign",
    )
    parser.add_argument(
        "--line-tilt-deg",
        type=number(-90, 90, lo_open=True, hi_open=True, what="an angle (deg)"),
        default=None,
        help="raster line drawn this far off the screen's x axis (degrees); default "
        "0, or drawn with --misalign",
    )
    parser.add_argument(
        "--misalign",
        action="store_true",
        help="with --randomize: also draw a laser offset (up to 1 mm) and a "
        "raster-line tilt (up to 5 degrees)",
    )
    parser.add_argument(
        "--tilt-deg",
        type=number(-90, 90, lo_open=True, hi_open=True, what="an angle (deg)"),
        default=None,
        help="camera tilt in degrees (default: the lab's)",
    )
    parser.add_argument(
        "--rate-hz",
        type=positive("a rate (Hz)"),
        default=None,
        help="force log sampling rate in Hz (default: the lab's)",
    )
    parser.add_argument(
        "--drop-fraction",
        type=number(0, 1, hi_open=True, what="a fraction"),
        default=None,
        help="fraction of force-log rows dropped, as a flaky logger does (default: "
        "the lab's)",
    )
    parser.add_argument(
        "--garble-fraction",
        type=number(0, 1, hi_open=True, what="a fraction"),
        default=None,
        help="fraction of force-log rows garbled (unparseable) (default: the lab's)",
    )
    parser.add_argument(
        "--moving-frames",
        type=count(0),
        default=None,
        help="caustic frames during moves",
    )
    parser.add_argument(
        "--video-format",
        choices=("avi", "tiff", "tiff-folder", "cine"),
        default="avi",
        help="container of the caustic and high-speed records (default avi)",
    )
    parser.add_argument(
        "--force-format",
        choices=("csv", "instron", "zwick"),
        default="csv",
        help="force log as plain CSV or a testing-machine export (default csv)",
    )
    parser.add_argument(
        "--count",
        type=count(1),
        default=1,
        help="write COUNT twins OUT/twin_000 ... with seeds SEED, SEED+1, ... "
        "(each written atomically; a failed one loses only itself)",
    )
    add_executor_arguments(parser, what="twins of --count")


def _params(args: argparse.Namespace, seed: int):
    from sulcus_lab.synth.twin import SynthParams, protocol_around

    if args.randomize:
        params = SynthParams.random(
            np.random.default_rng(seed), quick=args.quick, misalign=args.misalign
        )
    else:
        params = SynthParams.quick() if args.quick else SynthParams()
    cam = params.camera
    if args.codec is not None:
        cam = dataclasses.replace(cam, codec=args.codec)
    if args.bit_depth is not None:
        cam = dataclasses.replace(
            cam,
            bit_depth=args.bit_depth,
            saturation_level=255 if args.bit_depth == 8 else 65535,
        )
    if args.tilt_deg is not None:
        cam = dataclasses.replace(cam, tilt_deg=args.tilt_deg)
    if args.line_tilt_deg is not None:
        cam = dataclasses.replace(cam, line_tilt_deg=args.line_tilt_deg)
    changes: dict = {"camera": cam, "video_format": args.video_format}
    changes["force_format"] = args.force_format
    if args.laser_offset_mm is not None:
        changes["caustic"] = dataclasses.replace(
            params.caustic, laser_offset_mm=args.laser_offset_mm
        )
    aspect = getattr(args, "sim_aspect_ratio", None)
    if aspect:  # a twin of the diagram's slab: L_s from --length-mm, W_s = L_s/aspect
        changes.update(length_mm=args.length_mm, thickness_mm=args.length_mm / aspect)
        changes.update(protocol_around(args.sim_curves, params))
    for opt, name in (
        ("cycles", "n_cycles"),
        ("rate_hz", "rate_hz"),
        ("drop_fraction", "drop_fraction"),
        ("garble_fraction", "garble_fraction"),
        ("moving_frames", "moving_frames"),
    ):
        if getattr(args, opt) is not None:
            changes[name] = getattr(args, opt)
    return dataclasses.replace(params, **changes)


def _one(args: argparse.Namespace, sim, seed: int, out: Path, progress: bool) -> str:
    from sulcus_lab.synth.twin import make_twin

    truth = make_twin(
        out,
        sim=sim,
        params=_params(args, seed),
        seed=seed,
        randomize=args.randomize,
        progress=progress,
    )
    n_ev = sum(c["sulcus_event"] is not None for c in truth["summary"]["cycles"])
    return (
        f"wrote {out} ({len(truth['caustic_frames'])} caustic frames, "
        f"{truth['force_log']['n_rows']} force rows, {n_ev} sulcification(s)) and "
        f"{out.with_name(out.name + '.truth.json')}"
    )


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.compare.diagram import read_diagram
    from sulcus_lab.synth.sim import sim_from_branches, sim_from_json

    sim = None
    if args.sim is not None:
        if not args.sim.is_file():
            raise PipelineInputError(f"--sim {str(args.sim)!r}: no such file.")
        if args.sim.suffix.lower() in (".h5", ".hdf5"):
            sim = sim_from_branches(args.sim, args.length_mm)
            args.sim_aspect_ratio = read_diagram(args.sim).aspect_ratio
            args.sim_curves = sim
        else:
            sim = sim_from_json(args.sim, args.fold_gap_mm, args.vanishing_gap_mm)
    if args.count < 1:
        raise PipelineInputError(f"--count {args.count}: expected >= 1")
    spec = spec_from_args(args)
    if args.count == 1:
        from sulcus_lab.progress import bars_wanted

        print(_one(args, sim, args.seed, args.out, progress=bars_wanted()))
        return 0
    from functools import partial

    from sulcus_lab.jobs.executor import run_jobs

    jobs = [(args.seed + i, args.out / f"twin_{i:03d}") for i in range(args.count)]
    outcomes = sorted(
        run_jobs(partial(_one_job, args, sim), jobs, spec, desc="twins"),
        key=lambda o: o.index,
    )
    for o in outcomes:
        print(
            o.result
            if o.ok
            else f"failed: seed {o.params[0]}, {o.params[1]}: {o.error}"
        )
    return 0 if all(o.ok for o in outcomes) else 1


def _one_job(args: argparse.Namespace, sim, job: tuple[int, Path]) -> str:
    """One twin of ``--count`` (runs on a worker); its progress goes to
    ``OUT/twin_NNN.log`` beside it."""
    seed, out = job
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_name(out.name + ".log"), "w") as log:
        with contextlib.redirect_stdout(log):
            line = _one(args, sim, seed, out, False)
        log.write(line + "\n")
    return line
