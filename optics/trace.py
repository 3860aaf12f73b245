"""Vectorized non-sequential 2D ray tracing: vector Snell refraction, total internal
reflection, optional Fresnel splitting, a bounce cap and low-weight pruning.

At an interface with unit normal N pointing back into the incident medium (N·d < 0),
cos θi = -N·d, η = n1/n2, sin² θt = η² (1 - cos² θi) and

    refracted  d_t = η d + (η cos θi - cos θt) N      (if sin² θt < 1)
    reflected  d_r = d + 2 cos θi N               (always with Fresnel; alone if TIR)

so that the tangential invariant ``n (d × N)`` is conserved (Snell's law). N is the
Hermite-interpolated normal of the polygon (see :mod:`optics.geometry`); where that
would send a ray to the wrong side of the actual facet (grazing incidence), the facet
normal is used instead. A thin slit inside a body totally reflects past the critical
angle of ``n_body`` against ``n_ambient`` and otherwise lets light through undeviated.

Every ray carries a weight (fraction of its launched power), the medium it is in, its
label bits and a 64-bit path key (a hash of the sequence of smooth pieces met and of
transmit/reflect choices). Rays end as leaves with an outcome: on the screen, reflected
back up (+y), escaped (sideways / off the screen), trapped (bounce cap), absorbed
(opaque part), pruned (weight below ``min_weight``) or leaked (numerical: a ray inside a
body found no boundary; reported in the result's status, never silently).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from optics.errors import OpticsInputError
from optics.fresnel import check_polarisation, reflectance, thin_gap_reflectance
from optics.intersect import intersect, intersect_brute, intersect_lines
from optics.scene import (
    LABEL_BODY,
    LABEL_LEG_END,
    LABEL_SULCUS,
    OPAQUE,
    SLIT,
    CompiledScene,
    Scene,
    compile_scene,
    medium_at,
)

SCREEN, REFLECTED, ESCAPED, TRAPPED, ABSORBED, PRUNED, LEAKED = range(7)
OUTCOME_NAMES = (
    "transmitted",
    "reflected",
    "escaped",
    "trapped",
    "absorbed",
    "pruned",
    "leaked",
)
FAM_DIRECT, FAM_LENS, FAM_SULCUS, FAM_ENDS, FAM_TRAPPED = range(5)
FAMILY_NAMES = ("direct", "lens", "sulcus", "ends", "trapped")

_MULT = np.uint64(0x9E3779B97F4A7C15)
SEARCHES = {"lines": intersect_lines, "chunks": intersect, "brute": intersect_brute}


@dataclass
class TraceResult:
    """Leaves of a trace and its counters.

    Leaf arrays (one entry per leaf): ``launch`` (index of the launched ray), ``key``
    (uint64 path key), ``weight`` (fraction of the launched ray's power), ``outcome``
    (see ``OUTCOME_NAMES``), ``x_screen`` (screen abscissa, nan off the screen),
    ``end_point``, ``end_dir``, ``labels``, ``family`` (see ``FAMILY_NAMES``),
    ``n_interactions``. ``interactions`` (record=True) logs every interface event.
    """

    launch: np.ndarray
    key: np.ndarray
    weight: np.ndarray
    outcome: np.ndarray
    x_screen: np.ndarray
    end_point: np.ndarray
    end_dir: np.ndarray
    labels: np.ndarray
    family: np.ndarray
    n_interactions: np.ndarray
    n_launched: int
    n_events: int
    n_tests: int
    n_passes: int
    wall_time_s: float
    n_grazing: int = 0
    status: str = "ok"
    message: str = ""
    interactions: dict = field(default_factory=dict)
    paths: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "ok"


def _families(labels: np.ndarray, outcome: np.ndarray) -> np.ndarray:
    fam = np.full(len(labels), FAM_DIRECT, dtype=np.int64)
    fam[(labels & LABEL_BODY) != 0] = FAM_LENS
    fam[(labels & LABEL_LEG_END) != 0] = FAM_ENDS
    fam[(labels & LABEL_SULCUS) != 0] = FAM_SULCUS
    fam[outcome == TRAPPED] = FAM_TRAPPED
    return fam


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]


@dataclass
class _Rays:
    """The live rays of one generation, one entry per ray: position ``P`` and unit
    direction ``D`` (mm), weight ``W`` (fraction of the launched power), medium
    ``MED`` (body index, -1 ambient), launched ray ``LAUNCH``, path key ``KEY``,
    label bits ``LAB``, interface events so far ``NINT``, last segment met ``LAST``
    and, with recorded paths, the polyline index ``PATH``."""

    P: np.ndarray
    D: np.ndarray
    W: np.ndarray
    MED: np.ndarray
    LAUNCH: np.ndarray
    KEY: np.ndarray
    LAB: np.ndarray
    NINT: np.ndarray
    LAST: np.ndarray
    PATH: np.ndarray | None

    def take(self, mask: np.ndarray) -> _Rays:
        """The rays where ``mask`` holds."""
        return _Rays(
            *(a[mask] for a in (self.P, self.D, self.W, self.MED, self.LAUNCH,
                                self.KEY, self.LAB, self.NINT, self.LAST)),
            None if self.PATH is None else self.PATH[mask],
        )  # fmt: skip


@dataclass
class _Surface:
    """What the rays met at their hit points: segment ``kind`` (REFRACT/SLIT/
    OPAQUE), ``body``, label bits ``lab``, smooth-piece code ``code``, the
    interpolated normal ``Nint`` (unit) and the facet normal ``Fac``."""

    kind: np.ndarray
    body: np.ndarray
    lab: np.ndarray
    code: np.ndarray
    Nint: np.ndarray
    Fac: np.ndarray


@dataclass
class _Interface:
    """The optics of one generation's interface events (one entry per ray):
    indices ``n1`` -> ``n2``, the normal used ``Nn`` (pointing back into the incident
    medium), cos θi, total internal reflection ``tir``, refracted and reflected
    directions ``d_t``, ``d_r`` (unit), reflectance ``R``; masks ``slit``,
    ``entering`` (a body), ``bad`` (met from the wrong side: passes undeviated),
    ``t_mask`` / ``r_mask`` (a transmitted / reflected child exists)."""

    slit: np.ndarray
    entering: np.ndarray
    bad: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    Nn: np.ndarray
    cos_i: np.ndarray
    tir: np.ndarray
    d_t: np.ndarray
    d_r: np.ndarray
    R: np.ndarray
    t_mask: np.ndarray
    r_mask: np.ndarray


LEAF_FIELDS = ("launch", "key", "weight", "outcome", "x", "pt", "dir", "lab", "nint",
               "path")  # fmt: skip
LOG_FIELDS = ("n1", "n2", "d_in", "normal", "d_out", "event", "kind", "point")


class _Leaves:
    """Rays that ended, collected generation by generation."""

    def __init__(self) -> None:
        self.parts: dict[str, list] = {k: [] for k in LEAF_FIELDS}

    def emit(self, rays: _Rays, mask: np.ndarray, outcome: int, x=None) -> None:
        """End the rays where ``mask`` holds with ``outcome`` (``x``: their screen
        abscissa, else nan); the path key gains the outcome."""
        if not np.any(mask):
            return
        leaves = self.parts
        leaves["launch"].append(rays.LAUNCH[mask])
        key = rays.KEY[mask] * _MULT + np.uint64(1000 + outcome)
        leaves["key"].append(key)
        leaves["weight"].append(rays.W[mask])
        leaves["outcome"].append(np.full(int(mask.sum()), outcome))
        leaves["x"].append(np.full(int(mask.sum()), np.nan) if x is None else x[mask])
        leaves["pt"].append(rays.P[mask])
        leaves["dir"].append(rays.D[mask])
        leaves["lab"].append(rays.LAB[mask])
        leaves["nint"].append(rays.NINT[mask])
        if rays.PATH is not None:
            leaves["path"].append(rays.PATH[mask])

    def cat(self, name: str, shape=(), dtype=float) -> np.ndarray:
        """One leaf field over every generation."""
        v = self.parts[name]
        return np.concatenate(v) if v else np.zeros((0, *shape), dtype=dtype)


def _launched_rays(
    cs: CompiledScene,
    origins: np.ndarray,
    directions: np.ndarray,
    media: np.ndarray | None,
    check_media: bool,
    record_paths: bool,
) -> _Rays:
    """The launched rays, validated: (n, 2) finite origins and non-zero directions
    (normalised), media of shape (n,) that agree with the geometry when
    ``check_media``; weight 1, empty key and labels, no interactions yet."""
    P = np.array(origins, dtype=float).reshape(-1, 2)
    D = np.array(directions, dtype=float).reshape(-1, 2)
    n = len(P)
    if D.shape != P.shape:
        raise OpticsInputError(
            f"directions: expected shape {P.shape} like origins, got {D.shape}"
        )
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(D))):
        raise OpticsInputError("origins/directions contain non-finite values")
    norm = np.hypot(D[:, 0], D[:, 1])
    if np.any(norm == 0):
        raise OpticsInputError(f"direction of ray {int(np.argmin(norm))} is zero")
    D /= norm[:, None]
    MED = (
        np.full(n, -1, dtype=np.int64)
        if media is None
        else np.asarray(media, dtype=np.int64).reshape(-1).copy()
    )
    if MED.shape != (n,):
        raise OpticsInputError(f"media: expected shape ({n},), got {MED.shape}")
    if check_media and n:
        _check_media(cs, P, MED)
    return _Rays(
        P, D, np.ones(n), MED, np.arange(n), np.zeros(n, dtype=np.uint64),
        np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
        np.full(n, -1, dtype=np.int64), np.arange(n) if record_paths else None,
    )  # fmt: skip


def _check_media(cs: CompiledScene, P: np.ndarray, MED: np.ndarray) -> None:
    """Every ray starts in the medium it was declared in (else an error naming the
    first that does not)."""
    actual = medium_at(cs, P)
    bad = np.flatnonzero(actual != MED)
    if len(bad):
        i = int(bad[0])
        where = {-1: "ambient", -2: "an opaque part"}.get(
            int(actual[i]), f"body {int(actual[i])}"
        )
        raise OpticsInputError(
            f"ray {i} starts at {P[i].tolist()} inside {where} but was declared "
            f"in medium {int(MED[i])} (-1 = ambient); {len(bad)} ray(s) disagree. "
            "Start rays outside every body (e.g. above the geometry)"
        )


def _end_unhit(
    cs: CompiledScene,
    rays: _Rays,
    nohit: np.ndarray,
    leaves: _Leaves,
    paths: list | None,
) -> None:
    """End the rays that meet no boundary: in the ambient, on the screen (x where
    the straight ray crosses y = screen_y, within screen_x), reflected (going up)
    or escaped; inside a body, leaked."""
    P, D, MED = rays.P, rays.D, rays.MED
    amb = nohit & (MED == -1)
    leak = nohit & (MED != -1)
    down = D[:, 1] < 0
    xs = np.full(len(P), np.nan)
    on_screen = amb & down & (cs.screen_y is not None)
    if cs.screen_y is not None:
        tt = (cs.screen_y - P[:, 1]) / np.where(down, D[:, 1], -1.0)
        xs = P[:, 0] + tt * D[:, 0]
        if cs.screen_x is not None:
            on_screen &= (xs >= cs.screen_x[0]) & (xs <= cs.screen_x[1])
    if paths is not None:
        far = 2.0 * cs.scale
        for i in np.flatnonzero(nohit):
            if on_screen[i]:
                end = np.array([xs[i], cs.screen_y])
            else:
                end = P[i] + far * D[i]
            paths[rays.PATH[i]].append(end)
    leaves.emit(rays, on_screen, SCREEN, xs)
    leaves.emit(rays, amb & ~on_screen & (D[:, 1] > 0), REFLECTED)
    leaves.emit(rays, amb & ~on_screen & (D[:, 1] <= 0), ESCAPED)
    leaves.emit(rays, leak, LEAKED)


def _surface_at(
    cs: CompiledScene, j: np.ndarray, s: np.ndarray, X: np.ndarray
) -> _Surface:
    """The boundary at the hits: segment ``j`` (j >= M: circle j - M) at parameter
    ``s`` in [0, 1], point ``X``. Polygon normal angle by cubic Hermite
    interpolation, θ(s) = θ0 + (3s² - 2s³) Δθ + (s³ - 2s² + s) g0 + (s³ - s²) g1
    (continuous normal and curvature); a circle's normal is radial."""
    M = cs.n_segments
    if M and not len(cs.circ_radius):  # polygons only: no circle branches
        s2 = s * s
        s3 = s2 * s
        th = (
            cs.TH0[j]
            + (-2 * s3 + 3 * s2) * cs.DTH[j]
            + (s3 - 2 * s2 + s) * cs.G0[j]
            + (s3 - s2) * cs.G1[j]
        )
        nx, ny = np.cos(th), np.sin(th)
        h = np.hypot(nx, ny)
        Nint = np.column_stack([nx / h, ny / h])
        return _Surface(cs.kind[j], cs.body[j], cs.label[j], cs.piece[j], Nint,
                        cs.F[j])  # fmt: skip
    is_circ = j >= M
    jseg = np.where(is_circ, 0, j)
    qc = np.where(is_circ, j - M, 0)
    if M:
        kind = np.where(is_circ, 0, cs.kind[jseg])
        body = np.where(
            is_circ, cs.circ_body[qc] if len(cs.circ_body) else 0, cs.body[jseg]
        )
        lab = np.where(
            is_circ, cs.circ_label[qc] if len(cs.circ_label) else 0, cs.label[jseg]
        )
        code = np.where(
            is_circ, cs.circ_piece[qc] if len(cs.circ_piece) else 0, cs.piece[jseg]
        )
        s2 = s * s
        s3 = s2 * s
        th = (
            cs.TH0[jseg]
            + (-2 * s3 + 3 * s2) * cs.DTH[jseg]
            + (s3 - 2 * s2 + s) * cs.G0[jseg]
            + (s3 - s2) * cs.G1[jseg]
        )
        Nint = np.column_stack([np.cos(th), np.sin(th)])
        Fac = cs.F[jseg].copy()
    else:
        kind = np.zeros(len(j), dtype=np.int64)
        body = cs.circ_body[qc]
        lab = cs.circ_label[qc]
        code = cs.circ_piece[qc]
        Nint = np.zeros((len(j), 2))
        Fac = np.zeros((len(j), 2))
    if np.any(is_circ):
        rad = (X[is_circ] - cs.circ_center[qc[is_circ]]) / cs.circ_radius[qc[is_circ]][
            :, None
        ]
        rad /= np.hypot(rad[:, 0], rad[:, 1])[:, None]
        Nint[is_circ] = rad
        Fac[is_circ] = rad
    Nint /= np.hypot(Nint[:, 0], Nint[:, 1])[:, None]
    return _Surface(kind, body, lab, code, Nint, Fac)


def _interface(
    cs: CompiledScene, rays: _Rays, surf: _Surface, pol: str | None
) -> _Interface:
    """Refraction and reflection at the hits (module docstring): which side each
    ray meets, the indices, the normal, Snell's directions (facet normal where the
    smoothed one would send a ray to the wrong side) and the reflectance.

    Written per component (x, y) on contiguous arrays, with the slit and opaque
    branches only where such segments were met: the same operations in the same
    order as the vector form, so the same bits, at about half the cost."""
    MED, n_amb = rays.MED, cs.n_ambient
    kind, body = surf.kind, surf.body
    Dx, Dy = np.ascontiguousarray(rays.D.T)
    Fx, Fy = np.ascontiguousarray(surf.Fac.T)
    absorbed = kind == OPAQUE
    slit = kind == SLIT
    any_slit = bool(slit.any())
    any_abs = bool(absorbed.any())
    front = Dx * Fx + Dy * Fy < 0
    refr = ~absorbed & ~slit if any_slit or any_abs else np.ones(len(kind), bool)
    entering = refr & front
    nb = cs.n_body[np.clip(body, 0, None)]
    if any_slit:
        expected = np.where(entering | slit, np.where(slit, body, -1), body)
    else:
        expected = np.where(entering, -1, body)
    # met from the wrong side: a tangential touch at a vertex (a ray running
    # along a boundary); it passes on undeviated
    bad = MED != expected
    if any_abs:
        bad &= ~absorbed
    go = ~absorbed & ~bad if any_abs else ~bad
    n1 = np.where(entering, n_amb, nb)
    n2 = np.where(refr & ~entering, n_amb, nb)
    # normal pointing back into the incident medium
    Fnx = np.where(front, Fx, -Fx)
    Fny = np.where(front, Fy, -Fy)
    Nix, Niy = surf.Nint[:, 0], surf.Nint[:, 1]
    if any_slit:
        Nix, Niy = np.where(slit, Fx, Nix), np.where(slit, Fy, Niy)
    Nnx = np.where(front, Nix, -Nix)
    Nny = np.where(front, Niy, -Niy)
    cos_i = -(Dx * Nnx + Dy * Nny)
    use_f = cos_i <= 0
    if use_f.any():
        Nnx[use_f] = Fnx[use_f]
        Nny[use_f] = Fny[use_f]
        cos_i[use_f] = -(Dx[use_f] * Nnx[use_f] + Dy[use_f] * Nny[use_f])
    # critical angle test: body index against the gap index for slits
    n12 = n1 / n2
    eta = np.where(slit, nb / n_amb, n12) if any_slit else n12
    sin2_t = eta**2 * (1.0 - cos_i**2)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, None))
    e_r = np.where(slit, 1.0, n12) if any_slit else n12
    c_r = np.where(slit, cos_i, cos_t) if any_slit else cos_t
    k_t = e_r * cos_i - c_r
    dtx = e_r * Dx + k_t * Nnx
    dty = e_r * Dy + k_t * Nny
    c2 = 2 * cos_i
    drx = Dx + c2 * Nnx
    dry = Dy + c2 * Nny
    # the smoothed normal sent a ray to the wrong side of the facet: use the
    # facet normal there
    wrong = go & ~slit & ~tir & (dtx * Fnx + dty * Fny > 0)
    wrong |= go & (drx * Fnx + dry * Fny < 0)
    if np.any(wrong):
        wx, wy = Fnx[wrong], Fny[wrong]
        dx, dy = Dx[wrong], Dy[wrong]
        ci = -(dx * wx + dy * wy)
        s2 = eta[wrong] ** 2 * (1.0 - ci**2)
        ct = np.sqrt(np.clip(1.0 - s2, 0.0, None))
        er = e_r[wrong]
        cr = np.where(slit[wrong], ci, ct)
        kt = er * ci - cr
        dtx[wrong] = er * dx + kt * wx
        dty[wrong] = er * dy + kt * wy
        cc = 2 * ci
        drx[wrong] = dx + cc * wx
        dry[wrong] = dy + cc * wy
        Nnx[wrong] = wx
        Nny[wrong] = wy
        cos_i[wrong] = ci
        tir[wrong] = s2 >= 1.0
    R = _reflectance(slit, tir, nb, n_amb, n1, n2, cos_i, pol)
    ht = np.hypot(dtx, dty)
    hr = np.hypot(drx, dry)
    d_t = np.column_stack([dtx / ht, dty / ht])
    d_r = np.column_stack([drx / hr, dry / hr])
    t_mask = go & ~tir & (R < 1.0)
    r_mask = go & (R > 0.0)
    return _Interface(slit, entering, bad, n1, n2, np.column_stack([Nnx, Nny]), cos_i,
                      tir, d_t, d_r, R, t_mask, r_mask)  # fmt: skip


def _reflectance(slit, tir, nb, n_amb, n1, n2, cos_i, pol: str | None) -> np.ndarray:
    """Reflected power fraction R: 1 at total internal reflection; otherwise 0
    without Fresnel, else Fresnel's (a slit: its thin gap's, body against ambient)."""
    if pol is None:
        return np.where(tir, 1.0, 0.0)
    R = np.where(
        slit,
        thin_gap_reflectance(nb, n_amb, cos_i, pol),
        reflectance(n1, n2, np.clip(cos_i, 0, 1), pol),
    )
    return np.where(tir, 1.0, R)


def _log_events(log: dict[str, list], rays: _Rays, X, surf: _Surface,
                opt: _Interface) -> None:  # fmt: skip
    """Append the generation's transmissions (event 0) and reflections (1; 2 when
    total) to the interaction log."""
    n1, slit, tir = opt.n1, opt.slit, opt.tir
    for mask, dout, ev, nout in (
        (opt.t_mask, opt.d_t, 0, opt.n2),
        (opt.r_mask, opt.d_r, 1, n1),
    ):
        log["n1"].append(n1[mask])
        log["n2"].append(np.where(slit[mask], n1[mask], nout[mask]))
        log["d_in"].append(rays.D[mask])
        log["normal"].append(opt.Nn[mask])
        log["d_out"].append(dout[mask])
        log["event"].append(np.where(tir[mask], 2, ev))
        log["kind"].append(surf.kind[mask])
        log["point"].append(X[mask])


def _children(rays: _Rays, X: np.ndarray, surf: _Surface, opt: _Interface,
              paths: list | None) -> _Rays:  # fmt: skip
    """The next generation from the hits at ``X``: transmitted children (weight
    W (1 - R), medium across the boundary), reflected ones (weight W R, same
    medium) and the wrong-side rays passing on undeviated; the path key of a child
    is ``KEY * MULT + 3 code + 1 (+1 reflected, +2 totally)``. A reflected Fresnel
    child gets a copy of its parent's polyline."""
    KEY, MED, W = rays.KEY, rays.MED, rays.W
    t_mask, r_mask, R = opt.t_mask, opt.r_mask, opt.R
    new_med_t = np.where(opt.slit, MED, np.where(opt.entering, surf.body, -1))
    ev_r = np.where(opt.tir, 2, 1).astype(np.uint64)
    code_u = surf.code.astype(np.uint64) * np.uint64(3)
    key_t = KEY * _MULT + code_u + np.uint64(1)
    key_r = KEY * _MULT + code_u + np.uint64(1) + ev_r
    parts = [
        (t_mask, opt.d_t, W * (1.0 - R), new_med_t, key_t),
        (r_mask, opt.d_r, W * R, MED, key_r),
        (opt.bad, rays.D, W, MED, KEY),
    ]
    PATH = rays.PATH
    if PATH is not None:
        new_path = []
        for mask, *_ in parts:
            idx = []
            for i in np.flatnonzero(mask):
                if mask is r_mask and t_mask[i]:
                    paths.append(list(paths[PATH[i]]))
                    idx.append(len(paths) - 1)
                else:
                    idx.append(PATH[i])
            new_path.append(np.array(idx, dtype=np.int64))
        PATH = np.concatenate(new_path)
    # (plain tracing: usually one non-empty part covering every ray)
    live_parts = [pt for pt in parts if np.any(pt[0])]
    if not live_parts:  # every ray ended here (absorbed)
        return rays.take(np.zeros(len(X), dtype=bool))
    if len(live_parts) == 1 and np.all(live_parts[0][0]):
        _, D, W, MED, KEY = live_parts[0]
        return _Rays(X, D, W, MED, rays.LAUNCH, KEY, rays.LAB, rays.NINT, rays.LAST,
                     PATH)  # fmt: skip
    return _Rays(
        np.concatenate([X[m] for m, *_ in live_parts]),
        np.concatenate([dd[m] for m, dd, *_ in live_parts]),
        np.concatenate([w[m] for m, _, w, *_ in live_parts]),
        np.concatenate([md[m] for m, _, _, md, _ in live_parts]),
        np.concatenate([rays.LAUNCH[m] for m, *_ in live_parts]),
        np.concatenate([k[m] for m, *_, k in live_parts]),
        np.concatenate([rays.LAB[m] for m, *_ in live_parts]),
        np.concatenate([rays.NINT[m] for m, *_ in live_parts]),
        np.concatenate([rays.LAST[m] for m, *_ in live_parts]),
        PATH,
    )


def _end_weak_and_capped(rays: _Rays, leaves: _Leaves, min_weight: float,
                         max_interactions: int) -> _Rays:  # fmt: skip
    """End the rays whose weight fell below ``min_weight`` (pruned) and those that
    reached ``max_interactions`` events (trapped); the others go on."""
    pruned = rays.W < min_weight
    capped = ~pruned & (rays.NINT >= max_interactions)
    leaves.emit(rays, pruned, PRUNED)
    leaves.emit(rays, capped, TRAPPED)
    alive = ~pruned & ~capped
    return rays if np.all(alive) else rays.take(alive)


def _result(
    leaves: _Leaves,
    n: int,
    counts: dict[str, int],
    t0: float,
    log: dict[str, list] | None,
    paths: list | None,
) -> TraceResult:
    """The leaves sorted by launched ray and path key, with the counters, the
    status (``leaked`` when a ray lost its medium), the log and the polylines."""
    cat = leaves.cat
    outcome = cat("outcome", dtype=np.int64)
    labels = cat("lab", dtype=np.int64)
    launch = cat("launch", dtype=np.int64)
    order = np.lexsort((cat("key", dtype=np.uint64), launch))
    res = TraceResult(
        launch=launch[order],
        key=cat("key", dtype=np.uint64)[order],
        weight=cat("weight")[order],
        outcome=outcome[order],
        x_screen=cat("x")[order],
        end_point=cat("pt", (2,))[order],
        end_dir=cat("dir", (2,))[order],
        labels=labels[order],
        family=_families(labels, outcome)[order],
        n_interactions=cat("nint", dtype=np.int64)[order],
        n_launched=n,
        n_events=counts["events"],
        n_tests=counts["tests"],
        n_passes=counts["passes"],
        wall_time_s=time.perf_counter() - t0,
        n_grazing=counts["grazing"],
    )
    n_leak = int(np.sum(res.outcome == LEAKED))
    if n_leak:
        res.status = "leaked"
        res.message = (
            f"{n_leak} ray(s) lost track of their medium (a ray inside a body found no "
            "boundary, or met a boundary from the wrong side); their power is counted "
            "as 'leaked' in the ledger"
        )
    if log is not None:
        res.interactions = {
            k: (np.concatenate(v) if v else np.zeros((0,))) for k, v in log.items()
        }
    if paths is not None:
        leaf_path = cat("path", dtype=np.int64)[order]
        res.paths = [np.array(paths[i]) for i in leaf_path]
    return res


def trace(
    scene: Scene | CompiledScene,
    origins: np.ndarray,
    directions: np.ndarray,
    media: np.ndarray | None = None,
    *,
    fresnel: str | None = None,
    max_interactions: int = 64,
    min_weight: float = 1e-6,
    record: bool = False,
    record_paths: bool = False,
    brute_force: bool = False,
    check_media: bool = True,
    search: str = "lines",
) -> TraceResult:
    """Trace rays through a scene until each ends (see module docstring).

    Parameters
    ----------
    scene : a :class:`Scene` (validated and compiled here) or a compiled scene.
    origins, directions : (n, 2) start points and directions (normalised here).
    media : (n,) body index each ray starts in (-1 = ambient, the default). Checked
        against the geometry when ``check_media``: a ray declared in air that starts
        inside a body is an error naming the ray.
    fresnel : None (no partial reflection; TIR still reflects), "s", "p" or
        "unpolarized".
    max_interactions : bounce cap; a ray with that many interface events still going
        ends as trapped.
    min_weight : rays whose weight falls below it end as pruned.
    record : log every interface event (n1, n2, incident and outgoing directions,
        normal used, kind) in ``result.interactions``.
    record_paths : keep the polyline of every leaf (for figures; costs memory).
    brute_force : test every segment (reference for the accelerated search); the
        same as ``search="brute"``.
    search : nearest-hit search (:mod:`optics.intersect`), all with the same answer:
        "lines" (line-space table, the default), "chunks" (bounding boxes of chunks
        of segments, the former default, kept as a reference) or "brute".

    Each pass moves every live ray to its next boundary: rays that meet none end
    (:func:`_end_unhit`); at the others the surface (:func:`_surface_at`) and the
    optics (:func:`_interface`) give the children (:func:`_children`); weak and
    capped rays end (:func:`_end_weak_and_capped`).
    """
    t0 = time.perf_counter()
    pol = check_polarisation(fresnel)
    if int(max_interactions) < 1:
        raise OpticsInputError(f"max_interactions must be >= 1, got {max_interactions}")
    if not (0 <= float(min_weight) < 1):
        raise OpticsInputError(f"min_weight must be in [0, 1), got {min_weight}")
    cs = scene if isinstance(scene, CompiledScene) else compile_scene(scene)
    rays = _launched_rays(cs, origins, directions, media, check_media, record_paths)
    n = len(rays.P)
    tmin = 1e-9 * cs.scale
    leaves = _Leaves()
    log: dict[str, list] | None = {k: [] for k in LOG_FIELDS} if record else None
    paths = [[rays.P[i].copy()] for i in range(n)] if record_paths else None
    counts = {"events": 0, "grazing": 0, "tests": 0, "passes": 0}
    if search not in SEARCHES:
        raise OpticsInputError(
            f"search must be one of {tuple(SEARCHES)}, got {search!r}"
        )
    nearest = intersect_brute if brute_force else SEARCHES[search]
    if nearest is intersect_lines:  # one table for every pass, sized for this fan
        nearest = partial(intersect_lines, table=cs.line_table_for(n))
    while len(rays.P):
        counts["passes"] += 1
        hits = nearest(cs, rays.P, rays.D, rays.LAST, tmin)
        counts["tests"] += hits.tests
        nohit = hits.seg < 0
        if np.any(nohit):
            _end_unhit(cs, rays, nohit, leaves, paths)
        keep = ~nohit
        if not np.any(keep):
            break
        if not np.all(keep):
            rays = rays.take(keep)
        j = hits.seg[keep]
        s = np.clip(hits.s[keep], 0.0, 1.0)
        X = rays.P + hits.t[keep][:, None] * rays.D
        if paths is not None:
            for i in range(len(X)):
                paths[rays.PATH[i]].append(X[i].copy())
        surf = _surface_at(cs, j, s, X)
        rays.NINT = rays.NINT + 1
        rays.LAB = rays.LAB | surf.lab
        counts["events"] += len(j)
        rays.P = X
        rays.LAST = j
        leaves.emit(rays, surf.kind == OPAQUE, ABSORBED)
        opt = _interface(cs, rays, surf, pol)
        counts["grazing"] += int(opt.bad.sum())
        if log is not None:
            _log_events(log, rays, X, surf, opt)
        rays = _children(rays, X, surf, opt, paths)
        rays = _end_weak_and_capped(rays, leaves, min_weight, max_interactions)
    return _result(leaves, n, counts, t0, log, paths)
