"""Synthetic camera records with known answers, for the video-analysis tests.

Everything is drawn from explicit formulas (seeded noise), written with OpenCV into a
temporary folder, and read back through the code under test.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from analysis.steps import DWELL_COLUMNS

HALF_MAX = np.sqrt(
    2.0 * np.log(2.0)
)  # half width at half maximum / sigma of a Gaussian


def gaussian(x: np.ndarray, x0: float, sigma: float) -> np.ndarray:
    return np.exp(-0.5 * ((x - x0) / sigma) ** 2)


def caustic_profile(
    x_mm: np.ndarray,
    *,
    shadow: bool,
    peak_mm: float = 1.2,
    peak_sigma_mm: float = 0.3,
    band_sigma_mm: float = 2.0,
    background: float = 0.05,
    height: float = 0.6,
) -> np.ndarray:
    """Linear-intensity profile: a Gaussian band, or two Gaussian peaks at +-peak_mm.

    With the shadow, the floor between the peaks is ``background`` and each peak's
    inner half-depth point lies at ``peak_mm - peak_sigma_mm * sqrt(2 ln 2)``, so the
    shadow width is ``2 (peak_mm - peak_sigma_mm sqrt(2 ln 2))`` (exact while the two
    Gaussians do not overlap, ``peak_mm >= 4 peak_sigma_mm``).
    """
    if shadow:
        bump = gaussian(x_mm, -peak_mm, peak_sigma_mm) + gaussian(
            x_mm, peak_mm, peak_sigma_mm
        )
    else:
        bump = gaussian(x_mm, 0.0, band_sigma_mm)
    return background + height * bump


def shadow_width_mm(peak_mm: float, peak_sigma_mm: float) -> float:
    """Exact width (between half-depth points) of :func:`caustic_profile`'s shadow."""
    return 2.0 * (peak_mm - peak_sigma_mm * HALF_MAX)


def frame_from_profile(
    profile_fn,
    shape: tuple[int, int],
    axis_px: Sequence[float],
    mm_per_px: float,
    *,
    rng: np.random.Generator | None = None,
    noise: float = 0.0,
    dtype: type = np.uint8,
    tilt_deg: float = 0.0,
) -> np.ndarray:
    """Grey frame carrying ``profile_fn(x_mm)`` along a direction tilted by tilt_deg.

    x = ((u - a_u) cos(t) + (v - a_v) sin(t)) * mm_per_px, constant across that
    direction (plus noise). Returns recorded values ``round(I * max)`` clipped to the
    type's range.
    """
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(float)
    t = np.radians(tilt_deg)
    x = ((u - axis_px[0]) * np.cos(t) + (v - axis_px[1]) * np.sin(t)) * mm_per_px
    img = profile_fn(x)
    if rng is not None and noise > 0:
        img = img + rng.normal(0.0, noise, img.shape)
    top = np.iinfo(dtype).max
    return np.clip(np.round(img * top), 0, top).astype(dtype)


def write_video(path: Path, frames: Sequence[np.ndarray], fourcc: str = "FFV1") -> Path:
    """Write frames (grey or BGR, uint8; uint16 grey only with FFV1) to a video file."""
    first = frames[0]
    h, w = first.shape[:2]
    colour = first.ndim == 3
    params = [cv2.VIDEOWRITER_PROP_IS_COLOR, int(colour)]
    if first.dtype == np.uint16:
        params += [cv2.VIDEOWRITER_PROP_DEPTH, cv2.CV_16U]
    writer = cv2.VideoWriter(
        str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), 10.0, (w, h), params
    )
    if not writer.isOpened():
        raise RuntimeError(f"cannot open a {fourcc} writer for {path}")
    for f in frames:
        writer.write(f)
    writer.release()
    return path


def write_pngs(folder: Path, frames: Sequence[np.ndarray]) -> Path:
    """Write frames as folder/frame_00000.png, ... (lexicographic = frame order)."""
    folder.mkdir(parents=True, exist_ok=True)
    for k, f in enumerate(frames):
        if not cv2.imwrite(str(folder / f"frame_{k:05d}.png"), f):
            raise RuntimeError(f"cannot write frame {k} into {folder}")
    return folder


def steps_table(
    gaps_mm: Sequence[float],
    cycles: Sequence[int],
    *,
    dwell_s: float = 50.0,
    move_s: float = 1.0,
) -> pd.DataFrame:
    """Steps table with one move + dwell per gap; move k spans [k T, k T + move_s]."""
    gaps = np.asarray(gaps_mm, float)
    period = dwell_s + move_s
    start = np.arange(gaps.size) * period
    prev = np.r_[gaps[0] + 1.0, gaps[:-1]]
    return pd.DataFrame(
        {
            "step": np.arange(gaps.size),
            "cycle": np.asarray(cycles, int),
            "branch": np.where(gaps < prev, "loading", "unloading"),
            "move_start_s": start,
            "move_end_s": start + move_s,
            "dwell_end_s": start + period,
            "gap_mm": gaps,
        }
    )


def steps_from_gap_log(time_s: np.ndarray, gap_mm: np.ndarray) -> pd.DataFrame:
    """Minimal steps table from a plate-gap record (for the sample-a driver only).

    A move is a run of samples where the gap changes (runs closer than 0.2 s merged);
    the rest before the first move is step 0. A cycle starts at each decreasing move
    that follows an increasing one.
    """
    t = np.asarray(time_s, float)
    g = np.asarray(gap_mm, float)
    changing = np.flatnonzero(np.diff(g) != 0)
    if changing.size == 0:
        raise ValueError("gap never changes")
    split = np.flatnonzero(np.diff(t[changing]) > 0.2)
    first = np.r_[changing[0], changing[split + 1]]
    last = np.r_[changing[split], changing[-1]] + 1
    rows = [dict(move_start_s=t[0], move_end_s=t[0], gap_mm=g[0], direction=-1)]
    for a, b in zip(first, last, strict=True):
        rows.append(
            dict(
                move_start_s=t[a],
                move_end_s=t[b],
                gap_mm=g[b],
                direction=int(np.sign(g[b] - g[a])),
            )
        )
    table = pd.DataFrame(rows)
    table["dwell_end_s"] = np.r_[table["move_start_s"].to_numpy()[1:], t[-1]]
    d = table["direction"].to_numpy()
    table["cycle"] = np.cumsum(np.r_[0, (d[1:] < 0) & (d[:-1] > 0)])
    table["branch"] = np.where(d < 0, "loading", "unloading")
    table["step"] = np.arange(len(table))
    table["gap_mm"] = table["gap_mm"].round(6)
    return table[list(DWELL_COLUMNS)]
