"""The smooth-branch force model F(gap) between computed points: cubic Hermite.

A computed branch gives, at each point, the plate force ``F`` and its slope
``S = dF/dDelta`` from the exact tangent (``plate_force_slope``). On an interval
``[g0, g1]`` of length ``h`` with values ``F0, F1`` and end slopes ``S0, S1`` (per mm)
the cubic Hermite interpolant is, with ``t = (g - g0) / h``::

    F(g) = h00(t) F0 + h10(t) h S0 + h01(t) F1 + h11(t) h S1
    h00 = 2t^3 - 3t^2 + 1,  h10 = t^3 - 2t^2 + t,  h01 = -2t^3 + 3t^2,  h11 = t^3 - t^2

and its error is ``h^4 max|F''''| / 384``: fourth order in the spacing, against second
order (``h^2 max|F''| / 8``) for linear interpolation.

Where the slope jumps (a corner: the contact set changes; a fold: dDelta/ds = 0 and
dF/dDelta is infinite) the branch is split into smooth pieces, each its own
:class:`scipy.interpolate.CubicHermiteSpline`. The solver stores at a corner the slope
of the piece that follows it in continuation order, so an interval may know the slope
at one end only; it then takes the quadratic through both values with that slope
(``S_other = 2 (F1 - F0) / h - S_known``, third order). An interval with no usable
slope (files written before ``plate_force_slope`` existed hold NaN) is interpolated
linearly, and :attr:`ForceModel.note` says so.

Near a fold ``F - F_fold ~ c sqrt(Delta - Delta_fold)``: the slope diverges like
``(Delta - Delta_fold)^(-1/2)`` and no cubic in Delta follows it. A point closer to
the fold than to its neighbour on the far side lies in that square-root zone; its
slope is not used (the intervals there fall back to quadratic or linear).

Units: gaps in mm, forces in the model's unit (mu0 L_s for a simulated branch),
slopes in that unit per mm (``dF/dgap = (dF/dDelta) / L_s[mm]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from sulcus_lab.errors import PipelineInputError

HERMITE = "hermite"
LINEAR = "linear"
_GAP_TOL_MM = 1e-9


def finite_1d(name: str, value: object) -> np.ndarray:
    """``value`` as a 1-D float array; raises naming ``name`` unless it is
    one-dimensional and finite."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1:
        raise PipelineInputError(
            f"`{name}` must be one-dimensional: expected shape (n,), "
            f"actual {arr.shape}."
        )
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise PipelineInputError(
            f"`{name}` has a non-finite value at index {i}: {arr[i]!r}; expected "
            "finite numbers."
        )
    return arr


def validate_model_curve(
    model_gap_mm: object, model_f: object, source: str = "model curve"
) -> tuple[np.ndarray, np.ndarray]:
    """Check a model curve and return it sorted by gap.

    Raises :class:`PipelineInputError` for fewer than two points, mismatched lengths,
    non-finite values or repeated gaps (an interpolation would be ambiguous).
    """
    g = finite_1d(f"{source}: gap_mm", model_gap_mm)
    f = finite_1d(f"{source}: force", model_f)
    if g.shape != f.shape:
        raise PipelineInputError(
            f"{source}: gap_mm and force differ in length: {g.size} and {f.size}."
        )
    if g.size < 2:
        raise PipelineInputError(
            f"{source}: needs at least 2 points to interpolate, found {g.size}."
        )
    order = np.argsort(g, kind="stable")
    g, f = g[order], f[order]
    dup = np.flatnonzero(np.diff(g) <= 0)
    if dup.size:
        raise PipelineInputError(
            f"{source}: gap_mm = {g[dup[0]]!r} appears more than once; expected one "
            "force per gap (a single branch)."
        )
    return g, f


@dataclass(frozen=True)
class ForceModel:
    """A piecewise force curve ``F(gap)`` (see the module docstring).

    Attributes
    ----------
    gap_mm, f : the nodes, sorted by gap (mm, model unit).
    slope_left, slope_right : (n - 1,) dF/dgap at the left and right end of each
        interval as used (per mm; resolved: never NaN).
    interval_method : (n - 1,) "hermite" (both end slopes known), "quadratic" (one)
        or "linear" (none) per interval.
    method : "hermite" when every interval is Hermite, "linear" when none has a
        slope, "mixed" otherwise.
    note : one sentence on what was done (for logs and JSON).
    slope_given : (n - 1, 2) the end slopes as given (NaN where unknown), e.g. to
        pass on to :func:`sulcus_lab.compare.forcefit.fit_force`.
    """

    gap_mm: np.ndarray
    f: np.ndarray
    slope_left: np.ndarray
    slope_right: np.ndarray
    interval_method: np.ndarray
    method: str
    note: str
    slope_given: np.ndarray

    def dense(self, per_interval: int = 8) -> tuple[np.ndarray, np.ndarray]:
        """``(gap_mm, F)`` at the nodes and ``per_interval - 1`` points inside each
        interval (for figures)."""
        t = np.arange(per_interval) / per_interval
        h = np.diff(self.gap_mm)
        g = np.r_[
            (self.gap_mm[:-1, None] + t[None, :] * h[:, None]).ravel(), self.gap_mm[-1]
        ]
        return g, self(g)

    @property
    def pieces(self) -> list[tuple[int, int]]:
        """Node ranges ``(first, last)`` of the smooth pieces: a new piece starts at
        every node where the left and right slopes differ."""
        cuts = np.flatnonzero(self.slope_right[:-1] != self.slope_left[1:]) + 1
        bounds = np.r_[0, cuts, self.gap_mm.size - 1]
        return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]

    def splines(self) -> list[CubicHermiteSpline]:
        """One :class:`scipy.interpolate.CubicHermiteSpline` per smooth piece."""
        out = []
        for a, b in self.pieces:
            slopes = np.r_[self.slope_left[a:b], self.slope_right[b - 1]]
            out.append(
                CubicHermiteSpline(self.gap_mm[a : b + 1], self.f[a : b + 1], slopes)
            )
        return out

    def __call__(self, gap_mm: object) -> np.ndarray:
        """``F`` at ``gap_mm`` (mm); gaps outside the nodes' range are refused."""
        g = np.asarray(gap_mm, dtype=float)
        lo, hi = self.gap_mm[0], self.gap_mm[-1]
        bad = (g < lo - _GAP_TOL_MM) | (g > hi + _GAP_TOL_MM)
        if np.any(bad):
            out = g[bad]
            raise PipelineInputError(
                f"{out.size} measured gap(s) lie outside the model curve's range "
                f"[{lo:g}, {hi:g}] mm (first: {out.flat[0]:g} mm); the model is never "
                "extrapolated: supply a model curve that covers the measured gaps."
            )
        g = np.clip(g, lo, hi)
        pieces = self.pieces
        starts = np.array([self.gap_mm[a] for a, _ in pieces])
        which = np.clip(np.searchsorted(starts, g, side="right") - 1, 0, None)
        out = np.empty_like(g)
        for k, spline in enumerate(self.splines()):
            m = which == k
            out[m] = spline(g[m])
        return out


def _resolve(
    g: np.ndarray, f: np.ndarray, s0: np.ndarray, s1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End slopes of each interval with the unknown (NaN) ones filled: by the
    quadratic rule ``2 secant - known`` when one end is known, by the secant when
    neither is."""
    secant = np.diff(f) / np.diff(g)
    k0, k1 = np.isfinite(s0), np.isfinite(s1)
    left = np.where(k0, s0, np.where(k1, 2 * secant - s1, secant))
    right = np.where(k1, s1, np.where(k0, 2 * secant - s0, secant))
    kind = np.where(k0 & k1, HERMITE, np.where(k0 | k1, "quadratic", LINEAR))
    return left, right, kind


def force_model(
    gap_mm: object,
    f: object,
    slope_per_mm: object | None = None,
    source: str = "model curve",
) -> ForceModel:
    """A :class:`ForceModel` from nodes and slopes.

    Parameters
    ----------
    gap_mm, f : nodes (mm, any force unit), in any order; gaps must be distinct.
    slope_per_mm : dF/dgap, either one per node (``(n,)``, one smooth piece, NaN
        where unknown) or one pair per interval of the gap-sorted nodes
        (``(n - 1, 2)``: slope at the left and at the right end, NaN where unknown),
        which lets a corner carry a different slope on each side. ``None``: linear.
    """
    g_raw = np.asarray(gap_mm, dtype=float)
    g, ff = validate_model_curve(g_raw, f, source=source)
    n = g.size
    if slope_per_mm is None:
        s = np.full((n - 1, 2), np.nan)
    else:
        s = np.asarray(slope_per_mm, dtype=float)
        if s.shape == (n,):
            s = s[np.argsort(g_raw, kind="stable")]
            s = np.column_stack([s[:-1], s[1:]])
        elif s.shape != (n - 1, 2):
            raise PipelineInputError(
                f"{source}: slopes must have shape ({n},) or ({n - 1}, 2), got "
                f"{s.shape}."
            )
        s = np.where(np.isfinite(s), s, np.nan)
    left, right, kind = _resolve(g, ff, s[:, 0], s[:, 1])
    n_lin = int(np.sum(kind == LINEAR))
    n_her = int(np.sum(kind == HERMITE))
    if n_lin == kind.size:
        method = LINEAR
        note = (
            f"{source}: no dF/dgap at the nodes (plate_force_slope NaN, e.g. a file "
            "written before it was stored): linear interpolation between the "
            f"{n} points."
        )
    else:
        method = HERMITE if n_her == kind.size else "mixed"
        note = (
            f"{source}: cubic Hermite on {n_her} of {kind.size} intervals, quadratic "
            f"(one end slope, next to a corner or fold) on "
            f"{int(np.sum(kind == 'quadratic'))}, linear on {n_lin}."
        )
    return ForceModel(g, ff, left, right, kind, method, note, s)


def branch_force_model(
    delta: object,
    f: object,
    slope: object,
    label: object,
    point_id: object,
    length_mm: float,
    source: str = "branch",
    fold_delta: float | None = None,
) -> ForceModel:
    """The Hermite force model of one stable branch piece given per computed point.

    ``delta`` (L_s), ``f`` (mu0 L_s), ``slope`` (dF/dDelta, mu0), ``label``
    ("regular", "corner", "fold") and ``point_id`` (continuation order) per point;
    ``gap = delta * length_mm``, ``dF/dgap = slope / length_mm``. A regular point's
    slope serves both its intervals; a corner's only the interval that follows it in
    continuation order (the solver stores the outgoing piece's slope there); a fold's
    none (dF/dDelta is infinite there), nor a point in a fold's square-root zone
    (closer to the fold than to its neighbour away from it). The folds are the
    points labelled "fold" and ``fold_delta`` (e.g. the loading fold at the end of
    the stable smooth branch).
    """
    d = np.asarray(delta, dtype=float)
    order = np.argsort(d, kind="stable")
    d = d[order]
    ff = np.asarray(f, dtype=float)[order]
    s = np.asarray(slope, dtype=float)[order] / length_mm
    lab = np.asarray(label).astype(str)[order]
    pid = np.asarray(point_id, dtype=int)[order]
    s = np.where(_in_fold_zone(d, lab, fold_delta), np.nan, s)
    ends = np.full((max(d.size - 1, 0), 2), np.nan)
    for k in range(d.size - 1):
        first = 0 if pid[k] < pid[k + 1] else 1  # which end comes first in continuation
        adjacent = abs(int(pid[k + 1]) - int(pid[k])) == 1
        for side in (0, 1):
            j = k + side
            ok = lab[j] == "regular" or (
                lab[j] == "corner" and side == first and adjacent
            )
            if ok:
                ends[k, side] = s[j]
    return force_model(d * length_mm, ff, ends, source=source)


def _in_fold_zone(
    d: np.ndarray, label: np.ndarray, fold_delta: float | None
) -> np.ndarray:
    """Per point (sorted by ``d``): closer to a fold than to its neighbour on the
    side away from that fold (the square-root zone of the module docstring)."""
    folds = list(d[label == "fold"]) + ([] if fold_delta is None else [fold_delta])
    out = np.zeros(d.size, dtype=bool)
    for df in folds:
        for j in range(d.size):
            dist = abs(d[j] - df)
            if dist == 0.0 or label[j] != "regular":
                continue
            far = j + 1 if d[j] > df else j - 1
            if 0 <= far < d.size and dist < abs(d[far] - d[j]):
                out[j] = True
    return out
