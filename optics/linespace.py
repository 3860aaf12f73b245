"""A line-space table of a scene's segments: for every cell of (direction, offset)
line space, the segments that some line of the cell can meet.

A line with unit direction d at angle φ has normal n(φ) = (-sin φ, cos φ) and offset
ρ = n(φ)·(p - c) from the scene centre c for any of its points p; the line and its
reverse are one line (φ + π, -ρ), so d is folded to d_y ≥ 0, φ ∈ [0, π]. Direction
bins are uniform in the pseudo-angle q = d_x / (|d_x| + d_y) ∈ [-1, 1] (monotone in φ,
no arctangent per ray: φ = atan2(1 - q, q) for q ≥ 0, atan2(1 + q, q) for q < 0). The
line meets the segment [a, b] iff ρ lies between n(φ)·(a - c) and n(φ)·(b - c).
Since |d/dφ n(φ)·x| = |x|, over a direction bin of half width h around φ_k that
interval stays within

    [min(ρ_a, ρ_b) - h r, max(ρ_a, ρ_b) + h r],   ρ_a = n(φ_k)·(a - c),
                                                  r = max(|a - c|, |b - c|),

widened by the search's end tolerance and a rounding pad. Every cell of offset width
δ that this interval touches lists the segment. Within a cell the segments are kept
in bins of their reach along the line, τ = u(φ)·(x - c) with u = (cos φ, sin φ):
by the same bound a segment's points have τ ≤ τ_hi = max(τ_a, τ_b) + h r (and
τ_hi - τ_lo ≤ L for every segment and bin), so a ray from p travelling along +u
meets only segments with τ_hi ≥ τ(p) (a suffix of the cell's bins), one travelling
along -u only those with τ_hi ≤ τ(p) + L (a prefix): the entries behind a ray, such
as the boundary it has just left, are mostly skipped. A ray then needs one look-up
(its line's cell) and the exact test of that cell's few segments
(:mod:`optics.intersect`): the answer is the brute-force one, at a cost per ray that
does not grow with the number of segments. Lengths in the scene's unit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# the search accepts hits this far (in segment parameter) beyond a segment's ends
S_TOL = 1e-9


@dataclass(frozen=True)
class LineTable:
    """Cells ``k * n_rho + i`` (direction bin k of ``n_phi`` over [0, π], offset bin
    i of ``n_rho`` over [-radius, radius] about ``center``), each in ``n_tau`` bins
    b of τ_hi over [-radius, radius]: the segments of cell q with τ_hi in bin b are
    ``segments[offsets[q * n_tau + b]:offsets[q * n_tau + b + 1]]`` (ascending);
    ``reach`` bounds τ_hi - τ_lo."""

    center: tuple[float, float]
    radius: float
    n_phi: int
    n_rho: int
    offsets: np.ndarray  # (n_phi * n_rho * n_tau + 1,) int64
    segments: np.ndarray  # (entries,) int64
    n_tau: int = 1
    reach: float = np.inf
    # per segment, contiguous: start, vector and the search's parallel threshold
    # 1e-12 (|E_x| + |E_y|)
    ax: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ay: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ex: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ey: np.ndarray = field(default_factory=lambda: np.zeros(0))
    par: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def delta(self) -> float:
        """Offset width of a cell."""
        return 2.0 * self.radius / self.n_rho


def _median_length(length: np.ndarray, scale: float) -> float:
    return float(max(np.median(length), 1e-12 * scale))


def cell_scale_for(A: np.ndarray, E: np.ndarray, n_rays: int) -> float:
    """The ``cell_scale`` (a power of 2 in [1, 64]) that balances building the table
    against searching it for ``n_rays`` rays. Building costs ~ M n_phi (M segments,
    n_phi = π R / ℓ direction bins at scale 1) divided by the scale; a ray's search
    grows with it (about 6 s candidates a ray and pass at scale s): the sum is least
    near ``sqrt(0.2 M n_phi / n_rays)`` (the factor measured on this code: ~190 ns
    per segment and bin to build, ~50 ns a candidate, ~3 passes a ray), and no finer
    than ~4e6 (segment, bin) pairs."""
    A = np.asarray(A, dtype=float).reshape(-1, 2)
    E = np.asarray(E, dtype=float).reshape(-1, 2)
    if len(A) == 0:
        return 1.0
    B = A + E
    span = np.maximum(A.max(axis=0), B.max(axis=0)) - np.minimum(
        A.min(axis=0), B.min(axis=0)
    )
    scale = float(max(span.max(), 1e-300))
    ell = _median_length(np.hypot(E[:, 0], E[:, 1]), scale)
    n_phi = np.clip(np.pi * 0.5 * float(np.hypot(*span)) / ell, 8, 512)
    s_opt = np.sqrt(0.2 * len(A) * n_phi / max(int(n_rays), 1))
    # and at most ~4e6 (segment, bin) pairs to build (memory), even for huge fans
    s_opt = max(s_opt, len(A) * n_phi / 4e6)
    return float(2.0 ** np.clip(np.round(np.log2(max(s_opt, 1e-12))), 0, 6))


def build_line_table(
    A: np.ndarray, E: np.ndarray, cell_scale: float = 1.0
) -> LineTable:
    """The table of segments ``A + s E`` (s in [0, 1]). Bins sized from the median
    segment length ℓ: offset width δ ≈ ℓ·cell_scale and direction half width
    h ≈ ℓ·cell_scale / (2 R), so that a cell lists about three segments where its
    lines cross the boundary (clipped to 8..512 direction and 8..2048 offset bins)."""
    A = np.asarray(A, dtype=float).reshape(-1, 2)
    E = np.asarray(E, dtype=float).reshape(-1, 2)
    M = len(A)
    if M == 0:
        return LineTable((0.0, 0.0), 1.0, 1, 1, np.zeros(2, np.int64),
                         np.zeros(0, np.int64))  # fmt: skip
    B = A + E
    lo_xy = np.minimum(A.min(axis=0), B.min(axis=0))
    hi_xy = np.maximum(A.max(axis=0), B.max(axis=0))
    c = 0.5 * (lo_xy + hi_xy)
    a = A - c
    b = B - c
    r = np.maximum(np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1]))
    length = np.hypot(E[:, 0], E[:, 1])
    scale = float(max(hi_xy[0] - lo_xy[0], hi_xy[1] - lo_xy[1], 1e-300))
    pad = 1e-9 * scale + 2 * S_TOL * length  # rounding and the end tolerance
    radius = float(r.max() + 1e-6 * scale)
    ell = _median_length(length, scale) * float(cell_scale)
    n_phi = int(np.clip(np.ceil(np.pi * radius / ell), 8, 512))
    n_rho = int(np.clip(np.ceil(2 * radius / ell), 8, 2048))
    delta = 2.0 * radius / n_rho
    q = 1.0 - 2.0 * np.arange(n_phi + 1) / n_phi  # bin edges in pseudo-angle
    edges = np.where(q >= 0, np.arctan2(1 - q, q), np.arctan2(1 + q, q))
    edges[0], edges[-1] = 0.0, np.pi
    h = (0.5 * np.diff(edges))[:, None]
    phi = 0.5 * (edges[1:] + edges[:-1])
    nx, ny = -np.sin(phi)[:, None], np.cos(phi)[:, None]
    ra = nx * a[:, 0] + ny * a[:, 1]  # (n_phi, M)
    rb = nx * b[:, 0] + ny * b[:, 1]
    wid = h * (r + S_TOL * length) + pad
    lo = np.floor((np.minimum(ra, rb) - wid + radius) * (1.0 / delta))
    hi = np.floor((np.maximum(ra, rb) + wid + radius) * (1.0 / delta))
    ilo = np.clip(lo, 0, n_rho - 1).astype(np.int64)
    ihi = np.clip(hi, 0, n_rho - 1).astype(np.int64)
    cnt = (ihi - ilo + 1).ravel()
    total = int(cnt.sum())
    first = np.cumsum(cnt) - cnt
    base = (np.arange(n_phi)[:, None] * n_rho + ilo).ravel()
    cell = np.repeat(base - first, cnt) + np.arange(total)
    seg = np.repeat(np.tile(np.arange(M), n_phi), cnt)
    # reach along the line: τ_hi per (bin, segment), binned; L bounds τ_hi - τ_lo
    n_cells = n_phi * n_rho
    n_tau = int(np.clip(2_000_000 // n_cells, 1, 16))
    ta = ny * a[:, 0] - nx * a[:, 1]  # u = (cos φ, sin φ) = (n_y, -n_x)
    tb = ny * b[:, 0] - nx * b[:, 1]
    wid_t = wid + S_TOL * length
    t_hi = np.maximum(ta, tb) + wid_t
    reach = float(np.max(np.abs(ta - tb) + 2 * wid_t) + 2e-9 * scale)
    b_hi = np.clip(np.floor((t_hi + radius) * (n_tau / (2 * radius))), 0, n_tau - 1)
    key = cell * n_tau + np.repeat(b_hi.astype(np.int64).ravel(), cnt)
    # entries come ordered by (bin, segment): a stable sort by cell and τ bin
    # keeps the segments of each ascending
    order = np.argsort(key, kind="stable")
    counts = np.bincount(key, minlength=n_cells * n_tau)
    offsets = np.zeros(n_cells * n_tau + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return LineTable(
        (float(c[0]), float(c[1])), radius, n_phi, n_rho, offsets, seg[order],
        n_tau, reach,
        *(np.ascontiguousarray(v) for v in (A[:, 0], A[:, 1], E[:, 0], E[:, 1])),
        1e-12 * (np.abs(E[:, 0]) + np.abs(E[:, 1])),
    )  # fmt: skip


def line_cells(table: LineTable, p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Cell of the line through each ray (start ``p``, unit direction ``d``, (n, 2)),
    -1 where the line passes outside every segment's reach."""
    flip = d[:, 1] < 0
    fx = np.where(flip, -d[:, 0], d[:, 0])
    fy = np.abs(d[:, 1])
    q = fx / (np.abs(fx) + fy)
    k = np.minimum(((1.0 - q) * (0.5 * table.n_phi)).astype(np.int64),
                   table.n_phi - 1)  # fmt: skip
    rho = fx * (p[:, 1] - table.center[1]) - fy * (p[:, 0] - table.center[0])
    i = np.floor((rho + table.radius) * (1.0 / table.delta))
    inside = (i >= 0) & (i < table.n_rho)
    cell = k * table.n_rho + np.where(inside, i, 0).astype(np.int64)
    cell[~inside] = -1
    return cell


def line_ranges(
    table: LineTable, p: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(start, count) in ``table.segments`` of the candidates of each ray: its line's
    cell, less the τ bins behind it (count 0 where the line meets nothing)."""
    cell = line_cells(table, p, d)
    live = cell >= 0
    T = table.n_tau
    base = np.where(live, cell, 0) * T
    flip = d[:, 1] < 0
    fx = np.where(flip, -d[:, 0], d[:, 0])
    fy = np.abs(d[:, 1])
    tau = fx * (p[:, 0] - table.center[0]) + fy * (p[:, 1] - table.center[1])
    inv = T / (2 * table.radius)
    b_fwd = np.clip(np.floor((tau + table.radius) * inv), 0, T - 1).astype(np.int64)
    b_bwd = np.clip(np.floor((tau + table.reach + table.radius) * inv), 0, T - 1)
    off = table.offsets
    lo = np.where(flip, off[base], off[base + b_fwd])
    hi = np.where(flip, off[base + b_bwd.astype(np.int64) + 1], off[base + T])
    return lo, np.where(live, hi - lo, 0)
