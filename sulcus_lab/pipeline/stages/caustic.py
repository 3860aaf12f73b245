"""The ``caustic`` stage of ``sulcus-lab process``: the caustic record's raster
history and, per cycle, the gaps at which the shadow forms and vanishes.

The record is sampled along ``camera.raster_line_px``
(:func:`analysis.raster.sample_frames`), each frame timed (``caustic_frames.csv`` or
``fps`` + ``start_time_s``) and mapped to the force log's plate steps
(:func:`analysis.caustic.assign_frames`), the shadow decided per frame against the
unshadowed sheet profile of the first dwell's frames
(:func:`analysis.caustic.reference_profile`, :func:`analysis.shadow.shadow_table`: one
bright flank or two, anywhere in the field), the raster history (rows = steps in cycle
order, columns = screen x in mm) and, per cycle, the gap of the first frame with the
shadow (``formation_gap_mm``) and of the first later frame without it
(``vanishing_gap_mm``), each cross-checked against the force log's event
(:func:`sulcus_lab.compare.caustics.cross_check_cycle`). Needs the force log: without
plate steps a frame has no gap. Errors in the record are
:class:`~analysis.errors.ExperimentError` naming the file; the figure is drawn by
:mod:`sulcus_lab.figures.video`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.caustic import (
    assign_frames,
    frame_events,
    raster_history,
    reference_profile,
)
from analysis.config import TOML_NAME, check_raster_line, default_names
from analysis.errors import ExperimentError
from analysis.folder import first_frame_size, frame_coverage
from analysis.raster import sample_frames
from analysis.shadow import ShadowCriteria
from analysis.video import frame_times, iter_raw_frames
from sulcus_lab.compare.caustics import cross_check_cycle
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.pipeline.stage import Context, StageOutput, table_tree, units_of
from sulcus_lab.pipeline.stages.records import (
    about,
    frames_bar,
    none_if_nan,
    none_if_negative,
)

#: Raster sampling: parallel lines averaged, their spacing and the step along the
#: line (px). Five lines one pixel apart halve the pixel noise at no cost in x.
RASTER_LINES = 5
RASTER_SPACING_PX = 1.0
RASTER_STEP_PX = 1.0
#: Seconds after a plate move's end before a frame counts as equilibrated.
SETTLE_S = 0.0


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
    with about(path):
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
        "raster": _raster_tree(rec, reference, ref_frames),
        "frames": _per_frame_tree(frames, features, rec.saturated),
        "history": {
            "image": Quantity(history.image, "1"),
            "x_mm": Quantity(history.x_mm, "mm"),
            **table_tree(history.steps.copy(), units_of(history.steps)),
        },
        "events": table_tree(events, units_of(events)),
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
        parameters={"caustic": _parameters(criteria)},
        messages=messages,
        warnings=warnings,
    )


def _raster_tree(
    rec: CausticRecord, reference: np.ndarray, ref_frames: np.ndarray
) -> dict[str, Any]:
    """``caustic/raster``: the sampled profiles of every timed frame and the
    unshadowed sheet profile they are compared with."""
    return {
        "x_mm": Quantity(rec.raster.x_mm, "mm"),
        "time_s": Quantity(rec.times, "s"),
        # linear intensity in [0, 1]; NaN where a pixel was saturated
        "profiles": Quantity(rec.profiles, "1"),
        "saturated_fraction": Quantity(rec.saturated, "1"),
        # the unshadowed sheet profile each frame is compared with
        "reference": Quantity(reference, "1"),
        "reference_frames": Quantity(ref_frames.astype(np.int64), "1"),
    }


def _parameters(criteria: ShadowCriteria) -> dict[str, Any]:
    """The stage's settings for the provenance: raster sampling, settling time and
    the shadow criteria."""
    return {
        "n_lines": RASTER_LINES,
        "spacing_px": RASTER_SPACING_PX,
        "step_px": RASTER_STEP_PX,
        "settle_s": SETTLE_S,
        **asdict(criteria),
    }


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
        name = cam.file if cam is not None else default_names("caustic")
        return f"no caustic record ({name}) in {ctx.root}"
    if ctx.steps is None:
        force = ctx.experiment.force
        name = force.file if force is not None else default_names("force")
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
    with about(path):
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

    with about(path):
        raster = sample_frames(
            frames_bar(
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
                "vanishing_gap_mm": none_if_nan(ev.vanishing_gap_mm),
                "formation_step": int(ev.formation_step),
                "vanishing_step": none_if_negative(int(ev.vanishing_step)),
                "formation_frame": int(ev.formation_frame),
                "vanishing_frame": none_if_negative(int(ev.vanishing_frame)),
                # what the light did: an abrupt formation (or a sheet that faded),
                # the shadow's width there (a lower bound with a flank outside the
                # field) and the smooth branch's precursor seen before it
                "formation_kind": str(ev.formation_kind),
                "formation_width_mm": none_if_nan(ev.formation_width_mm),
                "formation_width_lower_bound": bool(ev.formation_width_lower_bound),
                "n_precursor_frames": int(ev.n_precursor),
                "precursor_gap_mm": none_if_nan(ev.precursor_gap_mm),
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
    return table_tree(per_frame, units_of(per_frame))


def _agreement(ctx: Context, cycles: dict[int, dict[str, Any]]) -> list[str]:
    """The caustic formation of each cycle against the force log's event
    (:func:`sulcus_lab.compare.caustics.cross_check_cycle`: a disagreement is
    logged at WARNING; both values go into the cycle's caustic entry). Both are
    kept: they are independent measurements."""
    force = ctx.outputs.get("force")
    if force is None or force.skipped is not None:
        return []
    for c, fields in sorted(cycles.items()):
        event = force.cycles.get(c, {}).get("sulcus_event")
        check = cross_check_cycle(c, fields["caustic"], event)
        if fields["caustic"] is not None:
            fields["caustic"]["force_check"] = check
    return []
