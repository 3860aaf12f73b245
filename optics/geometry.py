"""Closed polygons: validation, orientation, corner detection and smoothed normals.

A boundary is a closed polyline ``P_0 ... P_{m-1}`` (first point not repeated), segment
``j`` running from ``P_j`` to ``P_{j+1 mod m}``. Counter-clockwise orientation puts the
body on the left of every segment, so the outward unit normal of segment ``j`` with unit
tangent ``u_j`` is ``(u_y, -u_x)``.

Smoothed normals: at a smooth vertex the tangent is the second-order estimate of the
parabola through the vertex and its two neighbours, and the curvature is the Menger
curvature of the three points,

    t_i ∝ h_{i+1} u_i + h_i u_{i+1},    κ_i = 2 (P_i - P_{i-1}) × (P_{i+1} - P_i)
                                              / (h_i h_{i+1} |P_{i+1} - P_{i-1}|),

(both exact for a circle at any spacing; h_i = |P_i - P_{i-1}|). Along segment ``j``
the normal angle θ(s), s ∈ [0, 1], is the cubic Hermite interpolant of the end angles
and of the end slopes dθ/ds = κ h_j, so the normal AND the curvature are continuous
along a sampled curve: facets print neither stair steps nor jumps in the caustic. At a
corner (turning angle above ``corner_deg``) each side keeps its own facet normal with
the chord slope, so true corners stay sharp. Lengths in the caller's unit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optics.errors import OpticsInputError


def signed_area(points: np.ndarray) -> float:
    """Shoelace area ``½ Σ (x_i y_{i+1} - x_{i+1} y_i)``; > 0 if counter-clockwise."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def as_polygon(points: object, name: str = "polygon") -> np.ndarray:
    """Validate a closed polygon given as an (m, 2) array; return it as float64.

    A repeated closing point is dropped. Raises :class:`OpticsInputError` (naming
    ``name``) for a wrong shape, fewer than 3 points, non-finite values, repeated
    consecutive points or zero area.
    """
    try:
        p = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OpticsInputError(f"{name}: not a numeric (m, 2) array ({exc})") from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise OpticsInputError(
            f"{name}: expected an (m, 2) array of x, y points, got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)):
        bad = int(np.argwhere(~np.isfinite(p))[0, 0])
        raise OpticsInputError(f"{name}: point {bad} is not finite: {p[bad].tolist()}")
    if len(p) >= 2 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 3:
        raise OpticsInputError(
            f"{name}: a closed boundary needs at least 3 distinct points, got {len(p)}"
        )
    seg = np.roll(p, -1, axis=0) - p
    length = np.hypot(seg[:, 0], seg[:, 1])
    scale = float(np.max(np.abs(p - p.mean(axis=0))))
    if np.any(length <= 1e-12 * scale):
        j = int(np.argmin(length))
        raise OpticsInputError(
            f"{name}: points {j} and {(j + 1) % len(p)} coincide "
            f"({p[j].tolist()}); remove repeated points"
        )
    q = p - p[0]
    far = q[int(np.argmax(np.hypot(q[:, 0], q[:, 1])))]
    if np.max(np.abs(q[:, 0] * far[1] - q[:, 1] * far[0])) <= 1e-12 * scale**2:
        raise OpticsInputError(f"{name}: the polygon has zero area (collinear points)")
    return p


def _segments_cross(
    a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray
) -> np.ndarray:
    """Proper or touching intersection of segment pairs (a0 a1) and (b0 b1)."""

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (
            r[:, 0] - p[:, 0]
        )

    d1 = orient(b0, b1, a0)
    d2 = orient(b0, b1, a1)
    d3 = orient(a0, a1, b0)
    d4 = orient(a0, a1, b1)
    ea = a1 - a0
    la2 = np.sum(ea * ea, axis=1)
    lb2 = np.sum((b1 - b0) ** 2, axis=1)
    tol = 1e-12 * np.maximum(la2, lb2)
    collinear = (np.abs(d1) <= tol) & (np.abs(d2) <= tol)
    generic = ~collinear & (d1 * d2 <= 0) & (d3 * d4 <= 0)
    tb0 = np.sum((b0 - a0) * ea, axis=1)
    tb1 = np.sum((b1 - a0) * ea, axis=1)
    overlap = np.maximum(np.minimum(tb0, tb1), 0) <= np.minimum(
        np.maximum(tb0, tb1), la2
    )
    return generic | (collinear & overlap)


def find_crossings(
    a: np.ndarray, b: np.ndarray | None = None, chunk: int = 16
) -> np.ndarray:
    """Pairs of crossing segments: within closed polygon ``a`` (neighbours excluded),
    or between closed polygons ``a`` and ``b``. Returns an (k, 2) array of segment
    indices.

    Segments are grouped in runs of ``chunk`` consecutive segments; only runs whose
    bounding boxes overlap are tested segment by segment, so the cost stays near
    linear for the smooth outlines of this project.
    """
    same = b is None
    b = a if b is None else b
    ma, mb = len(a), len(b)

    def runs(p):
        q = np.vstack([p, p[:1]])
        starts = np.arange(0, len(p), chunk)
        boxes = []
        for s in starts:
            pts = q[s : min(s + chunk, len(p)) + 1]
            boxes.append([*pts.min(axis=0), *pts.max(axis=0)])
        return starts, np.array(boxes)

    sa, ba = runs(a)
    sb, bb = runs(b)
    ov = (
        (ba[:, None, 0] <= bb[None, :, 2])
        & (bb[None, :, 0] <= ba[:, None, 2])
        & (ba[:, None, 1] <= bb[None, :, 3])
        & (bb[None, :, 1] <= ba[:, None, 3])
    )
    ia, ib = np.nonzero(ov)
    if same:
        keep = ia <= ib
        ia, ib = ia[keep], ib[keep]
    if len(ia) == 0:
        return np.zeros((0, 2), dtype=int)
    # every segment pair of every overlapping run pair at once
    k = np.arange(chunk)
    JA = np.broadcast_to(
        sa[ia][:, None, None] + k[None, :, None], (len(ia), chunk, chunk)
    ).ravel()
    JB = np.broadcast_to(
        sb[ib][:, None, None] + k[None, None, :], (len(ia), chunk, chunk)
    ).ravel()
    keep = (JA < ma) & (JB < mb)
    if same:
        keep &= (JA < JB) & ((JB - JA) % ma != 1) & ((JA - JB) % ma != 1)
    JA, JB = JA[keep], JB[keep]
    if len(JA) == 0:
        return np.zeros((0, 2), dtype=int)
    hit = _segments_cross(a[JA], a[(JA + 1) % ma], b[JB], b[(JB + 1) % mb])
    if not np.any(hit):
        return np.zeros((0, 2), dtype=int)
    return np.unique(np.column_stack([JA[hit], JB[hit]]), axis=0)


def validate_simple(points: np.ndarray, name: str = "polygon") -> None:
    """Raise :class:`OpticsInputError` if the closed polygon crosses itself."""
    bad = find_crossings(points)
    if len(bad):
        i, j = bad[0]
        raise OpticsInputError(
            f"{name}: the boundary intersects itself: segment {i} "
            f"({points[i].tolist()} to {points[(i + 1) % len(points)].tolist()}) "
            f"crosses segment {j} ({points[j].tolist()} to "
            f"{points[(j + 1) % len(points)].tolist()}); {len(bad)} crossing pair(s) "
            "in all. Self-contact must be declared as a bonded fold (see "
            "optics.horseshoe.full_section), not drawn as crossing edges"
        )


def point_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of (k, 2) points against a closed polygon (boolean (k,))."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[:, 0][None, :], poly[:, 1][None, :]
    x1 = np.roll(poly[:, 0], -1)[None, :]
    y1 = np.roll(poly[:, 1], -1)[None, :]
    straddle = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(straddle & (x < xc), axis=1) % 2) == 1


def turning_angles(points: np.ndarray) -> np.ndarray:
    """Signed turning angle at every vertex of a closed polygon (radians; positive
    turns left, i.e. convex vertices of a counter-clockwise polygon)."""
    u_in = points - np.roll(points, 1, axis=0)
    u_out = np.roll(points, -1, axis=0) - points
    cross = u_in[:, 0] * u_out[:, 1] - u_in[:, 1] * u_out[:, 0]
    dot = np.sum(u_in * u_out, axis=1)
    return np.arctan2(cross, dot)


@dataclass(frozen=True)
class SmoothBoundary:
    """A closed counter-clockwise polygon with per-segment end normals.

    Attributes
    ----------
    points : (m, 2) vertices.
    normal_start, normal_end : (m, 2) outward unit normals at the two ends of each
        segment (equal to the facet normal at a corner).
    slope_start, slope_end : (m,) dθ/ds of the normal angle at the two ends in units
        of the segment parameter (κ h at a smooth vertex, the chord turn at a corner).
    piece : (m,) index of the smooth piece (run of segments between corners) each
        segment belongs to.
    corner : (m,) True where vertex ``i`` is a corner.
    """

    points: np.ndarray
    normal_start: np.ndarray
    normal_end: np.ndarray
    piece: np.ndarray
    corner: np.ndarray
    slope_start: np.ndarray
    slope_end: np.ndarray


def smooth_boundary(
    points: np.ndarray, corner_deg: float = 20.0, smooth: bool = True
) -> SmoothBoundary:
    """Per-segment end normals of a closed counter-clockwise polygon (see module
    docstring). ``smooth=False`` gives plain facet normals (every vertex a corner)."""
    p = np.asarray(points, dtype=float)
    m = len(p)
    seg = np.roll(p, -1, axis=0) - p
    h = np.hypot(seg[:, 0], seg[:, 1])
    u = seg / h[:, None]
    facet = np.column_stack([u[:, 1], -u[:, 0]])
    turn = turning_angles(p)
    corner = np.abs(turn) > np.deg2rad(corner_deg) if smooth else np.ones(m, bool)
    # vertex i joins segment i-1 (length h[i-1], tangent u[i-1]) and segment i
    t = h[:, None] * np.roll(u, 1, axis=0) + np.roll(h, 1)[:, None] * u
    t /= np.hypot(t[:, 0], t[:, 1])[:, None]
    vnormal = np.column_stack([t[:, 1], -t[:, 0]])
    n_start = np.where(corner[:, None], facet, vnormal)
    corner_end = np.roll(corner, -1)
    n_end = np.where(corner_end[:, None], facet, np.roll(vnormal, -1, axis=0))
    # pieces: a new piece starts at every corner vertex
    if np.any(corner):
        first = int(np.argmax(corner))
        order = (np.arange(m) + first) % m
        ids = np.cumsum(corner[order]) - 1
        piece = np.empty(m, dtype=np.int64)
        piece[order] = ids
    else:
        piece = np.zeros(m, dtype=np.int64)
    # Menger curvature at every vertex (signed, positive turning left)
    u_in = p - np.roll(p, 1, axis=0)
    u_out = np.roll(p, -1, axis=0) - p
    cr = u_in[:, 0] * u_out[:, 1] - u_in[:, 1] * u_out[:, 0]
    chord = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    kappa = 2 * cr / (np.roll(h, 1) * h * np.hypot(chord[:, 0], chord[:, 1]))
    th0 = np.arctan2(n_start[:, 1], n_start[:, 0])
    th1 = np.arctan2(n_end[:, 1], n_end[:, 0])
    dth = (th1 - th0 + np.pi) % (2 * np.pi) - np.pi
    g0 = np.where(corner, dth, kappa * h)
    g1 = np.where(corner_end, dth, np.roll(kappa, -1) * h)
    return SmoothBoundary(p, n_start, n_end, piece, corner, g0, g1)


def oriented_ccw(points: np.ndarray) -> np.ndarray:
    """The polygon, reversed if needed so that it runs counter-clockwise."""
    return points if signed_area(points) > 0 else points[::-1].copy()


def circle_polygon(
    radius: float, n_vertices: int, center: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Regular ``n_vertices``-gon inscribed in a circle, counter-clockwise, vertex 0 at
    angle ``π / n_vertices`` (so no vertex lies on the vertical axis)."""
    a = (np.arange(n_vertices) + 0.5) * 2 * np.pi / n_vertices
    return np.column_stack(
        [center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)]
    )
