"""The flux ledger of a trace: where the launched power went.

    launched = transmitted + reflected + escaped + trapped + absorbed + pruned + leaked

with ``transmitted`` the power reaching the screen, ``reflected`` the power leaving
back toward +y, ``escaped`` the power leaving sideways or beside a bounded screen,
``trapped`` the power still inside a body at the bounce cap, ``absorbed`` the power on
opaque parts, ``pruned`` the power of rays dropped below the weight threshold and
``leaked`` the power of rays that lost track of their medium (0 in a sound trace).
Every leaf carries ``ray_power[launch] * weight``; because R + T = 1 at every split,
the balance holds to rounding. Powers in intensity·mm (per unit sheet length).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from optics.trace import OUTCOME_NAMES, TraceResult


@dataclass(frozen=True)
class FluxLedger:
    """Power budget of one trace (see module docstring)."""

    launched: float
    transmitted: float
    reflected: float
    escaped: float
    trapped: float
    absorbed: float
    pruned: float
    leaked: float

    @property
    def accounted(self) -> float:
        return (
            self.transmitted
            + self.reflected
            + self.escaped
            + self.trapped
            + self.absorbed
            + self.pruned
            + self.leaked
        )

    @property
    def residual(self) -> float:
        """launched - accounted (rounding only)."""
        return self.launched - self.accounted

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        d["residual"] = self.residual
        return d


def ledger(result: TraceResult, ray_power: np.ndarray) -> FluxLedger:
    """Sum each leaf's power ``ray_power[launch] * weight`` by outcome."""
    ray_power = np.asarray(ray_power, dtype=float)
    p = ray_power[result.launch] * result.weight
    by = np.bincount(result.outcome, weights=p, minlength=len(OUTCOME_NAMES))
    vals = {name: float(by[i]) for i, name in enumerate(OUTCOME_NAMES)}
    return FluxLedger(launched=float(np.sum(ray_power)), **vals)
