"""The parameters that define one strip diagram: :class:`StripParams`.

One frozen record of what ``follow_strip`` used to take as loose keywords (skin
stiffness, slab thickness, mesh rule, element, loading path, step control, linear
solver), so a stored diagram carries it in its restart record and resumes from its
file alone. Lengths in L_s, B in mu0 L_s^3, angles in radians.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import skfem

from solver.errors import SolverInputError

from .mesh import W_DEFAULT, strip_mesh
from .problem import StripProblem

_STR_OR_NONE = ("linear_solver",)
_FLOAT_OR_NONE = ("h_max", "h_min")

#: the smallest element (L_s) of the skinless strip (B = 0) unless given: no l_r
#: sets it there (the h_min rung of benchmarks/skinless_strip.py measures it)
SKINLESS_H_MIN = 1e-5


@dataclass(frozen=True)
class StripParams:
    """What defines a strip diagram (the caps of one run, such as ``max_steps``, do
    not: they are arguments of :func:`follow_strip`).

    Attributes
    ----------
    B : skin stiffness (mu0 L_s^3), in [0, 1e-2); B = 0 is the skinless strip (no
        skin term; its mesh needs ``h_min``, default ``SKINLESS_H_MIN``).
    W : slab thickness (L_s); the aspect ratio is 1/W.
    element, kappa : mixed pair and augmentation (:class:`solver.mixed.MixedProblem`).
    h_min_factor, alpha, h_max : mesh rule (:func:`strip_mesh`): h_min = B^(1/3) /
        h_min_factor, grading slope alpha, largest element h_max (None: the rule's
        default, max(W/3, h_min)).
    h_min : the smallest element (L_s) given directly, instead of from l_r (None:
        l_r/h_min_factor; for B = 0 ``SKINLESS_H_MIN``).
    theta_end : half angle of Rivlin's bent start (loading path step 1).
    ds, ds_max : first and largest arclength step of the continuation.
    overshoot : the run stops once Delta is below the loading fold by this fraction
        of the hysteresis width (after the unloading event).
    linear_solver : backend of :mod:`solver.linsolve` (None: the default).
    corners : how the continuation places active-set changes
        (:func:`solver.continuation.pseudo_arclength`; "locate": one contact node at
        a time).
    """

    B: float
    W: float = W_DEFAULT
    element: str = "p2p1-aug"
    kappa: float = 10.0
    h_min_factor: float = 10.0
    alpha: float = 0.3
    h_max: float | None = None
    h_min: float | None = None
    theta_end: float = 0.45 * math.pi
    ds: float = 0.05
    ds_max: float = 1.0
    overshoot: float = 0.5
    linear_solver: str | None = None
    corners: str = "locate"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.B) and 0 <= self.B < 1e-2):
            raise SolverInputError(
                f"B: expected a skin stiffness in [0, 1e-2) (0: no skin), got "
                f"{self.B!r}"
            )
        if self.h_min is not None and not (
            np.isfinite(self.h_min) and 0 < self.h_min < self.W
        ):
            raise SolverInputError(
                f"h_min: expected a smallest element in (0, W = {self.W:g}) L_s, got "
                f"{self.h_min!r}"
            )

    @classmethod
    def of(cls, params: StripParams | float, **changes: Any) -> StripParams:
        """``params`` with ``changes`` (a bare B: the defaults for the rest);
        an unknown key is a :class:`SolverInputError` naming it."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise SolverInputError(
                f"{unknown[0]}: not a strip scene parameter (expected one of "
                f"{', '.join(f.name for f in dataclasses.fields(cls))})"
            )
        if isinstance(params, StripParams):
            return dataclasses.replace(params, **changes)
        return cls(B=float(params), **changes)

    def mesh(self) -> skfem.MeshTri:
        """The diagram's mesh (:func:`strip_mesh`)."""
        h_min = self.h_min
        if h_min is None and self.B == 0:
            h_min = SKINLESS_H_MIN
        return strip_mesh(
            self.B,
            W=self.W,
            h_min_factor=self.h_min_factor,
            alpha=self.alpha,
            h_max=self.h_max,
            h_min=h_min,
        )

    def problem(self) -> StripProblem:
        """The FE problem of the diagram on its mesh."""
        return StripProblem(
            self.mesh(),
            self.B,
            element=self.element,
            kappa=self.kappa,
            linear_solver=self.linear_solver,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain scalars for HDF5 attributes (h_max, h_min None stored as NaN)."""
        out = dataclasses.asdict(self)
        for k in _FLOAT_OR_NONE:
            v = getattr(self, k)
            out[k] = math.nan if v is None else float(v)
        return out

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> StripParams:
        """The parameters stored by :meth:`to_dict`. Keys missing from an older
        record take their defaults (h_max NaN or absent: the mesh rule's default);
        keys that are not parameters (the record's ``scene``, ``n_unknowns``, arrays)
        are ignored."""
        if "B" not in record:
            raise SolverInputError("restart: the record has no key 'B'")
        kw: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in record or f.name == "B":
                continue
            v = record[f.name]
            if f.name in _FLOAT_OR_NONE:
                v = None if v is None or not math.isfinite(float(v)) else float(v)
            elif f.name in _STR_OR_NONE:
                v = None if v is None else str(v)
            elif f.name in ("element", "corners"):
                v = str(v)
            else:
                v = float(v)
            kw[f.name] = v
        return cls(B=float(record["B"]), **kw)
