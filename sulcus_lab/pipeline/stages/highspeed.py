"""The ``highspeed`` stage of ``sulcus-lab process``: shadow area (mm^2), length
along z (mm) and centroid (mm) of every frame of the high-speed record, the nucleation
frame and the growth speed (mm/s) (:func:`analysis.highspeed.analyse_frames`),
oriented like the caustic record (z perpendicular to its raster line); the outlines
figure is drawn by :mod:`sulcus_lab.figures.video`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.config import default_names
from analysis.highspeed import analyse_frames
from analysis.video import read_frames
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.pipeline.stage import Context, StageOutput, table_tree, units_of
from sulcus_lab.pipeline.stages.records import (
    about,
    frames_bar,
    none_if_nan,
    none_if_negative,
)

#: Spacing of the high-speed outlines in the growth figure (s): the paper's 20 ms.
OUTLINE_EVERY_S = 0.02


def highspeed_stage(ctx: Context) -> StageOutput:
    """Shadow area, length, centroid, nucleation and growth of the high-speed record."""
    hs, inv = ctx.experiment.highspeed, ctx.inventory
    if hs is None or inv.highspeed is None:
        name = hs.file if hs is not None else default_names("highspeed")
        return StageOutput.skip(f"no high-speed record ({name}) in {ctx.root}")
    path = inv.highspeed
    cam = ctx.experiment.camera
    # "Same orientation as the caustic record": z is perpendicular to its raster line.
    line_px = cam.raster_line_px if cam is not None else None
    with about(path):
        frames = [
            f.intensity
            for f in frames_bar(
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
        "frames": table_tree(table, units_of(table)),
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
                "nucleation_frame": none_if_negative(growth.nucleation_frame),
                "nucleation_time_s": none_if_nan(growth.nucleation_time_s),
                "growth_speed_mm_s": none_if_nan(growth.growth_speed_mm_per_s),
                "max_area_mm2": float(table["area_mm2"].max()),
                "max_length_mm": float(table["length_mm"].max()),
            }
        },
        figures=figures,
        inputs=[path],
        parameters={"highspeed": {"outline_every_s": OUTLINE_EVERY_S}},
        messages=[f"highspeed: {len(frames)} frames of {path.name}: {growth.message}"],
    )
