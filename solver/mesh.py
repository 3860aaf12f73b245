"""Conforming triangle meshes of rectangles with named boundaries (lengths in L_s).

``graded_rect`` grades the element size toward one or more points,

    h(X) ~ clip(alpha * r(X), h_min, h_max),    r = min |X - focus|,

by conforming red-green-blue refinement (scikit-fem's ``MeshTri.refined(marked)``) of
a structured start mesh; ``layered_rect`` grades geometrically toward the upper side
(for surface-instability problems such as the Biot block). scikit-fem drops named
boundaries on refinement, so both re-tag them at the end (``tag_rect``).

Side names map to boundary names through ``names`` (keys "left" X1 = 0, "right"
X1 = width, "bottom" X2 = 0, "top" X2 = height). The default is the strip's:
left "symmetry", right "end", bottom "outer", top "upper". Biot and half-space blocks
use ``BLOCK_NAMES`` (left "symmetry", right "side", bottom "bottom", top "upper").
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import skfem
from numpy.typing import ArrayLike

from .errors import SolverInputError

STRIP_NAMES = {"left": "symmetry", "right": "end", "bottom": "outer", "top": "upper"}
BLOCK_NAMES = {"left": "symmetry", "right": "side", "bottom": "bottom", "top": "upper"}


def _positive(name: str, value: float) -> float:
    if not np.isfinite(value) or value <= 0:
        raise SolverInputError(f"{name}: expected a finite value > 0, got {value}")
    return float(value)


def _check_names(names: Mapping[str, str]) -> dict[str, str]:
    names = dict(names)
    if set(names) != {"left", "right", "bottom", "top"}:
        raise SolverInputError(
            "names: expected a mapping with exactly the keys left, right, bottom, top; "
            f"got {sorted(names)}"
        )
    return names


def tag_rect(
    mesh: skfem.MeshTri,
    width: float,
    height: float,
    names: Mapping[str, str] = STRIP_NAMES,
) -> skfem.MeshTri:
    """Return ``mesh`` with its boundary facets on the four sides of
    [0, width] x [0, height] named by ``names`` (corner facets belong to one side)."""
    names = _check_names(names)
    tol = 1e-9 * max(width, height)
    tests = {
        "left": lambda x: np.abs(x[0]) < tol,
        "right": lambda x: np.abs(x[0] - width) < tol,
        "bottom": lambda x: np.abs(x[1]) < tol,
        "top": lambda x: np.abs(x[1] - height) < tol,
    }
    return mesh.with_boundaries({names[k]: f for k, f in tests.items()})


def _diameters(mesh: skfem.MeshTri) -> tuple[np.ndarray, np.ndarray]:
    p, t = mesh.p, mesh.t
    e = [p[:, t[(i + 1) % 3]] - p[:, t[i]] for i in range(3)]
    diam = np.max([np.hypot(*v) for v in e], axis=0)
    return diam, p[:, t].mean(axis=1)


DISTANCES = ("element", "centroid")


def _foci(focus: ArrayLike, width: float, height: float) -> np.ndarray:
    """The grading points as a (k, 2) array, each inside or on the rectangle."""
    foci = np.atleast_2d(np.asarray(focus, dtype=float))
    if foci.ndim != 2 or foci.shape[1] != 2 or foci.shape[0] == 0:
        raise SolverInputError(
            f"focus: expected a point (X1, X2) or a list of points, got {focus!r}"
        )
    tol = 1e-12
    inside = (foci >= -tol) & (foci <= np.array([width, height]) + tol)
    if not inside.all():
        raise SolverInputError(
            f"focus: {focus} is outside the rectangle [0, {width}] x [0, {height}]"
        )
    return foci


def graded_rect(
    width: float,
    height: float,
    *,
    focus: ArrayLike,
    h_min: float,
    alpha: float,
    h_max: float,
    names: Mapping[str, str] = STRIP_NAMES,
    distance: str = "element",
    max_rounds: int = 60,
) -> skfem.MeshTri:
    """Conforming mesh of [0, width] x [0, height] graded toward ``focus``.

    Elements are refined until their longest edge is at most
    clip(alpha * r, h_min, h_max), with r the distance from the nearest focus to the
    element: with ``distance`` "element" the centroid's distance minus the element's
    diameter (a lower bound, so the smallest elements, at the focus, have edges
    between h_min / 2 and h_min); with "centroid" the centroid's distance itself
    (the half-space blocks' rule: an element straddling a focus may keep an edge up
    to alpha times its centroid distance).

    Parameters
    ----------
    width, height : rectangle sides (L_s).
    focus : grading point (X1, X2), or a list of them, inside or on the rectangle.
    h_min : smallest element size (L_s), 0 < h_min <= min(width, height).
    alpha : grading slope (> 0): size grows as alpha * distance.
    h_max : largest element size (L_s), >= h_min.
    names : side -> boundary name (see the module docstring).
    distance : "element" or "centroid", see above.
    """
    width = _positive("width", width)
    height = _positive("height", height)
    h_min = _positive("h_min", h_min)
    h_max = _positive("h_max", h_max)
    alpha = _positive("alpha", alpha)
    names = _check_names(names)
    if h_min > min(width, height):
        raise SolverInputError(
            f"h_min: {h_min} is larger than the domain (width {width}, height "
            f"{height}); expected h_min <= {min(width, height)}"
        )
    if h_max < h_min:
        raise SolverInputError(f"h_max: expected h_max >= h_min = {h_min}, got {h_max}")
    if distance not in DISTANCES:
        raise SolverInputError(
            f"distance: expected one of {', '.join(DISTANCES)}, got {distance!r}"
        )
    foci = _foci(focus, width, height)
    nx = max(1, int(np.ceil(width / h_max)))
    ny = max(1, int(np.ceil(height / h_max)))
    mesh = skfem.MeshTri.init_tensor(
        np.linspace(0.0, width, nx + 1), np.linspace(0.0, height, ny + 1)
    )
    for _ in range(max_rounds):
        marked = _too_large(mesh, foci, h_min, alpha, h_max, distance)
        if marked.size == 0:
            break
        mesh = mesh.refined(marked)
    else:
        raise SolverInputError(
            f"graded_rect: grading did not finish in {max_rounds} refinement rounds "
            f"(h_min {h_min}, alpha {alpha}); increase h_min or alpha"
        )
    return tag_rect(mesh, width, height, names)


def _too_large(
    mesh: skfem.MeshTri,
    foci: np.ndarray,
    h_min: float,
    alpha: float,
    h_max: float,
    distance: str,
) -> np.ndarray:
    """Elements whose longest edge exceeds clip(alpha * r, h_min, h_max)."""
    diam, c = _diameters(mesh)
    r = np.min(np.hypot(c[0][:, None] - foci[:, 0], c[1][:, None] - foci[:, 1]), 1)
    if distance == "element":
        r = np.maximum(r - diam, 0.0)
    target = np.clip(alpha * r, h_min, h_max)
    return np.flatnonzero(diam > target * (1 + 1e-9))


def layered_rect(
    width: float,
    height: float,
    *,
    nx: int,
    h_top: float,
    growth: float = 1.2,
    h_max: float | None = None,
    names: Mapping[str, str] = BLOCK_NAMES,
) -> skfem.MeshTri:
    """Tensor-product triangle mesh uniform in X1 (``nx`` columns) and graded in X2:
    rows of thickness h_top at the top (X2 = height), growing by ``growth`` per row
    downward up to h_max (default: width / nx * 4)."""
    width = _positive("width", width)
    height = _positive("height", height)
    h_top = _positive("h_top", h_top)
    if h_top > height:
        raise SolverInputError(
            f"h_top: {h_top} is larger than the domain height {height}"
        )
    if int(nx) < 1:
        raise SolverInputError(f"nx: expected an integer >= 1, got {nx}")
    if not growth >= 1.0:
        raise SolverInputError(f"growth: expected a value >= 1, got {growth}")
    h_max = 4 * width / nx if h_max is None else _positive("h_max", h_max)
    depth = [0.0]  # depth below the top of each row boundary
    h = h_top
    while depth[-1] < height:
        depth.append(depth[-1] + h)
        h = min(h * growth, max(h_max, h_top))
    depth[-1] = height
    if len(depth) > 2 and depth[-1] - depth[-2] < 0.5 * (depth[-2] - depth[-3]):
        del depth[-2]  # merge a sliver row at the bottom into the one above
    y = np.sort(height - np.array(depth))
    y[0] = 0.0
    mesh = skfem.MeshTri.init_tensor(np.linspace(0.0, width, int(nx) + 1), y)
    return tag_rect(mesh, width, height, names)
