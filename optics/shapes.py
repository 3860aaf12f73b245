"""Parametric horseshoe half-sections (synthetic stand-ins for solver output, used by
tests, benchmarks and demos).

Half-section in x ≥ 0, in the solver's convention: closed, counter-clockwise, first
point on the axis x = 0 at the upper (inner) surface. The body is an annular sector
(centre (0, 0), inner radius ``r_inner``, thickness ``thickness``, polar angle from
-90° at the bottom to 0°) continued by a straight vertical leg of length ``leg``. The
inner surface near the axis may carry

* a V notch (``notch_halfwidth``, ``notch_depth``): straight flanks from shoulders at
  |x| = a on the arc down to a tip on the axis, or
* a closed fold (``fold_depth`` > 0): the surface curls down over ``shoulder`` (half-
  width) by ``shoulder_drop`` along an elliptic quarter with a vertical tangent at the
  mouth, then runs down the axis (self-contact) for ``fold_depth`` to the tip.

Lengths in any unit (mm in the benchmarks).
"""

from __future__ import annotations

import numpy as np


def horseshoe_half(
    r_inner: float = 4.0,
    thickness: float = 4.0,
    leg: float = 8.0,
    n_arc: int = 96,
    n_leg: int = 24,
    notch_halfwidth: float = 0.0,
    notch_depth: float = 0.0,
    fold_depth: float = 0.0,
    shoulder: float = 0.6,
    shoulder_drop: float = 0.3,
    n_shoulder: int = 24,
    n_fold: int = 8,
) -> np.ndarray:
    """Half outline (m, 2) of a horseshoe (see module docstring)."""
    ri, ro = float(r_inner), float(r_inner) + float(thickness)
    phi_out = np.linspace(-np.pi / 2, 0.0, n_arc + 1)
    outer_arc = np.column_stack([ro * np.cos(phi_out), ro * np.sin(phi_out)])
    outer_leg = np.column_stack(
        [np.full(n_leg, ro), np.linspace(0, leg, n_leg + 1)[1:]]
    )
    end = np.column_stack([np.linspace(ro, ri, 5)[1:-1], np.full(3, leg)])
    inner_leg = np.column_stack(
        [np.full(n_leg + 1, ri), np.linspace(leg, 0, n_leg + 1)]
    )
    phi_in = np.linspace(0.0, -np.pi / 2, n_arc + 1)[1:]
    inner_arc = np.column_stack([ri * np.cos(phi_in), ri * np.sin(phi_in)])
    y_bottom_in = -ri
    if fold_depth > 0:
        a = float(shoulder)
        keep = inner_arc[:, 0] > a
        ya = -np.sqrt(ri**2 - a**2)
        u = np.linspace(0.0, 1.0, n_shoulder + 1)[1:]  # u = (a - x)/a, 1 at the mouth
        xs = a * (1 - u)
        ys = ya - shoulder_drop * (1 - np.sqrt(np.clip(1 - u**2, 0, None)))
        mouth_y = ya - shoulder_drop
        tip_y = mouth_y - fold_depth
        fold = np.column_stack(
            [np.zeros(n_fold - 1), np.linspace(mouth_y, tip_y, n_fold + 1)[1:-1]]
        )
        inner = np.vstack([inner_arc[keep], np.column_stack([xs, ys]), fold])
        tip = np.array([[0.0, tip_y]])
    elif notch_halfwidth > 0:
        a = float(notch_halfwidth)
        keep = inner_arc[:, 0] > a
        ya = -np.sqrt(ri**2 - a**2)
        tip_y = y_bottom_in - notch_depth
        k = 8
        flank = np.column_stack(
            [np.linspace(a, 0, k + 1)[:-1], np.linspace(ya, tip_y, k + 1)[:-1]]
        )
        inner = np.vstack([inner_arc[keep], flank])
        tip = np.array([[0.0, tip_y]])
    else:
        inner = inner_arc[:-1]
        tip = np.array([[0.0, y_bottom_in]])
    axis = np.column_stack([np.zeros(4), np.linspace(tip[0, 1], -ro, 6)[1:-1]])
    return np.vstack([tip, axis, outer_arc, outer_leg, end, inner_leg, inner])
