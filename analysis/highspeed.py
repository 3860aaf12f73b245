"""High-speed record of a nucleating sulcus: shadow area, length and growth.

Each frame's linear intensity ``I`` is compared with the unloaded background ``I_0``
(frame 0 unless given). A global threshold on the whole frame merges the dark shadow
with the dark background, so the shadow is looked for only inside the bright caustic:

1. the ring: ``I_s > t``, with ``I_s`` the frame smoothed by a Gaussian of ``smooth_px``
   and ``t`` Otsu's threshold of ``I_s`` (bright caustic against dark background);
2. the hole: pixels inside the outer boundary of the ring's largest contour that are not
   ring pixels (if the shadow has opened the ring, the convex hull of the contour),
   grown by ``margin_px`` (the ring's edge is blurred) but kept inside that boundary;
   and the unloaded sheet itself (``I_0`` smoothed above Otsu's threshold of itself):
   a shadow whose flanks leave the caustic, or the field, turns the lit sheet dark
   without leaving a ring around it;
3. the shadow: hole pixels that lost at least ``loss`` of their unloaded light and
   whose loss is significant, ``I_0 - I >= max(loss * I_0, k * sigma)`` (``sigma`` the
   robust noise of ``I - I_0``), largest connected component of at least
   ``min_area_px`` pixels.

Per frame: area ``A = n_px * mm_per_px**2`` (mm^2); with unit vectors ``e_x`` along the
caustic record's raster line (the record has the caustic camera's orientation; default
the image's u axis) and ``e_z = (-e_x,v, e_x,u)`` perpendicular to it, the length along
z ``L = (max q.e_z - min q.e_z + 1) * mm_per_px`` over the shadow pixels q (mm) and the
centroid (mm from ``axis_px``, components along e_x and e_z).

Detection is the first frame with a shadow that is still there in the next frame. It
lags the nucleation: a young shadow is too narrow to be seen. The shadow grows
self-similarly, length ``L = v tau`` and width ``W = w' tau`` (``tau = t - t_0``,
``t_0`` the onset), and only the part of it whose local width exceeds the resolution
limit d (blur, pixel size, loss threshold) is segmented. For a lens-shaped shadow
(pointed tips, local width ``W (1 - (2 z / L)^2)``) the segmented length is

    L_d(t) = L sqrt(1 - d / W) = v sqrt(tau (tau - c)),   c = d / w',

zero until ``t_0 + c`` (the detection lag) and tending to ``v tau`` later. ``v, t_0, c``
are fitted by least squares to L(t) from detection up to the frame before L first
reaches 90 % of its maximum (the growth window; that frame may have caught the shadow
stopping at its full length); the onset is ``t_0`` (never after the detection time),
and the nucleation frame the first frame at or after it. With fewer than 4 frames in
the window the onset is the zero of a straight-line fit (``c = 0``), and with fewer
than 2 the detection frame. A growth that slows from its first frame on (a shadow
that appears at a finite length, like the bundled sample's) makes the fit take the
model's square-root branch, ``c`` longer than the window: its onset is the detection.
A round-tipped shadow (local width ``W sqrt(1 - (2 z / L)^2)``) would give
``v sqrt(tau^2 - c^2)``: this model then places the onset up to ``c / 2`` early.
The growth speed is the slope of a least-squares line ``L(t)`` from detection until L
first reaches 90 % of its maximum.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from analysis.errors import ExperimentError
from analysis.video import read_frames

COLUMNS = (
    "frame",
    "time_s",
    "has_shadow",
    "area_mm2",
    "length_mm",
    "centroid_x_mm",
    "centroid_z_mm",
)


@dataclass(frozen=True)
class ShadowSegmentation:
    """Shadow of one frame.

    Attributes
    ----------
    mask : numpy.ndarray
        (h, w) bool shadow pixels.
    region : numpy.ndarray
        (h, w) bool search region (the hole of the caustic ring).
    ring_threshold : float
        Otsu threshold of the ring (linear intensity).
    noise : float
        Robust noise of ``I - I_0``.
    """

    mask: np.ndarray
    region: np.ndarray
    ring_threshold: float
    noise: float


def _otsu(values: np.ndarray) -> float:
    """Otsu threshold of float values (256-bin histogram over their range)."""
    lo, hi = float(values.min()), float(values.max())
    if hi <= lo:
        return hi
    hist, edges = np.histogram(values, bins=256, range=(lo, hi))
    centres = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(hist)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * centres)
    mu0 = m0 / np.maximum(w0, 1)
    mu1 = (m0[-1] - m0) / np.maximum(w1, 1)
    between = w0 * w1 * (mu0 - mu1) ** 2
    return float(centres[int(np.argmax(between))])


def _lit(background: np.ndarray) -> np.ndarray:
    """The unloaded sheet: the background above Otsu's threshold of itself."""
    return background > _otsu(background)


def robust_sigma(values: np.ndarray) -> float:
    """``1.4826 * median|v - median v|`` (a normal distribution's sigma)."""
    v = values[np.isfinite(values)]
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def segment_shadow(
    intensity: np.ndarray,
    background: np.ndarray,
    *,
    smooth_px: float = 0.8,
    loss: float = 0.5,
    k_sigma: float = 4.0,
    min_area_px: int = 5,
    margin_px: float = 2.0,
) -> ShadowSegmentation:
    """Segment the dark shadow inside the bright caustic ring (module docstring).

    Parameters
    ----------
    intensity, background : numpy.ndarray
        (h, w) linear intensity of the frame and of the unloaded background.
    smooth_px : float
        Gaussian smoothing (px) before thresholding.
    margin_px : float
        Growth of the hole (px) before the shadow threshold.
    loss : float
        Minimum fraction of the background light a shadow pixel has lost.
    k_sigma : float
        Minimum loss in units of the difference image's noise.
    min_area_px : int
        Smallest shadow (px) reported.
    """
    if intensity.shape != background.shape:
        raise ExperimentError(
            f"frame {intensity.shape} and background {background.shape} differ in size"
        )
    img = intensity.astype(np.float32)
    bg = background.astype(np.float32)
    smooth = cv2.GaussianBlur(img, (0, 0), smooth_px) if smooth_px > 0 else img
    bg_smooth = cv2.GaussianBlur(bg, (0, 0), smooth_px) if smooth_px > 0 else bg
    diff = smooth - bg_smooth
    noise = robust_sigma(diff)
    t = _otsu(smooth)
    ring = (smooth > t).astype(np.uint8)
    empty = np.zeros(img.shape, bool)
    contours, _ = cv2.findContours(ring, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return ShadowSegmentation(empty, empty, t, noise)
    largest = max(contours, key=cv2.contourArea)
    filled = np.zeros_like(ring)
    cv2.drawContours(filled, [largest], -1, 1, thickness=cv2.FILLED)
    hole = filled.astype(bool) & ~ring.astype(bool)
    if hole.sum() < min_area_px:
        # The shadow may have cut the ring open: its hole is then not closed.
        hull = np.zeros_like(ring)
        cv2.drawContours(hull, [cv2.convexHull(largest)], -1, 1, thickness=cv2.FILLED)
        filled = hull
        hole = hull.astype(bool) & ~ring.astype(bool)
    # The ring's edge is blurred by the smoothing and by the bright rim of the shadow:
    # grow the hole by a margin so that the shadow's own boundary lies inside it.
    grow = 2 * int(np.ceil(margin_px)) + 1
    region = cv2.dilate(hole.astype(np.uint8), np.ones((grow, grow), np.uint8))
    region = region.astype(bool) & filled.astype(bool)
    # A shadow wider than the caustic (its flanks beside or outside the field) opens
    # the ring into the dark background: where the unloaded sheet was lit, a field
    # gone dark is the shadow too.
    region |= _lit(bg_smooth)
    dark = region & (-diff >= np.maximum(loss * bg_smooth, k_sigma * noise))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), 8)
    if n <= 1:
        return ShadowSegmentation(empty, region, t, noise)
    areas = stats[1:, cv2.CC_STAT_AREA]
    best = 1 + int(np.argmax(areas))
    if areas[best - 1] < min_area_px:
        return ShadowSegmentation(empty, region, t, noise)
    return ShadowSegmentation(labels == best, region, t, noise)


@dataclass(frozen=True)
class GrowthResult:
    """Shadow growth in a high-speed record.

    Attributes
    ----------
    status : int
        0 nucleation found; 1 no shadow in any frame; 2 shadow in frame 0 only.
    message : str
        What was found.
    table : pandas.DataFrame
        One row per frame, :data:`COLUMNS` (area mm^2, length mm, centroid mm).
    nucleation_frame : int
        First frame at or after the onset time (-1 if no shadow).
    nucleation_time_s : float
        Onset time ``t_0`` fitted to the growth (s, experiment clock; module
        docstring); NaN if none.
    growth_speed_mm_per_s : float
        Slope of length against time during growth (mm/s); NaN if undetermined.
    outlines_mm : dict
        frame -> (n, 2) outline of the shadow, columns x_mm, z_mm.
    detection_frame : int
        First frame with a lasting shadow (-1 if none).
    detection_lag_s : float
        Fitted lag c between onset and a detectable shadow (s); 0 for the straight-line
        fallback, NaN if none.
    onset_method : str
        "lens fit", "line fit" or "detection" (how the onset was found).
    """

    status: int
    message: str
    table: pd.DataFrame
    nucleation_frame: int
    nucleation_time_s: float
    growth_speed_mm_per_s: float
    outlines_mm: dict[int, np.ndarray] = field(default_factory=dict)
    detection_frame: int = -1
    detection_lag_s: float = float("nan")
    onset_method: str = ""

    @property
    def success(self) -> bool:
        return self.status == 0


def analyse_frames(
    frames: list[np.ndarray] | np.ndarray,
    *,
    mm_per_px: float,
    fps: float,
    start_time_s: float = 0.0,
    axis_px: tuple[float, float] | None = None,
    line_px: tuple[tuple[float, float], tuple[float, float]] | None = None,
    background: np.ndarray | None = None,
    **segment_kw: float,
) -> GrowthResult:
    """Shadow area, length, centroid, nucleation and growth speed of linear frames.

    Parameters
    ----------
    frames : sequence of numpy.ndarray
        (h, w) linear intensities in time order.
    mm_per_px : float
        Scale (mm per pixel).
    fps : float
        Frame rate (1/s); frame k is at ``start_time_s + k / fps``.
    start_time_s : float
        Time of frame 0 (s, experiment clock).
    axis_px : (u, v), optional
        Origin of the centroid coordinates (default the image centre).
    line_px : [[u0, v0], [u1, v1]], optional
        Two points on a line along screen x (e.g. the caustic record's raster line),
        which sets e_x and e_z; default the image's u axis.
    background : numpy.ndarray, optional
        Unloaded background; default frame 0.
    **segment_kw
        Passed to :func:`segment_shadow`.
    """
    if not (np.isfinite(mm_per_px) and mm_per_px > 0):
        raise ExperimentError(
            f"highspeed mm_per_px must be positive, got {mm_per_px!r}"
        )
    if not (np.isfinite(fps) and fps > 0):
        raise ExperimentError(f"highspeed fps must be positive, got {fps!r}")
    if len(frames) == 0:
        raise ExperimentError("high-speed record has no frames")
    bg = frames[0] if background is None else background
    h, w = bg.shape
    au, av = ((w - 1) / 2, (h - 1) / 2) if axis_px is None else axis_px
    ex = np.array([1.0, 0.0])
    if line_px is not None:
        d = np.subtract(line_px[1], line_px[0]).astype(float)
        if not np.hypot(*d) > 0:
            raise ExperimentError(f"line_px end points coincide: {line_px!r}")
        ex = d / np.hypot(*d)
    ez = np.array([-ex[1], ex[0]])
    rows, outlines = [], {}
    for k, img in enumerate(frames):
        seg = segment_shadow(img, bg, **segment_kw)
        row = dict(
            frame=k,
            time_s=start_time_s + k / fps,
            has_shadow=False,
            area_mm2=0.0,
            length_mm=0.0,
            centroid_x_mm=np.nan,
            centroid_z_mm=np.nan,
        )
        if seg.mask.any():
            vv, uu = np.nonzero(seg.mask)
            qx = (uu - au) * ex[0] + (vv - av) * ex[1]
            qz = (uu - au) * ez[0] + (vv - av) * ez[1]
            row.update(
                has_shadow=True,
                area_mm2=vv.size * mm_per_px**2,
                length_mm=(qz.max() - qz.min() + 1) * mm_per_px,
                centroid_x_mm=qx.mean() * mm_per_px,
                centroid_z_mm=qz.mean() * mm_per_px,
            )
            cs, _ = cv2.findContours(
                seg.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
            )
            c = max(cs, key=cv2.contourArea)[:, 0, :].astype(float) - (au, av)
            outlines[k] = np.column_stack([c @ ex, c @ ez]) * mm_per_px
        rows.append(row)
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    has = table["has_shadow"].to_numpy()
    lasting = np.flatnonzero(has & np.r_[has[1:], True])
    if background is None:
        lasting = lasting[lasting > 0]
    if lasting.size == 0:
        status = 1 if not has.any() else 2
        msg = "no lasting shadow in any frame" if status == 1 else "shadow never lasts"
        return GrowthResult(
            status, msg, table, -1, float("nan"), float("nan"), outlines
        )
    k0 = int(lasting[0])
    t = table["time_s"].to_numpy()
    length = table["length_mm"].to_numpy()
    top = length[k0:].max()
    reach = k0 + int(np.argmax(length[k0:] >= 0.9 * top))
    speed = float("nan")
    if reach > k0:
        speed = float(np.polyfit(t[k0 : reach + 1], length[k0 : reach + 1], 1)[0])
    # The onset from the growth before the first frame at 90 %: that frame may have
    # caught the shadow already stopping at its full length.
    grow = max(reach, k0 + 1)
    onset, _, lag, method = growth_onset(t[k0:grow], length[k0:grow])
    first = 0 if background is not None else 1
    # the first frame at or after the onset (1e-9 s: a frame time equal to it)
    k_nuc = int(np.searchsorted(t, onset - 1e-9))
    k_nuc = min(max(k_nuc, first), k0)
    msg = (
        f"nucleation at frame {k_nuc} (onset t = {onset:.4f} s, {method}); shadow"
        f" detected from frame {k0} (t = {t[k0]:.4f} s); length grows at"
        f" {speed:.3g} mm/s until frame {reach}"
    )
    return GrowthResult(
        0, msg, table, k_nuc, float(onset), speed, outlines, k0, lag, method
    )


def growth_onset(t: np.ndarray, length: np.ndarray) -> tuple[float, float, float, str]:
    """Onset of a growing shadow from its segmented length (module docstring).

    Parameters
    ----------
    t : numpy.ndarray
        (n,) frame times of the growth window (s), from the detection frame on.
    length : numpy.ndarray
        (n,) segmented length L_d (mm), positive.

    Returns
    -------
    onset_s, speed_mm_per_s, lag_s, method : float, float, float, str
        ``t_0`` (s, never after ``t[0]``), ``v`` (mm/s), ``c`` (s) of
        ``L_d = v sqrt((t - t_0) (t - t_0 - c))`` and how they were found: "lens
        fit" (n >= 4), "line fit" (``c = 0``, 2 <= n < 4, or the lens fit failed) or
        "detection" (``t_0 = t[0]``: too few frames or no growth, speed NaN; or a
        growth slowing from the first frame, fitted lag longer than the window).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(length, dtype=float)
    if t.size < 2 or not np.ptp(t) > 0:
        return float(t[0]), float("nan"), float("nan"), "detection"
    slope, icpt = np.polyfit(t, y, 1)
    if not slope > 0:
        return float(t[0]), float("nan"), float("nan"), "detection"
    line_onset = min(-icpt / slope, float(t[0]))
    if t.size < 4:
        return line_onset, float(slope), 0.0, "line fit"
    # Fit in units of the window (frames, mm of the largest length) for conditioning.
    dt = float(np.median(np.diff(t)))
    scale = float(y.max())
    tt = (t - t[0]) / dt
    yy = y / scale

    def residual(p: np.ndarray) -> np.ndarray:
        v, t0, c = p
        tau = tt - t0
        return v * np.sqrt(np.clip(tau, 0, None) * np.clip(tau - c, 0, None)) - yy

    guess = [slope * dt / scale, (line_onset - t[0]) / dt - 1.0, 1.0]
    fit = least_squares(
        residual,
        guess,
        bounds=([0.0, -np.inf, 0.0], [np.inf, 0.0, np.inf]),
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        x_scale="jac",
    )
    v, t0, c = fit.x
    if c > tt[-1]:
        # A lag longer than the window: the fit took (or runs off along) the model's
        # square-root branch (t_0 + c at the detection, t_0 far before) to follow a
        # growth that slows from its first frame. Such a shadow was not hidden by the
        # resolution: it appeared at a finite length when first seen, so the onset is
        # the detection.
        return float(t[0]), float(slope), 0.0, "detection"
    if not (fit.success and v > 0 and np.isfinite(t0)):
        return line_onset, float(slope), 0.0, "line fit"
    return float(t[0] + t0 * dt), float(v * scale / dt), float(c * dt), "lens fit"


def analyse_highspeed(
    path: str | Path,
    *,
    mm_per_px: float,
    fps: float,
    start_time_s: float = 0.0,
    channel: str = "luminance",
    gamma: float = 1.0,
    saturation_level: float | None = None,
    axis_px: tuple[float, float] | None = None,
    line_px: tuple[tuple[float, float], tuple[float, float]] | None = None,
    background: np.ndarray | None = None,
    **segment_kw: float,
) -> GrowthResult:
    """Decode a high-speed record and analyse its shadow (see :func:`analyse_frames`).

    ``channel``, ``gamma`` and ``saturation_level`` are those of
    :func:`analysis.video.read_frames`.
    """
    frames = [f.intensity for f in read_frames(path, channel, gamma, saturation_level)]
    return analyse_frames(
        frames,
        mm_per_px=mm_per_px,
        fps=fps,
        start_time_s=start_time_s,
        axis_px=axis_px,
        line_px=line_px,
        background=background,
        **segment_kw,
    )
