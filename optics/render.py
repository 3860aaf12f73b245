"""Caustic rasters: a cross-section, a laser profile and a screen in, irradiance per
camera pixel out (the pipeline's entry points).

The section (mm) opens upward; the sheet (profile I0(x - center_mm)) starts above the
section and travels toward -y; the screen lies ``screen_distance_mm`` below the lowest
point where the section's boundary meets the sheet axis x = center_mm. Irradiance is
in the profile's intensity unit, so that ``Σ irradiance · pixel width`` is the power
(intensity·mm) that reached the raster: the ledger's ``transmitted`` when the raster
covers every screen hit.

Pair matching: leaf ``a`` of ray ``i`` and leaf ``b`` of ray ``i + 1`` with the same
path key (same pieces met, same choices, same outcome) share interval ``i``: its power
``Π_i (w_a + w_b) / 2`` is spread between their screen points. A leaf without a partner
on one side (a path boundary between the two rays) keeps its half ``Π_i w_a / 2`` as a
point deposit, so the raster's power equals the ledger's transmitted power exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from optics.errors import OpticsInputError
from optics.geometry import as_polygon, oriented_ccw
from optics.horseshoe import Section, full_section, label_section, lowest_point_on_axis
from optics.ledger import FluxLedger, ledger
from optics.scene import SLIT, OpaqueBody, PolygonBody, Scene, Slit, compile_scene
from optics.screen import deposit_pairs, deposit_points, gaussian_blur, pixel_edges
from optics.source import RayFan, fan_at, make_profile, ray_fan
from optics.trace import FAMILY_NAMES, SCREEN, TraceResult, trace

METHODS = ("pairs", "histogram")


@dataclass
class RasterResult:
    """One raster.

    Attributes
    ----------
    x_edges_mm, x_centers_mm : pixel edges (n + 1,) and centres (n,), screen frame.
    irradiance : (n,) pixel-averaged irradiance (profile intensity units).
    family_irradiance : family name -> (n,) irradiance of that path family.
    ledger : the trace's :class:`FluxLedger` (intensity·mm).
    raster_power : Σ irradiance · width (intensity·mm).
    n_rays : rays launched; n_leaves, n_events : leaves and interface events.
    timings : seconds for "trace", "deposit", "total".
    method : "pairs" or "histogram".
    screen_y_mm, source_y_mm : heights of the screen and of the launch line.
    status, message : "ok", or what went wrong (e.g. leaked rays).
    """

    x_edges_mm: np.ndarray
    x_centers_mm: np.ndarray
    irradiance: np.ndarray
    family_irradiance: dict
    ledger: FluxLedger
    raster_power: float
    n_rays: int
    n_leaves: int
    n_events: int
    n_tests: int
    timings: dict
    method: str
    screen_y_mm: float
    source_y_mm: float
    status: str = "ok"
    message: str = ""
    trace_result: TraceResult | None = field(default=None, repr=False)
    fan: RayFan | None = field(default=None, repr=False)


def build_section(
    geometry: object,
    *,
    half_section: bool = False,
    fold: str = "bonded",
    name: str = "geometry",
) -> Section:
    """A :class:`Section` from a Section, a full closed polygon or (``half_section``) a
    solver half outline, all in mm."""
    if isinstance(geometry, Section):
        return geometry
    if half_section:
        # compile_scene validates the mirrored polygon: do not do it twice
        return full_section(geometry, fold=fold, name=name, validate=False)
    poly = oriented_ccw(as_polygon(geometry, name))
    labels, sw = label_section(poly)
    return Section(poly, labels, None, sw, 0.0)


def make_scene(
    section: Section,
    n: float,
    *,
    screen_distance_mm: float,
    center_mm: float = 0.0,
    opaque: Sequence[np.ndarray] = (),
    n_ambient: float = 1.0,
    screen_y_mm: float | None = None,
) -> Scene:
    """The scene of one section: body, optional slit, plates, screen below it
    (``screen_distance_mm`` below the section's lowest point on the sheet axis, or
    at the absolute height ``screen_y_mm`` when given)."""
    d = float(screen_distance_mm)
    if not np.isfinite(d) or d <= 0:
        raise OpticsInputError(
            f"screen_distance_mm must be > 0 (the screen lies below the sample), got "
            f"{screen_distance_mm!r}"
        )
    low = lowest_point_on_axis(section.polygon, float(center_mm))
    if low is None:
        low = float(section.polygon[:, 1].min())
    all_y = [section.polygon[:, 1].min()] + [
        np.min(np.asarray(o)[:, 1]) for o in opaque
    ]
    screen_y = low - d if screen_y_mm is None else float(screen_y_mm)
    if not screen_y < min(all_y):
        raise OpticsInputError(
            f"the screen at y = {screen_y:.6g} (screen_distance_mm = {d}, screen_y_mm "
            f"= {screen_y_mm}) is not below the lowest part of the scene (y = "
            f"{min(all_y):.6g}); increase the distance"
        )
    return Scene(
        bodies=[PolygonBody(section.polygon, n, "section", labels=section.labels)],
        slits=[] if section.slit is None else [Slit(section.slit, 0, "fold slit")],
        opaque=[OpaqueBody(o, f"opaque {k}") for k, o in enumerate(opaque)],
        n_ambient=n_ambient,
        screen_y=screen_y,
    )


def raster_from_trace(
    res: TraceResult,
    fan: RayFan,
    edges: np.ndarray,
    method: str = "pairs",
) -> tuple[np.ndarray, dict]:
    """Pixel powers (total and per family) of a traced fan (see module docstring)."""
    if method not in METHODS:
        raise OpticsInputError(f"method must be one of {METHODS}, got {method!r}")
    scr = res.outcome == SCREEN
    fam = res.family
    npx = len(edges) - 1
    pi = fan.interval_power
    fam_pow = {name: np.zeros(npx) for name in FAMILY_NAMES}
    if method == "histogram":
        p = fan.ray_power[res.launch] * res.weight
        for f, name in enumerate(FAMILY_NAMES):
            m = scr & (fam == f)
            if np.any(m):
                fam_pow[name] = deposit_points(res.x_screen[m], p[m], edges)
        return sum(fam_pow.values()), fam_pow
    # leaves sorted by (key, launch): partners are neighbours with launch differing by 1
    idx, a, b, has_left, has_right = _partners(res)
    k = res.launch[a]
    ppair = pi[k] * 0.5 * (res.weight[a] + res.weight[b])
    pi_left = np.r_[0.0, pi]  # Π_{i-1} for ray i
    pi_right = np.r_[pi, 0.0]  # Π_i for ray i
    li = res.launch[idx]
    pdelta = (
        0.5
        * res.weight[idx]
        * (
            np.where(has_left[idx], 0.0, pi_left[li])
            + np.where(has_right[idx], 0.0, pi_right[li])
        )
    )
    for f, name in enumerate(FAMILY_NAMES):
        mp = fam[a] == f
        md = (fam[idx] == f) & (pdelta > 0)
        if not (np.any(mp) or np.any(md)):
            continue
        fam_pow[name] = deposit_pairs(
            res.x_screen[a[mp]], res.x_screen[b[mp]], ppair[mp], edges
        ) + deposit_points(res.x_screen[idx[md]], pdelta[md], edges)
    return sum(fam_pow.values()), fam_pow


def _partners(res: TraceResult):
    """Screen leaves, and which of them have a same-path partner on the next (right)
    and previous (left) ray."""
    idx = np.flatnonzero(res.outcome == SCREEN)
    order = idx[np.lexsort((res.launch[idx], res.key[idx]))]
    la, ke = res.launch[order], res.key[order]
    pair = (ke[1:] == ke[:-1]) & (la[1:] == la[:-1] + 1)
    a, b = order[:-1][pair], order[1:][pair]
    has_right = np.zeros(len(res.launch), bool)
    has_left = np.zeros(len(res.launch), bool)
    has_right[a] = True
    has_left[b] = True
    return idx, a, b, has_left, has_right


def broken_intervals(res: TraceResult, fan: RayFan, tol: float) -> np.ndarray:
    """Intervals whose two rays followed different paths (a corner, a path family
    boundary, the onset of TIR) and whose unmatched power exceeds ``tol`` times the
    launched power."""
    idx, _, _, has_left, has_right = _partners(res)
    pi = fan.interval_power
    n_int = len(pi)
    li = res.launch[idx]
    thr = tol * max(fan.power, 1e-300)
    right = idx[(~has_right[idx]) & (li < n_int)]
    right = right[0.5 * pi[res.launch[right]] * res.weight[right] > thr]
    left = idx[(~has_left[idx]) & (li > 0)]
    left = left[0.5 * pi[res.launch[left] - 1] * res.weight[left] > thr]
    return np.unique(np.r_[res.launch[right], res.launch[left] - 1])


def merge_traces(
    a: TraceResult, xa: np.ndarray, b: TraceResult, xb: np.ndarray
) -> tuple[TraceResult, np.ndarray]:
    """Leaves of two traces of one scene as a single fan ordered by abscissa."""
    x = np.r_[xa, xb]
    order = np.argsort(x, kind="stable")
    rank = np.empty(len(x), dtype=np.int64)
    rank[order] = np.arange(len(x))
    launch = np.r_[rank[a.launch], rank[len(xa) + b.launch]]
    cat = {
        f: np.concatenate([getattr(a, f), getattr(b, f)])
        for f in (
            "key",
            "weight",
            "outcome",
            "x_screen",
            "end_point",
            "end_dir",
            "labels",
            "family",
            "n_interactions",
        )
    }
    status = a.status if a.status != "ok" else b.status
    msg = a.message or b.message
    res = TraceResult(
        launch=launch,
        **cat,
        n_launched=a.n_launched + b.n_launched,
        n_events=a.n_events + b.n_events,
        n_tests=a.n_tests + b.n_tests,
        n_passes=a.n_passes + b.n_passes,
        wall_time_s=a.wall_time_s + b.wall_time_s,
        n_grazing=a.n_grazing + b.n_grazing,
        status=status,
        message=msg,
    )
    return res, x[order]


def _with_corner_rays(fan, profile, cs, y0, center_mm):
    """The fan plus two rays straddling the abscissa of every corner vertex (the
    first vertex of every smooth piece)."""
    x_rel = fan.x - float(center_mm)
    prv = np.r_[-1, cs.piece[:-1]]
    first = (cs.piece != prv) & (cs.kind != SLIT)
    xs = np.unique(cs.A[first, 0]) - float(center_mm)
    eps = 1e-7 * cs.scale
    add = np.r_[xs - eps, xs + eps]
    add = add[(add > x_rel[0]) & (add < x_rel[-1])]
    if len(add) == 0:
        return fan
    return fan_at(profile, np.unique(np.r_[x_rel, add]), y0, center_mm)


def render_raster(
    geometry: object,
    profile_x_mm: object,
    profile_I: object,
    *,
    n: float,
    screen_distance_mm: float,
    x_edges_mm: object | None = None,
    x_range: tuple[float, float, int] | None = None,
    n_rays: int = 2048,
    fresnel: str | None = None,
    blur_mm: float = 0.0,
    center_mm: float = 0.0,
    half_section: bool = False,
    fold: str = "bonded",
    method: str = "pairs",
    max_interactions: int = 64,
    min_weight: float = 1e-4,
    opaque: Sequence[np.ndarray] = (),
    n_ambient: float = 1.0,
    refine_levels: int = 4,
    refine_tol: float = 1e-8,
    sampling: str = "uniform",
    corner_rays: bool = True,
    screen_y_mm: float | None = None,
    keep_trace: bool = False,
    search: str = "lines",
) -> RasterResult:
    """Ray-trace one cross-section into a screen raster.

    Parameters
    ----------
    geometry : full closed boundary (m, 2) in mm, a :class:`Section`, or with
        ``half_section=True`` the solver's half outline scaled to mm.
    profile_x_mm, profile_I : the laser profile (x relative to the sheet centre).
    n : refractive index of the section; ``n_ambient`` of the surroundings.
    screen_distance_mm : screen distance below the section's lowest point on the axis.
    screen_y_mm : absolute screen height instead (a history keeps the first state's
        screen: the experiment measures the distance once, at the start).
    x_edges_mm or x_range : camera pixels (edges, or (x_min, x_max, n_pixels)); when
        both are None the raster spans every screen hit with 512 pixels.
    n_rays : rays in the fan; fresnel : None, "s", "p", "unpolarized".
    blur_mm : Gaussian blur (standard deviation) applied to the pixel raster.
    fold : "bonded" or "slit" for a closed self-contact fold (half sections).
    method : "pairs" (pair deposition) or "histogram".
    max_interactions, min_weight : bounce cap and pruning weight (Fresnel children
        below ``min_weight`` of their launched power end as "pruned" in the ledger).
    opaque : opaque polygons (mm), e.g. the plates.
    refine_levels, refine_tol : bisect intervals whose two rays took different paths
        (corners, family boundaries, TIR onset) up to ``refine_levels`` times while
        their unmatched power exceeds ``refine_tol`` x launched power; this shrinks
        the point-deposited power at path boundaries by 2^-levels.
    sampling : "uniform" rays, or "power" (denser where the laser is bright).
    corner_rays : add a ray just left and just right of every corner vertex under the
        sheet, so the path boundaries of directly lit corners fall between two rays
        a hair apart (the bisection refinement handles the hidden ones).
    search : the tracer's nearest-hit search ("lines", "chunks" or "brute"; same
        rasters, see :func:`optics.trace.trace`).
    """
    t0 = time.perf_counter()
    # validate the cheap options before any tracing
    if method not in METHODS:
        raise OpticsInputError(f"method must be one of {METHODS}, got {method!r}")
    if not (np.isfinite(float(blur_mm)) and float(blur_mm) >= 0):
        raise OpticsInputError(f"blur_mm must be >= 0, got {blur_mm!r}")
    if x_edges_mm is not None or x_range is not None:
        pixel_edges(x_edges_mm, x_range)
    section = build_section(geometry, half_section=half_section, fold=fold)
    profile = make_profile(profile_x_mm, profile_I, "laser profile")
    scene = make_scene(
        section,
        n,
        screen_distance_mm=screen_distance_mm,
        center_mm=center_mm,
        opaque=opaque,
        n_ambient=n_ambient,
        screen_y_mm=screen_y_mm,
    )
    cs = compile_scene(scene)
    span = cs.bounds[3] - cs.bounds[1]
    y0 = cs.bounds[3] + 0.05 * max(span, 1e-9)
    fan = ray_fan(profile, n_rays, y0, center_mm, sampling)
    if corner_rays:
        fan = _with_corner_rays(fan, profile, cs, y0, center_mm)
    t1 = time.perf_counter()

    def run(f):
        return trace(
            cs,
            f.origins,
            f.directions,
            fresnel=fresnel,
            max_interactions=max_interactions,
            min_weight=min_weight,
            check_media=False,  # the launch line lies above every part of the scene
            search=search,
        )

    res = run(fan)
    x_rel = fan.x - float(center_mm)
    for _ in range(int(refine_levels)):
        broken = broken_intervals(res, fan, refine_tol)
        if len(broken) == 0:
            break
        x_new = 0.5 * (x_rel[broken] + x_rel[broken + 1])
        sub = fan_at(profile, x_new, y0, center_mm) if len(x_new) > 1 else None
        if sub is None:  # a single new ray: fan_at needs two abscissae
            sub = RayFan(x_new + float(center_mm), y0, np.zeros(0), np.zeros(1))
        res, x_rel = merge_traces(res, x_rel, run(sub), x_new)
        fan = fan_at(profile, x_rel, y0, center_mm)
    t2 = time.perf_counter()
    if x_edges_mm is None and x_range is None:
        xs = res.x_screen[res.outcome == SCREEN]
        if len(xs) == 0:
            raise OpticsInputError(
                "no ray reached the screen; give x_range or x_edges_mm explicitly"
            )
        pad = 0.02 * max(float(np.ptp(xs)), 1e-6)
        x_range = (float(xs.min()) - pad, float(xs.max()) + pad, 512)
    edges = pixel_edges(x_edges_mm, x_range)
    pix, fam_pix = raster_from_trace(res, fan, edges, method)
    width = np.diff(edges)
    irr = gaussian_blur(pix / width, edges, blur_mm)
    fam_irr = {k: gaussian_blur(v / width, edges, blur_mm) for k, v in fam_pix.items()}
    t3 = time.perf_counter()
    return RasterResult(
        x_edges_mm=edges,
        x_centers_mm=0.5 * (edges[1:] + edges[:-1]),
        irradiance=irr,
        family_irradiance=fam_irr,
        ledger=ledger(res, fan.ray_power),
        raster_power=float(np.sum(irr * width)),
        n_rays=int(len(fan.x)),
        n_leaves=len(res.launch),
        n_events=res.n_events,
        n_tests=res.n_tests,
        timings={
            "setup": t1 - t0,
            "trace": t2 - t1,
            "deposit": t3 - t2,
            "total": t3 - t0,
        },
        method=method,
        screen_y_mm=float(cs.screen_y),
        source_y_mm=float(y0),
        status=res.status,
        message=res.message,
        trace_result=res if keep_trace else None,
        fan=fan if keep_trace else None,
    )


@dataclass
class RasterHistory:
    """Rasters of a sequence of states: ``irradiance`` (n_states, n_pixels), stacked
    in the order given (loading steps); ``np.asarray(history)`` is that array."""

    x_edges_mm: np.ndarray
    x_centers_mm: np.ndarray
    irradiance: np.ndarray
    results: list[RasterResult]
    wall_time_s: float

    def __array__(self, dtype=None, copy=None):
        return self.irradiance if dtype is None else self.irradiance.astype(dtype)


def render_history(
    geometries: Sequence[object],
    profile_x_mm: object,
    profile_I: object,
    *,
    progress: Callable[[int, int], None] | None = None,
    **kwargs,
) -> RasterHistory:
    """One raster per state (same pixels for all; see :func:`render_raster` for the
    keyword arguments). Without explicit pixels the first state's automatic range is
    used for every state; the screen stays where the first state puts it (as in the
    experiment, where its distance is measured once). ``progress(i, n)`` is called
    after each state."""
    t0 = time.perf_counter()
    if len(geometries) == 0:
        raise OpticsInputError("render_history: no geometries given")
    results = []
    for i, g in enumerate(geometries):
        r = render_raster(g, profile_x_mm, profile_I, **kwargs)
        if i == 0:
            if kwargs.get("x_edges_mm") is None and kwargs.get("x_range") is None:
                kwargs = {**kwargs, "x_edges_mm": r.x_edges_mm}
            if kwargs.get("screen_y_mm") is None:
                kwargs = {**kwargs, "screen_y_mm": r.screen_y_mm}
        results.append(r)
        if progress is not None:
            progress(i + 1, len(geometries))
    e = results[0].x_edges_mm
    return RasterHistory(
        x_edges_mm=e,
        x_centers_mm=results[0].x_centers_mm,
        irradiance=np.vstack([r.irradiance for r in results]),
        results=results,
        wall_time_s=time.perf_counter() - t0,
    )


def ray_paths(
    geometry: object,
    profile_x_mm: object,
    profile_I: object,
    *,
    n: float,
    screen_distance_mm: float,
    n_rays: int = 80,
    fresnel: str | None = None,
    center_mm: float = 0.0,
    half_section: bool = False,
    fold: str = "bonded",
    max_interactions: int = 64,
    min_weight: float = 1e-3,
) -> tuple[Section, Scene, TraceResult]:
    """A small fan traced with its polylines kept (``result.paths``, one per leaf,
    ordered like the leaves) for figures of rays coloured by family."""
    section = build_section(geometry, half_section=half_section, fold=fold)
    profile = make_profile(profile_x_mm, profile_I, "laser profile")
    scene = make_scene(
        section, n, screen_distance_mm=screen_distance_mm, center_mm=center_mm
    )
    cs = compile_scene(scene)
    y0 = cs.bounds[3] + 0.05 * (cs.bounds[3] - cs.bounds[1])
    fan = ray_fan(profile, n_rays, y0, center_mm)
    res = trace(
        cs,
        fan.origins,
        fan.directions,
        fresnel=fresnel,
        max_interactions=max_interactions,
        min_weight=min_weight,
        record_paths=True,
        check_media=False,
    )
    return section, scene, res
