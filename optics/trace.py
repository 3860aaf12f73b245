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

import numpy as np

from optics.errors import OpticsInputError
from optics.fresnel import check_polarisation, reflectance, thin_gap_reflectance
from optics.intersect import intersect, intersect_brute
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
    brute_force : test every segment (reference for the accelerated search).
    """
    t0 = time.perf_counter()
    pol = check_polarisation(fresnel)
    if int(max_interactions) < 1:
        raise OpticsInputError(f"max_interactions must be >= 1, got {max_interactions}")
    if not (0 <= float(min_weight) < 1):
        raise OpticsInputError(f"min_weight must be in [0, 1), got {min_weight}")
    cs = scene if isinstance(scene, CompiledScene) else compile_scene(scene)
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
    W = np.ones(n)
    LAUNCH = np.arange(n)
    KEY = np.zeros(n, dtype=np.uint64)
    LAB = np.zeros(n, dtype=np.int64)
    NINT = np.zeros(n, dtype=np.int64)
    LAST = np.full(n, -1, dtype=np.int64)
    M = cs.n_segments
    tmin = 1e-9 * cs.scale
    n_amb = cs.n_ambient
    leaves: dict[str, list] = {
        k: []
        for k in (
            "launch",
            "key",
            "weight",
            "outcome",
            "x",
            "pt",
            "dir",
            "lab",
            "nint",
            "path",
        )
    }
    log: dict[str, list] = {
        k: [] for k in ("n1", "n2", "d_in", "normal", "d_out", "event", "kind", "point")
    }
    paths_pts: list[list[np.ndarray]] | None = (
        [[P[i].copy()] for i in range(n)] if record_paths else None
    )
    PATH = np.arange(n) if record_paths else None
    n_events = 0
    n_grazing = 0
    n_tests = 0
    n_passes = 0

    def emit(mask, outcome, x=None):
        if not np.any(mask):
            return
        leaves["launch"].append(LAUNCH[mask])
        key = KEY[mask] * _MULT + np.uint64(1000 + outcome)
        leaves["key"].append(key)
        leaves["weight"].append(W[mask])
        leaves["outcome"].append(np.full(int(mask.sum()), outcome))
        leaves["x"].append(np.full(int(mask.sum()), np.nan) if x is None else x[mask])
        leaves["pt"].append(P[mask])
        leaves["dir"].append(D[mask])
        leaves["lab"].append(LAB[mask])
        leaves["nint"].append(NINT[mask])
        if PATH is not None:
            leaves["path"].append(PATH[mask])

    while len(P):
        n_passes += 1
        hits = (intersect_brute if brute_force else intersect)(cs, P, D, LAST, tmin)
        n_tests += hits.tests
        j = hits.seg
        nohit = j < 0
        if np.any(nohit):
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
            if paths_pts is not None:
                far = 2.0 * cs.scale
                for i in np.flatnonzero(nohit):
                    if on_screen[i]:
                        end = np.array([xs[i], cs.screen_y])
                    else:
                        end = P[i] + far * D[i]
                    paths_pts[PATH[i]].append(end)
            emit(on_screen, SCREEN, xs)
            emit(amb & ~on_screen & (D[:, 1] > 0), REFLECTED)
            emit(amb & ~on_screen & (D[:, 1] <= 0), ESCAPED)
            emit(leak, LEAKED)
        keep = ~nohit
        if not np.any(keep):
            break
        if not np.all(keep):
            P, D, W, MED, LAUNCH, KEY, LAB, NINT = (
                a[keep] for a in (P, D, W, MED, LAUNCH, KEY, LAB, NINT)
            )
            j = j[keep]
            s = np.clip(hits.s[keep], 0.0, 1.0)
            X = P + hits.t[keep][:, None] * D
        else:
            s = np.clip(hits.s, 0.0, 1.0)
            X = P + hits.t[:, None] * D
        if PATH is not None:
            PATH = PATH[keep]
            for i in range(len(X)):
                paths_pts[PATH[i]].append(X[i].copy())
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
            # cubic Hermite normal angle: continuous normal and curvature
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
            rad = (X[is_circ] - cs.circ_center[qc[is_circ]]) / cs.circ_radius[
                qc[is_circ]
            ][:, None]
            rad /= np.hypot(rad[:, 0], rad[:, 1])[:, None]
            Nint[is_circ] = rad
            Fac[is_circ] = rad
        Nint /= np.hypot(Nint[:, 0], Nint[:, 1])[:, None]
        NINT = NINT + 1
        LAB = LAB | lab
        n_events += len(j)
        P = X
        LAST = j
        # absorbed by opaque parts
        absorbed = kind == OPAQUE
        emit(absorbed, ABSORBED)
        slit = kind == SLIT
        refr = ~absorbed & ~slit
        entering = refr & (_dot(D, Fac) < 0)
        nb = cs.n_body[np.clip(body, 0, None)]
        expected = np.where(entering | slit, np.where(slit, body, -1), body)
        # met from the wrong side: a tangential touch at a vertex (a ray running
        # along a boundary); it passes on undeviated
        bad = ~absorbed & (MED != expected)
        n_grazing += int(bad.sum())
        go = ~absorbed & ~bad
        n1 = np.where(entering, n_amb, nb)
        n2 = np.where(refr & ~entering, n_amb, nb)
        # normal pointing back into the incident medium
        sgn = np.where(_dot(D, Fac) < 0, 1.0, -1.0)[:, None]
        Nn = np.where(slit[:, None], Fac, Nint) * sgn
        Fn = Fac * sgn
        cos_i = -_dot(D, Nn)
        use_f = cos_i <= 0
        Nn[use_f] = Fn[use_f]
        cos_i = -_dot(D, Nn)
        # critical angle test: body index against the gap index for slits
        eta = np.where(slit, nb / n_amb, n1 / n2)
        sin2_t = eta**2 * (1.0 - cos_i**2)
        tir = sin2_t >= 1.0
        cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, None))
        e_r = np.where(slit, 1.0, n1 / n2)
        c_r = np.where(slit, cos_i, cos_t)
        d_t = e_r[:, None] * D + (e_r * cos_i - c_r)[:, None] * Nn
        d_r = D + 2 * cos_i[:, None] * Nn
        # the smoothed normal sent a ray to the wrong side of the facet: use the
        # facet normal there
        wrong = go & ~slit & ~tir & (_dot(d_t, Fn) > 0)
        wrong |= go & (_dot(d_r, Fn) < 0)
        if np.any(wrong):
            Nw = Fn[wrong]
            ci = -_dot(D[wrong], Nw)
            s2 = eta[wrong] ** 2 * (1.0 - ci**2)
            ct = np.sqrt(np.clip(1.0 - s2, 0.0, None))
            er = e_r[wrong]
            cr = np.where(slit[wrong], ci, ct)
            d_t[wrong] = er[:, None] * D[wrong] + (er * ci - cr)[:, None] * Nw
            d_r[wrong] = D[wrong] + 2 * ci[:, None] * Nw
            Nn[wrong] = Nw
            cos_i[wrong] = ci
            tir[wrong] = s2 >= 1.0
        if pol is None:
            R = np.where(tir, 1.0, 0.0)
        else:
            R = np.where(
                slit,
                thin_gap_reflectance(nb, n_amb, cos_i, pol),
                reflectance(n1, n2, np.clip(cos_i, 0, 1), pol),
            )
            R = np.where(tir, 1.0, R)
        d_t /= np.hypot(d_t[:, 0], d_t[:, 1])[:, None]
        d_r /= np.hypot(d_r[:, 0], d_r[:, 1])[:, None]
        t_mask = go & ~tir & (R < 1.0)
        r_mask = go & (R > 0.0)
        if record:
            for mask, dout, ev, nout in (
                (t_mask, d_t, 0, n2),
                (r_mask, d_r, 1, n1),
            ):
                log["n1"].append(n1[mask])
                log["n2"].append(np.where(slit[mask], n1[mask], nout[mask]))
                log["d_in"].append(D[mask])
                log["normal"].append(Nn[mask])
                log["d_out"].append(dout[mask])
                log["event"].append(np.where(tir[mask], 2, ev))
                log["kind"].append(kind[mask])
                log["point"].append(X[mask])
        new_med_t = np.where(slit, MED, np.where(entering, body, -1))
        ev_r = np.where(tir, 2, 1).astype(np.uint64)
        code_u = code.astype(np.uint64) * np.uint64(3)
        key_t = KEY * _MULT + code_u + np.uint64(1)
        key_r = KEY * _MULT + code_u + np.uint64(1) + ev_r
        parts = [
            (t_mask, d_t, W * (1.0 - R), new_med_t, key_t),
            (r_mask, d_r, W * R, MED, key_r),
            (bad, D, W, MED, KEY),
        ]
        if PATH is not None:
            # a reflected Fresnel child gets a copy of its parent's path
            new_path = []
            for mask, *_ in parts:
                idx = []
                for i in np.flatnonzero(mask):
                    if mask is r_mask and t_mask[i]:
                        paths_pts.append(list(paths_pts[PATH[i]]))
                        idx.append(len(paths_pts) - 1)
                    else:
                        idx.append(PATH[i])
                new_path.append(np.array(idx, dtype=np.int64))
            PATH = np.concatenate(new_path)
        # (plain tracing: usually one non-empty part covering every ray)
        live_parts = [pt for pt in parts if np.any(pt[0])]
        if len(live_parts) == 1 and np.all(live_parts[0][0]):
            _, D, W, MED, KEY = live_parts[0]
            P = X
        else:
            P = np.concatenate([X[m] for m, *_ in live_parts])
            D = np.concatenate([dd[m] for m, dd, *_ in live_parts])
            W = np.concatenate([w[m] for m, _, w, *_ in live_parts])
            MED = np.concatenate([md[m] for m, _, _, md, _ in live_parts])
            KEY = np.concatenate([k[m] for m, *_, k in live_parts])
            LAUNCH = np.concatenate([LAUNCH[m] for m, *_ in live_parts])
            LAB = np.concatenate([LAB[m] for m, *_ in live_parts])
            NINT = np.concatenate([NINT[m] for m, *_ in live_parts])
            LAST = np.concatenate([LAST[m] for m, *_ in live_parts])
        pruned = W < min_weight
        capped = ~pruned & (NINT >= max_interactions)
        emit(pruned, PRUNED)
        emit(capped, TRAPPED)
        alive = ~pruned & ~capped
        if not np.all(alive):
            P, D, W, MED, LAUNCH, KEY, LAB, NINT, LAST = (
                a[alive] for a in (P, D, W, MED, LAUNCH, KEY, LAB, NINT, LAST)
            )
        else:
            alive = slice(None)
        if PATH is not None:
            PATH = PATH[alive]

    def cat(name, shape=(), dtype=float):
        v = leaves[name]
        return np.concatenate(v) if v else np.zeros((0, *shape), dtype=dtype)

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
        n_events=n_events,
        n_tests=n_tests,
        n_passes=n_passes,
        wall_time_s=time.perf_counter() - t0,
        n_grazing=n_grazing,
    )
    n_leak = int(np.sum(res.outcome == LEAKED))
    if n_leak:
        res.status = "leaked"
        res.message = (
            f"{n_leak} ray(s) lost track of their medium (a ray inside a body found no "
            "boundary, or met a boundary from the wrong side); their power is counted "
            "as 'leaked' in the ledger"
        )
    if record:
        res.interactions = {
            k: (np.concatenate(v) if v else np.zeros((0,))) for k, v in log.items()
        }
    if paths_pts is not None:
        leaf_path = cat("path", dtype=np.int64)[order]
        res.paths = [np.array(paths_pts[i]) for i in leaf_path]
    return res
