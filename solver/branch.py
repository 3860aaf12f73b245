"""Plain-data records of computed equilibria, the solver's output contract.

Lengths are dimensionless in units of the slab length L_s, energies in mu0 L_s^2 (per
unit depth), forces in mu0 L_s (per unit depth). ``sulcus_lab`` maps them to mm, J and
N; ``optics`` ray-traces ``outline`` polylines; nothing here imports h5py.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class StatePoint:
    """One converged equilibrium on a branch.

    Attributes
    ----------
    delta : plate separation Delta (L_s).
    h : minimum height x2 of the upper (inner) surface (L_s).
    energy, energy_bulk, energy_skin : total, bulk neo-Hookean and skin energies.
    plate_force : sum of the plate-contact multipliers (= -dE/dDelta), mu0 L_s.
    index : number of negative directions of the constrained Hessian (stable by
        :func:`solver.stability.is_stable` with ``index_upper``),
        every active contact row counted as an equality (a lower bound).
    index_upper : the index with the weakly active rows (multiplier ~ 0) released,
        an upper bound (= index when no row is weak; -1 undecided or not computed).
    n_weak : number of weakly active contact rows (small complementarity margin).
    plate_force_slope : dF/dDelta along the branch at the point, from the exact
        tangent (mu0 L_s per L_s); with ``plate_force`` it gives a cubic Hermite
        force model between computed points. NaN where not computed.
    n_active_self, n_active_plate : sizes of the two active contact sets.
    strain_x0 : compressive surface strain 1 - lambda_x at X = 0.
    max_strain_free : largest 1 - lambda_x on the upper surface outside self-contact.
    label : "regular", "fold" (dDelta/ds changes sign) or "corner" (active set change).
    surface_X1 : reference positions X1 of the upper-surface samples (L_s).
    surface_strain : 1 - lambda_x at those samples.
    outline : closed deformed half-section, (m, 2), counter-clockwise, starting on the
        symmetry axis x1 = 0 at the upper surface; first point not repeated.
    outline_fine : optional, the same boundary with each element edge drawn as the
        P2 field puts it (the quadratic through its two vertices and its midpoint,
        :func:`solver.scenes.strip.branch.p2_outline`) at sub-points; None when not
        computed.
    """

    delta: float
    h: float
    energy: float
    energy_bulk: float
    energy_skin: float
    plate_force: float
    index: int
    n_active_self: int
    n_active_plate: int
    strain_x0: float
    max_strain_free: float
    label: str
    surface_X1: np.ndarray
    surface_strain: np.ndarray
    outline: np.ndarray
    index_upper: int = -1
    n_weak: int = 0
    plate_force_slope: float = float("nan")
    outline_fine: np.ndarray | None = None


@dataclass
class Branch:
    """A computed equilibrium curve for one skin stiffness B and aspect ratio.

    ``status`` is "complete", "stopped" (a limit such as a Delta range was reached) or
    "failed"; ``message`` says where and why. Every point computed before a failure is
    kept.
    """

    B: float
    aspect_ratio: float
    points: list[StatePoint] = field(default_factory=list)
    status: str = "complete"
    message: str = ""
    wall_time_s: float = 0.0
    n_unknowns: int = 0

    def column(self, name: str) -> np.ndarray:
        """One scalar attribute of every point as an array, e.g. ``column("delta")``."""
        return np.array([getattr(p, name) for p in self.points])
