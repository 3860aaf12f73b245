"""A branches file of ``sulcus-lab solve strip`` as the comparison's model curves.

One branch (one skin stiffness B) of the file is picked (:func:`pick_branch`), its
points labelled smooth or sulcus (:func:`branch_labels`: an active self-contact set
makes a sulcus point) and turned into the plain arrays of
:class:`sulcus_lab.compare.mapping.BranchData`. From those come the force models in
experiment units: gap (mm) = delta * ``sample.length_mm``, force ``f`` per unit depth
in mu0 L_s (:func:`model_curves`, :func:`smooth_force_model`). ``compare``,
``fit-force`` and ``synth --sim`` read a diagram only through this module.
"""

from __future__ import annotations

import os

import numpy as np

from solver.branch import Branch
from sulcus_lab.compare.force_model import ForceModel, validate_model_curve
from sulcus_lab.compare.mapping import (
    SMOOTH,
    SULCUS,
    BranchData,
    check_aspect_ratio,
    delta_to_gap_mm,
)
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.branches import read_branches
from sulcus_lab.log import logger


def pick_branch(branches: list[Branch], B: float | None, source: str) -> Branch:
    """The branch with skin stiffness ``B`` (default: the smallest B in the file)."""
    if not branches:
        raise PipelineInputError(f"{source}: holds no branch")
    if B is None:
        return min(branches, key=lambda b: b.B)
    for b in branches:
        if np.isclose(b.B, B, rtol=1e-6, atol=0):
            return b
    raise PipelineInputError(
        f"{source}: no branch with B = {B:g}; it holds B = "
        f"{', '.join(f'{b.B:g}' for b in branches)}"
    )


def branch_labels(branch: Branch) -> np.ndarray:
    """ "sulcus" for points with an active self-contact set, else "smooth" (the pendant
    middle branch is unstable and never visited by the mapping)."""
    return np.array(
        [SULCUS if p.n_active_self > 0 else SMOOTH for p in branch.points], dtype=str
    )


def branch_data(branch: Branch) -> BranchData:
    """The plain arrays :mod:`sulcus_lab.compare.mapping` works on."""
    return BranchData.from_arrays(
        branch.column("delta"),
        branch.column("index"),
        branch.column("h"),
        branch.column("plate_force"),
        branch_labels(branch),
        plate_force_slope=branch.column("plate_force_slope"),
        point_label=np.array([p.label for p in branch.points], dtype=str),
    )


def model_curves(
    bd: BranchData, length_mm: float, source: str = "branch"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Force models ``(gap_mm, f, sulcus_gap_mm, sulcus_f)`` from the stable smooth
    (compression) and sulcus (unloading) branches, sorted by gap; ``f`` in mu0 L_s."""
    out = []
    for label in (SMOOTH, SULCUS):
        d, _, f, _ = bd.curve(label)
        out += validate_model_curve(
            delta_to_gap_mm(d, length_mm), f, source=f"{source}, {label} branch"
        )
    return tuple(out)


def smooth_force_model(
    bd: BranchData, length_mm: float, source: str = "branch"
) -> ForceModel:
    """The compression model of ``compare`` and ``fit-force``: the stable smooth
    branch's force as a function of the gap (mm), cubic Hermite with the branch's
    dF/dDelta where stored (:mod:`sulcus_lab.compare.force_model`); a note is logged
    when some interval falls back to linear interpolation (no slope at either end)."""
    model = bd.force_model(SMOOTH, length_mm, source)
    if np.any(model.interval_method == "linear"):
        logger("compare").info("force model: %s", model.note)
    return model


def read_diagram(path: str | os.PathLike[str], B: float | None = None) -> Branch:
    """The branch of skin stiffness ``B`` (default: the smallest) of a branches file."""
    return pick_branch(read_branches(path), B, str(path))


def check_slab(
    path: str | os.PathLike[str],
    length_mm: float,
    thickness_mm: float,
    B: float | None = None,
) -> Branch:
    """The diagram's branch, refused (one line naming both aspect ratios) when it was
    computed for another slab shape than ``length_mm`` x ``thickness_mm``."""
    branch = read_diagram(path, B)
    check_aspect_ratio(branch.aspect_ratio, length_mm, thickness_mm, str(path))
    return branch


def model_from_h5(
    path: str | os.PathLike[str], length_mm: float, B: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Stable smooth and sulcus branches of a branches file (the branch of skin
    stiffness ``B``, default the smallest), as ``(gap_mm, f, sulcus_gap_mm,
    sulcus_f)``; ``f`` in units of mu0 L_s."""
    return model_curves(branch_data(read_diagram(path, B)), length_mm, str(path))


def slopes_from_h5(
    path: str | os.PathLike[str], length_mm: float, B: float | None = None
) -> np.ndarray:
    """End slopes dF/dgap (per mm, NaN where unknown) of each interval of the stable
    smooth branch of :func:`model_from_h5`, for the Hermite force model."""
    bd = branch_data(read_diagram(path, B))
    return smooth_force_model(bd, length_mm, str(path)).slope_given
