"""The camera records as stages of ``sulcus-lab process``: caustic, high-speed, beads.

:func:`sulcus_lab.pipeline.process.default_stages` runs its :data:`STAGES` after the
force stages. Each stage reads the
:class:`~sulcus_lab.pipeline.process.Context` and returns a
:class:`~sulcus_lab.pipeline.process.StageOutput` (HDF5 subtree with units, summary
fields, figures, the input files for their hashes), or one line saying why it was
skipped.

- ``caustic``: the caustic record sampled along ``camera.raster_line_px``
  (:func:`analysis.raster.sample_frames`), each frame timed (``caustic_frames.csv``
  or ``fps`` + ``start_time_s``) and mapped to the force log's plate steps
  (:func:`analysis.caustic.assign_frames`), the shadow decided per frame against
  the unshadowed sheet profile of the first dwell's frames
  (:func:`analysis.caustic.reference_profile`, :func:`analysis.shadow.shadow_table`:
  one bright flank or two, anywhere in the field), the raster history (rows = steps
  in cycle order, columns = screen x in mm) and, per cycle, the gap of the first
  frame with the shadow (``formation_gap_mm``) and of the first later frame without it
  (``vanishing_gap_mm``). Needs the force log: without plate steps a frame has no gap.
- ``highspeed``: shadow area (mm^2), length along z (mm) and centroid (mm) of every
  frame, the nucleation frame and the growth speed (mm/s)
  (:func:`analysis.highspeed.analyse_frames`), oriented like the caustic record.
- ``beads``: detected beads and the width (mm) of the bead-free scar along it
  (:func:`analysis.beads.scar_width_profile`).

Errors in a record are :class:`~analysis.errors.ExperimentError` whose message names
the file. Figures are drawn by :mod:`sulcus_lab.figures.video` (matplotlib is
imported only when a stage has something to draw).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from analysis.beads import NoScarFound, read_image, scar_width_profile
from analysis.caustic import (
    ShadowCriteria,
    assign_frames,
    frame_events,
    raster_history,
    reference_profile,
)
from analysis.config import TOML_NAME, check_raster_line
from analysis.errors import ExperimentError
from analysis.folder import first_frame_size, frame_coverage
from analysis.highspeed import analyse_frames
from analysis.raster import sample_frames
from analysis.video import frame_times, iter_raw_frames, read_frames
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.pipeline.process import Context, Stage, StageOutput, table_tree

#: Raster sampling: parallel lines averaged, their spacing and the step along the
#: line (px). Five lines one pixel apart halve the pixel noise at no cost in x.
RASTER_LINES = 5
RASTER_SPACING_PX = 1.0
RASTER_STEP_PX = 1.0
#: Seconds after a plate move's end before a frame counts as equilibrated.
SETTLE_S = 0.0
#: Spacing of the high-speed outlines in the growth figure (s): the paper's 20 ms.
OUTLINE_EVERY_S = 0.02

_T = TypeVar("_T")


@contextmanager
def _about(path: Path) -> Iterator[None]:
    """Re-raise an ExperimentError with ``path`` in front unless it names it."""
    try:
        yield
    except ExperimentError as exc:
        msg = str(exc)
        if str(path) in msg:
            raise
        # A message that starts with the bare file name gets the full path instead.
        msg = msg.removeprefix(f"{path.name}: ")
        raise type(exc)(f"{path}: {msg}") from None


def _progress(
    items: Iterable[_T], desc: str, enabled: bool, total: int | None = None
) -> Iterable[_T]:
    from sulcus_lab.progress import iter_bar

    return iter_bar(items, desc, enabled, total=total, unit="frame", leave=False)


def _none_if_nan(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _none_if_negative(k: int) -> int | None:
    return None if k < 0 else int(k)


def _units_of(df: pd.DataFrame, extra: dict[str, str] | None = None) -> dict[str, str]:
    units: dict[str, str] = {}
    for c in map(str, df.columns):
        if c.endswith("_mm2"):
            units[c] = "mm^2"
        elif c.endswith("_mm_s"):
            units[c] = "mm/s"
        elif c.endswith("_mm"):
            units[c] = "mm"
        elif c.endswith("_s"):
            units[c] = "s"
        elif c.endswith("_px"):
            units[c] = "px"
        else:
            units[c] = "1"
    units.update(extra or {})
    return units


def _frames_csv(ctx: Context) -> Path | None:
    """The frame-times file, or None for ``fps`` + ``start_time_s``.

    A ``frames_file`` that is named but absent is an error (``process`` checks the
    folder first; a stage called alone must not fall back silently either).
    """
    cam = ctx.experiment.camera
    assert cam is not None  # checked by the caller
    if cam.frames_file is None:
        return None
    path = ctx.root / cam.frames_file
    if not path.is_file():
        raise ExperimentError(
            f"{ctx.root / TOML_NAME}: [camera] frames_file = {cam.frames_file!r}: no"
            f" such file in {ctx.root} (expected the file named, or the key left out)"
        )
    return path


# ------------------------------------------------------------------------- caustic
def caustic_stage(ctx: Context) -> StageOutput:
    """Raster history, per-frame shadow and per-cycle formation/vanishing gaps."""
    why = _caustic_missing(ctx)
    if why is not None:
        return StageOutput.skip(why)
    cam, path = ctx.experiment.camera, ctx.inventory.caustic
    frames_csv = _frames_csv(ctx)
    rec = _read_caustic(ctx, path, frames_csv)
    criteria = ShadowCriteria(level_max=rec.level_max, gamma=cam.gamma)
    frames = assign_frames(rec.times, ctx.steps, settle_s=SETTLE_S)
    # the unshadowed sheet: the frames of the first dwell, before the sulcus
    with _about(path):
        reference, ref_frames = reference_profile(rec.profiles, frames)
    features, events = frame_events(
        rec.profiles, rec.raster.x_mm, frames, reference, criteria
    )
    history = raster_history(rec.profiles, rec.raster.x_mm, frames, ctx.steps)
    cycles = _caustic_cycles(events)
    # data quality (what a result means): warnings, kept in the summary
    warnings = [
        *rec.messages,
        *_coverage(ctx, rec.times, path),
        *_agreement(ctx, cycles),
    ]
    messages: list[str] = []
    in_dwell = int((frames["step"] >= 0).sum())
    h5 = {
        "attrs": _caustic_attrs(cam, path, frames_csv, rec, in_dwell),
        "raster": {
            "x_mm": Quantity(rec.raster.x_mm, "mm"),
            "time_s": Quantity(rec.times, "s"),
            # linear intensity in [0, 1]; NaN where a pixel was saturated
            "profiles": Quantity(rec.profiles, "1"),
            "saturated_fraction": Quantity(rec.saturated, "1"),
            # the unshadowed sheet profile each frame is compared with
            "reference": Quantity(reference, "1"),
            "reference_frames": Quantity(ref_frames.astype(np.int64), "1"),
        },
        "frames": _per_frame_tree(frames, features, rec.saturated),
        "history": {
            "image": Quantity(history.image, "1"),
            "x_mm": Quantity(history.x_mm, "mm"),
            **table_tree(history.steps.copy(), _units_of(history.steps)),
        },
        "events": table_tree(events, _units_of(events)),
    }
    from sulcus_lab.figures import (
        video as figures_video,  # matplotlib only when drawing
    )

    figures = figures_video.raster_history_figure(
        history, events, ctx.out_dir / "raster_history"
    )
    n_shadow = int(features["shows_shadow"].sum())
    n_formed = sum(c["caustic"] is not None for c in cycles.values())
    messages.insert(
        0,
        f"caustic: {rec.raster.n_frames} frames of {path.name}, {in_dwell} in dwells, "
        f"shadow in {n_shadow}; formation seen in {n_formed} of {len(cycles)} "
        "cycle(s)",
    )
    return StageOutput(
        h5=h5,
        cycles=cycles,
        summary={
            "caustic": {
                "file": path.name,
                "n_frames": rec.raster.n_frames,
                "n_frames_in_dwells": in_dwell,
                "n_frames_with_shadow": n_shadow,
                "max_saturated_fraction": float(rec.saturated.max()),
                "frames_with_saturation": int((rec.saturated > 0).sum()),
            }
        },
        figures=list(figures),
        inputs=[path, *([frames_csv] if frames_csv is not None else [])],
        parameters={
            "caustic": {
                "n_lines": RASTER_LINES,
                "spacing_px": RASTER_SPACING_PX,
                "step_px": RASTER_STEP_PX,
                "settle_s": SETTLE_S,
                **asdict(criteria),
            }
        },
        messages=messages,
        warnings=warnings,
    )


def _coverage(ctx: Context, times: np.ndarray, path: Path) -> list[str]:
    """A line when caustic frames lie before or after the force log (no gap)."""
    if ctx.log is None or ctx.steps is None:
        return []
    _, note = frame_coverage(times, ctx.steps, ctx.log.time_s, path)
    return [f"caustic: {note}"] if note is not None else []


def _caustic_missing(ctx: Context) -> str | None:
    """Why the caustic stage cannot run (no record, or no plate steps), or None."""
    cam, inv = ctx.experiment.camera, ctx.inventory
    if cam is None or inv.caustic is None:
        name = cam.file if cam is not None else "caustic.avi, caustic.mp4 or caustic/"
        return f"no caustic record ({name}) in {ctx.root}"
    if ctx.steps is None:
        force = ctx.experiment.force
        name = force.file if force is not None else "force.csv"
        return (
            f"the caustic record needs the plate steps of the force log, and there "
            f"is no force log ({name}) in {ctx.root}"
        )
    return None


@dataclass(frozen=True)
class CausticRecord:
    """The caustic record sampled along the raster line: ``raster`` (every decoded
    frame), the frames' ``times`` (s) and the ``profiles`` and ``saturated``
    fractions of the timed frames; ``level_max`` the largest recorded grey level
    (None for float frames); ``messages`` what was noted while reading."""

    raster: Any
    times: np.ndarray
    profiles: np.ndarray
    saturated: np.ndarray
    level_max: float | None
    messages: list[str]


def _read_caustic(ctx: Context, path: Path, frames_csv: Path | None) -> CausticRecord:
    """Check the raster line against the frame size, sample every frame along it
    (:func:`analysis.raster.sample_frames`) and time the frames
    (:func:`analysis.video.frame_times`); untimed trailing frames are dropped, with
    a note."""
    cam = ctx.experiment.camera
    with _about(path):
        width, height = first_frame_size(path)
    try:
        check_raster_line(cam, width, height)
    except ExperimentError as exc:
        msg = str(exc).removeprefix(f"{TOML_NAME}: ")
        raise ExperimentError(f"{ctx.root / TOML_NAME}: {msg}") from None
    listed = None
    if frames_csv is not None:
        # Only a hint for the progress bar; frame_times checks the file.
        listed = max(sum(1 for _ in frames_csv.open()) - 1, 0)
    seen: dict[str, np.dtype] = {}

    def remember_dtype(frames):
        for f in frames:
            seen.setdefault("dtype", f.dtype)
            yield f

    with _about(path):
        raster = sample_frames(
            _progress(
                remember_dtype(iter_raw_frames(path)),
                f"reading {path.name}",
                ctx.progress,
                listed,
            ),
            cam.raster_line_px,
            cam.axis_px,
            cam.mm_per_px,
            channel=cam.channel,
            gamma=cam.gamma,
            saturation_level=cam.saturation_level,
            n_lines=RASTER_LINES,
            spacing_px=RASTER_SPACING_PX,
            step_px=RASTER_STEP_PX,
            source=str(path),
        )
        times = frame_times(
            raster.n_frames,
            frames_csv=frames_csv,
            fps=cam.fps,
            start_time_s=cam.start_time_s,
            source=path,
        )
    profiles, saturated = raster.profiles, raster.saturated_fraction
    messages: list[str] = []
    if times.size < raster.n_frames:
        # More frames decoded than timed: the untimed tail has no gap; say so.
        assert frames_csv is not None  # fps times cover every decoded frame
        messages.append(
            f"caustic: {path} decodes to {raster.n_frames} frames but "
            f"{frames_csv.name} lists {times.size}; the last "
            f"{raster.n_frames - times.size} frame(s) are ignored"
        )
        profiles, saturated = profiles[: times.size], saturated[: times.size]
    # one recorded grey level is the noise floor of the shadow decision (a codec can
    # flatten a dark background below it)
    dtype = seen.get("dtype")
    level_max = (
        float(np.iinfo(dtype).max)
        if dtype is not None and np.issubdtype(dtype, np.integer)
        else None
    )
    return CausticRecord(raster, times, profiles, saturated, level_max, messages)


def _caustic_cycles(events: pd.DataFrame) -> dict[int, dict[str, Any]]:
    """The summary's ``caustic`` of each cycle (None where no shadow formed)."""
    cycles: dict[int, dict[str, Any]] = {}
    for ev in events.itertuples(index=False):
        formed = np.isfinite(ev.formation_gap_mm)
        cycles[int(ev.cycle)] = {
            "caustic": None
            if not formed
            else {
                "formation_gap_mm": float(ev.formation_gap_mm),
                "vanishing_gap_mm": _none_if_nan(ev.vanishing_gap_mm),
                "formation_step": int(ev.formation_step),
                "vanishing_step": _none_if_negative(int(ev.vanishing_step)),
                "formation_frame": int(ev.formation_frame),
                "vanishing_frame": _none_if_negative(int(ev.vanishing_frame)),
                # what the light did: an abrupt formation (or a sheet that faded),
                # the shadow's width there (a lower bound with a flank outside the
                # field) and the smooth branch's precursor seen before it
                "formation_kind": str(ev.formation_kind),
                "formation_width_mm": _none_if_nan(ev.formation_width_mm),
                "formation_width_lower_bound": bool(ev.formation_width_lower_bound),
                "n_precursor_frames": int(ev.n_precursor),
                "precursor_gap_mm": _none_if_nan(ev.precursor_gap_mm),
                "seen": "sulcus and precursor" if ev.n_precursor else "sulcus",
            }
        }
    return cycles


def _caustic_attrs(
    cam: Any, path: Path, frames_csv: Path | None, rec: CausticRecord, in_dwell: int
) -> dict[str, Any]:
    """Attributes of ``caustic/``: the record, its frame counts and the camera."""
    return {
        "source": path.name,
        "frames_file": frames_csv.name if frames_csv is not None else "",
        "n_frames_decoded": rec.raster.n_frames,
        "n_frames_timed": int(rec.times.size),
        "n_frames_in_dwells": in_dwell,
        "raster_line_px": [list(p) for p in cam.raster_line_px],
        "axis_px": list(cam.axis_px),
        "mm_per_px": cam.mm_per_px,
        "channel": cam.channel,
        "gamma": cam.gamma,
    }


def _per_frame_tree(
    frames: pd.DataFrame, features: pd.DataFrame, saturated: np.ndarray
) -> dict[str, Any]:
    """``caustic/frames``: each frame's step, shadow features and saturation."""
    per_frame = pd.concat(
        [frames.drop(columns=["frame"]), features.reset_index(drop=True)], axis=1
    )
    per_frame.insert(0, "frame", np.arange(len(per_frame)))
    per_frame["saturated_fraction"] = saturated
    per_frame["branch"] = per_frame["branch"].fillna("")
    return table_tree(per_frame, _units_of(per_frame))


def _agreement(ctx: Context, cycles: dict[int, dict[str, Any]]) -> list[str]:
    """The caustic formation of each cycle against the force log's event
    (:func:`sulcus_lab.compare.caustics.cross_check_cycle`: a disagreement is
    logged at WARNING; both values go into the cycle's caustic entry). Both are
    kept: they are independent measurements."""
    from sulcus_lab.compare.caustics import cross_check_cycle

    force = ctx.outputs.get("force")
    if force is None or force.skipped is not None:
        return []
    for c, fields in sorted(cycles.items()):
        event = force.cycles.get(c, {}).get("sulcus_event")
        check = cross_check_cycle(c, fields["caustic"], event)
        if fields["caustic"] is not None:
            fields["caustic"]["force_check"] = check
    return []


# ----------------------------------------------------------------------- high-speed
def highspeed_stage(ctx: Context) -> StageOutput:
    """Shadow area, length, centroid, nucleation and growth of the high-speed record."""
    hs, inv = ctx.experiment.highspeed, ctx.inventory
    if hs is None or inv.highspeed is None:
        name = hs.file if hs is not None else "highspeed.avi or highspeed.mp4"
        return StageOutput.skip(f"no high-speed record ({name}) in {ctx.root}")
    path = inv.highspeed
    cam = ctx.experiment.camera
    # "Same orientation as the caustic record": z is perpendicular to its raster line.
    line_px = cam.raster_line_px if cam is not None else None
    with _about(path):
        frames = [
            f.intensity
            for f in _progress(
                read_frames(path, hs.channel), f"reading {path.name}", ctx.progress
            )
        ]
        growth = analyse_frames(
            frames,
            mm_per_px=hs.mm_per_px,
            fps=hs.fps,
            start_time_s=hs.start_time_s,
            line_px=line_px,
        )
    table = growth.table
    outlines = {
        f"frame_{k:05d}": {
            "attrs": {"frame": k, "time_s": float(table["time_s"].iloc[k])},
            "outline_mm": Quantity(c, "mm"),
        }
        for k, c in growth.outlines_mm.items()
    }
    h5 = {
        "attrs": {
            "source": path.name,
            "n_frames": len(frames),
            "fps": hs.fps,
            "start_time_s": hs.start_time_s,
            "mm_per_px": hs.mm_per_px,
            "status": growth.status,
            "message": growth.message,
        },
        "frames": table_tree(table, _units_of(table)),
        "nucleation_frame": Quantity(np.int64(growth.nucleation_frame), "1"),
        "nucleation_time_s": Quantity(growth.nucleation_time_s, "s"),
        "growth_speed_mm_s": Quantity(growth.growth_speed_mm_per_s, "mm/s"),
        "outlines": outlines,
    }
    figures: list[Path] = []
    if growth.outlines_mm:
        from sulcus_lab.figures import (
            video as figures_video,  # matplotlib only when drawing
        )

        figures = list(
            figures_video.shadow_outlines_figure(
                growth, ctx.out_dir / "shadow_outlines", every_s=OUTLINE_EVERY_S
            )
        )
    return StageOutput(
        h5=h5,
        summary={
            "highspeed": {
                "file": path.name,
                "n_frames": len(frames),
                "status": growth.status,
                "message": growth.message,
                "nucleation_frame": _none_if_negative(growth.nucleation_frame),
                "nucleation_time_s": _none_if_nan(growth.nucleation_time_s),
                "growth_speed_mm_s": _none_if_nan(growth.growth_speed_mm_per_s),
                "max_area_mm2": float(table["area_mm2"].max()),
                "max_length_mm": float(table["length_mm"].max()),
            }
        },
        figures=figures,
        inputs=[path],
        parameters={"highspeed": {"outline_every_s": OUTLINE_EVERY_S}},
        messages=[f"highspeed: {len(frames)} frames of {path.name}: {growth.message}"],
    )


# ---------------------------------------------------------------------------- beads
def beads_stage(ctx: Context) -> StageOutput:
    """Beads and the width of the bead-free scar along the sulcus."""
    bd, inv = ctx.experiment.beads, ctx.inventory
    if bd is None or inv.beads is None:
        name = bd.file if bd is not None else "beads.png"
        return StageOutput.skip(f"no beads image ({name}) in {ctx.root}")
    path = inv.beads
    try:
        with _about(path):
            image = read_image(path)
            # the width between the innermost bead centres (the reference sample's
            # convention, docs/experiment-format.md); the bare band is one bead
            # diameter narrower
            scar = scar_width_profile(
                image,
                bd.mm_per_px,
                scar_direction=bd.scar_direction,
                bead_radius_px=0.0,
            )
    except NoScarFound as exc:  # a result (no measurable scar), not bad input
        line = f"beads: {path.name}: {exc}"
        return StageOutput(
            summary={"beads": {"scar_found": False, "message": str(exc)}},
            inputs=[path],
            messages=[line],
        )
    tab = scar.table
    on_sample = tab[tab["width_mm"].notna()]
    centre = None
    if len(on_sample):
        centre = float(on_sample["width_mm"].iloc[np.argmin(on_sample["z_mm"].abs())])
    max_width = float(on_sample["width_mm"].max()) if len(on_sample) else None
    h5 = {
        "attrs": {
            "source": path.name,
            "mm_per_px": bd.mm_per_px,
            "scar_direction": scar.scar_direction,
            "tilt_deg": scar.tilt_deg,
            "message": scar.message,
        },
        "profile": table_tree(tab, _units_of(tab)),
        "detected": table_tree(scar.beads, _units_of(scar.beads)),
        "density_per_mm2": Quantity(scar.density_per_mm2, "1/mm^2"),
        "center_mm": Quantity(scar.center_mm, "mm"),
    }
    from sulcus_lab.figures import (
        video as figures_video,  # matplotlib only when drawing
    )

    figures = figures_video.beads_figure(
        image, scar, bd.mm_per_px, ctx.out_dir / "beads_scar"
    )
    return StageOutput(
        h5=h5,
        summary={
            "beads": {
                "file": path.name,
                "n_beads": len(scar.beads),
                "density_per_mm2": scar.density_per_mm2,
                "tilt_deg": scar.tilt_deg,
                "center_mm": scar.center_mm,
                "max_width_mm": max_width,
                "scar_found": True,
                "center_width_mm": centre,
            }
        },
        figures=list(figures),
        inputs=[path],
        messages=[f"beads: {path.name}: {scar.message}"],
    )


STAGES: list[Stage] = [
    Stage("caustic", caustic_stage, "caustic record: raster history, formation"),
    Stage("highspeed", highspeed_stage, "high-speed record: nucleation and growth"),
    Stage("beads", beads_stage, "beads image: scar width along the sulcus"),
]
