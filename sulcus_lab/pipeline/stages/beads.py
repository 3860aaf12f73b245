"""The ``beads`` stage of ``sulcus-lab process``: the beads detected in the beads
image and the width (mm) of the bead-free scar along the sulcus
(:func:`analysis.beads.scar_width_profile`); the figure is drawn by
:mod:`sulcus_lab.figures.video`.
"""

from __future__ import annotations

import numpy as np

from analysis.beads import NoScarFound, read_image, scar_width_profile
from analysis.config import default_names
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.pipeline.stage import Context, StageOutput, table_tree, units_of
from sulcus_lab.pipeline.stages.records import about


def beads_stage(ctx: Context) -> StageOutput:
    """Beads and the width of the bead-free scar along the sulcus."""
    bd, inv = ctx.experiment.beads, ctx.inventory
    if bd is None or inv.beads is None:
        name = bd.file if bd is not None else default_names("beads")
        return StageOutput.skip(f"no beads image ({name}) in {ctx.root}")
    path = inv.beads
    try:
        with about(path):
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
        "profile": table_tree(tab, units_of(tab)),
        "detected": table_tree(scar.beads, units_of(scar.beads)),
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
