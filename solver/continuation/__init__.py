"""Continuation of the curve f(z, lam; A) = 0 (protocol in :mod:`solver.protocol`),
and the fixed-parameter corrector of every problem of that protocol.

Modules, in the order a step uses them:

- :mod:`.records`: :class:`ContinuationPoint`, :class:`Event`,
  :class:`ContinuationResult` (what a run returns).
- :mod:`.tangent`: the unit tangent t = (-b, 1)/|(-b, 1)|, Df b = df/dlam, and the
  small vector helpers (norm |w|^2 = inner(z, z) + lam^2, constraint values).
- :mod:`.corrector`: :class:`Corrector` (Newton/active-set on f = 0 and a
  hyperplane, with nudge, chord steps, stall test and polish) and
  :class:`FixedParameter`, its fixed-lam form as a method of
  :func:`solver.newton.newton`.
- :mod:`.corners`: corner location (an active-set change, one switching
  constraint at a time).
- :mod:`.folds`: fold location (t_lam = 0, Brent on the arclength).
- :mod:`.settings`: :class:`ArclengthSettings`, the knobs of one run.
- :mod:`.arclength`: :func:`pseudo_arclength`, the driver (step control, events).
- :mod:`.natural`: :func:`natural_parameter` (for comparison: fails at folds).
"""

from __future__ import annotations

from .arclength import pseudo_arclength
from .corrector import Corrector, FixedParameter
from .natural import natural_parameter
from .records import ContinuationPoint, ContinuationResult, Event
from .settings import ArclengthSettings
from .tangent import tangent

__all__ = [
    "ArclengthSettings",
    "ContinuationPoint",
    "ContinuationResult",
    "Corrector",
    "Event",
    "FixedParameter",
    "natural_parameter",
    "pseudo_arclength",
    "tangent",
]
