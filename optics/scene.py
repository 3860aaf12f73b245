"""Scenes: refracting bodies (polygons with smoothed normals, or exact circles), thin
air slits inside a body, opaque bodies, an ambient index and a screen line y = y_screen.

A scene is compiled once into flat arrays (structure of arrays) that the tracer reads:
every polygon edge is one segment ``A_j + s E_j, s ∈ [0, 1]`` with its end normals, the
body it bounds, its kind (refracting boundary, slit, opaque), its smooth-piece code (for
path keys) and label bits (for path families). Lengths are in the caller's unit (mm in
the pipeline); indices are dimensionless and must be positive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from optics.errors import OpticsInputError
from optics.geometry import (
    as_polygon,
    find_crossings,
    oriented_ccw,
    point_in_polygon,
    smooth_boundary,
    validate_simple,
)
from optics.linespace import LineTable, build_line_table, cell_scale_for

# segment kinds
REFRACT = 0
SLIT = 1
OPAQUE = 2

# label bits accumulated along a ray's path (families are derived from them)
LABEL_BODY = 1
LABEL_INNER = 2
LABEL_SULCUS = 4
LABEL_LEG_END = 8
LABEL_OUTER = 16
LABEL_SLIT = 32
LABEL_OPAQUE = 64

LABEL_NAMES = {
    "body": LABEL_BODY,
    "inner": LABEL_INNER,
    "sulcus": LABEL_SULCUS,
    "leg_end": LABEL_LEG_END,
    "outer": LABEL_OUTER,
    "slit": LABEL_SLIT,
    "opaque": LABEL_OPAQUE,
}


@dataclass(frozen=True)
class PolygonBody:
    """A refracting body bounded by a closed polygon.

    ``labels`` (optional, one int per segment) are extra label bits, e.g. which segments
    form the inner surface of a horseshoe; ``corner_deg`` separates true corners from
    sampled curvature; ``smooth=False`` keeps plain facet normals.
    """

    points: np.ndarray
    n: float
    name: str = "body"
    labels: np.ndarray | None = None
    corner_deg: float = 20.0
    smooth: bool = True


@dataclass(frozen=True)
class CircleBody:
    """A refracting disc (exact circle, exact normals): the analytic test case."""

    center: tuple[float, float]
    radius: float
    n: float
    name: str = "circle"
    labels: int = 0


@dataclass(frozen=True)
class Slit:
    """A thin air slit inside body ``body`` along an open polyline (k, 2): light is
    totally reflected past the critical angle of the body index against the ambient
    index and otherwise passes straight through (weight (1-R)/(1+R) with Fresnel)."""

    points: np.ndarray
    body: int = 0
    name: str = "slit"


@dataclass(frozen=True)
class OpaqueBody:
    """An opaque closed polygon (e.g. a plate): rays that reach it are absorbed."""

    points: np.ndarray
    name: str = "opaque"


@dataclass
class Scene:
    """Bodies, slits, opaque parts, the ambient index and the screen.

    ``screen_y`` is the height of the screen line (rays travelling down reach it);
    ``screen_x`` optionally bounds it. Validated and compiled by :func:`compile_scene`.
    """

    bodies: list[PolygonBody | CircleBody] = field(default_factory=list)
    slits: list[Slit] = field(default_factory=list)
    opaque: list[OpaqueBody] = field(default_factory=list)
    n_ambient: float = 1.0
    screen_y: float | None = None
    screen_x: tuple[float, float] | None = None


@dataclass(frozen=True)
class CompiledScene:
    """Flat arrays of a validated scene (see module docstring)."""

    A: np.ndarray  # (M, 2) segment starts
    E: np.ndarray  # (M, 2) segment vectors
    N0: np.ndarray  # (M, 2) outward normal at s = 0
    N1: np.ndarray  # (M, 2) outward normal at s = 1
    TH0: np.ndarray  # (M,) normal angle at s = 0
    DTH: np.ndarray  # (M,) normal angle change along the segment (unwrapped)
    G0: np.ndarray  # (M,) dθ/ds at s = 0 (segment parameter units)
    G1: np.ndarray  # (M,) dθ/ds at s = 1
    F: np.ndarray  # (M, 2) facet normal (outward)
    kind: np.ndarray  # (M,)
    body: np.ndarray  # (M,) body index (-1 for opaque)
    piece: np.ndarray  # (M,) scene-wide smooth-piece code
    label: np.ndarray  # (M,) label bits
    chunk_table: np.ndarray  # (K, C) segment indices per chunk (M = dummy)
    chunk_box: np.ndarray  # (K, 4) xmin, ymin, xmax, ymax
    circ_center: np.ndarray  # (Q, 2)
    circ_radius: np.ndarray  # (Q,)
    circ_body: np.ndarray  # (Q,)
    circ_piece: np.ndarray  # (Q,)
    circ_label: np.ndarray  # (Q,)
    n_body: np.ndarray  # (B,) index of each body
    n_ambient: float
    screen_y: float | None
    screen_x: tuple[float, float] | None
    body_polygons: tuple  # polygon (or None for circles) of each body
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of all parts
    scale: float
    chunk_cols: tuple = ()  # (Ax, Ay, Ex, Ey) per chunk slot, (K, C) each, dummy 0

    @property
    def n_segments(self) -> int:
        return len(self.kind)

    @cached_property
    def _line_tables(self) -> dict:
        return {}

    def line_table_for(self, n_rays: int) -> LineTable:
        """The segments' line-space table (:mod:`optics.linespace`) sized for a trace
        of ``n_rays`` rays (:func:`optics.linespace.cell_scale_for`), built on first
        use and kept; a finer table already built serves too."""
        want = cell_scale_for(self.A, self.E, n_rays)
        tables = self._line_tables
        have = [s for s in tables if s <= want]
        if have:
            return tables[min(have)]
        tables[want] = build_line_table(self.A, self.E, want)
        return tables[want]

    @property
    def line_table(self) -> LineTable:
        """The finest line-space table (cell scale 1)."""
        return self.line_table_for(1 << 62)


def _check_index(value: float, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise OpticsInputError(
            f"{what}: refractive index {value!r} is not a number"
        ) from exc
    if not np.isfinite(v) or v <= 0:
        raise OpticsInputError(
            f"{what}: refractive index must be a positive finite number, got {value!r}"
        )
    return v


def _facet_normals(e: np.ndarray) -> np.ndarray:
    """Unit normals (e_y, -e_x) / |e| of segment vectors ``e`` (outward for a
    counter-clockwise polygon)."""
    h = np.hypot(e[:, 0], e[:, 1])
    return np.column_stack([e[:, 1] / h, -e[:, 0] / h])


@dataclass
class _Segments:
    """Segments gathered part by part before stacking (the columns of
    :class:`CompiledScene`), with the next free smooth-piece code, the circles, the
    polygon of each body (None for a circle or an opaque part), each body's index
    and every part's points (for the bounds)."""

    columns: dict[str, list] = field(
        default_factory=lambda: {k: [] for k in SEGMENT_COLUMNS}
    )
    next_piece: int = 0
    circ: dict[str, list] = field(
        default_factory=lambda: {"c": [], "r": [], "b": [], "p": [], "l": []}
    )
    polys: list = field(default_factory=list)
    n_body: list = field(default_factory=list)
    all_pts: list = field(default_factory=list)

    def add(self, **cols: np.ndarray) -> None:
        """Append one part's segments (every column of :data:`SEGMENT_COLUMNS`)."""
        for k in SEGMENT_COLUMNS:
            self.columns[k].append(cols[k])

    def add_straight(self, A, e, f, kind: int, body: int, label: int) -> None:
        """Append straight segments (facet normal ``f`` at both ends, no curvature)
        of one smooth piece."""
        m = len(e)
        zero = np.zeros(len(f))
        piece = np.full(m, self.next_piece)
        self.add(A=A, E=e, N0=f, N1=f, G0=zero, G1=zero.copy(), F=f,
                 kind=np.full(m, kind), body=np.full(m, body), piece=piece,
                 label=np.full(m, label))  # fmt: skip
        self.next_piece += 1


SEGMENT_COLUMNS = ("A", "E", "N0", "N1", "G0", "G1", "F", "kind", "body", "piece",
                   "label")  # fmt: skip


def _add_circle(seg: _Segments, ib: int, b: CircleBody, what: str) -> None:
    """An exact circle body: no segments, one smooth piece."""
    r = float(b.radius)
    c = np.asarray(b.center, dtype=float)
    if not (np.isfinite(r) and r > 0) or c.shape != (2,):
        raise OpticsInputError(
            f"{what}: radius must be positive and center an (x, y) pair, got "
            f"radius={b.radius!r}, center={b.center!r}"
        )
    seg.circ["c"].append(c)
    seg.circ["r"].append(r)
    seg.circ["b"].append(ib)
    seg.circ["p"].append(seg.next_piece)
    seg.circ["l"].append(int(b.labels) | LABEL_BODY)
    seg.next_piece += 1
    seg.polys.append(None)
    seg.all_pts.append(np.array([c - r, c + r]))


def _add_polygon(
    seg: _Segments, ib: int, b: PolygonBody, what: str, validate: bool
) -> None:
    """A refracting polygon, made counter-clockwise (its per-segment labels
    re-ordered to match), with the smoothed end normals and slopes of
    :func:`optics.geometry.smooth_boundary`."""
    p = as_polygon(b.points, what)
    flip = not np.array_equal(oriented_ccw(p), p)
    p = oriented_ccw(p)
    if validate:
        validate_simple(p, what)
    sb = smooth_boundary(p, b.corner_deg, b.smooth)
    m = len(p)
    seg_e = np.roll(p, -1, axis=0) - p
    lab = np.zeros(m, dtype=np.int64)
    if b.labels is not None:
        lab = np.asarray(b.labels, dtype=np.int64)
        if lab.shape != (m,):
            raise OpticsInputError(
                f"{what}: labels must have one entry per segment ({m}), got "
                f"shape {lab.shape}"
            )
        if flip:  # segment j of the reversed polygon is old segment m-2-j
            lab = np.roll(lab[::-1], -1)
    seg.add(A=p, E=seg_e, N0=sb.normal_start, N1=sb.normal_end, G0=sb.slope_start,
            G1=sb.slope_end, F=_facet_normals(seg_e), kind=np.full(m, REFRACT),
            body=np.full(m, ib), piece=sb.piece + seg.next_piece,
            label=lab | LABEL_BODY)  # fmt: skip
    seg.next_piece += int(sb.piece.max()) + 1
    seg.polys.append(p)
    seg.all_pts.append(p)


def _add_slit(seg: _Segments, k: int, s: Slit, n_bodies: int) -> None:
    """A slit: an open polyline inside a polygon body, one smooth piece."""
    what = f"slit {k} ({s.name})"
    q = np.asarray(s.points, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) < 2 or not np.all(np.isfinite(q)):
        raise OpticsInputError(f"{what}: expected a finite (k >= 2, 2) polyline")
    if not (0 <= s.body < n_bodies) or seg.polys[s.body] is None:
        raise OpticsInputError(
            f"{what}: body index {s.body} is not a polygon body of the scene"
        )
    e = np.diff(q, axis=0)
    h = np.hypot(e[:, 0], e[:, 1])
    if np.any(h == 0):
        raise OpticsInputError(f"{what}: repeated points")
    seg.add_straight(q[:-1], e, _facet_normals(e), SLIT, s.body,
                     LABEL_SLIT | LABEL_SULCUS)  # fmt: skip
    seg.all_pts.append(q)


def _add_opaque(seg: _Segments, k: int, o: OpaqueBody) -> None:
    """An opaque polygon (counter-clockwise), one smooth piece, body -1."""
    p = oriented_ccw(as_polygon(o.points, f"opaque {k} ({o.name})"))
    e = np.roll(p, -1, axis=0) - p
    seg.add_straight(p, e, _facet_normals(e), OPAQUE, -1, LABEL_OPAQUE)
    seg.polys.append(None)
    seg.all_pts.append(p)


def _stack(lst: list, shape_tail=(2,), dtype=float) -> np.ndarray:
    """Concatenate the parts' arrays of one column (empty: shape (0, *tail))."""
    if not lst:
        return np.zeros((0, *shape_tail), dtype=dtype)
    return np.concatenate(lst).astype(dtype)


def _stacked_columns(seg: _Segments) -> dict[str, np.ndarray]:
    """The segment columns as arrays, with the end-normal angles θ0 = atan2(N0)
    and Δθ = atan2(N1) - θ0 wrapped into [-π, π)."""
    c = seg.columns
    out = {k: _stack(c[k]) for k in ("A", "E", "N0", "N1", "F")}
    out |= {k: _stack(c[k], (), float) for k in ("G0", "G1")}
    out |= {k: _stack(c[k], (), np.int64) for k in ("kind", "body", "piece", "label")}
    N0, N1 = out["N0"], out["N1"]
    out["TH0"] = np.arctan2(N0[:, 1], N0[:, 0])
    out["DTH"] = (np.arctan2(N1[:, 1], N1[:, 0]) - out["TH0"] + np.pi) % (
        2 * np.pi
    ) - np.pi
    return out


def _check_screen(scene: Scene, ymin: float) -> None:
    """The screen, if any, lies strictly below every part (rays travel toward -y)."""
    if scene.screen_y is not None:
        ys = float(scene.screen_y)
        if not np.isfinite(ys) or ys >= ymin:
            raise OpticsInputError(
                f"scene.screen_y = {scene.screen_y!r} must lie below every part of the "
                f"scene (lowest point y = {ymin:.6g}); rays travel toward -y"
            )


def _chunks(
    A: np.ndarray, E: np.ndarray, chunk: int | None
) -> tuple[np.ndarray, np.ndarray, int]:
    """(table, boxes, chunk): consecutive segments in chunks of ``chunk`` (default
    ``2^round(log2(sqrt(M) / 2))`` within [8, 64]; the table padded with the dummy
    index M) and each chunk's bounding box (xmin, ymin, xmax, ymax)."""
    M = len(A)
    if chunk is None:
        chunk = int(np.clip(2 ** round(np.log2(max(np.sqrt(M), 1.0) / 2)), 8, 64))
    chunk = int(chunk)
    if chunk < 1:
        raise OpticsInputError(f"chunk must be >= 1, got {chunk}")
    K = max(1, -(-M // chunk))
    table = np.full((K, chunk), M, dtype=np.int64)
    idx = np.arange(M)
    table.ravel()[:M] = idx
    A_pad = np.vstack([A, np.zeros((1, 2))])
    B_pad = np.vstack([A + E, np.zeros((1, 2))])
    if not M:
        return np.zeros((0, chunk), dtype=np.int64), np.zeros((0, 4)), chunk
    ends = np.concatenate([A_pad[table], B_pad[table]], axis=1)  # (K, 2C, 2)
    valid = np.concatenate([table < M, table < M], axis=1)
    big = np.where(valid[..., None], ends, np.nan)
    box = np.column_stack(
        [
            np.nanmin(big[..., 0], axis=1),
            np.nanmin(big[..., 1], axis=1),
            np.nanmax(big[..., 0], axis=1),
            np.nanmax(big[..., 1], axis=1),
        ]
    )
    return table, box, chunk


def compile_scene(
    scene: Scene, chunk: int | None = None, validate: bool = True
) -> CompiledScene:
    """Validate a scene and flatten it for the tracer.

    ``chunk`` segments share one bounding box in the intersection search; by default
    ``2^round(log2(sqrt(M) / 2))`` within [8, 64] for M segments (measured fastest
    from 500 to 4000 segments).

    Raises :class:`OpticsInputError` for non-positive indices, open or self-intersecting
    polygons, bodies that overlap one another, slits outside their body and a screen
    that is not below every part of the scene.
    """
    n_amb = _check_index(scene.n_ambient, "scene.n_ambient")
    seg = _Segments()
    for ib, b in enumerate(scene.bodies):
        what = f"body {ib} ({b.name})"
        seg.n_body.append(_check_index(b.n, what))
        if isinstance(b, CircleBody):
            _add_circle(seg, ib, b, what)
        else:
            _add_polygon(seg, ib, b, what, validate)
    for k, s in enumerate(scene.slits):
        _add_slit(seg, k, s, len(scene.bodies))
    for k, o in enumerate(scene.opaque):
        _add_opaque(seg, k, o)
    if not seg.all_pts:
        raise OpticsInputError("scene: no bodies, slits or opaque parts")
    cat = np.vstack(seg.all_pts)
    xmin, ymin = cat.min(axis=0)
    xmax, ymax = cat.max(axis=0)
    col = _stacked_columns(seg)
    if validate:
        _validate_overlaps(
            scene, seg.polys, col["A"], col["E"], col["kind"], col["body"]
        )
    _check_screen(scene, ymin)
    table, box, _ = _chunks(col["A"], col["E"], chunk)
    circ = seg.circ
    A_, E_ = col["A"], col["E"]
    return CompiledScene(
        **{k: col[k] for k in (*SEGMENT_COLUMNS, "TH0", "DTH")},
        chunk_table=table,
        chunk_box=box,
        circ_center=np.array(circ["c"], dtype=float).reshape(-1, 2),
        circ_radius=np.array(circ["r"], dtype=float),
        circ_body=np.array(circ["b"], dtype=np.int64),
        circ_piece=np.array(circ["p"], dtype=np.int64),
        circ_label=np.array(circ["l"], dtype=np.int64),
        n_body=np.array(seg.n_body, dtype=float),
        n_ambient=n_amb,
        screen_y=None if scene.screen_y is None else float(scene.screen_y),
        screen_x=scene.screen_x,
        body_polygons=tuple(seg.polys),
        bounds=(float(xmin), float(ymin), float(xmax), float(ymax)),
        scale=float(max(xmax - xmin, ymax - ymin)),
        chunk_cols=tuple(
            np.ascontiguousarray(np.r_[v, 0.0][table])
            for v in (A_[:, 0], A_[:, 1], E_[:, 0], E_[:, 1])
        ),
    )


def _validate_overlaps(scene, polys, A, E, kind, body) -> None:
    """Bodies and opaque parts must not overlap; slits must lie inside their body."""
    closed = [
        (f"body {i} ({b.name})", p)
        for i, (b, p) in enumerate(
            zip(scene.bodies, polys[: len(scene.bodies)], strict=True)
        )
        if p is not None
    ]
    closed += [
        (f"opaque {k} ({o.name})", oriented_ccw(as_polygon(o.points)))
        for k, o in enumerate(scene.opaque)
    ]
    for i in range(len(closed)):
        for j in range(i + 1, len(closed)):
            (na, pa), (nb, pb) = closed[i], closed[j]
            if (
                len(find_crossings(pa, pb))
                or point_in_polygon(pa[:1], pb)[0]
                or (point_in_polygon(pb[:1], pa)[0])
            ):
                raise OpticsInputError(
                    f"{na} and {nb} overlap; bodies must be disjoint"
                )
    for k, s in enumerate(scene.slits):
        q = np.asarray(s.points, dtype=float)
        mid = 0.5 * (q[1:] + q[:-1])
        inside = point_in_polygon(mid, polys[s.body])
        if not np.all(inside):
            bad = int(np.argmin(inside))
            raise OpticsInputError(
                f"slit {k} ({s.name}): segment {bad} (midpoint {mid[bad].tolist()}) is "
                f"not inside body {s.body}"
            )


def medium_at(cs: CompiledScene, points: np.ndarray) -> np.ndarray:
    """Index of the body containing each point (-1 = ambient, -2 = inside an opaque
    part)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    out = np.full(len(pts), -1, dtype=np.int64)
    for ib, poly in enumerate(cs.body_polygons[: len(cs.n_body)]):
        if poly is None:
            q = np.nonzero(cs.circ_body == ib)[0][0]
            inside = (
                np.sum((pts - cs.circ_center[q]) ** 2, axis=1) < cs.circ_radius[q] ** 2
            )
        else:
            inside = point_in_polygon(pts, poly)
        out[inside] = ib
    op = cs.kind == OPAQUE
    if np.any(op):
        # opaque polygons are stored consecutively; rebuild them from the segments
        starts = np.nonzero(op)[0]
        pieces = np.unique(cs.piece[starts])
        for pc in pieces:
            poly = cs.A[(cs.piece == pc) & op]
            out[point_in_polygon(pts, poly)] = -2
    return out
