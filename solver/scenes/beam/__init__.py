"""The compressed free beam between frictionless plates: buckling against
sulcification (issue 16). :mod:`.dispersion` the exact straight-beam spectrum,
:mod:`.problem` the FE scene, :mod:`.spectrum` the FE thresholds by inertia,
:mod:`.branches` the buckled branch and the sulcus on it, :mod:`.record` its
results (:class:`~.record.BeamPoint`, :class:`~.record.BeamDiagram`).

:func:`solve` is the scene contract of :mod:`solver.scenes`: the diagram with
``summary()`` and ``arrays()`` (lengths in H, forces in mu0 H).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .record import BeamDiagram

#: the coarse version (``quick``): rows across the thickness and a step cap
QUICK = {"ny": 8, "max_steps": 120}
#: defaults of the scene: L/H and the skin stiffness B (mu0 H^3)
ASPECT_DEFAULT = 4.0
B_DEFAULT = 1e-4


def solve(
    aspect: float = ASPECT_DEFAULT,
    B: float = B_DEFAULT,
    *,
    quick: bool = False,
    progress: Callable[[int, int | None, str], None] | None = None,
    **options: Any,
) -> BeamDiagram:
    """The beam's bifurcation diagram (:func:`.branches.follow_beam`) for aspect
    L/H and skin B; ``quick``: :data:`QUICK` (options given win); ``options`` pass
    to :func:`~.branches.follow_beam` (nx, ny, max_steps, max_wall_s, element, ...)."""
    from .branches import follow_beam

    opts = {**(QUICK if quick else {}), **options}
    return follow_beam(aspect, B, progress=progress, **opts)
