"""The beam's results in its own named fields: :class:`BeamPoint` (one equilibrium),
:class:`BeamBranch` (the straight or the buckled branch) and :class:`BeamDiagram`
(the scene's result, with ``summary()`` and ``arrays()``, :mod:`solver.scenes`).

Lengths in the beam's thickness H, energies in mu0 H^2, forces in mu0 H, per unit
depth; strains dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from solver.branch import Branch
from solver.scenes.strip import T_POINT_STRAIN  # quasiconvexity loss, 0.354

#: BeamPoint scalar fields and their units (the order of the records' columns)
SCALARS: dict[str, str] = {
    "delta": "H",
    "strain": "1",
    "sway": "H",
    "end_force": "mu0 H",
    "inner_strain": "1",
    "strain_upper_0": "1",
    "strain_upper_L": "1",
    "strain_lower_0": "1",
    "strain_lower_L": "1",
    "max_face_strain": "1",
    "energy": "mu0 H^2",
    "energy_bulk": "mu0 H^2",
    "energy_skin": "mu0 H^2",
    "index": "1",
    "n_active_self": "1",
}
#: the integer ones
INTS = ("index", "n_active_self")


@dataclass(frozen=True)
class BeamPoint:
    """One converged equilibrium of the beam.

    Attributes
    ----------
    delta : end shortening Delta (H); strain : Delta / L.
    sway : u2 of the mid-thickness at X1 = L minus that at X1 = 0 (H), the first
        mode's end-to-end deflection.
    end_force : compressive plate force dE/dDelta (mu0 H).
    inner_strain : the largest face strain at a plate (either face, either end).
    strain_upper_0, strain_upper_L, strain_lower_0, strain_lower_L : face strain
        1 - lambda_t at X1 = 0 and X1 = L.
    max_face_strain : the largest strain on either face.
    energy, energy_bulk, energy_skin : total, bulk and skin energies (mu0 H^2).
    index : negative directions of the constrained Hessian (0 = stable; -1
        undecided).
    n_active_self : active sulcus contact rows.
    label : "regular", "fold" or "corner".
    surface_X1, surface_strain : the face with the larger strain at X1 = 0, its
        reference X1 (H) and strain at its nodes.
    outline : the whole deformed boundary (m, 2), H.
    """

    delta: float
    strain: float
    sway: float
    end_force: float
    inner_strain: float
    strain_upper_0: float
    strain_upper_L: float
    strain_lower_0: float
    strain_lower_L: float
    max_face_strain: float
    energy: float
    energy_bulk: float
    energy_skin: float
    index: int
    n_active_self: int
    label: str
    surface_X1: np.ndarray
    surface_strain: np.ndarray
    outline: np.ndarray

    def scalars(self) -> dict[str, Any]:
        """The scalar fields and the label as a dict."""
        out = {k: getattr(self, k) for k in SCALARS}
        out["label"] = self.label
        return out


ARRAY_FIELDS = tuple(
    f.name for f in fields(BeamPoint) if f.name not in SCALARS and f.name != "label"
)


@dataclass
class BeamBranch(Branch):
    """One computed branch of the beam, ``kind`` "straight" or "buckled", its
    points :class:`BeamPoint` and its events (folds, corners: dicts)."""

    points: list[BeamPoint] = field(default_factory=list)  # type: ignore[assignment]
    kind: str = ""
    events: list[dict[str, Any]] = field(default_factory=list)

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The points' scalar fields, one dict per point."""
        return [p.scalars() for p in self.points]

    def col(self, name: str) -> np.ndarray:
        """One scalar field of every point as a float array."""
        return np.array([getattr(p, name) for p in self.points], dtype=float)


@dataclass
class BeamDiagram:
    """The beam scene's result (:func:`solver.scenes.beam.solve`)."""

    aspect: float
    B: float
    parameters: dict[str, Any]
    thresholds: list[dict[str, Any]]
    straight: BeamBranch
    buckled: BeamBranch
    nucleation: dict[str, Any] | None
    switch: dict[str, Any]
    wall_time_s: float = 0.0
    states: list[tuple[np.ndarray, float]] = field(default_factory=list, repr=False)
    problem: Any = field(default=None, repr=False)

    def summary(self) -> dict[str, Any]:
        """Headline numbers. ``pitchfork``: "supercritical" if the buckled branch
        leaves the bifurcation toward larger Delta, "subcritical" if toward smaller
        (from the first switched point). ``sulcus_order``: "after buckling" if the
        sulcus nucleates at an end strain above the buckling strain, "before
        buckling" if below it (possible only on a subcritical buckled branch).
        ``quasiconvexity_order``: whether the straight beam reaches the T-point
        strain 0.354 before it buckles."""
        eps_b = self.thresholds[0]["strain"] if self.thresholds else math.nan
        nuc = self.nucleation
        order = None
        if nuc is not None:
            order = "after buckling" if nuc["strain"] >= eps_b else "before buckling"
        dd = self.switch.get("Delta_first_minus_c")
        pitch = None if dd is None else ("supercritical" if dd > 0 else "subcritical")
        return {
            "scene": "beam",
            "aspect": self.aspect,
            "B": self.B,
            "buckling_strain": eps_b,
            "thresholds": self.thresholds,
            "switch": self.switch,
            "pitchfork": pitch,
            "nucleation": nuc,
            "first_fold": next(
                (e for e in self.buckled.events if e["kind"] == "fold"), None
            ),
            "events": self.buckled.events,
            "sulcus_order": order,
            "quasiconvexity_order": (
                "T-point before buckling"
                if eps_b > T_POINT_STRAIN
                else "buckling before the T-point"
            ),
            "buckled_status": self.buckled.status,
            "buckled_message": self.buckled.message,
            "n_points": len(self.buckled.points),
            "parameters": self.parameters,
            "wall_time_s": self.wall_time_s,
        }

    def arrays(self) -> dict[str, Any]:
        """Each branch's scalar fields as (array, units), and the thresholds."""
        out: dict[str, Any] = {
            "thresholds": (
                np.array([t["strain"] for t in self.thresholds], dtype=float),
                "1",
            )
        }
        for br in (self.straight, self.buckled):
            out[br.kind] = {
                k: (br.col(k).astype(np.int64) if k in INTS else br.col(k), u)
                for k, u in SCALARS.items()
            }
        return out
