"""The stages of ``sulcus-lab process``, one module each, run in the order of
:data:`STAGES`: :mod:`.force` (``force``, ``force_figures``), :mod:`.caustic`,
:mod:`.highspeed` and :mod:`.beads` (the camera records; shared helpers in
:mod:`.records`). Each is a :class:`~sulcus_lab.pipeline.stage.Stage`; a new stage is
a module here and one entry in :data:`STAGES` (``docs/architecture.md``).
"""

from __future__ import annotations

from sulcus_lab.pipeline.stage import Stage
from sulcus_lab.pipeline.stages import beads, caustic, force, highspeed

#: The stages of ``process``, in order: a later stage reads earlier ones' outputs
#: (``ctx.outputs``), e.g. the caustic stage the force stage's events.
STAGES: tuple[Stage, ...] = (
    *force.STAGES,
    Stage(
        "caustic", caustic.caustic_stage, "caustic record: raster history, formation"
    ),
    Stage(
        "highspeed",
        highspeed.highspeed_stage,
        "high-speed record: nucleation and growth",
    ),
    Stage("beads", beads.beads_stage, "beads image: scar width along the sulcus"),
)


def default_stages() -> list[Stage]:
    """The stages of ``process`` (:data:`STAGES`), as a new list."""
    return list(STAGES)
