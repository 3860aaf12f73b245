"""Bead image of an unfolded sample: bead detection and the width of the bead-free scar.

Detection (small bright beads on a dark background). The image I is smoothed with a
Gaussian of ``sigma_px`` (matched to the bead size); a bead is a local maximum of the
smoothed image ``I_s`` over a (2 r + 1)^2 window, r = ``min_separation_px``, with

    I_s - B(u, v) >= k_sigma * sigma_n(u, v),

B the local background and ``sigma_n`` the local noise (:func:`local_background`): in
tiles of ``background_px`` (many beads wide, small against the variation of the
illumination) B is the mode of I_s (the background pixels form its sharpest peak,
however many beads cover the rest, where the median moves into the beads' light) and
``sigma_n`` the robust spread of the pixels darker than B (beads only add light, so
those are background), interpolated between tile centres. A global B and sigma_n would
take an illumination gradient for noise. Positions are refined by a Gaussian vertex
through the three samples at the maximum in each axis.

The scar is free of beads, so its edges lie one bead radius R inside the band free of
bead centres; R is the equivalent-disc radius ``sqrt(2) s`` of the beads' spots
(:func:`bead_radius`).

Scar width. The scar runs along z (image rows for ``scar_direction = "vertical"``,
columns for ``"horizontal"``); across it (coordinate u) the bead density drops over a
band. Its centre line ``u = c + slope * z`` is first the tilt and offset whose band (of
the whole-image half-depth width w0) holds the fewest beads, then refined by a
straight-line fit to the band midpoints of the windows. Across the straightened scar,
in a window of length H along z, beads are a Poisson process of rate ``rho H`` per px
outside the band and ``f rho H`` inside (``f`` = ``depleted_fraction``: a few stray
beads are allowed). Among intervals [u_i, u_j] between beads that contain the centre
line, the band maximizes the log-likelihood ratio

    Lambda = (1 - f) rho H (u_j - u_i) + n_in log f,   n_in = j - i - 1,

and counts only if ``Lambda >= min_score`` (else the width is 0: not significantly
depleted). The first bead beyond a hard edge lies an exponential distance (mean = the
local bead spacing) outside it, so each edge is placed inward of the innermost bead by
the mean spacing of the next m = ``n_spacing`` beads,
``a = u_i + (u_i - u_{i-m}) / m``, ``b = u_j - (u_{j+m} - u_j) / m``; the width is
``(b - a - 2 R) * mm_per_px`` (mm), 0 if negative. Poisson counting limits each edge
to about ``1 / (rho H)`` px, hence windows of a few mm; where the width changes along a
window the band free of beads over the whole window is its narrowest part, so the
estimate follows the window's minimum width (bias ~ |dw/dz| H / 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d, maximum_filter

from analysis.errors import ExperimentError

DIRECTIONS = ("vertical", "horizontal")
#: Smallest significance (Poisson sigmas) of the whole-image density dip of a scar: a
#: field without a scar has ~n / (2.5 s) independent smoothed columns (n columns,
#: smoothing s = 6 px), whose deepest dip passes 4 sigma with probability
#: ~n / (2.5 s) * 3e-5, ~1e-3 for the images of a few hundred columns.
MIN_DIP_SIGMA = 4.0


def read_image(path: str | Path) -> np.ndarray:
    """Read a grey or colour 8/16-bit image as float64 (colour: mean of its planes)."""
    path = Path(path)
    if not path.exists():
        raise ExperimentError(f"{path}: file not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ExperimentError(f"{path}: cannot decode this image")
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)
    return img.astype(float)


def _gauss_vertex(img: np.ndarray, v: int, u: int, axis: int) -> float:
    """Sub-pixel offset of a Gaussian through the 3 samples at (v, u) along an axis.

    ``d = (ln a - ln c) / (2 (ln a - 2 ln b + ln c))``, exact for a Gaussian peak.
    """
    n = img.shape[axis]
    k = v if axis == 0 else u
    if k == 0 or k == n - 1:
        return 0.0
    if axis == 0:
        a, b, c = img[v - 1, u], img[v, u], img[v + 1, u]
    else:
        a, b, c = img[v, u - 1], img[v, u], img[v, u + 1]
    if min(a, b, c) <= 0:
        return 0.0
    la, lb, lc = np.log(a), np.log(b), np.log(c)
    den = la - 2 * lb + lc
    if den >= 0:
        return 0.0
    return float(np.clip(0.5 * (la - lc) / den, -0.5, 0.5))


def half_sample_mode(values: np.ndarray) -> float:
    """Mode of a sample: the half-sample mode (Bickel and Fruehwirth 2006).

    The sorted sample is repeatedly cut to the half (``ceil(n / 2)`` values) of
    smallest range until at most 3 values remain; the mode is their mean (of 3, the
    mean of the closer pair). Robust to any fraction of outliers below one half that
    do not pile up into a sharper peak, unlike the median.
    """
    v = np.sort(np.asarray(values, dtype=float).ravel())
    while v.size > 3:
        m = (v.size + 1) // 2
        k = int(np.argmin(v[m - 1 :] - v[: v.size - m + 1]))
        v = v[k : k + m]
    if v.size == 3:
        v = (
            v[:2]
            if v[1] - v[0] < v[2] - v[1]
            else v[1:]
            if v[1] - v[0] > v[2] - v[1]
            else v
        )
    return float(v.mean())


def background_stats(values: np.ndarray) -> tuple[float, float]:
    """Background level B and noise sigma of pixels of dark background and bright beads.

    ``B`` is the mode (:func:`half_sample_mode`): the background pixels, however many
    beads cover the rest, form the histogram's sharpest peak, while the median moves
    into the beads' light when they cover much of the area. Beads only add light, so
    the pixels darker than B are background:
    ``sigma = 1.4826 median(B - v | v < B)``.
    """
    v = np.asarray(values, dtype=float).ravel()
    b = half_sample_mode(v)
    dark = v[v < b]
    sigma = float(1.4826 * np.median(b - dark)) if dark.size else 0.0
    return b, sigma


def _tile_axis(n: int, tile: int) -> tuple[np.ndarray, np.ndarray]:
    """Tile edges along one axis (tiles of ~``tile`` px) and their centres (px)."""
    k = max(int(round(n / tile)), 1)
    edges = np.linspace(0, n, k + 1).round().astype(int)
    return edges, 0.5 * (edges[1:] + edges[:-1]) - 0.5


def local_background(
    image: np.ndarray, tile_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """Background ``B(u, v)`` and noise ``sigma(u, v)`` of an image of bright spots.

    In tiles of about ``tile_px`` px (much larger than a bead), B and sigma are the
    mode of the tile's pixels and the spread of those darker than it
    (:func:`background_stats`); both are interpolated bilinearly between tile
    centres (constant beyond the outer centres). An illumination that varies slowly
    over a tile is followed, so the noise is the pixel noise, not the spread of the
    lighting.

    Returns
    -------
    background, noise : numpy.ndarray
        (h, w) each, in the image's units.
    """
    h, w = image.shape
    ev, cv = _tile_axis(h, int(tile_px))
    eu, cu = _tile_axis(w, int(tile_px))
    bg = np.empty((cv.size, cu.size))
    sg = np.empty_like(bg)
    for i in range(cv.size):
        for j in range(cu.size):
            block = image[ev[i] : ev[i + 1], eu[j] : eu[j + 1]]
            bg[i, j], sg[i, j] = background_stats(block)

    def expand(grid: np.ndarray) -> np.ndarray:
        rows = np.array([np.interp(np.arange(w), cu, g) for g in grid])
        return np.array([np.interp(np.arange(h), cv, c) for c in rows.T]).T

    return expand(bg), expand(sg)


def detect_beads(
    image: np.ndarray,
    *,
    sigma_px: float = 1.0,
    min_separation_px: int = 2,
    k_sigma: float = 8.0,
    background_px: float = 32.0,
) -> pd.DataFrame:
    """Detect small bright beads (equations in the module docstring).

    Parameters
    ----------
    image : numpy.ndarray
        (h, w) intensity (any scale).
    sigma_px : float
        Gaussian smoothing matched to the bead size (px).
    min_separation_px : int
        Half-size r of the local-maximum window (px).
    k_sigma : float
        Detection threshold in background noise units.
    background_px : float
        Tile size (px) of the local background and noise (:func:`local_background`);
        many beads wide, small against the illumination's variation.

    Returns
    -------
    pandas.DataFrame
        Columns ``u_px, v_px`` (refined centre, 0-based pixel coordinates) and
        ``amplitude`` (peak of ``I_s - B``), one row per bead.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ExperimentError(f"bead image must be 2-D, got shape {img.shape}")
    if not background_px > 4 * max(sigma_px, 1.0):
        raise ExperimentError(
            f"background_px = {background_px!r} must be much larger than a bead"
            f" (> 4 sigma_px = {4 * max(sigma_px, 1.0):g} px)"
        )
    smooth = cv2.GaussianBlur(img, (0, 0), sigma_px) if sigma_px > 0 else img
    b, noise = local_background(smooth.astype(float), background_px)
    # A noise-free image: any maximum above the background is a bead.
    floor = max(float(np.ptp(smooth)) * 1e-6, 1e-12)
    noise = np.maximum(noise, floor)
    r = int(min_separation_px)
    signal = smooth - b
    peaks = (smooth == maximum_filter(smooth, size=2 * r + 1)) & (
        signal >= k_sigma * noise
    )
    vv, uu = np.nonzero(peaks)
    signal = np.clip(signal, 0, None)
    us, vs, amps = [], [], []
    for v, u in zip(vv, uu, strict=True):
        us.append(u + _gauss_vertex(signal, v, u, 1))
        vs.append(v + _gauss_vertex(signal, v, u, 0))
        amps.append(signal[v, u])
    return pd.DataFrame({"u_px": us, "v_px": vs, "amplitude": amps})


def bead_radius(image: np.ndarray, beads: pd.DataFrame) -> float:
    """Equivalent-disc radius of the beads (px), ``R = sqrt(2) s``.

    Beads near the optical resolution image as spots of nearly Gaussian profile
    ``A exp(-r^2 / (2 s^2))``; a disc of the same peak A and the same light
    ``Phi = 2 pi s^2 A`` has radius ``R = sqrt(Phi / (pi A)) = sqrt(2) s``. The spot
    width s comes from the curvature of ``ln(I - B)`` at each bead's brightest pixel
    (B the local background, :func:`local_background`), ``1 / s^2 = -(ln a - 2 ln b +
    ln c)`` for the three samples a, b, c across it, in both image axes: three pixels,
    so that the overlapping neighbours of a dense field barely enter. R is the median
    over beads and axes. Returns NaN without a usable bead.
    """
    img = np.asarray(image, dtype=float)
    h, w = img.shape
    if len(beads) == 0:
        return float("nan")
    b, _ = local_background(img, 32)
    signal = img - b
    iu = np.round(beads["u_px"].to_numpy()).astype(int)
    iv = np.round(beads["v_px"].to_numpy()).astype(int)
    ok = (iu >= 1) & (iu < w - 1) & (iv >= 1) & (iv < h - 1)
    iu, iv = iu[ok], iv[ok]
    curv = []
    for du, dv in ((1, 0), (0, 1)):
        a_ = signal[iv - dv, iu - du]
        b_ = signal[iv, iu]
        c_ = signal[iv + dv, iu + du]
        good = (a_ > 0) & (b_ > 0) & (c_ > 0)
        with np.errstate(divide="ignore"):
            k = -(np.log(a_[good]) - 2 * np.log(b_[good]) + np.log(c_[good]))
        curv.append(k)
    k = np.concatenate(curv)
    k = k[np.isfinite(k)]
    if k.size == 0:
        return float("nan")
    kmed = float(np.median(k))
    return float(np.sqrt(2.0 / kmed)) if kmed > 0 else float("nan")


class NoScarFound(ExperimentError):
    """The image holds beads but no significantly depleted stripe: a measurement
    result (a scar too narrow or too faint for the bead density), not bad input."""


@dataclass(frozen=True)
class ScarProfile:
    """Width of the bead-free scar along its length.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per window: ``z_mm`` (window centre along the scar), ``width_mm``,
        ``left_mm``, ``right_mm`` (edges across the scar, mm from ``center_px``),
        ``score`` (log-likelihood ratio of the band), ``n_beads`` (beads in the
        window). Windows off the sample (too few beads) are NaN.
    density_per_mm2 : float
        Bead density outside the scar.
    beads : pandas.DataFrame
        The detected beads (``u_px, v_px, amplitude``).
    scar_direction : str
        "vertical" or "horizontal".
    center_mm : float
        Scar centre line across the scar at z = 0 (mm from ``center_px``).
    tilt_deg : float
        Angle of the scar's centre line from the image axis it runs along (degrees).
    message : str
        What was found (beads, density, windows with a significant band).
    """

    table: pd.DataFrame
    density_per_mm2: float
    beads: pd.DataFrame
    scar_direction: str
    center_mm: float
    tilt_deg: float
    message: str = ""


def scar_width_profile(
    image: np.ndarray,
    mm_per_px: float,
    *,
    scar_direction: str = "vertical",
    window_mm: float = 2.0,
    step_mm: float = 0.5,
    kernel_px: float = 2.0,
    n_spacing: int = 3,
    depleted_fraction: float = 0.1,
    min_score: float = 5.0,
    max_tilt_deg: float = 5.0,
    center_px: tuple[float, float] | None = None,
    beads: pd.DataFrame | None = None,
    bead_radius_px: float | None = None,
    **detect_kw: float,
) -> ScarProfile:
    """Detect beads and measure the scar width against position along it.

    Parameters
    ----------
    image : numpy.ndarray
        (h, w) bead image.
    mm_per_px : float
        Image scale (mm per pixel).
    scar_direction : str
        "vertical": the scar runs along image rows (z = v); "horizontal": along u.
    window_mm : float
        Window length H along the scar (mm).
    step_mm : float
        Spacing of the window centres (mm); centres at z = k * step_mm.
    kernel_px : float
        The whole-image bead density across the scar, which locates it, is smoothed
        with a Gaussian of ``3 * kernel_px`` (px).
    n_spacing : int
        Beads beyond each edge whose mean spacing corrects the edge.
    depleted_fraction : float
        Density ratio f of stray beads inside the scar to beads outside.
    min_score : float
        Smallest log-likelihood ratio of a band reported (else width 0).
    max_tilt_deg : float
        Largest tilt of the scar searched (degrees).
    center_px : (u, v), optional
        Image point where z = 0 and across-scar coordinates are measured from; default
        the image centre.
    beads : pandas.DataFrame, optional
        Already detected beads (skip detection).
    bead_radius_px : float, optional
        Bead radius R (px) taken off each edge of the band of bead centres; default
        measured from the image (:func:`bead_radius`); 0 gives the centre-free band.
    **detect_kw
        Passed to :func:`detect_beads`.

    Returns
    -------
    ScarProfile
        Width table, outside density and the beads.
    """
    _check_scar_arguments(scar_direction, mm_per_px, window_mm, step_mm, kernel_px)
    img = np.asarray(image, dtype=float)
    if beads is None:
        beads = detect_beads(img, **detect_kw)
    fr = _scar_frame(beads, img.shape, center_px, scar_direction)
    if len(beads) < 10:
        raise ExperimentError(f"only {len(beads)} beads detected; cannot find the scar")
    c0, w0, rho = _locate_stripe(fr, kernel_px)
    z_centres = _window_centres(fr, mm_per_px, step_mm)
    zc_px = z_centres / mm_per_px
    geometry = (zc_px, window_mm / mm_per_px, fr.lo_along, fr.hi_along, fr.n_across,
                rho, n_spacing, depleted_fraction, min_score)  # fmt: skip
    slope, offset = _scar_line(fr.across, fr.along, c0, w0, max_tilt_deg)
    slope, offset = _refine_line(fr, geometry, slope, offset, w0)
    cos = 1.0 / np.hypot(1.0, slope)
    straight = (fr.across - offset - slope * fr.along) * cos
    table = _window_edges(straight, fr.along, *geometry)
    radius = _radius_px(img, beads, bead_radius_px)
    out = _width_table(table, radius, offset + slope * zc_px, cos, z_centres,
                       mm_per_px)  # fmt: skip
    tilt = float(np.degrees(np.arctan(slope)))
    found = int((out["width_mm"] > 0).sum())
    if bead_radius_px is None:
        size = f"of radius {radius:.2f} px (measured)"
    elif radius == 0:
        size = "(width between bead centres, no radius subtracted)"
    else:
        size = f"of radius {radius:.2f} px (given)"
    message = (
        f"{len(beads)} beads {size},"
        f" {rho / mm_per_px**2:.2f} per mm^2 outside the scar;"
        f" scar tilted {tilt:.2f} deg; a significant band in {found} of"
        f" {int(out['width_mm'].notna().sum())} windows on the sample"
    )
    return ScarProfile(
        out,
        rho / mm_per_px**2,
        beads,
        scar_direction,
        offset * mm_per_px,
        tilt,
        message,
    )


def _check_scar_arguments(
    scar_direction: str,
    mm_per_px: float,
    window_mm: float,
    step_mm: float,
    kernel_px: float,
) -> None:
    """A known scar direction, a positive finite scale and positive window, step
    and smoothing (else :class:`ExperimentError` naming the value)."""
    if scar_direction not in DIRECTIONS:
        raise ExperimentError(
            f"scar_direction {scar_direction!r} is not one of {', '.join(DIRECTIONS)}"
        )
    if not (np.isfinite(mm_per_px) and mm_per_px > 0):
        raise ExperimentError(f"beads mm_per_px must be positive, got {mm_per_px!r}")
    if not (window_mm > 0 and step_mm > 0 and kernel_px > 0):
        raise ExperimentError(
            f"window_mm, step_mm and kernel_px must be positive, got {window_mm},"
            f" {step_mm}, {kernel_px}"
        )


@dataclass(frozen=True)
class _Frame:
    """Bead centres in scar coordinates (px from ``center_px``): ``across`` and
    ``along`` the scar; the image spans ``n_across`` pixel columns across it from
    ``lo_across``, and ``lo_along`` .. ``hi_along`` (pixel centres) along it."""

    across: np.ndarray
    along: np.ndarray
    n_across: int
    lo_across: float
    lo_along: float
    hi_along: float


def _scar_frame(
    beads: pd.DataFrame,
    shape: tuple[int, int],
    center_px: tuple[float, float] | None,
    scar_direction: str,
) -> _Frame:
    """The beads in scar coordinates: "vertical" (the scar along image rows):
    across = u - c_u, along = v - c_v; "horizontal": the other way round; (c_u, c_v)
    = ``center_px``, default the image centre ((w - 1) / 2, (h - 1) / 2)."""
    h, w = shape
    cu, cv = ((w - 1) / 2, (h - 1) / 2) if center_px is None else center_px
    u, v = beads["u_px"].to_numpy(), beads["v_px"].to_numpy()
    if scar_direction == "vertical":
        return _Frame(u - cu, v - cv, w, -cu, -cv, h - 1 - cv)
    return _Frame(v - cv, u - cu, h, -cv, -cu, w - 1 - cu)


def _locate_stripe(fr: _Frame, kernel_px: float) -> tuple[float, float, float]:
    """(centre c0 (px), width w0 (px), outside density rho (beads / px^2)) of the
    whole-image bead-depleted stripe.

    The column counts of bead centres across the scar, per unit length along it and
    smoothed with a Gaussian of 3 ``kernel_px``, locate it: the contiguous run around
    their minimum (5 % margins excluded) below half depth, (min + median) / 2. A
    lens-shaped scar is narrow over much of its length, so the whole-image density
    need not fall to half of its median. The dip must stand out of the Poisson noise
    of the smoothed counts, sigma = sqrt(rho L / (2 sqrt(pi) s)) / L (L the image
    length along the scar, s the smoothing), by :data:`MIN_DIP_SIGMA` (else
    :class:`NoScarFound`). rho is the mean density farther than 1.5 w0 + 4
    ``kernel_px`` from the stripe (the median density if nothing is that far).
    """
    n_across = fr.n_across
    grid = fr.lo_across + np.arange(n_across)  # across-scar pixel centres
    length = fr.hi_along - fr.lo_along + 1
    counts = np.bincount(
        np.clip(np.round(fr.across - fr.lo_across).astype(int), 0, n_across - 1),
        minlength=n_across,
    )
    prof = gaussian_filter1d(counts / length, 3 * kernel_px, mode="nearest")
    margin = max(int(0.05 * n_across), 1)
    inner = prof[margin:-margin] if n_across > 2 * margin + 2 else prof
    k_c = margin + int(np.argmin(inner)) if inner is not prof else int(np.argmin(prof))
    rho_all = float(np.median(prof))
    depth = rho_all - float(prof[k_c])
    noise = np.sqrt(rho_all * length / (2 * np.sqrt(np.pi) * 3 * kernel_px)) / length
    half = rho_all - 0.5 * depth
    left = k_c
    while left - 1 >= 0 and prof[left - 1] < half:
        left -= 1
    right = k_c
    while right + 1 < n_across and prof[right + 1] < half:
        right += 1
    if not depth >= MIN_DIP_SIGMA * noise or right - left < 1:
        raise NoScarFound(
            "no bead-depleted stripe found: the deepest dip of the bead density across"
            f" the image is {depth / max(noise, 1e-300):.1f} sigma of its counting"
            f" noise (at least {MIN_DIP_SIGMA:g} expected)"
        )
    w0 = right - left + 1
    c0 = grid[k_c]
    far = np.abs(grid - c0) > 1.5 * w0 + 4 * kernel_px
    rho = float(prof[far].mean()) if far.any() else rho_all  # beads / px^2
    return c0, w0, rho


def _window_centres(fr: _Frame, mm_per_px: float, step_mm: float) -> np.ndarray:
    """Window centres z = k ``step_mm`` (mm) within the image along the scar."""
    z_lo, z_hi = fr.lo_along * mm_per_px, fr.hi_along * mm_per_px
    return np.arange(np.ceil(z_lo / step_mm), np.floor(z_hi / step_mm) + 1) * step_mm


def _refine_line(
    fr: _Frame, geometry: tuple, slope: float, offset: float, w0: float
) -> tuple[float, float]:
    """The centre line ``offset + slope * along`` (px) refined twice by a straight-line
    fit to the band midpoints of the windows whose band is wider than w0 / 2 (stops
    early when fewer than three windows have one)."""
    zc_px = geometry[0]
    for _ in range(2):
        cos = 1.0 / np.hypot(1.0, slope)
        table = _window_edges(
            (fr.across - offset - slope * fr.along) * cos, fr.along, *geometry
        )
        mid = 0.5 * (table["right"] - table["left"]).to_numpy()
        good = np.isfinite(mid) & (table["width"].to_numpy() > 0.5 * w0)
        if good.sum() < 3:
            break
        d_slope, d_offset = np.polyfit(zc_px[good], mid[good] / cos, 1)
        slope, offset = slope + d_slope, offset + d_offset
    return slope, offset


def _radius_px(
    img: np.ndarray, beads: pd.DataFrame, bead_radius_px: float | None
) -> float:
    """The bead radius R (px) given, or measured (:func:`bead_radius`); an error if
    it is not a finite R >= 0."""
    radius = bead_radius(img, beads) if bead_radius_px is None else bead_radius_px
    if not (np.isfinite(radius) and radius >= 0):
        raise ExperimentError(
            f"bead radius {radius!r} px: cannot be measured from the image (no bead"
            " with a resolved peak); pass bead_radius_px"
        )
    return radius


def _width_table(
    table: pd.DataFrame,
    radius: float,
    line: np.ndarray,
    cos: float,
    z_centres: np.ndarray,
    mm_per_px: float,
) -> pd.DataFrame:
    """The scar per window (mm): the band of bead centres is free of centres, the
    scar (free of beads) ends one bead radius R inside each edge, so width =
    max(left + right - 2R, 0) where a band was found (0 where none, NaN off the
    sample); edges at ``line`` -/+ (edge - R) / cos across the tilted centre line."""
    left_px = table["left"].to_numpy() - radius
    right_px = table["right"].to_numpy() - radius
    width_px = np.where(
        table["width"].to_numpy() > 0, np.maximum(left_px + right_px, 0.0), 0.0
    )
    width_px = np.where(np.isfinite(table["width"].to_numpy()), width_px, np.nan)
    return pd.DataFrame(
        {
            "z_mm": z_centres,
            "width_mm": width_px * mm_per_px,
            "left_mm": (line - left_px / cos) * mm_per_px,
            "right_mm": (line + right_px / cos) * mm_per_px,
            "score": table["score"].to_numpy(),
            "n_beads": table["n_beads"].to_numpy(),
        }
    )


def _depleted_band(
    u: np.ndarray, rate: float, f: float, m: int
) -> tuple[float, float, float] | None:
    """Most depleted interval between beads around u = 0, and its edges.

    ``u`` sorted across-scar positions (px, centre line at 0), ``rate`` = rho H (beads
    per px of across-scar length), ``f`` the depleted density ratio, ``m`` the beads
    used for the spacing correction. Returns (left edge, right edge, log-likelihood
    ratio Lambda), edges as signed positions.
    """
    n = u.size
    split = int(np.searchsorted(u, 0.0))
    if split < m + 1 or n - split < m + 1:
        return None
    i = np.arange(m, split)[:, None]  # innermost bead on the left
    j = np.arange(split, n - m)[None, :]  # innermost bead on the right
    score = (1.0 - f) * rate * (u[j] - u[i]) + (j - i - 1) * np.log(f)
    ki, kj = np.unravel_index(int(np.argmax(score)), score.shape)
    i, j = int(i[ki, 0]), int(j[0, kj])
    left = u[i] + (u[i] - u[i - m]) / m
    right = u[j] - (u[j + m] - u[j]) / m
    return float(left), float(right), float(score[ki, kj])


def _window_edges(
    across: np.ndarray,
    along: np.ndarray,
    centres: np.ndarray,
    h_px: float,
    lo_along: float,
    hi_along: float,
    n_across: int,
    rho: float,
    m: int,
    f: float,
    min_score: float,
) -> pd.DataFrame:
    """Band edges (px from the centre line, both positive outward) in each window."""
    rows = []
    for zc in centres:
        # Windows are clipped at the image ends; H is the clipped length.
        a = max(zc - h_px / 2, lo_along - 0.5)
        b = min(zc + h_px / 2, hi_along + 0.5)
        sel = (along >= a) & (along < b)
        p = across[sel]
        rate = rho * (b - a)
        row = dict(
            left=np.nan,
            right=np.nan,
            width=np.nan,
            score=np.nan,
            n_beads=int(sel.sum()),
        )
        # A window with far fewer beads than the density predicts is (partly) off the
        # sample, where an empty band means nothing.
        if sel.sum() < 0.5 * rate * n_across:
            rows.append(row)
            continue
        band = _depleted_band(np.sort(p), rate, f, m)
        row.update(left=0.0, right=0.0, width=0.0, score=0.0)
        if band is not None:
            row["score"] = band[2]
            if band[2] >= min_score:
                row.update(
                    left=-band[0], right=band[1], width=max(band[1] - band[0], 0.0)
                )
        rows.append(row)
    return pd.DataFrame(rows)


def _scar_line(
    across: np.ndarray, along: np.ndarray, c0: float, w0: float, max_tilt_deg: float
) -> tuple[float, float]:
    """Centre line ``c0' + slope * along`` of the band of width w0 with fewest beads.

    Tilts are searched on a grid whose end-to-end shift is 1/4 px; for each tilt the
    band is found by a moving count over 1/4-px bins of ``across - slope * along``.
    """
    span = float(np.ptp(along)) or 1.0
    max_slope = np.tan(np.radians(max_tilt_deg))
    slopes = np.arange(-max_slope, max_slope + 1e-12, 0.25 / span)
    width_bins = max(int(round(4 * w0)), 1)
    found = []
    for slope in slopes:
        proj = across - slope * along
        near = np.abs(proj - c0) <= 2 * w0
        if not near.any():
            continue
        lo = c0 - 2 * w0
        idx = np.floor((proj[near] - lo) * 4).astype(int)
        hist = np.bincount(idx, minlength=16 * int(np.ceil(w0)) + 2)
        run = np.convolve(hist, np.ones(width_bins), mode="valid")
        k = int(np.argmin(run))
        found.append((float(run[k]), float(slope), lo + (k + width_bins / 2) / 4))
    if not found:
        return 0.0, c0
    # A lens-shaped scar holds a band of width w0 over a range of tilts: take the
    # middle of the tied range.
    counts = np.array([f[0] for f in found])
    tied = [f for f in found if f[0] == counts.min()]
    return tied[len(tied) // 2][1], tied[len(tied) // 2][2]


def analyse_beads(
    path: str | Path,
    mm_per_px: float,
    *,
    scar_direction: str = "vertical",
    **kw: float,
) -> ScarProfile:
    """Read a bead image and measure its scar (see :func:`scar_width_profile`)."""
    return scar_width_profile(
        read_image(path), mm_per_px, scar_direction=scar_direction, **kw
    )
