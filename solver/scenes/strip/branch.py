"""A computed strip branch with what is needed to resume it: :class:`StripBranch`
and its restart record :class:`StripRestart` (states in the units of
:mod:`solver.scenes.strip`: lengths L_s, multipliers mu0 L_s)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from solver.branch import Branch
from solver.errors import SolverInputError

from .params import StripParams

#: the arrays of a restart record, one row per point of the branch
ARRAYS = ("w", "delta", "tangent_w", "tangent_delta", "active")

#: where to start a continuation: (w, Delta, active set, (t_w, t_Delta))
Start = tuple[np.ndarray, float, np.ndarray, tuple[np.ndarray, float]]

#: sub-points per element edge of a fine outline (``p2_outline``): every piece of
#: the stored outline (vertex to midpoint) in two
FINE_SUBDIVISIONS = 4


def p2_outline(outline: np.ndarray, n_sub: int = FINE_SUBDIVISIONS) -> np.ndarray:
    """The deformed boundary of a P2 displacement field at ``n_sub`` points per edge.

    A P2 outline (:meth:`solver.mixed.MixedProblem.outline`) alternates the element
    edges' vertices and midpoints, ``v_0, m_0, v_1, m_1, ...`` (closed). On an edge the
    deformed position is the P2 trace, the quadratic through ``v_j`` (t = 0), ``m_j``
    (t = 1/2) and ``v_{j+1}`` (t = 1)::

        x(t) = (1 - t)(1 - 2t) v_j + 4 t (1 - t) m_j + t (2t - 1) v_{j+1}

    sampled at t = k / n_sub, k = 0 .. n_sub - 1 (an even ``n_sub`` keeps every
    stored point). Returns the (n_edges n_sub, 2) closed polyline, same orientation
    and start.
    """
    o = np.asarray(outline, float)
    if o.ndim != 2 or o.shape[1] != 2 or o.shape[0] % 2 or o.shape[0] < 6:
        raise SolverInputError(
            f"p2_outline: expected an even number (>= 6) of (x, y) points alternating "
            f"vertices and edge midpoints, got shape {o.shape}"
        )
    if n_sub < 1:
        raise SolverInputError(f"p2_outline: n_sub must be >= 1, got {n_sub}")
    v, m = o[0::2], o[1::2]
    v1 = np.roll(v, -1, axis=0)
    t = (np.arange(n_sub) / n_sub)[None, :, None]
    x = (1 - t) * (1 - 2 * t) * v[:, None] + 4 * t * (1 - t) * m[:, None]
    x = x + t * (2 * t - 1) * v1[:, None]
    return x.reshape(-1, 2)


def half_section_outline(outline: np.ndarray, n_sub: int = FINE_SUBDIVISIONS):
    """:func:`p2_outline` of a strip's half-section, its x1 kept >= 0: the symmetry
    plane x1 = 0 is where the fold meets its mirror image (self-contact), imposed at
    the nodes; between two nodes in contact the quadratic edge may dip past the
    plane by O(h^2), where the two halves touch instead."""
    fine = p2_outline(outline, n_sub)
    fine[:, 0] = np.maximum(fine[:, 0], 0.0)
    return fine


def with_fine_outlines(branch: Branch, n_sub: int = FINE_SUBDIVISIONS) -> Branch:
    """``branch`` with every point's ``outline_fine`` (:func:`half_section_outline`)
    filled where it is missing (a P2 displacement's outline)."""
    branch.points = [
        p
        if p.outline_fine is not None
        else dataclasses.replace(p, outline_fine=half_section_outline(p.outline, n_sub))
        for p in branch.points
    ]
    return branch


@dataclass(frozen=True)
class StripRestart:
    """The continuation states of every point of a branch and the scene parameters,
    enough to resume it from any point (:func:`solver.scenes.strip.resume_strip`).

    Attributes
    ----------
    params : the diagram's :class:`StripParams`.
    w : (n_points, n_unknowns) states [z_free, pi].
    delta : (n_points,) plate gaps Delta (L_s).
    tangent_w, tangent_delta : unit tangents (t_w stored as float32).
    active : (n_points, m) active contact rows.
    """

    params: StripParams
    w: np.ndarray
    delta: np.ndarray
    tangent_w: np.ndarray
    tangent_delta: np.ndarray
    active: np.ndarray

    @classmethod
    def from_states(cls, params: StripParams, states: Sequence[tuple]) -> StripRestart:
        """From the (w, Delta, t_w, t_Delta, active) of every point."""
        return cls(
            params,
            w=np.array([s[0] for s in states]),
            delta=np.array([s[1] for s in states]),
            tangent_w=np.array([s[2] for s in states], dtype=np.float32),
            tangent_delta=np.array([s[3] for s in states]),
            active=np.array([s[4] for s in states]),
        )

    @property
    def n_points(self) -> int:
        return len(self.delta)

    @property
    def n_unknowns(self) -> int:
        return int(self.w.shape[1]) if self.w.ndim == 2 else 0

    def states(self) -> list[tuple]:
        """(w, Delta, t_w, t_Delta, active) of every point."""
        return list(zip(*(getattr(self, k) for k in ARRAYS), strict=True))

    def start(self, index: int, reverse: bool = False) -> Start:
        """The continuation start at point ``index`` along the stored tangent (or
        against it with ``reverse``)."""
        n = self.n_points
        if not -n <= index < n:
            raise SolverInputError(
                f"index: expected a point index in [0, {n}), got {index}"
            )
        sign = -1.0 if reverse else 1.0
        return (
            self.w[index],
            float(self.delta[index]),
            self.active[index],
            (
                sign * np.asarray(self.tangent_w[index], float),
                sign * float(self.tangent_delta[index]),
            ),
        )

    def joined(self, more: StripRestart, k: int) -> StripRestart:
        """The first ``k`` points of this record, then ``more`` without its first
        point (which is this record's point k - 1); ``more``'s parameters."""
        arrays = {
            key: np.concatenate(
                [np.asarray(getattr(self, key))[:k], np.asarray(getattr(more, key))[1:]]
            )
            for key in ARRAYS
        }
        return StripRestart(more.params, **arrays)

    def to_dict(self) -> dict[str, Any]:
        """A flat plain record: the arrays, ``scene`` = "strip", ``n_unknowns`` and
        the parameters' scalars (:meth:`StripParams.to_dict`), for HDF5."""
        out: dict[str, Any] = {k: getattr(self, k) for k in ARRAYS}
        out.update(scene="strip", **self.params.to_dict(), n_unknowns=self.n_unknowns)
        return out

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> StripRestart:
        """The record of :meth:`to_dict` (or of an older file: parameters it lacks
        take their defaults, :meth:`StripParams.from_dict`)."""
        missing = [k for k in ARRAYS if k not in record]
        if missing:
            raise SolverInputError(
                f"restart: the record has no {missing[0]!r} (expected the arrays "
                f"{', '.join(ARRAYS)} of a strip branch)"
            )
        scene = record.get("scene", "strip")
        if scene != "strip":
            raise SolverInputError(f"restart: scene {scene!r}, expected 'strip'")
        arrays = {k: np.asarray(record[k]) for k in ARRAYS}
        arrays["active"] = arrays["active"].astype(bool)
        return cls(StripParams.from_dict(record), **arrays)


@dataclass
class StripBranch(Branch):
    """A strip branch: its events (folds and corners, with the index of their point),
    the fixed-Delta samples of its top and middle branches (``samples``, from
    :func:`solver.scenes.strip.sample_branches`, None if not computed), run
    statistics and, to resume it, its :class:`StripRestart` (None if not kept)."""

    restart: StripRestart | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    samples: dict[str, Any] | None = None
    stats: dict[str, Any] = field(default_factory=dict)
