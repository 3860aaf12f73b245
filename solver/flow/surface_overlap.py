"""Whether the deformed upper surface Γ overlaps itself: the check that a strip flow
is still inside its model.

The strip's only self-contact is the sulcus's, with the mirror image at X1 = 0
(x1 ≥ 0 on Γ, :mod:`solver.contact`). A fold that forms anywhere else on Γ has
faces nothing keeps apart: the surface passes through itself and the flow leaves
the model (its energy is no longer the slab's; the energy inequality fails). This
happens where the mesh does not resolve the skin's length l_r = B^(1/3): measured
at B = 1e-15 on the full-mesh rule (h = α r, α = 0.3), a fold nucleates at
X1 ≈ 1.1e-4 L_s, where the surface's node spacing doubles to 0.87 l_r, and its faces
cross after 28 steps (l = 2.7 l_r).

Γ is a polyline x_0 … x_n (nodes sorted by their reference abscissa X1, L_s). Two
non-adjacent segments p + t r and q + u s (t, u ∈ [0, 1]) cross where

    t = (q − p) × s / (r × s),   u = (q − p) × r / (r × s),   0 < t, u < 1,

with a × b = a_1 b_2 − a_2 b_1 (strict inequalities: segments that only touch, or
run along each other on the mirror line inside the sulcus's contact, do not
count).
"""

from __future__ import annotations

import numpy as np

__all__ = ["deepest_abscissa", "polyline_crossings"]


def polyline_crossings(
    x: np.ndarray, block: int = 4096
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j), i < j − 1, of segments [x_i, x_{i+1}] and [x_j, x_{j+1}] of
    the polyline ``x`` (n + 1, 2) that cross (module docstring). Pairs are tested
    in blocks of ``block`` rows of the upper triangle (memory O(block · n))."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"polyline_crossings: x must have shape (n, 2), got {x.shape}")
    a, d = x[:-1], np.diff(x, axis=0)
    n = a.shape[0]
    hits_i, hits_j = [], []
    rows = np.arange(n)
    step = max(1, block // max(n, 1))
    for lo in range(0, n, step):
        i = np.repeat(rows[lo : lo + step], n)
        j = np.tile(rows, min(step, n - lo))
        keep = j > i + 1
        i, j = i[keep], j[keep]
        p, r, q, s = a[i], d[i], a[j], d[j]
        rxs = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
        qp = q - p
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / rxs
            u = (qp[:, 0] * r[:, 1] - qp[:, 1] * r[:, 0]) / rxs
        hit = (rxs != 0.0) & (t > 0.0) & (t < 1.0) & (u > 0.0) & (u < 1.0)
        hits_i.append(i[hit])
        hits_j.append(j[hit])
    if not hits_i:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.concatenate(hits_i), np.concatenate(hits_j)


def deepest_abscissa(X1: np.ndarray, x: np.ndarray) -> float:
    """The reference abscissa X1 (L_s) of Γ's lowest node (least x2): 0 for the
    sulcus at the symmetry line, > 0 for a fold elsewhere."""
    return float(np.asarray(X1, float)[int(np.argmin(np.asarray(x, float)[:, 1]))])
