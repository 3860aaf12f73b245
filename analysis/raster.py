"""Sampling a camera record along the raster line: intensity against screen x (mm).

The line runs from end point ``p0 = [u0, v0]`` to ``p1`` (0-based pixel centres, u =
column, v = row). With unit tangent ``t = (p1 - p0) / |p1 - p0|`` and normal
``n = (-t_v, t_u)``, sample k of parallel line j sits at

    q_jk = p0 + s_k t + o_j n,
    s_k = k * step_px,   o_j = (j - (n_lines - 1) / 2) * spacing_px,

and its screen coordinate is the signed distance from the line point nearest the axis,

    x_k = (s_k - (a - p0) . t) * mm_per_px,   a = axis_px,

positive toward ``p1`` (EXPERIMENT_FORMAT.md). Intensity at q is the bilinear
interpolation of the four surrounding pixel centres (of the linear intensity), and the
profile is the mean over the parallel lines. A profile sample is NaN when any pixel
with a non-zero interpolation weight is saturated, since the mean would then be biased
low.

The interpolation indices and weights are computed once per record; per frame only
the few pixels needed are gathered and linearized, so sampling costs little next to
decoding.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.errors import ExperimentError
from analysis.video import Linearizer, iter_raw_frames, make_linearizer


@dataclass(frozen=True)
class RasterLine:
    """Precomputed bilinear sampling of parallel lines in a frame of given shape.

    Attributes
    ----------
    x_mm : numpy.ndarray
        (n_samples,) screen x (mm) of the samples.
    u, v : numpy.ndarray
        (n_lines, n_samples) pixel coordinates of every sample.
    index : numpy.ndarray
        (4, n_lines, n_samples) flat pixel indices of the four neighbours.
    weight : numpy.ndarray
        (4, n_lines, n_samples) float32 bilinear weights (sum 1).
    frame_shape : tuple of int
        (height, width) of the frames it samples.
    """

    x_mm: np.ndarray
    u: np.ndarray
    v: np.ndarray
    index: np.ndarray
    weight: np.ndarray
    frame_shape: tuple[int, int]


def raster_line(
    line_px: Sequence[Sequence[float]],
    axis_px: Sequence[float],
    mm_per_px: float,
    frame_shape: tuple[int, ...],
    *,
    n_lines: int = 5,
    spacing_px: float = 1.0,
    step_px: float = 1.0,
) -> RasterLine:
    """Sampling geometry of the raster line (equations in the module docstring).

    Parameters
    ----------
    line_px : [[u0, v0], [u1, v1]]
        End points, 0-based pixel centres.
    axis_px : [u, v]
        Pixel where screen x = 0 (its nearest point on the line is x = 0).
    mm_per_px : float
        Scale at the screen (mm per pixel).
    frame_shape : tuple
        Shape of the frames, (height, width[, planes]).
    n_lines : int
        Number of parallel lines averaged (offsets along the normal).
    spacing_px : float
        Distance between parallel lines (px).
    step_px : float
        Distance between samples along the line (px).

    Raises
    ------
    ExperimentError
        Degenerate line, non-positive scale, or a sample outside the frame.
    """
    p = np.asarray(line_px, dtype=float)
    a = np.asarray(axis_px, dtype=float)
    if p.shape != (2, 2) or not np.isfinite(p).all():
        raise ExperimentError(
            f"raster_line_px must be [[u0, v0], [u1, v1]], got {np.asarray(line_px)!r}"
        )
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ExperimentError(f"axis_px must be [u, v], got {axis_px!r}")
    if not (np.isfinite(mm_per_px) and mm_per_px > 0):
        raise ExperimentError(f"mm_per_px must be positive, got {mm_per_px!r}")
    if n_lines < 1 or not spacing_px > 0 or not step_px > 0:
        raise ExperimentError(
            f"n_lines >= 1, spacing_px > 0 and step_px > 0 expected, got {n_lines},"
            f" {spacing_px}, {step_px}"
        )
    height, width = int(frame_shape[0]), int(frame_shape[1])
    d = p[1] - p[0]
    length = float(np.hypot(*d))
    if length == 0:
        raise ExperimentError(f"raster_line_px end points coincide: {p.tolist()}")
    t = d / length
    n = np.array([-t[1], t[0]])
    s = np.arange(int(np.floor(length / step_px + 1e-9)) + 1) * step_px
    o = (np.arange(n_lines) - (n_lines - 1) / 2) * spacing_px
    q = p[0] + s[None, :, None] * t + o[:, None, None] * n  # (lines, samples, 2)
    u, v = q[..., 0], q[..., 1]
    eps = 1e-9
    if (
        u.min() < -eps
        or v.min() < -eps
        or u.max() > width - 1 + eps
        or v.max() > height - 1 + eps
    ):
        raise ExperimentError(
            f"raster_line_px {p.tolist()} (with {n_lines} parallel lines"
            f" {spacing_px:g} px apart) leaves the {width}x{height} px frame: samples"
            f" span u in [{u.min():.1f}, {u.max():.1f}], v in [{v.min():.1f},"
            f" {v.max():.1f}]; expected 0 <= u <= {width - 1}, 0 <= v <= {height - 1}"
        )
    u = np.clip(u, 0, width - 1)
    v = np.clip(v, 0, height - 1)
    # The lower-left neighbour, kept one short of the last pixel so that i0 + 1 exists;
    # a sample exactly on the last row/column then gets weight 1 on i0 + 1.
    i0 = np.minimum(np.floor(u), max(width - 2, 0)).astype(np.int64)
    j0 = np.minimum(np.floor(v), max(height - 2, 0)).astype(np.int64)
    fu, fv = u - i0, v - j0
    i1 = np.minimum(i0 + 1, width - 1)
    j1 = np.minimum(j0 + 1, height - 1)
    index = np.stack(
        [j0 * width + i0, j0 * width + i1, j1 * width + i0, j1 * width + i1]
    )
    weight = np.stack(
        [(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv]
    ).astype(np.float32)
    s_axis = float((a - p[0]) @ t)
    x_mm = (s - s_axis) * mm_per_px
    return RasterLine(x_mm, u, v, index, weight, (height, width))


def sample_frame(
    raw: np.ndarray, line: RasterLine, linearizer: Linearizer
) -> tuple[np.ndarray, np.ndarray]:
    """Profile of one recorded frame along the raster line.

    Parameters
    ----------
    raw : numpy.ndarray
        Recorded frame, (h, w) or (h, w, planes).
    line : RasterLine
        Sampling geometry for frames of this shape.
    linearizer : Linearizer
        Recorded value -> linear intensity of the channel.

    Returns
    -------
    profile : numpy.ndarray
        (n_samples,) float64 mean linear intensity over the parallel lines; NaN where a
        contributing pixel is saturated.
    saturated : numpy.ndarray
        (n_samples,) bool.
    """
    if raw.shape[:2] != line.frame_shape:
        raise ExperimentError(
            f"frame of {raw.shape[1]}x{raw.shape[0]} px does not match the raster"
            " line's"
            f" {line.frame_shape[1]}x{line.frame_shape[0]} px"
        )
    n_lines = line.weight.shape[1]
    weight = line.weight.reshape(-1, line.weight.shape[-1])  # (4 n_lines, n_samples)
    planes = 1 if raw.ndim == 2 else raw.shape[2]
    if linearizer.weights is None:
        # One plane (grey, a colour channel, or grey content in three planes): a 1-D
        # take of only the pixels needed is the fast path.
        plane = linearizer.plane or 0
        flat_index = line.index.reshape(weight.shape) * planes + plane
        gathered = np.ravel(raw).take(flat_index)
        values = linearizer.lut.take(gathered)
        sat_px = gathered >= linearizer.saturation_level
    else:
        flat = raw.reshape(-1, planes)
        values, sat_px = linearizer(flat[line.index.reshape(weight.shape)])
    profile = np.einsum("ij,ij->j", values, weight, dtype=np.float64) / n_lines
    # A zero-weight neighbour (sample on a pixel centre) must not flag saturation.
    if sat_px.any():
        sat = (sat_px & (weight > 0)).any(axis=0)
        profile[sat] = np.nan
    else:
        sat = np.zeros(profile.shape, dtype=bool)
    return profile, sat


@dataclass(frozen=True)
class Raster:
    """Profiles of every frame of a record along the raster line.

    Attributes
    ----------
    x_mm : numpy.ndarray
        (n_samples,) screen x (mm).
    profiles : numpy.ndarray
        (n_frames, n_samples) linear intensity (dimensionless, [0, 1]); NaN = saturated.
    saturated_fraction : numpy.ndarray
        (n_frames,) fraction of each profile's samples flagged saturated.
    n_frames : int
        Frames decoded.
    source : str
        The record read.
    """

    x_mm: np.ndarray
    profiles: np.ndarray
    saturated_fraction: np.ndarray
    n_frames: int
    source: str


def sample_frames(
    frames: Iterable[np.ndarray],
    line_px: Sequence[Sequence[float]],
    axis_px: Sequence[float],
    mm_per_px: float,
    *,
    channel: str = "luminance",
    gamma: float = 1.0,
    saturation_level: float | None = None,
    n_lines: int = 5,
    spacing_px: float = 1.0,
    step_px: float = 1.0,
    source: str = "record",
) -> Raster:
    """Raster of an iterable of recorded frames (see :func:`extract_raster`)."""
    line = lin = None
    profiles, fractions = [], []
    for raw in frames:
        if line is None:
            line = raster_line(
                line_px,
                axis_px,
                mm_per_px,
                raw.shape,
                n_lines=n_lines,
                spacing_px=spacing_px,
                step_px=step_px,
            )
            lin = make_linearizer(raw, channel, gamma, saturation_level, source=source)
        profile, sat = sample_frame(raw, line, lin)
        profiles.append(profile)
        fractions.append(sat.mean())
    if line is None:
        raise ExperimentError(f"{source}: no frames to sample (read 0 frames)")
    return Raster(
        line.x_mm, np.array(profiles), np.array(fractions), len(profiles), str(source)
    )


def extract_raster(
    path: str | Path,
    line_px: Sequence[Sequence[float]],
    axis_px: Sequence[float],
    mm_per_px: float,
    *,
    channel: str = "luminance",
    gamma: float = 1.0,
    saturation_level: float | None = None,
    n_lines: int = 5,
    spacing_px: float = 1.0,
    step_px: float = 1.0,
) -> Raster:
    """Decode a record and sample every frame along the raster line.

    Parameters
    ----------
    path : str or Path
        .avi/.mp4 file or folder of .png frames.
    line_px, axis_px, mm_per_px
        ``camera.raster_line_px``, ``camera.axis_px``, ``camera.mm_per_px``.
    channel, gamma, saturation_level
        ``camera.channel``, ``camera.gamma``, ``camera.saturation_level``.
    n_lines, spacing_px, step_px
        Parallel lines averaged, their spacing (px) and the sample step (px).

    Returns
    -------
    Raster
        Profiles (linear intensity) against screen x (mm) and saturated fractions.
    """
    return sample_frames(
        iter_raw_frames(path),
        line_px,
        axis_px,
        mm_per_px,
        channel=channel,
        gamma=gamma,
        saturation_level=saturation_level,
        n_lines=n_lines,
        spacing_px=spacing_px,
        step_px=step_px,
        source=str(path),
    )
