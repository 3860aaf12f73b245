"""Caustic raster features: the sulcus shadow, its flanking peaks, formation, vanishing.

When a sulcus forms, the screen shows a dark shadow on the axis flanked by two bright
caustic peaks. For a profile I(x) (linear intensity against screen x in mm) the features
are read from the pair of significant maxima with the deepest minimum between them:

- peaks ``x_L < x_R``: sub-pixel vertices of a parabola through the three samples at
  each maximum; heights ``P_L, P_R``;
- floor ``F``: the minimum between the peaks of the profile smoothed with a Gaussian of
  ``smooth_px`` samples (robust to pixel noise);
- depth ``D = min(P_L, P_R) - F``; width ``w = x_2 - x_1``, where I crosses the half
  levels ``(P_L + F) / 2`` on the left and ``(P_R + F) / 2`` on the right (linear
  interpolation between samples);
- noise ``sigma``: robust standard deviation of sample-to-sample differences,
  ``1.4826 median|I_{k+1} - I_k| / sqrt(2)``, floored at one quantization level
  ``q(F)`` of the record at the floor (:func:`quantization_step`, when the criteria
  give the record's ``level_max`` and ``gamma``): a codec that flattens the dark
  background (MJPG) drives the median difference below one level, which no record
  resolves;
- contrast ``C = D / (P_max - B)`` with ``P_max`` the brightest light of the profile
  (``max(P_L, P_R)`` or brighter: the main caustic peaks) and ``B`` the profile's 5th
  percentile (the dark background); significance ``S = D / sigma``. A true shadow's
  flanks are the main caustic peaks, so ``C`` is ~1 for it; a dip between a grey-level
  bump of the background and the laser peak is a tiny fraction of the caustic.

A frame "shows the shadow" when ``C >= min_contrast`` and ``S >= min_significance``;
both are ratios of the frame's own intensities, so the decision does not depend on
exposure, bit depth or gain. Saturated samples (NaN) are bright by definition and are
replaced by the profile's largest finite value before the analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from analysis.errors import ExperimentError

FEATURE_COLUMNS = (
    "shows_shadow",  # bool
    "width_mm",  # shadow width between half-depth points (mm); NaN without a dip
    "left_peak_mm",  # x of the left caustic peak (mm)
    "right_peak_mm",  # x of the right caustic peak (mm)
    "center_mm",  # midpoint of the half-depth points (mm)
    "depth",  # min(P_L, P_R) - floor (linear intensity)
    "contrast",  # depth / (brightest light - background), dimensionless
    "significance",  # depth / noise, dimensionless
    "noise",  # robust pixel noise, floored at one level (linear intensity)
)


@dataclass(frozen=True)
class ShadowCriteria:
    """Thresholds of the scale-free shadow decision.

    Attributes
    ----------
    min_contrast : float
        Minimum depth relative to the peak height above background.
    min_significance : float
        Minimum depth relative to the pixel noise.
    smooth_px : float
        Gaussian smoothing (samples) used to find peaks and the floor.
    search_halfwidth_mm : float or None
        Only dips whose floor lies within this distance of x = 0 are considered.
    level_max : float or None
        Largest recorded value of the record (255 for 8 bit, 65535 for 16 bit); with
        ``gamma`` it sets the noise floor of one quantization level (see
        :func:`quantization_step`). None: no floor (the profile's own noise only).
    gamma : float
        Camera gamma of the record, ``recorded / level_max = linear ** (1 / gamma)``.
    """

    min_contrast: float = 0.5
    min_significance: float = 8.0
    smooth_px: float = 1.0
    search_halfwidth_mm: float | None = None
    level_max: float | None = None
    gamma: float = 1.0


def robust_noise(profile: np.ndarray) -> float:
    """Robust pixel noise ``1.4826 median|diff I| / sqrt(2)`` (units of the profile)."""
    d = np.diff(profile[np.isfinite(profile)])
    if d.size == 0:
        return float("nan")
    return float(1.4826 * np.median(np.abs(d)) / np.sqrt(2.0))


def quantization_step(intensity: float, level_max: float, gamma: float = 1.0) -> float:
    """Linear-intensity step of one recorded level at ``intensity``.

    With ``linear = (n / L) ** gamma`` (n the recorded value, L = ``level_max``), the
    step at ``I`` is ``((n + 1) / L) ** gamma - (n / L) ** gamma`` with
    ``n = floor(L I ** (1 / gamma))`` (dimensionless, intensity units of [0, 1]). A
    codec that flattens a dark background (MJPG) can make the median sample-to-sample
    difference, and so :func:`robust_noise`, smaller than this step, although no
    intensity difference below one level is resolved: the step is the noise floor.
    """
    if not (np.isfinite(level_max) and level_max > 0):
        raise ExperimentError(f"level_max must be positive, got {level_max!r}")
    if not (np.isfinite(gamma) and gamma > 0):
        raise ExperimentError(f"gamma must be positive, got {gamma!r}")
    i = min(max(float(intensity), 0.0), 1.0)
    n = min(np.floor(level_max * i ** (1.0 / gamma) + 1e-9), level_max - 1.0)
    return float(((n + 1.0) / level_max) ** gamma - (n / level_max) ** gamma)


def _parabolic_vertex(y: np.ndarray, k: int) -> tuple[float, float]:
    """Sub-sample vertex (offset from k in samples, value) of the parabola at k."""
    if k <= 0 or k >= y.size - 1:
        return 0.0, float(y[k])
    a, b, c = y[k - 1], y[k], y[k + 1]
    den = a - 2 * b + c
    if den >= 0:
        return 0.0, float(b)
    off = 0.5 * (a - c) / den
    return float(off), float(b - 0.25 * (a - c) * off)


def _crossing(y: np.ndarray, start: int, stop: int, level: float) -> float:
    """Fractional index where y first reaches ``level``, walking from start to stop."""
    step = 1 if stop > start else -1
    for k in range(start, stop + step, step):
        if y[k] >= level:
            prev = k - step
            frac = (level - y[prev]) / (y[k] - y[prev])
            return prev + step * frac
    return float(stop)


def shadow_features(
    profile: np.ndarray, x_mm: np.ndarray, criteria: ShadowCriteria | None = None
) -> dict[str, float | bool]:
    """Shadow features of one profile (equations in the module docstring).

    Parameters
    ----------
    profile : numpy.ndarray
        (n,) linear intensity along the raster line; NaN = saturated.
    x_mm : numpy.ndarray
        (n,) increasing, evenly spaced screen x (mm).
    criteria : ShadowCriteria, optional
        Decision thresholds.

    Returns
    -------
    dict
        The :data:`FEATURE_COLUMNS`.
    """
    crit = criteria or ShadowCriteria()
    y = np.asarray(profile, dtype=float)
    x = np.asarray(x_mm, dtype=float)
    if y.shape != x.shape or y.ndim != 1 or y.size < 5:
        raise ExperimentError(
            f"profile and x_mm must be equal 1-D arrays of >= 5 samples, got {y.shape}"
            f" and {x.shape}"
        )
    finite = np.isfinite(y)
    if not finite.any():
        raise ExperimentError("profile has no finite sample (all saturated?)")
    y = np.where(finite, y, np.nanmax(y))
    dx = float(x[1] - x[0])
    noise = robust_noise(y)
    ys = gaussian_filter1d(y, crit.smooth_px, mode="nearest") if crit.smooth_px else y
    background = float(np.percentile(y, 5))
    out: dict[str, float | bool] = dict.fromkeys(FEATURE_COLUMNS, float("nan"))
    out["shows_shadow"] = False
    out["noise"] = noise
    # Peaks must stand out of the noise; noise of the smoothed profile is lower, so the
    # raw noise is a conservative prominence floor.
    peaks, _ = find_peaks(ys, prominence=max(3.0 * noise, 1e-12))
    # Any pair of significant peaks, not only neighbours: a noise bump on the floor of a
    # wide shadow must not split it.
    best = None
    for a, i0 in enumerate(peaks[:-1]):
        for i1 in peaks[a + 1 :]:
            k = i0 + int(np.argmin(ys[i0 : i1 + 1]))
            if (
                crit.search_halfwidth_mm is not None
                and abs(x[k]) > crit.search_halfwidth_mm
            ):
                continue
            depth = min(ys[i0], ys[i1]) - ys[k]
            if best is None or depth > best[0]:
                best = (depth, i0, k, i1)
    if best is None:
        return out
    _, i0, k, i1 = best
    # Refine each peak on the raw profile at its largest sample near the smoothed peak.
    refined = []
    for i in (i0, i1):
        lo, hi = max(i - 2, 0), min(i + 3, y.size)
        j = lo + int(np.argmax(y[lo:hi]))
        off, val = _parabolic_vertex(y, j)
        refined.append((x[j] + off * dx, val, j))
    (xl, pl, jl), (xr, pr, jr) = refined
    floor = float(ys[k])
    depth = min(pl, pr) - floor
    left = _crossing(y, k, jl, 0.5 * (pl + floor))
    right = _crossing(y, k, jr, 0.5 * (pr + floor))
    x1 = x[0] + left * dx
    x2 = x[0] + right * dx
    # Against the brightest caustic light of the profile, not the smaller of the two
    # flanking maxima: a dip between a grey-level bump of the dark background and the
    # laser peak is then a tiny fraction of the caustic, while a true shadow, whose
    # flanks are the caustic peaks themselves, keeps its contrast.
    height = max(float(np.max(ys)), pl, pr) - background
    contrast = depth / height if height > 0 else 0.0
    # Depth is a difference of levels around the dark floor: below one quantization
    # level there it is not resolved, whatever the codec did to the pixel noise.
    if crit.level_max is not None:
        noise = max(noise, quantization_step(floor, crit.level_max, crit.gamma))
    significance = depth / noise if noise > 0 else float("inf")
    out.update(
        width_mm=x2 - x1,
        left_peak_mm=xl,
        right_peak_mm=xr,
        center_mm=0.5 * (x1 + x2),
        depth=depth,
        contrast=contrast,
        significance=significance,
        noise=noise,
    )
    out["shows_shadow"] = bool(
        contrast >= crit.min_contrast and significance >= crit.min_significance
    )
    return out


def shadow_table(
    profiles: np.ndarray, x_mm: np.ndarray, criteria: ShadowCriteria | None = None
) -> pd.DataFrame:
    """Shadow features of every frame: one row per frame, :data:`FEATURE_COLUMNS`."""
    profiles = np.atleast_2d(profiles)
    rows = [shadow_features(p, x_mm, criteria) for p in profiles]
    table = pd.DataFrame(rows, columns=list(FEATURE_COLUMNS))
    table.index.name = "frame"
    return table


STEP_COLUMNS = (
    "step",
    "cycle",
    "branch",
    "move_start_s",
    "move_end_s",
    "dwell_end_s",
    "gap_mm",
)


def _check_steps(steps: pd.DataFrame) -> None:
    missing = [c for c in STEP_COLUMNS if c not in steps.columns]
    if missing:
        raise ExperimentError(
            f"steps table lacks column(s) {missing}; found {list(steps.columns)},"
            f" expected {list(STEP_COLUMNS)}"
        )


def assign_frames(
    times_s: np.ndarray, steps: pd.DataFrame, *, settle_s: float = 0.0
) -> pd.DataFrame:
    """Map frames to plate steps by their times.

    A frame at time t belongs to the step whose dwell holds it,
    ``move_end_s + settle_s <= t <= dwell_end_s``; a frame taken during a plate move (or
    before the plate settled) belongs to no step (step = -1, gap NaN).

    Parameters
    ----------
    times_s : numpy.ndarray
        (n_frames,) frame times on the experiment clock (s).
    steps : pandas.DataFrame
        Columns ``step, cycle, branch, move_start_s, move_end_s, dwell_end_s, gap_mm``.
    settle_s : float
        Time after a move's end before a frame counts as equilibrated (s).

    Returns
    -------
    pandas.DataFrame
        One row per frame: ``frame, time_s, step, cycle, branch, gap_mm``.
    """
    _check_steps(steps)
    t = np.asarray(times_s, dtype=float)
    start = steps["move_end_s"].to_numpy(float) + settle_s
    end = steps["dwell_end_s"].to_numpy(float)
    inside = (t[:, None] >= start[None, :]) & (t[:, None] <= end[None, :])
    has = inside.any(axis=1)
    row = np.where(has, inside.argmax(axis=1), -1)
    table = pd.DataFrame({"frame": np.arange(t.size), "time_s": t})
    pick = steps.reset_index(drop=True)
    table["step"] = np.where(has, pick["step"].to_numpy()[row], -1)
    table["cycle"] = np.where(has, pick["cycle"].to_numpy()[row], -1)
    table["branch"] = np.where(has, pick["branch"].to_numpy(object)[row], None)
    table["gap_mm"] = np.where(has, pick["gap_mm"].to_numpy(float)[row], np.nan)
    return table


@dataclass(frozen=True)
class RasterHistory:
    """Raster history image: one row per step in cycle order.

    Attributes
    ----------
    image : numpy.ndarray
        (n_steps, n_x) mean linear intensity of the step's frames; NaN rows for steps
        without a frame.
    x_mm : numpy.ndarray
        (n_x,) screen x (mm).
    steps : pandas.DataFrame
        The steps in row order (``step, cycle, branch, gap_mm``) and ``n_frames``.
    """

    image: np.ndarray
    x_mm: np.ndarray
    steps: pd.DataFrame


def raster_history(
    profiles: np.ndarray,
    x_mm: np.ndarray,
    frames: pd.DataFrame,
    steps: pd.DataFrame,
) -> RasterHistory:
    """Average each step's frames into one row; rows ordered by (cycle, step).

    Parameters
    ----------
    profiles : numpy.ndarray
        (n_frames, n_x) profiles.
    x_mm : numpy.ndarray
        (n_x,) screen x (mm).
    frames : pandas.DataFrame
        Output of :func:`assign_frames`.
    steps : pandas.DataFrame
        The steps table.
    """
    _check_steps(steps)
    profiles = np.atleast_2d(profiles)
    if len(frames) != profiles.shape[0]:
        raise ExperimentError(
            f"{profiles.shape[0]} profiles but {len(frames)} frame times"
        )
    order = steps.sort_values(["cycle", "step"], kind="stable").reset_index(drop=True)
    image = np.full((len(order), profiles.shape[1]), np.nan)
    counts = np.zeros(len(order), dtype=int)
    step_of = frames["step"].to_numpy()
    for r, s in enumerate(order["step"].to_numpy()):
        sel = step_of == s
        counts[r] = int(sel.sum())
        if counts[r]:
            block = profiles[sel]
            # nanmean would warn on an all-saturated column; keep NaN there instead.
            with np.errstate(invalid="ignore"):
                n = np.isfinite(block).sum(axis=0)
                image[r] = np.where(
                    n > 0, np.nansum(block, axis=0) / np.maximum(n, 1), np.nan
                )
    table = order[["step", "cycle", "branch", "gap_mm"]].copy()
    table["n_frames"] = counts
    return RasterHistory(image, np.asarray(x_mm, float), table)


EVENT_COLUMNS = (
    "cycle",
    "formation_gap_mm",
    "formation_step",
    "formation_frame",
    "vanishing_gap_mm",
    "vanishing_step",
    "vanishing_frame",
)


def caustic_events(shows_shadow: np.ndarray, frames: pd.DataFrame) -> pd.DataFrame:
    """Formation and vanishing of the shadow in each cycle.

    ``formation_gap_mm`` is the gap of the cycle's first frame (in time, among frames
    that belong to a step) that shows the shadow; ``vanishing_gap_mm`` the gap of the
    first later frame of the cycle without it. NaN (step/frame -1) when the event is
    not seen.

    Parameters
    ----------
    shows_shadow : numpy.ndarray
        (n_frames,) bool decisions (:func:`shadow_table` column ``shows_shadow``).
    frames : pandas.DataFrame
        Output of :func:`assign_frames`.

    Returns
    -------
    pandas.DataFrame
        One row per cycle with the :data:`EVENT_COLUMNS`.
    """
    shows = np.asarray(shows_shadow, dtype=bool)
    if shows.shape != (len(frames),):
        raise ExperimentError(f"{shows.size} shadow decisions but {len(frames)} frames")
    table = frames.assign(shows=shows)
    table = table[table["step"] >= 0].sort_values("time_s", kind="stable")
    rows = []
    for cycle, group in table.groupby("cycle", sort=True):
        row = dict.fromkeys(EVENT_COLUMNS, np.nan)
        row.update(
            cycle=int(cycle),
            formation_step=-1,
            formation_frame=-1,
            vanishing_step=-1,
            vanishing_frame=-1,
        )
        flags = group["shows"].to_numpy()
        on = np.flatnonzero(flags)
        if on.size:
            f = group.iloc[on[0]]
            row.update(
                formation_gap_mm=float(f["gap_mm"]),
                formation_step=int(f["step"]),
                formation_frame=int(f["frame"]),
            )
            off = np.flatnonzero(~flags[on[0] :])
            if off.size:
                v = group.iloc[on[0] + off[0]]
                row.update(
                    vanishing_gap_mm=float(v["gap_mm"]),
                    vanishing_step=int(v["step"]),
                    vanishing_frame=int(v["frame"]),
                )
        rows.append(row)
    return pd.DataFrame(rows, columns=list(EVENT_COLUMNS))
