"""The sulcus shadow in one caustic raster row: a dark band beside bright caustic light.

When a sulcus forms, the fold deflects the light of the laser sheet that hits it to
the sides: the screen shows a dark band where that light would have landed, bounded
by the bright caustic flank(s) where it lands. With the sheet centred on the slab's
axis both flanks are bright; with the sheet a fraction of a millimetre off the axis,
one flank carries most of the deflected light and the other may be lost in the
sheet's dark tail. The band may lie anywhere in the field.

Against the reference (:func:`shadow_features` with ``reference``)
-----------------------------------------------------------------
``R(x)`` is the unshadowed sheet profile measured before the sulcus (e.g. the frames
of the first dwell), ``I(x)`` the frame's profile, both linear intensity on the same
screen x (mm) and at the same exposure. Both are smoothed with a Gaussian of
``smooth_px`` samples and the dark level ``b`` (5th percentile of R) is subtracted:
``I^ = I - b``, ``R^ = R - b``, ``R_max = max R^``.

- inside the sheet, ``R^ >= min_sheet_fraction R_max``, the transmission is
  ``T = I^ / R^``; the *band* is the run of samples inside the sheet with
  ``T < max_transmission`` that misses the most light, ``M = sum(R^ - I^)`` over it;
- band edges ``x_1 < x_2``: where T crosses ``max_transmission`` (linear
  interpolation between samples; the last band sample where the band meets the edge
  of the sheet or of the field); width ``w = x_2 - x_1``, centre their midpoint;
- depth ``D = max(R^ - I^)`` over the band; contrast ``C = D / R_max``;
- noise ``sigma = sqrt(n_I**2 + n_R**2)`` with ``n`` the robust pixel noise
  (:func:`robust_noise`), ``n_I`` floored at one quantization level at the band's
  floor (:func:`quantization_step`); significance ``S = D / sigma``;
- a *flank* on each side: within two band widths (plus 3 samples) beyond the edge,
  the excess ``E = I^ - R^`` (the caustic borders the shadow); it counts when its
  maximum ``E_max >= min_flank_significance sigma`` (real light, at ``x_L`` or
  ``x_R``), its power ``sum(E+) >= min_flank_power M`` (the fold deflects the
  light it takes from the band, it does not absorb it, so a real flank carries a
  part of ``M``), and its brightest light exceeds the brightest of the band by
  ``min_flank_significance sigma``: the band is a dip of the frame itself, not
  the top of a sheet that broadened since the reference (its wings then gain what
  its centre lost, but nothing beside the centre is brighter). A flank window
  where the frame saturates counts too: where the sheet itself saturates the
  camera no excess can be measured, and light at the saturation level beside a
  dark band is the caustic.

The frame shows the shadow when at least one flank counts, ``C >= min_contrast_ref``
and ``S >= min_significance``. Every threshold is a ratio of the frame's and the
reference's own intensities: the record's gain and bit depth do not enter. A dimmer
frame, or an absorbing speck (a band without light beside it), is no shadow.

Without a reference (two flanks needed)
---------------------------------------
Only a band between two bright maxima can be told from the sheet's own edge. For a
profile I(x) the features are read from the pair of significant maxima with the
deepest minimum between them:

- peaks ``x_L < x_R``: sub-pixel vertices of a parabola through the three samples at
  each maximum; heights ``P_L, P_R``; floor ``F``: the minimum between the peaks of
  the smoothed profile;
- depth ``D = min(P_L, P_R) - F``; width ``w = x_2 - x_1``, where I crosses the half
  levels ``(P_L + F) / 2`` on the left and ``(P_R + F) / 2`` on the right;
- contrast ``C = D / (P_max - B)`` with ``P_max`` the brightest light of the profile
  and ``B`` its 5th percentile; significance ``S = D / sigma``;

shown when ``C >= min_contrast`` and ``S >= min_significance``.

Saturated samples (NaN) are bright by definition: they are replaced by the largest
finite value of the profile (and of the reference, when given; the saturation level
lies above every unsaturated sample of the record) before the analysis.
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
    "width_mm",  # band width (mm); NaN without a band
    "left_peak_mm",  # x of the left caustic flank's maximum (mm); NaN without one
    "right_peak_mm",  # x of the right caustic flank's maximum (mm); NaN without one
    "center_mm",  # midpoint of the band edges (mm)
    "depth",  # missing light at the band's darkest point (linear intensity)
    "contrast",  # depth / brightest light, dimensionless
    "significance",  # depth / noise, dimensionless
    "noise",  # robust pixel noise, floored at one level (linear intensity)
    "n_flanks",  # bright caustic flanks that count (0, 1 or 2)
)


@dataclass(frozen=True)
class ShadowCriteria:
    """Thresholds of the scale-free shadow decision (module docstring).

    Attributes
    ----------
    min_contrast : float
        Without a reference: minimum depth relative to the brightest light.
    min_significance : float
        Minimum depth (and flank excess) relative to the pixel noise.
    smooth_px : float
        Gaussian smoothing (samples) of the profiles.
    search_halfwidth_mm : float or None
        Only bands (dips) whose darkest point lies within this distance of x = 0.
    level_max : float or None
        Largest recorded value (255 for 8 bit, 65535 for 16 bit); with ``gamma`` it
        sets the noise floor of one quantization level. None: no floor.
    gamma : float
        Camera gamma, ``recorded / level_max = linear ** (1 / gamma)``.
    max_transmission : float
        With a reference: the band is where ``I / R`` is below this.
    min_sheet_fraction : float
        With a reference: the sheet is where ``R >= min_sheet_fraction max R``.
    min_flank_significance : float
        With a reference: a flank's largest excess over R, relative to the noise.
    min_flank_power : float
        With a reference: a flank's excess power, relative to the band's missing
        light.
    min_contrast_ref : float
        With a reference: minimum depth relative to ``max R``.
    """

    min_contrast: float = 0.5
    min_significance: float = 8.0
    smooth_px: float = 1.0
    search_halfwidth_mm: float | None = None
    level_max: float | None = None
    gamma: float = 1.0
    max_transmission: float = 0.5
    min_sheet_fraction: float = 0.1
    min_flank_significance: float = 3.0
    min_flank_power: float = 0.1
    min_contrast_ref: float = 0.1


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


def _checked(
    profile: np.ndarray, x_mm: np.ndarray, name: str = "profile"
) -> tuple[np.ndarray, np.ndarray]:
    """(profile, x) as float arrays (NaN kept: saturated), shapes checked."""
    y = np.asarray(profile, dtype=float)
    x = np.asarray(x_mm, dtype=float)
    if y.shape != x.shape or y.ndim != 1 or y.size < 5:
        raise ExperimentError(
            f"{name} and x_mm must be equal 1-D arrays of >= 5 samples, got {y.shape}"
            f" and {x.shape}"
        )
    if not np.isfinite(y).any():
        raise ExperimentError(f"{name} has no finite sample (all saturated?)")
    return y, x


def _saturated_as_bright(y: np.ndarray, level: float) -> np.ndarray:
    """``y`` with its saturated (NaN) samples set to ``level``."""
    return np.where(np.isfinite(y), y, level)


def _empty(noise: float) -> dict[str, float | bool]:
    out: dict[str, float | bool] = dict.fromkeys(FEATURE_COLUMNS, float("nan"))
    out.update(shows_shadow=False, noise=noise, n_flanks=0)
    return out


def _smooth(y: np.ndarray, smooth_px: float) -> np.ndarray:
    return gaussian_filter1d(y, smooth_px, mode="nearest") if smooth_px else y


def _noise_floor(noise: float, floor: float, crit: ShadowCriteria) -> float:
    """The pixel noise, at least one quantization level at ``floor`` (when known)."""
    if crit.level_max is None:
        return noise
    return max(noise, quantization_step(floor, crit.level_max, crit.gamma))


# ------------------------------------------------------------- against the reference
def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the True runs of ``mask``."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True))


def _band(
    t: np.ndarray,
    inside: np.ndarray,
    deficit: np.ndarray,
    x: np.ndarray,
    crit: ShadowCriteria,
) -> tuple[int, int] | None:
    """The run of dark samples inside the sheet that misses the most light."""
    best, best_loss = None, 0.0
    for a, b in _runs(inside & (t < crit.max_transmission)):
        k = a + int(np.argmax(deficit[a : b + 1]))
        if (
            crit.search_halfwidth_mm is not None
            and abs(x[k]) > crit.search_halfwidth_mm
        ):
            continue
        loss = float(deficit[a : b + 1].sum())
        if loss > best_loss:
            best, best_loss = (int(a), int(b)), loss
    return best


def _edge(t: np.ndarray, inside: np.ndarray, k: int, step: int, level: float) -> float:
    """Fractional index of the band edge beyond band sample ``k`` (direction
    ``step``): where T crosses ``level``, or ``k`` where the sheet or field ends."""
    j = k + step
    if j < 0 or j >= t.size or not inside[j]:
        return float(k)
    return k + step * (level - t[k]) / (t[j] - t[k])


def _flank(
    img: np.ndarray,
    ref: np.ndarray,
    saturated: np.ndarray,
    edge: int,
    step: int,
    reach: int,
) -> dict[str, float | int | bool] | None:
    """The light within ``reach`` samples beyond ``edge`` (direction ``step``): the
    largest excess ``E = img - ref`` and where, the excess power ``sum(E+)``, the
    brightest light ``max img`` and whether the frame saturates there; None at the
    field's end."""
    lo, hi = (edge + 1, edge + reach) if step > 0 else (edge - reach, edge - 1)
    lo, hi = max(lo, 0), min(hi, img.size - 1)
    if lo > hi:
        return None
    window = img[lo : hi + 1] - ref[lo : hi + 1]
    j = int(np.argmax(window))
    return {
        "index": lo + j,
        "excess": float(window[j]),
        "power": float(np.clip(window, 0, None).sum()),
        "brightest": float(img[lo : hi + 1].max()),
        "saturated": bool(saturated[lo : hi + 1].any()),
    }


def _flanks(
    img: np.ndarray,
    ref: np.ndarray,
    saturated: np.ndarray,
    band: tuple[int, int],
    noise: float,
    crit: ShadowCriteria,
) -> list[dict[str, float | int | bool] | None]:
    """The left and right flanks of ``band`` that count (None where none does)."""
    a, b = band
    reach = 2 * (b - a + 1) + 3
    missing = float(np.clip(ref[a : b + 1] - img[a : b + 1], 0, None).sum())
    inside_band = float(img[a : b + 1].max())
    out = []
    for edge, step in ((a, -1), (b, +1)):
        f = _flank(img, ref, saturated, edge, step, reach)
        ok = f is not None and (
            f["saturated"]
            or (
                f["excess"] >= crit.min_flank_significance * noise
                and f["power"] >= crit.min_flank_power * missing
                and f["brightest"] >= inside_band + crit.min_flank_significance * noise
            )
        )
        out.append(f if ok else None)
    return out


def _reference_features(
    y: np.ndarray,
    r: np.ndarray,
    x: np.ndarray,
    saturated: np.ndarray,
    crit: ShadowCriteria,
) -> dict[str, float | bool]:
    """Shadow features of profile ``y`` (``saturated`` samples set bright) against
    the unshadowed reference ``r``."""
    ys, rs = _smooth(y, crit.smooth_px), _smooth(r, crit.smooth_px)
    dark = float(np.percentile(rs, 5))
    img, ref = ys - dark, rs - dark
    noise_i, noise_r = robust_noise(y), robust_noise(r)
    r_max = float(ref.max())
    if not r_max > 0:
        return _empty(float(np.hypot(noise_i, noise_r)))
    inside = ref >= crit.min_sheet_fraction * r_max
    t = np.where(inside, img / np.where(inside, ref, 1.0), np.inf)
    deficit = ref - img
    band = _band(t, inside, deficit, x, crit)
    if band is None:
        return _empty(float(np.hypot(noise_i, noise_r)))
    a, b = band
    floor = float(ys[a : b + 1].min())
    noise = float(np.hypot(_noise_floor(noise_i, floor, crit), noise_r))
    flanks = _flanks(img, ref, saturated, band, noise, crit)
    dx = float(x[1] - x[0])
    x1 = x[0] + _edge(t, inside, a, -1, crit.max_transmission) * dx
    x2 = x[0] + _edge(t, inside, b, +1, crit.max_transmission) * dx
    depth = float(deficit[a : b + 1].max())
    contrast = depth / r_max
    significance = depth / noise if noise > 0 else float("inf")
    n_flanks = sum(f is not None for f in flanks)
    out = _empty(noise)
    out.update(
        width_mm=x2 - x1,
        left_peak_mm=np.nan if flanks[0] is None else float(x[flanks[0]["index"]]),
        right_peak_mm=np.nan if flanks[1] is None else float(x[flanks[1]["index"]]),
        center_mm=0.5 * (x1 + x2),
        depth=depth,
        contrast=contrast,
        significance=significance,
        n_flanks=n_flanks,
        shows_shadow=bool(
            n_flanks >= 1
            and contrast >= crit.min_contrast_ref
            and significance >= crit.min_significance
        ),
    )
    return out


# ------------------------------------------------------------- two flanks, no reference
def _deepest_pair(
    ys: np.ndarray, x: np.ndarray, noise: float, crit: ShadowCriteria
) -> tuple[int, int, int] | None:
    """(left peak, floor, right peak) indices of the significant maxima pair with the
    deepest minimum between them (any pair, not only neighbours: a noise bump on the
    floor of a wide shadow must not split it)."""
    peaks, _ = find_peaks(ys, prominence=max(3.0 * noise, 1e-12))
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
    return None if best is None else best[1:]


def _refined_peak(y: np.ndarray, x: np.ndarray, i: int) -> tuple[float, float, int]:
    """(x, height, index) of a peak on the raw profile near smoothed peak ``i``."""
    lo, hi = max(i - 2, 0), min(i + 3, y.size)
    j = lo + int(np.argmax(y[lo:hi]))
    off, val = _parabolic_vertex(y, j)
    return float(x[j] + off * (x[1] - x[0])), val, j


def _two_flank_features(
    y: np.ndarray, x: np.ndarray, crit: ShadowCriteria
) -> dict[str, float | bool]:
    """Shadow features of a profile alone (two bright flanks needed)."""
    noise = robust_noise(y)
    ys = _smooth(y, crit.smooth_px)
    background = float(np.percentile(y, 5))
    # Peaks must stand out of the noise; noise of the smoothed profile is lower, so the
    # raw noise is a conservative prominence floor.
    pair = _deepest_pair(ys, x, noise, crit)
    if pair is None:
        return _empty(noise)
    i0, k, i1 = pair
    (xl, pl, jl), (xr, pr, jr) = _refined_peak(y, x, i0), _refined_peak(y, x, i1)
    floor = float(ys[k])
    depth = min(pl, pr) - floor
    dx = float(x[1] - x[0])
    x1 = x[0] + _crossing(y, k, jl, 0.5 * (pl + floor)) * dx
    x2 = x[0] + _crossing(y, k, jr, 0.5 * (pr + floor)) * dx
    # Against the brightest caustic light of the profile, not the smaller of the two
    # flanking maxima: a dip between a grey-level bump of the dark background and the
    # laser peak is then a tiny fraction of the caustic.
    height = max(float(np.max(ys)), pl, pr) - background
    contrast = depth / height if height > 0 else 0.0
    # Depth is a difference of levels around the dark floor: below one quantization
    # level there it is not resolved, whatever the codec did to the pixel noise.
    noise = _noise_floor(noise, floor, crit)
    significance = depth / noise if noise > 0 else float("inf")
    out = _empty(noise)
    out.update(
        width_mm=x2 - x1,
        left_peak_mm=xl,
        right_peak_mm=xr,
        center_mm=0.5 * (x1 + x2),
        depth=depth,
        contrast=contrast,
        significance=significance,
        n_flanks=2,
        shows_shadow=bool(
            contrast >= crit.min_contrast and significance >= crit.min_significance
        ),
    )
    return out


# --------------------------------------------------------------------------- public
def shadow_features(
    profile: np.ndarray,
    x_mm: np.ndarray,
    criteria: ShadowCriteria | None = None,
    reference: np.ndarray | None = None,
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
    reference : numpy.ndarray, optional
        (n,) the unshadowed sheet profile on ``x_mm`` (measured before the sulcus).
        With it one bright flank suffices; without it two are needed.

    Returns
    -------
    dict
        The :data:`FEATURE_COLUMNS`.
    """
    crit = criteria or ShadowCriteria()
    y, x = _checked(profile, x_mm)
    if reference is None:
        return _two_flank_features(_saturated_as_bright(y, np.nanmax(y)), x, crit)
    r, _ = _checked(reference, x_mm, "reference")
    # A saturated sample is brighter than every unsaturated one of the record.
    level = max(float(np.nanmax(y)), float(np.nanmax(r)))
    saturated = ~np.isfinite(y)
    y, r = _saturated_as_bright(y, level), _saturated_as_bright(r, level)
    return _reference_features(y, r, x, saturated, crit)


def shadow_table(
    profiles: np.ndarray,
    x_mm: np.ndarray,
    criteria: ShadowCriteria | None = None,
    reference: np.ndarray | None = None,
) -> pd.DataFrame:
    """Shadow features of every frame: one row per frame, :data:`FEATURE_COLUMNS`
    (``reference``: the unshadowed sheet profile, see :func:`shadow_features`)."""
    profiles = np.atleast_2d(profiles)
    rows = [shadow_features(p, x_mm, criteria, reference) for p in profiles]
    table = pd.DataFrame(rows, columns=list(FEATURE_COLUMNS))
    table.index.name = "frame"
    return table


# ------------------------------------------------------------- what the light does
#: Per-row columns of :func:`light_features` (besides :data:`FEATURE_COLUMNS`).
LIGHT_COLUMNS = (
    "dark_centre",  # bool: the sheet's core holds a dark centre (dip or sheet gone)
    "sheet_gone",  # bool: the field went dark, or the core's darkest point did
    "centre_mm",  # x of the core's least-transmitting point (mm)
    "centre_transmission",  # I^/R^ there, dimensionless
    "centre_dip",  # I^ there over the smaller of the brightest light on each side
    "centre_dip_bright",  # I^ there over the larger of them
    "field_light",  # sum I^ / sum R^ over the field, dimensionless
    "width_lower_bound",  # bool: a band edge lies at the field's end (flank outside)
)


@dataclass(frozen=True)
class LightCriteria:
    """Thresholds of :func:`light_features` (module docstring, "What the light
    does"); every one a ratio of the frame's and the reference's own light.

    Attributes
    ----------
    dark_fraction : float
        The sheet is gone from its core when the field's brightest light is below
        this fraction of the reference's peak (the field gone dark), or the core's
        darkest point holds less than this fraction of the brightest light beside it
        (the flanks took its light).
    dip_level : float
        A dark centre: the darkest point holds less than this fraction of the
        brightest light on each side of it (the half level of a band's edges).
    core_level : float
        The sheet's core: where the reference holds at least this fraction of its
        peak (0.5: the full width at half maximum).
    window_px : int
        Half-width (samples) of the mean taken at the darkest point. One: the
        narrowest shadow a camera resolves is about three samples across, and a
        wider mean fills it with the (often saturated) light of its flanks.
    abrupt_ratio : float
        A formation is abrupt: in one step the centre's light falls by at least this
        factor, or the dark centre widens by at least this factor.
    relit_transmission : float
        After a formation the central sheet has returned (a vanishing) when the
        core's darkest point holds at least this fraction of its reference light
        and no dark centre is left (a shadow narrower than the camera's blur, with
        one dim flank, keeps the centre below it).
    """

    dark_fraction: float = 0.2
    relit_transmission: float = 0.5
    dip_level: float = 0.5
    core_level: float = 0.5
    window_px: int = 1
    abrupt_ratio: float = 2.0


def _side_edge(img: np.ndarray, k: int, step: int, level: float) -> tuple[float, bool]:
    """Fractional index where ``img`` first reaches ``level`` walking from ``k`` in
    direction ``step``, and whether the walk ran off the field instead."""
    j = k
    while 0 <= j + step < img.size:
        j += step
        if img[j] >= level:
            prev = j - step
            den = img[j] - img[prev]
            frac = min(max((level - img[prev]) / den, 0.0), 1.0) if den > 0 else 1.0
            return prev + step * frac, False
    return float(j), True


def light_features(
    profile: np.ndarray,
    x_mm: np.ndarray,
    reference: np.ndarray,
    criteria: ShadowCriteria | None = None,
    light: LightCriteria | None = None,
) -> dict[str, float | bool]:
    """What the light of one raster row does against the unshadowed sheet.

    With ``I^ = I - b`` and ``R^ = R - b`` (smoothed by ``smooth_px``; ``b`` the 5th
    percentile of R, the dark level), the sheet's *core* is where ``R^ >=
    core_level max R^``; ``x_d`` the core's darkest point relative to the sheet:
    where ``I^ / R^`` is least (I^ the mean over ``2 window_px + 1`` samples; the
    least absolute light would be the core's edge, where R^ is half its peak,
    whenever the shadow is narrower than the mean's reach). There

    - ``t = I^(x_d) / R^(x_d)`` (``centre_transmission``), the light the centre
      kept;
    - ``P_L, P_R`` the brightest light (same mean) of the field on each side of
      ``x_d`` (a side without light above ``min_significance`` sigma counts as
      dark), ``d = I^(x_d) / min(P_L, P_R)`` (``centre_dip``) and ``d_b = I^(x_d) /
      max(P_L, P_R)`` (``centre_dip_bright``);
    - the sheet is *gone* from its core when the field went dark (its brightest
      light below ``dark_fraction max R^``) or ``d_b < dark_fraction`` (the
      centre is dark beside the light that left it); a *dark centre* when the
      sheet is gone or ``d < dip_level`` with light on both sides;
    - band edges: from ``x_d`` outward, where I^ reaches ``dip_level`` times that
      side's brightest light; an edge that runs off the field (its flank outside
      the camera's view) is the field's end, and the width is then a lower bound
      (``width_lower_bound``); the flank maxima ``left/right_peak_mm``, each the
      first maximum of the windowed light outward from its edge (NaN when the
      flank is outside); ``field_light = sum I^ / sum R^``.

    ``shows_shadow`` is the dark centre of this row alone; whether it is a sulcus
    or the smooth branch's precursor is decided over the rows
    (:func:`analysis.caustic.light_events`).

    Returns
    -------
    dict
        :data:`FEATURE_COLUMNS` and :data:`LIGHT_COLUMNS`.
    """
    crit = criteria or ShadowCriteria()
    lc = light or LightCriteria()
    y, x = _checked(profile, x_mm)
    r, _ = _checked(reference, x_mm, "reference")
    level = max(float(np.nanmax(y)), float(np.nanmax(r)))
    y, r = _saturated_as_bright(y, level), _saturated_as_bright(r, level)
    ys, rs = _smooth(y, crit.smooth_px), _smooth(r, crit.smooth_px)
    dark = float(np.percentile(rs, 5))
    img, ref = ys - dark, rs - dark
    out: dict[str, float | bool] = dict.fromkeys(
        (*FEATURE_COLUMNS, *LIGHT_COLUMNS), float("nan")
    )
    noise = float(np.hypot(robust_noise(y), robust_noise(r)))
    out.update(
        shows_shadow=False,
        dark_centre=False,
        sheet_gone=False,
        width_lower_bound=False,
        n_flanks=0,
        noise=noise,
    )
    r_max = float(ref.max())
    if not r_max > 0:
        return out
    n = lc.window_px
    kernel = np.ones(2 * n + 1) / (2 * n + 1)
    img_w = np.convolve(np.pad(img, n, mode="edge"), kernel, mode="valid")
    core = np.flatnonzero(ref >= lc.core_level * r_max)
    k = int(core[np.argmin(img_w[core] / ref[core])])
    centre_light = max(float(img_w[k]), 0.0)
    t = centre_light / float(ref[k])
    lit = crit.min_significance * noise
    left = float(img_w[:k].max()) if k > 0 else 0.0
    right = float(img_w[k + 1 :].max()) if k < img.size - 1 else 0.0
    sides = [s if s >= lit else 0.0 for s in (left, right)]
    both_lit = min(sides) > 0
    dip = centre_light / min(sides) if both_lit else float("nan")
    dip_bright = centre_light / max(sides) if max(sides) > 0 else float("nan")
    field_dark = float(img_w.max()) < lc.dark_fraction * r_max
    gone = bool(field_dark or dip_bright < lc.dark_fraction)
    dark_centre = bool(gone or (both_lit and dip < lc.dip_level))
    dx = float(x[1] - x[0])
    out.update(
        centre_mm=float(x[k]),
        centre_transmission=t,
        centre_dip=dip,
        centre_dip_bright=dip_bright,
        field_light=float(np.clip(img, 0, None).sum() / np.clip(ref, 0, None).sum()),
        sheet_gone=bool(gone),
        dark_centre=dark_centre,
        shows_shadow=dark_centre,
        depth=float(ref[k] - centre_light),
        contrast=float((ref[k] - centre_light) / r_max),
        significance=float((ref[k] - centre_light) / noise) if noise > 0 else np.inf,
    )
    if not dark_centre:
        return out
    peaks, outside = [], []
    for side, step in ((sides[0], -1), (sides[1], +1)):
        if side > 0:
            e, off = _side_edge(img, k, step, lc.dip_level * side)
        else:
            e, off = (0.0 if step < 0 else float(img.size - 1)), True
        outside.append(off)
        if off:
            peaks.append(float("nan"))
        else:
            # the flank's first maximum outward from the edge (the caustic's inner
            # peak, not the brightest speckle of a broad side)
            j = int(np.floor(e)) if step < 0 else int(np.ceil(e))
            j = min(max(j, 0), img.size - 1)
            while 0 <= j + step < img.size and img_w[j + step] >= img_w[j]:
                j += step
            peaks.append(float(x[j]))
        if step < 0:
            x1 = x[0] + e * dx
        else:
            x2 = x[0] + e * dx
    out.update(
        width_mm=float(x2 - x1),
        center_mm=float(0.5 * (x1 + x2)),
        left_peak_mm=peaks[0],
        right_peak_mm=peaks[1],
        n_flanks=int(sum(np.isfinite(p) for p in peaks)),
        width_lower_bound=bool(any(outside)),
    )
    return out


def light_table(
    profiles: np.ndarray,
    x_mm: np.ndarray,
    reference: np.ndarray,
    criteria: ShadowCriteria | None = None,
    light: LightCriteria | None = None,
) -> pd.DataFrame:
    """:func:`light_features` of every row (index ``frame``)."""
    profiles = np.atleast_2d(profiles)
    rows = [light_features(p, x_mm, reference, criteria, light) for p in profiles]
    table = pd.DataFrame(rows, columns=[*FEATURE_COLUMNS, *LIGHT_COLUMNS])
    table.index.name = "frame"
    return table
