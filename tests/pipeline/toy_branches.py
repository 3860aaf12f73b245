"""A labelled two-branch strip diagram written with the real branches format
(:func:`sulcus_lab.io.branches.write_branches`), for tests of the pipeline that need a
simulation but not the solver: each point's plate force and stability are given."""

from __future__ import annotations

import numpy as np

from solver.branch import Branch, StatePoint
from sulcus_lab.io.branches import write_branches


def _point(
    delta: float,
    force: float,
    index: int,
    n_self: int,
    slope: float = float("nan"),
    label: str = "regular",
) -> StatePoint:
    square = np.array([[0.0, 0.1], [0.0, 0.0], [0.2, 0.0], [0.2, 0.1]])
    return StatePoint(
        delta=float(delta),
        h=0.1 * float(delta),
        energy=0.0,
        energy_bulk=0.0,
        energy_skin=0.0,
        plate_force=float(force),
        index=int(index),
        n_active_self=int(n_self),
        n_active_plate=1,
        strain_x0=0.4,
        max_strain_free=0.4,
        label=label,
        surface_X1=np.linspace(0.0, 0.5, 3),
        surface_strain=np.zeros(3),
        outline=square,
        plate_force_slope=float(slope),
    )


def write_toy_branches(
    path,
    smooth_gap_mm: np.ndarray,
    smooth_f: np.ndarray,
    smooth_index: np.ndarray,
    sulcus_gap_mm: np.ndarray,
    sulcus_f: np.ndarray,
    length_mm: float = 36.0,
    B: float = 1e-7,
) -> None:
    """One branch: the smooth points (no self-contact) then the sulcus points (three
    active self-contact constraints, all stable)."""
    pts = [
        _point(g / length_mm, f, i, 0)
        for g, f, i in zip(smooth_gap_mm, smooth_f, smooth_index, strict=True)
    ] + [
        _point(g / length_mm, f, 0, 3)
        for g, f in zip(sulcus_gap_mm, sulcus_f, strict=True)
    ]
    write_branches(path, [Branch(B=B, aspect_ratio=9.0, points=pts)])
