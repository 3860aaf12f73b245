"""The full horseshoe cross-section from the solver's half-section, and the labels of
its surfaces (inner, sulcus, leg ends, outer) that define the path families.

The solver's half-section is a closed polyline in x ≥ 0 whose vertices on the symmetry
axis x = 0 form one contiguous run: from the mouth of the sulcus (the highest axis point
of the upper surface) down through the fold tip (the upper-surface corner X = (0, W),
the outline's first point) to the bottom of the outer surface. Mirroring the rest of the
outline about x = 0 and joining the halves on that run gives the full section: the
self-contact fold (mouth to tip) becomes bonded PDMS (no interface), or, on request, a
thin air slit from the tip to the mouth. Without a fold, mouth and tip coincide.

Labels: from the axis point of the inner surface, each side runs up to the first corner
(inner surface), then to the next corner (leg end), and the rest is outer surface. The
sulcus is the part of the inner surface next to the axis that bulges convexly into the
air (it curls into the fold), ending where the surface turns concave like the cylinder
(the maximum of the cumulative turning, robust to noisy outlines) — see
:func:`label_section`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optics.errors import OpticsInputError
from optics.geometry import as_polygon, oriented_ccw, turning_angles, validate_simple
from optics.scene import LABEL_INNER, LABEL_LEG_END, LABEL_OUTER, LABEL_SULCUS


@dataclass(frozen=True)
class Section:
    """A full cross-section ready for a scene.

    ``polygon`` (m, 2) counter-clockwise; ``labels`` (m,) label bits per segment (or
    None); ``slit`` (k, 2) open polyline of an air slit (or None);
    ``sulcus_halfwidth`` the half-width of the labelled sulcus (0 if none); ``fold``
    the fold length on the axis (0 if none).
    """

    polygon: np.ndarray
    labels: np.ndarray | None
    slit: np.ndarray | None
    sulcus_halfwidth: float
    fold: float


def close_tip_cavity(outline: np.ndarray) -> tuple[np.ndarray, float]:
    """Close the cavity between a self-contact fold and its tip (optically bonded).

    The solver's half outline starts at the fold tip X = (0, W) and ends on the upper
    surface coming back to it. On the self-contacting branch the surface touches the
    axis x1 = 0 along the contact set, and between the contact set and the tip the
    fold may stay open by a cavity of size ~ l_r (the paper's "cavity of fixed size
    l_r"). Its width is far below the laser wavelength (sub-micrometre at the
    experiment's scale), where frustrated total internal reflection makes it
    transparent; a bonded fold (:func:`full_section`) needs it closed, so the cavity's
    wall is put on the axis. Call it on a solver half outline before
    :func:`full_section` when the fold is to be bonded. Returns the outline and
    the widest gap closed (same units).
    """
    o = np.array(outline, dtype=float)
    size = float(np.max(np.ptp(o, axis=0)))
    on = np.abs(o[:, 0]) <= 1e-7 * size
    k = 0  # end of the axis run that starts at the tip (the symmetry edge)
    while k + 1 < len(o) and on[k + 1]:
        k += 1
    later = np.flatnonzero(on[k + 1 :]) + k + 1
    if len(later) == 0:
        return o, 0.0
    first = int(later[0])
    gap = float(np.max(np.abs(o[first:, 0])))
    o[first:, 0] = 0.0
    return o, gap


def full_section(
    half: object,
    fold: str = "bonded",
    axis_tol: float = 1e-7,
    corner_deg: float = 60.0,
    name: str = "half-section",
    validate: bool = True,
) -> Section:
    """Mirror a half-section about x = 0 (see module docstring).

    Parameters
    ----------
    half : (m, 2) closed half outline in x >= 0, first point the upper-surface point on
        the axis (fold tip), either orientation.
    fold : "bonded" (no interface in the closed fold, default) or "slit" (air slit).
    axis_tol : vertices with |x| <= axis_tol * size count as on the axis (snapped).
    corner_deg : turning angle of the leg-end corners (for the labels only; the
        optics keeps its own, smaller, corner threshold).
    validate : check that the mirrored section does not cross itself (skip only when
        the caller validates it anyway, as :func:`optics.scene.compile_scene` does).
    """
    if fold not in ("bonded", "slit"):
        raise OpticsInputError(f"fold must be 'bonded' or 'slit', got {fold!r}")
    h = as_polygon(half, name)
    size = float(np.max(np.ptp(h, axis=0)))
    tol = axis_tol * size
    if np.any(h[:, 0] < -tol):
        i = int(np.argmin(h[:, 0]))
        raise OpticsInputError(
            f"{name}: the half-section must lie in x >= 0, point {i} has x = {h[i, 0]}"
        )
    on = np.abs(h[:, 0]) <= tol
    if not on[0]:
        raise OpticsInputError(
            f"{name}: the first point {h[0].tolist()} must lie on the symmetry axis "
            "x = 0 (the upper-surface point of the solver's outline)"
        )
    h = h.copy()
    h[on, 0] = 0.0
    m = len(h)
    # orient counter-clockwise, keeping track of the tip (input point 0)
    if np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1]) < 0:
        h = np.roll(h[::-1], 1, axis=0)
        on = np.roll(on[::-1], 1)
    # the axis run containing the tip, found cyclically from index 0
    if on.all():
        raise OpticsInputError(f"{name}: every point lies on the axis x = 0")
    lo = 0
    while on[(lo - 1) % m]:
        lo -= 1
    hi = 0
    while on[(hi + 1) % m]:
        hi += 1
    run = [(k % m) for k in range(lo, hi + 1)]
    others = np.flatnonzero(on)
    if len(others) != len(run):
        raise OpticsInputError(
            f"{name}: the outline meets the axis x = 0 in more than one run of points "
            f"({len(others)} axis points, {len(run)} of them next to the tip); the "
            "half-section must touch the axis only along its fold and symmetry edge"
        )
    # counter-clockwise in x >= 0 the axis run goes downward: mouth first, bottom last
    mouth, bottom = h[run[0]], h[run[-1]]
    if len(run) < 2 or mouth[1] <= bottom[1]:
        raise OpticsInputError(
            f"{name}: expected the axis run to go down from the upper surface to the "
            f"outer surface, found it from y = {mouth[1]} to y = {bottom[1]}"
        )
    # free arc from bottom (run end) around to mouth (run start)
    arc = np.array([h[(run[-1] + k) % m] for k in range(m - len(run) + 2)])
    mirrored = arc[-2:0:-1] * np.array([-1.0, 1.0])
    poly = np.vstack([arc, mirrored])
    if validate:
        validate_simple(poly, f"{name} (mirrored full section)")
    tip = h[0]
    fold_len = float(mouth[1] - tip[1])
    slit = None
    if fold == "slit" and fold_len > 0:
        slit = np.array([h[k % m] for k in range(lo, 1)])
    labels, sw = label_section(poly, axis_x=0.0, corner_deg=corner_deg)
    return Section(poly, labels, slit, sw, max(fold_len, 0.0))


def _axis_crossings(poly: np.ndarray, x0: float) -> list[tuple[float, int, float]]:
    """(y, segment, s) where the closed polygon meets the vertical line x = x0."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    out = []
    for j in range(len(a)):
        xa, xb = a[j, 0] - x0, b[j, 0] - x0
        if xa == 0 and xb == 0:
            continue
        if (xa <= 0 < xb) or (xb <= 0 < xa) or (xa < 0 <= xb) or (xb < 0 <= xa):
            s = xa / (xa - xb)
            if 0 <= s < 1:
                out.append((float(a[j, 1] + s * (b[j, 1] - a[j, 1])), j, float(s)))
    return out


def lowest_point_on_axis(poly: np.ndarray, x0: float) -> float | None:
    """Lowest y where the polygon boundary meets x = x0 (None if it does not)."""
    c = _axis_crossings(np.asarray(poly, float), x0)
    return min(y for y, _, _ in c) if c else None


def label_section(
    polygon: np.ndarray,
    axis_x: float = 0.0,
    corner_deg: float = 60.0,
    min_turn_deg: float = 5.0,
) -> tuple[np.ndarray | None, float]:
    """Label bits per segment of a horseshoe-like full section (see module docstring).

    Returns (labels, sulcus half-width); labels is None if the shape is not a horseshoe
    (the axis must cross the boundary exactly twice, with two corners on each side of
    the inner crossing).
    """
    p = oriented_ccw(np.asarray(polygon, dtype=float))
    m = len(p)
    cross = _axis_crossings(p, axis_x)
    if len(cross) != 2:
        return None, 0.0
    top = max(cross)
    j0, s0 = top[1], top[2]
    # start vertex of the inner surface on the axis (or the segment straddling it)
    turn = turning_angles(p)
    corner = np.abs(turn) > np.deg2rad(corner_deg)
    labels = np.full(m, LABEL_OUTER, dtype=np.int64)
    halfwidths = []
    # walk forward (segments j0, j0+1, ...) and backward (j0-1, j0-2, ...)
    for direction in (+1, -1):
        if direction > 0:
            j = j0
            v = (j0 + 1) % m
        else:
            j = (j0 - 1) % m if s0 == 0 else j0
            v = j % m
        # inner surface: segments until a corner vertex is reached
        inner, ends = [], []
        guard = 0
        while guard < m:
            guard += 1
            inner.append(j)
            if corner[v]:
                break
            j = (j + direction) % m
            v = (v + direction) % m
        else:
            return None, 0.0
        j = (j + direction) % m
        v = (v + direction) % m
        while guard < 2 * m:
            guard += 1
            ends.append(j)
            if corner[v]:
                break
            j = (j + direction) % m
            v = (v + direction) % m
        labels[np.array(inner)] = LABEL_INNER
        labels[np.array(ends)] = LABEL_LEG_END
        # sulcus: walking outward from the axis, the cumulative turning (the tangent
        # angle relative to the axis point; position noise does not accumulate in
        # it) rises over the convex shoulder and falls along the concave cylinder:
        # the shoulder ends at its maximum, if that exceeds min_turn_deg
        verts = [(k + 1) % m if direction > 0 else k for k in inner]
        # (neither the axis vertex nor the leg-end corner that closes the walk)
        on_axis = np.isclose(p[np.array(verts[:-1], dtype=np.int64), 0], axis_x)
        verts = [vv for vv, on in zip(verts[:-1], on_axis, strict=True) if not on]
        last_convex = None
        if verts:
            cum = np.cumsum(turn[np.array(verts)])
            k_max = int(np.argmax(cum))
            if cum[k_max] > np.deg2rad(min_turn_deg):
                last_convex = verts[k_max]
        if last_convex is not None:
            xs = abs(p[last_convex, 0] - axis_x)
            halfwidths.append(xs)
            for k in inner:
                mid = 0.5 * (p[k, 0] + p[(k + 1) % m, 0])
                if abs(mid - axis_x) <= xs:
                    labels[k] = LABEL_INNER | LABEL_SULCUS
    return labels, float(max(halfwidths)) if halfwidths else 0.0


def plate_polygons(
    delta: float,
    y_min: float,
    y_max: float,
    thickness: float = 5.0,
    clearance: float = 1e-6,
) -> list[np.ndarray]:
    """The two rigid plates as opaque rectangles facing each other at x = ±delta/2
    (inner faces ``clearance`` outside, so a slab in contact does not overlap them),
    spanning ``y_min`` to ``y_max``; units of ``delta``."""
    if not (np.isfinite(delta) and delta > 0):
        raise OpticsInputError(f"plate separation delta must be > 0, got {delta!r}")
    if not y_max > y_min:
        raise OpticsInputError(f"plates need y_max > y_min, got {y_min}, {y_max}")
    x0 = 0.5 * float(delta) + float(clearance)
    right = np.array(
        [[x0, y_min], [x0 + thickness, y_min], [x0 + thickness, y_max], [x0, y_max]]
    )
    return [right, right[::-1] * np.array([-1.0, 1.0])]
