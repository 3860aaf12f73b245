"""Nearest intersection of many rays with the segments and circles of a compiled scene.

Ray ``p + t d`` (|d| = 1) meets segment ``A + s E`` where

    t = (w × E) / (d × E),   s = (w × d) / (d × E),   w = A - p,

with ``a × b = a_x b_y - a_y b_x``; a hit needs ``t > t_min`` and ``0 ≤ s ≤ 1``. A
circle |x - c| = R is met at ``t = -b ± sqrt(b² - (|p - c|² - R²))``, ``b = (p - c)·d``.
The segment (or circle) a ray last interacted with is excluded: a straight segment
cannot be met twice in a row, and a chord from a point on a circle has the exact length
``-2 b``.

Two accelerations, numpy only (no compiled code), both with the brute-force answer
(same nearest segment, same t and s to the last bit, ties to the lowest index):

* ``"lines"`` (:func:`intersect_lines`, the default): one look-up per ray in the
  scene's line-space table (:mod:`optics.linespace`) gives the few segments its line
  can meet; all rays' candidate pairs are tested in one flat batch.
* ``"chunks"`` (:func:`intersect`, the former default, kept as a reference):
  segments grouped in chunks of consecutive edges with bounding boxes; a separating
  axis test of every ray against every box selects the chunks a ray can meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optics.linespace import S_TOL as LINE_S_TOL
from optics.linespace import LineTable, line_ranges
from optics.scene import CompiledScene

NO_HIT = -1
# a ray through a vertex must meet one of its two segments despite rounding: accept
# hits slightly beyond the ends (the tracer clips s to [0, 1] for the normal); the
# line-space table widens its cells by the same tolerance
S_TOL = LINE_S_TOL


@dataclass(frozen=True)
class Hits:
    """Nearest hits of a batch of rays: ``t`` (inf if none), ``seg`` (segment index,
    or ``M + q`` for circle ``q``, or -1), ``s`` (segment parameter, 0 for circles),
    ``tests`` (ray-segment pairs evaluated)."""

    t: np.ndarray
    seg: np.ndarray
    s: np.ndarray
    tests: int


def _segment_t(p, d, A, E, tmin):
    """t and s of ray rows p, d (k, 2) against segments A, E (k, 2) (element-wise)."""
    wx = A[:, 0] - p[:, 0]
    wy = A[:, 1] - p[:, 1]
    denom = d[:, 0] * E[:, 1] - d[:, 1] * E[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / denom
        t = (wx * E[:, 1] - wy * E[:, 0]) * inv
        s = (wx * d[:, 1] - wy * d[:, 0]) * inv
    par = np.abs(denom) <= 1e-12 * (np.abs(E[:, 0]) + np.abs(E[:, 1]))
    ok = (t > tmin) & (s >= -S_TOL) & (s <= 1.0 + S_TOL) & ~par
    return np.where(ok, t, np.inf), s


def intersect_brute(
    cs: CompiledScene, p: np.ndarray, d: np.ndarray, exclude: np.ndarray, tmin: float
) -> Hits:
    """Reference: every ray against every segment (O(n M) memory per block)."""
    n, M = len(p), cs.n_segments
    t_best = np.full(n, np.inf)
    j_best = np.full(n, NO_HIT, dtype=np.int64)
    s_best = np.zeros(n)
    block = max(1, 2_000_000 // max(M, 1))
    for a in range(0, n, block):
        b = min(n, a + block)
        k = b - a
        if M == 0:
            break
        P = np.repeat(p[a:b], M, axis=0)
        D = np.repeat(d[a:b], M, axis=0)
        AA = np.tile(cs.A, (k, 1))
        EE = np.tile(cs.E, (k, 1))
        t, s = _segment_t(P, D, AA, EE, tmin)
        t = t.reshape(k, M)
        s = s.reshape(k, M)
        ex = exclude[a:b]
        m = (ex >= 0) & (ex < M)
        t[np.nonzero(m)[0], ex[m]] = np.inf
        j = np.argmin(t, axis=1)
        tb = t[np.arange(k), j]
        hit = np.isfinite(tb)
        t_best[a:b] = tb
        j_best[a:b] = np.where(hit, j, NO_HIT)
        s_best[a:b] = s[np.arange(k), j]
    _circles(cs, p, d, exclude, tmin, t_best, j_best, s_best)
    return Hits(t_best, j_best, s_best, n * (M + len(cs.circ_radius)))


def intersect(
    cs: CompiledScene, p: np.ndarray, d: np.ndarray, exclude: np.ndarray, tmin: float
) -> Hits:
    """Nearest hit of each ray (chunk-accelerated; same answer as
    :func:`intersect_brute`). Rays outside the scene's bounding box and moving away
    from it are skipped."""
    x0, y0, x1, y1 = cs.bounds
    away = (
        ((p[:, 0] < x0) & (d[:, 0] <= 0))
        | ((p[:, 0] > x1) & (d[:, 0] >= 0))
        | ((p[:, 1] < y0) & (d[:, 1] <= 0))
        | ((p[:, 1] > y1) & (d[:, 1] >= 0))
    )
    if not np.any(away):
        return _intersect(cs, p, d, exclude, tmin)
    n = len(p)
    t = np.full(n, np.inf)
    seg = np.full(n, NO_HIT, dtype=np.int64)
    s = np.zeros(n)
    live = np.flatnonzero(~away)
    if len(live) == 0:
        return Hits(t, seg, s, 0)
    h = _intersect(cs, p[live], d[live], exclude[live], tmin)
    t[live], seg[live], s[live] = h.t, h.seg, h.s
    return Hits(t, seg, s, h.tests)


def _intersect(
    cs: CompiledScene, p: np.ndarray, d: np.ndarray, exclude: np.ndarray, tmin: float
) -> Hits:
    # blocks of rays keep the (rays x boxes) temporaries in cache
    n = len(p)
    block = max(64, 32768 // max(len(cs.chunk_box), 1))
    if n <= block:
        return _intersect_block(cs, p, d, exclude, tmin)
    t = np.empty(n)
    seg = np.empty(n, dtype=np.int64)
    s = np.empty(n)
    tests = 0
    for a in range(0, n, block):
        b = min(n, a + block)
        h = _intersect_block(cs, p[a:b], d[a:b], exclude[a:b], tmin)
        t[a:b], seg[a:b], s[a:b] = h.t, h.seg, h.s
        tests += h.tests
    return Hits(t, seg, s, tests)


def _intersect_block(
    cs: CompiledScene, p: np.ndarray, d: np.ndarray, exclude: np.ndarray, tmin: float
) -> Hits:
    n = len(p)
    M = cs.n_segments
    t_best = np.full(n, np.inf)
    j_best = np.full(n, NO_HIT, dtype=np.int64)
    s_best = np.zeros(n)
    tests = 0
    if M and n:
        box = cs.chunk_box
        # separating-axis test of the ray's line against every chunk box (centre c,
        # half extents h): |n·(c - p)| <= |n_x| h_x + |n_y| h_y with n ⊥ d, and the
        # box not wholly behind the start. Conservative in float32 (a wider pad
        # only adds candidates; the segment test below is exact).
        c = np.empty((2, len(box)), dtype=np.float32)
        c[0] = 0.5 * (box[:, 0] + box[:, 2])
        c[1] = 0.5 * (box[:, 1] + box[:, 3])
        hb = np.empty((2, len(box)), dtype=np.float32)
        hb[0] = 0.5 * (box[:, 2] - box[:, 0]) + 1e-4 * cs.scale
        hb[1] = 0.5 * (box[:, 3] - box[:, 1]) + 1e-4 * cs.scale
        nrm = np.column_stack([-d[:, 1], d[:, 0]]).astype(np.float32)
        d32 = d.astype(np.float32)
        p32 = p.astype(np.float32)
        off = nrm @ c
        off -= np.sum(nrm * p32, axis=1)[:, None]
        ext = np.abs(nrm) @ hb
        ahead = d32 @ c
        ahead -= np.sum(d32 * p32, axis=1)[:, None]
        ahead += np.abs(d32) @ hb
        cand = (np.abs(off) <= ext) & (ahead >= 0)
        tests += n * len(box)
        rr, c = np.nonzero(cand)
        if len(rr):
            # all slots of each candidate chunk at once: (pairs, C) arrays gathered
            # by chunk rows, the ray's own values broadcast
            tax, tay, tex, tey = (v[c] for v in cs.chunk_cols)
            tab = cs.chunk_table[c]
            tests += tab.size
            px = p[rr, 0][:, None]
            py = p[rr, 1][:, None]
            dx = d[rr, 0][:, None]
            dy = d[rr, 1][:, None]
            wx = tax - px
            wy = tay - py
            den = dx * tey - dy * tex
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / den
                t = (wx * tey - wy * tex) * inv
                s = (wx * dy - wy * dx) * inv
            ok = (t > tmin) & (s >= -S_TOL) & (s <= 1.0 + S_TOL)
            ok &= np.abs(den) > 1e-12 * (np.abs(tex) + np.abs(tey))  # not parallel
            ok &= tab != exclude[rr][:, None]
            t = np.where(ok, t, np.inf)
            k = np.argmin(t, axis=1)
            row = np.arange(len(rr))
            tp, sp, jp = t[row, k], s[row, k], tab[row, k]
            # rr is sorted: reduce the pairs of each ray
            starts = np.flatnonzero(np.r_[True, rr[1:] != rr[:-1]])
            tmin_r = np.minimum.reduceat(tp, starts)
            counts = np.diff(np.r_[starts, len(rr)])
            is_min = (tp == np.repeat(tmin_r, counts)) & np.isfinite(tp)
            idx = np.flatnonzero(is_min)
            if len(idx):
                first = idx[np.r_[True, rr[idx][1:] != rr[idx][:-1]]]
                ray_f = rr[first]
                t_best[ray_f] = tp[first]
                j_best[ray_f] = jp[first]
                s_best[ray_f] = sp[first]
    _circles(cs, p, d, exclude, tmin, t_best, j_best, s_best)
    tests += n * len(cs.circ_radius)
    return Hits(t_best, j_best, s_best, tests)


def _circles(cs, p, d, exclude, tmin, t_best, j_best, s_best) -> None:
    M = cs.n_segments
    for q in range(len(cs.circ_radius)):
        w = p - cs.circ_center[q]
        b = np.sum(w * d, axis=1)
        cc = np.sum(w * w, axis=1) - cs.circ_radius[q] ** 2
        disc = b * b - cc
        ok = disc >= 0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        # stable roots: q1 = -b - sign(b) sqrt(disc), q2 = cc / q1
        q1 = -b - np.copysign(sq, b)
        with np.errstate(divide="ignore", invalid="ignore"):
            q2 = np.where(q1 != 0, cc / q1, 0.0)
        lo = np.minimum(q1, q2)
        hi = np.maximum(q1, q2)
        t = np.where(lo > tmin, lo, np.where(hi > tmin, hi, np.inf))
        on = exclude == M + q
        # leaving a point of this circle: the other root is the chord -2 b
        t = np.where(on, np.where(-2 * b > tmin, -2 * b, np.inf), t)
        t = np.where(ok, t, np.inf)
        better = t < t_best
        t_best[better] = t[better]
        j_best[better] = M + q
        s_best[better] = 0.0


def _away(cs: CompiledScene, p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Rays outside the scene's bounding box and moving away from it."""
    x0, y0, x1, y1 = cs.bounds
    return (
        ((p[:, 0] < x0) & (d[:, 0] <= 0))
        | ((p[:, 0] > x1) & (d[:, 0] >= 0))
        | ((p[:, 1] < y0) & (d[:, 1] <= 0))
        | ((p[:, 1] > y1) & (d[:, 1] >= 0))
    )


def intersect_lines(
    cs: CompiledScene,
    p: np.ndarray,
    d: np.ndarray,
    exclude: np.ndarray,
    tmin: float,
    table: LineTable | None = None,
) -> Hits:
    """Nearest hit of each ray through the scene's line-space table (same answer
    as :func:`intersect_brute`): the candidate segments of every ray's line cell,
    tested as flat batches of (ray, segment) pairs (blocks of rays small enough to
    keep the pair arrays in cache); the nearest per ray, ties to the lowest segment
    index. ``table``: the scene's
    table to use (default: :meth:`CompiledScene.line_table_for` these rays)."""
    n, M = len(p), cs.n_segments
    t_best = np.full(n, np.inf)
    j_best = np.full(n, NO_HIT, dtype=np.int64)
    s_best = np.zeros(n)
    tests = 0
    if M and n:
        if table is None:
            table = cs.line_table_for(n)
        start, cnt = line_ranges(table, p, d)
        cnt[_away(cs, p, d)] = 0
        rays = np.flatnonzero(cnt)
        tests += int(cnt.sum())
        for a in range(0, len(rays), LINE_BLOCK):
            _pairs_block(table, p, d, exclude, tmin, rays[a : a + LINE_BLOCK],
                         start, cnt, t_best, j_best, s_best)  # fmt: skip
    _circles(cs, p, d, exclude, tmin, t_best, j_best, s_best)
    tests += n * len(cs.circ_radius)
    return Hits(t_best, j_best, s_best, tests)


# rays per batch of intersect_lines: ~6 pairs a ray keep a batch's arrays in cache
# (measured faster than (rays, k) arrays of each ray's first k candidates)
LINE_BLOCK = 4096


def _pairs_block(table, p, d, exclude, tmin, rays, start, cnt, t_best, j_best,
                 s_best) -> None:  # fmt: skip
    """Test the candidate pairs of ``rays`` (each with cnt > 0 candidates from
    ``start`` in the table) and write each ray's nearest hit."""
    c_r = cnt[rays]
    total = int(c_r.sum())
    first = np.cumsum(c_r) - c_r
    pos = np.arange(total) + np.repeat(start[rays] - first, c_r)
    j = table.segments[pos]
    rr = np.repeat(np.arange(len(rays)), c_r)
    px, py = p[rays, 0][rr], p[rays, 1][rr]
    dx, dy = d[rays, 0][rr], d[rays, 1][rr]
    ex, ey = table.ex[j], table.ey[j]
    wx = table.ax[j] - px
    wy = table.ay[j] - py
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / den
        t = (wx * ey - wy * ex) * inv
        s = (wx * dy - wy * dx) * inv
    ok = (t > tmin) & (s >= -S_TOL) & (s <= 1.0 + S_TOL)
    ok &= np.abs(den) > table.par[j]  # not parallel
    ok &= j != exclude[rays][rr]
    t = np.where(ok, t, np.inf)
    t_r = np.minimum.reduceat(t, first)
    win = np.flatnonzero(ok & (t == np.repeat(t_r, c_r)))
    if len(win):
        # a ray's candidates are ascending within each τ bin only: of equally near
        # hits (a vertex) keep the lowest segment index, as brute force does
        rw = rr[win]
        head = np.r_[True, rw[1:] != rw[:-1]]
        if not np.all(head):
            g = np.flatnonzero(head)
            jw = j[win]
            j_min = np.minimum.reduceat(jw, g)
            win = win[jw == np.repeat(j_min, np.diff(np.r_[g, len(win)]))]
            rw = rr[win]
            head = np.ones(len(win), dtype=bool)
        pick = win[head]
        ray_f = rays[rw[head]]
        t_best[ray_f] = t[pick]
        j_best[ray_f] = j[pick]
        s_best[ray_f] = s[pick]
