"""What a continuation run returns: its points, its events and the run's outcome.

A point is a converged state w = (z, lam) of the curve f(z, lam; A) = 0 with its unit
tangent (t_z, t_lam) (|t|^2 = inner(t_z, t_z) + t_lam^2 = 1) and active set A; s is
the arclength accumulated along the chords. Units are the problem's own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ContinuationPoint", "ContinuationResult", "Event"]


@dataclass
class ContinuationPoint:
    """A converged point of the curve (state, parameter, unit tangent, active set)."""

    z: np.ndarray
    lam: float
    tz: np.ndarray
    tlam: float
    active: np.ndarray | None
    label: str = "regular"  # "start", "regular", "fold", "corner", "end"
    s: float = 0.0  # accumulated arclength (chords)
    iterations: int = 0
    residual_norm: float = 0.0
    step: float = 0.0
    nudged: bool = False


@dataclass(frozen=True)
class Event:
    """A fold (dlam/ds changes sign) or a corner (active-set change)."""

    kind: str
    lam: float
    point_index: int
    detail: str = ""
    reverses: bool = False  # a corner where dlam/ds also changes sign
    # folds: located or not; t_lam at the fold point and the search's stop
    # tolerance on it; the lam bracket of the search; the index on its two sides
    located: bool | None = None
    t_lam: float | None = None
    t_lam_tol: float | None = None
    bracket: tuple[float, float] | None = None
    index_sides: tuple[int, int] | None = None


@dataclass
class ContinuationResult:
    """Outcome of a continuation run; every converged point is kept, even on failure.

    ``status`` is "complete" (the parameter range was reached), "stopped" (max_steps
    or the callback asked to stop) or "failed" (``message`` says where and why).
    ``steps`` records every attempted step as (ds, accepted, reason).
    """

    points: list[ContinuationPoint] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    status: str = "complete"
    message: str = ""
    steps: list[tuple[float, bool, str]] = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def success(self) -> bool:
        return self.status != "failed"

    @property
    def folds(self) -> list[Event]:
        return [e for e in self.events if e.kind == "fold"]

    @property
    def corners(self) -> list[Event]:
        return [e for e in self.events if e.kind == "corner"]

    @property
    def n_rejected(self) -> int:
        return sum(1 for _, ok, _ in self.steps if not ok)

    def lam(self) -> np.ndarray:
        return np.array([p.lam for p in self.points])
