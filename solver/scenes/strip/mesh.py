"""Mesh rules of the strip: the graded mesh for a skin stiffness B and the
documented coarse mesh of ``--quick`` (lengths in L_s)."""

from __future__ import annotations

from solver.errors import SolverInputError
from solver.mesh import graded_rect

W_DEFAULT = 1.0 / 9.0

QUICK_MESH = {"h_min_factor": 1.5, "alpha": 0.3, "h_max_W": 0.5}


def quick_mesh(W: float = W_DEFAULT) -> dict[str, float]:
    """The documented coarse mesh of ``--quick``: h_min = l_r/1.5, element size
    0.3 r away from the corner (r the distance to X = (0, W)) as on the full mesh,
    but at most W/2 — 4.3k unknowns at B = 1e-7 (full mesh, h_min = l_r/10: 7.3k).
    A coarser far field (0.4 r) loses the loading fold at B = 1e-7 (measured). Its
    error against the full mesh is charted by ``benchmarks/solver_speed.py``."""
    return {
        "h_min_factor": QUICK_MESH["h_min_factor"],
        "alpha": QUICK_MESH["alpha"],
        "h_max": QUICK_MESH["h_max_W"] * W,
    }


def strip_mesh(
    B: float,
    *,
    W: float = W_DEFAULT,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
    h_min: float | None = None,
):
    """Mesh of the right half-slab graded toward X = (0, W) with h_min = l_r /
    h_min_factor, l_r = B^(1/3), or the ``h_min`` given (needed for B = 0: no l_r)."""
    if h_min is None:
        if B <= 0:
            raise SolverInputError(
                f"strip_mesh: B = {B!r} has no regularization length; give h_min"
            )
        h_min = B ** (1.0 / 3.0) / h_min_factor
    h_max = max(W / 3.0, h_min) if h_max is None else h_max
    return graded_rect(0.5, W, focus=(0.0, W), h_min=h_min, alpha=alpha, h_max=h_max)
