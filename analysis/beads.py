"""Bead image of an unfolded sample: bead detection and the width of the bead-free scar.

Detection (small bright beads on a dark background). The image I is smoothed with a
Gaussian of ``sigma_px`` (matched to the bead size); a bead is a local maximum of the
smoothed image ``I_s`` over a (2 r + 1)^2 window, r = ``min_separation_px``, with

    I_s - B >= k_sigma * sigma_n,

B the median of I_s and ``sigma_n`` the robust spread of the pixels darker than B (beads
only add light, so the dark half of the histogram is background). Positions are refined
to the intensity-weighted centroid of ``I_s - B`` in the window.

Scar width. The scar runs along z (image rows for ``scar_direction = "vertical"``,
columns for ``"horizontal"``); across it (coordinate u) the bead density drops over a
band. Its centre line ``u = c + slope * z`` is first the tilt and offset whose band (of
the whole-image half-density width w0) holds the fewest beads, then refined by a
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
``(b - a) * mm_per_px`` (mm). Poisson counting limits each edge to about
``1 / (rho H)`` px, hence windows of a few mm; where the width changes along a window
the band free of beads over the whole window is its narrowest part, so the estimate
follows the window's minimum width (bias ~ |dw/dz| H / 2).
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


def detect_beads(
    image: np.ndarray,
    *,
    sigma_px: float = 1.0,
    min_separation_px: int = 2,
    k_sigma: float = 8.0,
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

    Returns
    -------
    pandas.DataFrame
        Columns ``u_px, v_px`` (refined centre, 0-based pixel coordinates) and
        ``amplitude`` (peak of ``I_s - B``), one row per bead.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ExperimentError(f"bead image must be 2-D, got shape {img.shape}")
    smooth = cv2.GaussianBlur(img, (0, 0), sigma_px) if sigma_px > 0 else img
    b = float(np.median(smooth))
    dark = smooth[smooth < b]
    noise = float(1.4826 * np.median(b - dark)) if dark.size else 0.0
    if noise <= 0:
        # A noise-free image: any maximum above the background is a bead.
        noise = max(float(np.ptp(smooth)) * 1e-6, 1e-12)
    r = int(min_separation_px)
    peaks = (smooth == maximum_filter(smooth, size=2 * r + 1)) & (
        smooth - b >= k_sigma * noise
    )
    vv, uu = np.nonzero(peaks)
    signal = np.clip(smooth - b, 0, None)
    h, w = img.shape
    us, vs, amps = [], [], []
    for v, u in zip(vv, uu, strict=True):
        us.append(u + _gauss_vertex(signal, v, u, 1))
        vs.append(v + _gauss_vertex(signal, v, u, 0))
        amps.append(signal[v, u])
    return pd.DataFrame({"u_px": us, "v_px": vs, "amplitude": amps})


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
    **detect_kw
        Passed to :func:`detect_beads`.

    Returns
    -------
    ScarProfile
        Width table, outside density and the beads.
    """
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
    img = np.asarray(image, dtype=float)
    if beads is None:
        beads = detect_beads(img, **detect_kw)
    h, w = img.shape
    cu, cv = ((w - 1) / 2, (h - 1) / 2) if center_px is None else center_px
    if scar_direction == "vertical":
        across, along = beads["u_px"].to_numpy() - cu, beads["v_px"].to_numpy() - cv
        n_across, lo_along, hi_along = w, -cv, h - 1 - cv
        lo_across = -cu
    else:
        across, along = beads["v_px"].to_numpy() - cv, beads["u_px"].to_numpy() - cu
        n_across, lo_along, hi_along = h, -cu, w - 1 - cu
        lo_across = -cv
    if len(beads) < 10:
        raise ExperimentError(f"only {len(beads)} beads detected; cannot find the scar")
    grid = lo_across + np.arange(n_across)  # across-scar pixel centres
    length = hi_along - lo_along + 1
    # Whole-image density across the scar locates it and gives the outside density.
    counts = np.bincount(
        np.clip(np.round(across - lo_across).astype(int), 0, n_across - 1),
        minlength=n_across,
    )
    prof = gaussian_filter1d(counts / length, 3 * kernel_px, mode="nearest")
    margin = max(int(0.05 * n_across), 1)
    inner = prof[margin:-margin] if n_across > 2 * margin + 2 else prof
    k_c = margin + int(np.argmin(inner)) if inner is not prof else int(np.argmin(prof))
    rho_all = float(np.median(prof))
    below = np.flatnonzero(prof < 0.5 * rho_all)
    # The scar's whole-image band: contiguous run of half-density around its minimum.
    left = k_c
    while left - 1 >= 0 and prof[left - 1] < 0.5 * rho_all:
        left -= 1
    right = k_c
    while right + 1 < n_across and prof[right + 1] < 0.5 * rho_all:
        right += 1
    if below.size == 0 or right - left < 1:
        raise ExperimentError(
            "no bead-depleted stripe found: the bead density never drops below half of"
            " its median across the image"
        )
    w0 = right - left + 1
    c0 = grid[k_c]
    far = np.abs(grid - c0) > 1.5 * w0 + 4 * kernel_px
    rho = float(prof[far].mean()) if far.any() else rho_all  # beads / px^2
    h_px = window_mm / mm_per_px
    z_lo, z_hi = lo_along * mm_per_px, hi_along * mm_per_px
    z_centres = (
        np.arange(np.ceil(z_lo / step_mm), np.floor(z_hi / step_mm) + 1) * step_mm
    )
    zc_px = z_centres / mm_per_px
    slope, offset = _scar_line(across, along, c0, w0, max_tilt_deg)
    geometry = (
        zc_px,
        h_px,
        lo_along,
        hi_along,
        n_across,
        rho,
        n_spacing,
        depleted_fraction,
        min_score,
    )
    # Refine the centre line by a straight-line fit to the band midpoints.
    for _ in range(2):
        cos = 1.0 / np.hypot(1.0, slope)
        table = _window_edges((across - offset - slope * along) * cos, along, *geometry)
        mid = 0.5 * (table["right"] - table["left"]).to_numpy()
        good = np.isfinite(mid) & (table["width"].to_numpy() > 0.5 * w0)
        if good.sum() < 3:
            break
        d_slope, d_offset = np.polyfit(zc_px[good], mid[good] / cos, 1)
        slope, offset = slope + d_slope, offset + d_offset
    cos = 1.0 / np.hypot(1.0, slope)
    straight = (across - offset - slope * along) * cos
    table = _window_edges(straight, along, *geometry)
    # Second pass: follow each edge's local slope inside a window, so that a band whose
    # width changes along the window is not measured at its narrowest.
    line = offset + slope * zc_px
    out = pd.DataFrame(
        {
            "z_mm": z_centres,
            "width_mm": table["width"].to_numpy() * mm_per_px,
            "left_mm": (line - table["left"].to_numpy() / cos) * mm_per_px,
            "right_mm": (line + table["right"].to_numpy() / cos) * mm_per_px,
            "score": table["score"].to_numpy(),
            "n_beads": table["n_beads"].to_numpy(),
        }
    )
    tilt = float(np.degrees(np.arctan(slope)))
    found = int((out["width_mm"] > 0).sum())
    message = (
        f"{len(beads)} beads, {rho / mm_per_px**2:.2f} per mm^2 outside the scar;"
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
