"""The settings of one pseudo-arclength run (:func:`.pseudo_arclength`).

Step control: ds <- ds * clip(sqrt(kappa_target / kappa), 1/2, 2) with kappa the
corrector's contraction |dw_2|/|dw_1|, within [ds_min, ds_max] (arclength in the
problem's norm |w|^2 = inner(z, z) + lam^2); the run ends at lam_min or lam_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral
from typing import Any

from solver.errors import SolverInputError

from .corrector import Corrector

__all__ = ["ArclengthSettings"]


@dataclass(frozen=True)
class ArclengthSettings:
    """The knobs of one continuation run, checked when made (SolverInputError).

    Attributes
    ----------
    ds, ds_min, ds_max : initial arclength step and its bounds (positive, ordered).
    lam_min, lam_max : the run ends ("complete") on the first point outside, which is
        replaced by the solution exactly at the bound.
    max_steps : the run stops ("stopped") after this many steps.
    tol : corrector tolerance on sqrt(|f|^2 + g^2) (problem norm); ``max_iter`` its
        iteration cap; ``ctol`` the active-set tolerance on gaps and multipliers.
    kappa_target : the corrector contraction the step control aims at.
    nudge, nudge_fraction, cycle_repeats : what to do where the active set cycles
        (:class:`~solver.continuation.Corrector`).
    locate_folds, fold_tol : search every fold (:func:`~solver.continuation.folds.
        locate_fold`), stopping at |t_lam| <= fold_tol (or the relative floor).
    divergence_factor : a corrector farther than this times ds from its point fails.
    correct_start : correct the start at fixed lam0 first.
    anderson : depth of the Anderson mixing of the correctors' chord steps (0: plain
        chord steps; :class:`~solver.continuation.Corrector`).
    max_residual_growth : a corrector's Newton step that raises the residual this many
        times fails the step (None: never).
    basin_growth : the same factor for a Newton step from a residual within
        ``BASIN_TOL_FACTOR`` tol, where Newton converges quadratically if at all
        (:class:`~solver.continuation.Corrector`; None: that test off).
    corners : "locate" (default): every active-set change is crossed at its located
        corner, one switching constraint at a time (constraints that switch within
        ``group_tol`` of the step's arclength of the first switch together), and a
        fold between a point and the corner after it is located too, so the event
        list is a property of the branch, not of the step sizes; "estimate":
        the step that changes the active set is accepted as it is and the corner's
        lam is estimated from the switching constraints.
    """

    ds: float = 1e-2
    ds_min: float = 1e-7
    ds_max: float = 1e-1
    lam_min: float = -math.inf
    lam_max: float = math.inf
    max_steps: int = 500
    tol: float = 1e-10
    max_iter: int = 12
    kappa_target: float = 0.05
    nudge: bool = True
    nudge_fraction: float = 0.1
    ctol: float = 1e-12
    locate_folds: bool = True
    fold_tol: float = 1e-9
    divergence_factor: float = 10.0
    correct_start: bool = True
    cycle_repeats: int = 2
    corners: str = "locate"
    group_tol: float = 1e-6
    anderson: int = 2
    max_residual_growth: float | None = 10.0
    basin_growth: float | None = 1.0

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max"):
            val = getattr(self, name)
            if not (val > 0 and math.isfinite(val)):
                raise SolverInputError(f"{name} must be a positive number, got {val!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise SolverInputError(
                f"need ds_min <= ds <= ds_max, got {self.ds_min!r}, {self.ds!r}, "
                f"{self.ds_max!r}"
            )
        if self.corners not in ("locate", "estimate"):
            raise SolverInputError(
                f"corners must be 'locate' or 'estimate', got {self.corners!r}"
            )
        if math.isnan(self.lam_min) or math.isnan(self.lam_max):
            raise SolverInputError(
                f"lam_min, lam_max must be numbers, got {self.lam_min!r}, "
                f"{self.lam_max!r}"
            )
        for name in ("tol", "kappa_target", "nudge_fraction", "divergence_factor"):
            val = getattr(self, name)
            if not (val > 0 and math.isfinite(val)):
                raise SolverInputError(f"{name} must be a positive number, got {val!r}")
        for name in ("ctol", "fold_tol", "group_tol"):
            val = getattr(self, name)
            if not (val >= 0 and math.isfinite(val)):
                raise SolverInputError(f"{name} must be a number >= 0, got {val!r}")
        # a growth factor: any rise fails at basin_growth = 1, near the solution
        for name, strict in (("max_residual_growth", True), ("basin_growth", False)):
            val = getattr(self, name)
            if val is not None and not (
                (val > 1 if strict else val >= 1) and math.isfinite(val)
            ):
                raise SolverInputError(
                    f"{name} must be None or a number {'>' if strict else '>='} 1, "
                    f"got {val!r}"
                )
        for name, low in (("max_iter", 1), ("max_steps", 0), ("cycle_repeats", 1),
                          ("anderson", 0)):  # fmt: skip
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, Integral) or val < low:
                raise SolverInputError(
                    f"{name} must be an integer >= {low}, got {val!r}"
                )

    def corrector(self, **options: Any) -> Corrector:
        """The corrector with the run's tolerances (``options``: the step's own)."""
        kw = dict(anderson=self.anderson, max_residual_growth=self.max_residual_growth,
                  basin_growth=self.basin_growth)  # fmt: skip
        kw.update(options)
        return Corrector(tol=self.tol, max_iter=self.max_iter, ctol=self.ctol, **kw)
