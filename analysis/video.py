"""Reading camera records: AVI/MP4 video or a folder of PNG files, 8 or 16 bit (TIFF
stacks and folders: :mod:`analysis.tiff`; Phantom .cine: :mod:`analysis.cine`).

Every frame is decoded (a container's frame count is never trusted, but it is
checked: a video that decodes to another number of frames than its header announces
is truncated or corrupt, and :func:`iter_raw_frames` logs a warning with both numbers
through the ``analysis.video`` logger when it reaches the end). 16-bit depth is
kept: OpenCV reduces frames to 8-bit BGR unless ``CAP_PROP_CONVERT_RGB`` is off, so a
record is first opened with conversion off; if that yields 8-bit frames (for YUV codecs
OpenCV then returns only the luma plane), it is reopened with conversion on to get the
colour planes. Codecs that only carry 8-bit YUV (MJPG, XVID, mp4v, ...) are opened with
conversion on directly.

Intensities are linearized with the camera's gamma,

    recorded / level_max = linear ** (1 / gamma),
    linear = (recorded / level_max) ** gamma,

with ``level_max`` the largest value of the image's type (255 or 65535), so linear
intensity is dimensionless in [0, 1]. ``channel = "luminance"`` combines the linearized
colour planes with the Rec. 709 weights ``Y = 0.2126 R + 0.7152 G + 0.0722 B``; a grey
record (one plane, or three identical planes) has only ``"luminance"``. A pixel is
saturated when its recorded value (in any plane that enters the channel) reaches
``saturation_level`` (default ``level_max``).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from analysis import cine, tiff  # a lab's own formats (TIFF, Phantom .cine)
from analysis.cine import CINE_SUFFIXES, check_time_stamps, cine_time_stamps
from analysis.errors import ExperimentError
from analysis.frame_names import numbered_pngs

CHANNELS = ("luminance", "red", "green", "blue")
# OpenCV stores colour planes as B, G, R.
_PLANE = {"blue": 0, "green": 1, "red": 2}
_LUMA_BGR = np.array([0.0722, 0.7152, 0.2126])
VIDEO_SUFFIXES = (".avi", ".mp4")
# 8-bit YUV codecs: decoded straight to B, G, R (conversion off would give only luma).
_YUV8_CODECS = ("MJPG", "XVID", "MP4V", "DIVX", "FMP4", "H264", "AVC1")

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Frame:
    """One decoded, linearized frame.

    Attributes
    ----------
    index : int
        0-based frame index in decoding order.
    intensity : numpy.ndarray
        (height, width) float32 linear intensity in [0, 1] of the selected channel.
    saturated : numpy.ndarray
        (height, width) bool, True where the recorded value reached saturation.
    """

    index: int
    intensity: np.ndarray
    saturated: np.ndarray


@dataclass(frozen=True)
class Linearizer:
    """Maps recorded pixel values of one record to linear intensity of one channel.

    Build it with :func:`make_linearizer` from the first decoded frame. Applying it to
    an array of recorded values (last axis = planes for a colour record) returns the
    linear intensity and the saturation flag; the raster sampler applies it to the few
    pixels it gathers, so a frame is never converted whole.
    """

    lut: np.ndarray  # float32, recorded value -> linear intensity in [0, 1]
    plane: int | None  # colour plane used, or None (grey or luminance)
    weights: np.ndarray | None  # luminance weights over B, G, R planes, or None
    saturation_level: float

    def __call__(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear intensity and saturation of recorded values.

        Parameters
        ----------
        values : numpy.ndarray
            Recorded integer values, shape (...,) for grey or (..., planes) for colour.

        Returns
        -------
        intensity : numpy.ndarray
            float32 linear intensity, shape (...,).
        saturated : numpy.ndarray
            bool, shape (...,).
        """
        if self.plane is not None:
            values = values[..., self.plane]
        linear = self.lut[values]
        saturated = values >= self.saturation_level
        if self.weights is not None:
            linear = linear @ self.weights.astype(np.float32)
            saturated = saturated.any(axis=-1)
        return linear.astype(np.float32, copy=False), saturated


def make_linearizer(
    first: np.ndarray,
    channel: str = "luminance",
    gamma: float = 1.0,
    saturation_level: float | None = None,
    *,
    grey: bool | None = None,
    source: str | Path = "record",
) -> Linearizer:
    """Build the value -> linear-intensity map for a record from its first frame.

    Parameters
    ----------
    first : numpy.ndarray
        First decoded frame, (h, w) grey or (h, w, 3) B, G, R; uint8 or uint16.
    channel : str
        "luminance", "red", "green" or "blue".
    gamma : float
        Camera gamma, recorded = linear ** (1 / gamma); positive.
    saturation_level : float, optional
        Recorded value at which a pixel saturates; default the dtype's maximum.
    grey : bool, optional
        Whether a 3-plane record carries grey content (identical planes); detected from
        ``first`` when not given.
    source : str or Path
        File named in error messages.
    """
    if channel not in CHANNELS:
        raise ExperimentError(
            f"{source}: channel {channel!r} is not one of {', '.join(CHANNELS)}"
        )
    if not (np.isfinite(gamma) and gamma > 0):
        raise ExperimentError(
            f"{source}: gamma must be a positive number, got {gamma!r}"
        )
    if first.dtype not in (np.uint8, np.uint16):
        raise ExperimentError(
            f"{source}: pixel type {first.dtype} is not supported (expected 8 or 16"
            " bit)"
        )
    level_max = float(np.iinfo(first.dtype).max)
    if saturation_level is None:
        saturation_level = level_max
    if not (0 < saturation_level <= level_max):
        raise ExperimentError(
            f"{source}: saturation_level {saturation_level!r} is outside"
            f" (0, {level_max:g}]"
            f" for this {8 * first.dtype.itemsize}-bit record"
        )
    lut = ((np.arange(int(level_max) + 1) / level_max) ** gamma).astype(np.float32)
    planes = 1 if first.ndim == 2 else first.shape[2]
    if planes == 1:
        if channel != "luminance":
            raise ExperimentError(
                f"{source}: channel {channel!r} does not exist in this grey record"
                ' (one plane); use channel = "luminance"'
            )
        return Linearizer(lut, None, None, float(saturation_level))
    if grey is None:
        grey = bool(
            np.array_equal(first[..., 0], first[..., 1])
            and np.array_equal(first[..., 1], first[..., 2])
        )
    if grey:
        if channel != "luminance":
            raise ExperimentError(
                f"{source}: channel {channel!r} does not exist: the record is grey (its"
                ' three decoded planes are identical); use channel = "luminance"'
            )
        return Linearizer(lut, 0, None, float(saturation_level))
    if channel == "luminance":
        return Linearizer(lut, None, _LUMA_BGR, float(saturation_level))
    return Linearizer(lut, _PLANE[channel], None, float(saturation_level))


def _drop_alpha(img: np.ndarray) -> np.ndarray:
    return img[..., :3] if img.ndim == 3 and img.shape[2] == 4 else img


def _iter_png(folder: Path) -> Iterator[np.ndarray]:
    for file in numbered_pngs(folder):
        img = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ExperimentError(f"{file}: cannot decode this PNG frame")
        yield _drop_alpha(img)


def _iter_video(path: Path) -> Iterator[np.ndarray]:
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        raise ExperimentError(
            f"{path}: cannot open this video (expected AVI with MJPG, FFV1 or XVID, or"
            " MP4 with mp4v); read 0 frames"
        )
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little")
    yuv8 = fourcc.decode("latin-1").upper() in _YUV8_CODECS
    if not yuv8:
        # A codec that may hold 16-bit frames: conversion off keeps their depth.
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    ok, first = cap.read()
    if not yuv8 and ok and first is not None and first.dtype != np.uint16:
        # 8-bit after all: conversion off may have given only a luma plane; reopen
        # with conversion on to get B, G, R.
        cap.release()
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        ok, first = cap.read()
    if not ok or first is None:
        cap.release()
        raise ExperimentError(f"{path}: cannot decode any frame (read 0 frames)")
    try:
        yield _drop_alpha(first)
        while True:
            ok, img = cap.read()
            if not ok or img is None:
                return
            yield _drop_alpha(img)
    finally:
        cap.release()


def container_frame_count(path: str | Path) -> int | None:
    """Frames a video's container announces (its header), or None for a folder of
    PNG frames or a container that does not say."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower() not in VIDEO_SUFFIXES:
        return None
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        n = cap.get(cv2.CAP_PROP_FRAME_COUNT) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return int(n) if np.isfinite(n) and n > 0 else None


def frame_count_mismatch(path: str | Path, decoded: int) -> str | None:
    """The line for a video that decodes to another number of frames than its
    container announces (None when they agree or the container does not say)."""
    announced = container_frame_count(path)
    if announced is None or announced == decoded:
        return None
    return (
        f"{path}: decoded {decoded} frames but the container announces {announced};"
        " the record is truncated or corrupt (only the decoded frames are analysed)"
    )


def iter_raw_frames(
    path: str | Path, *, check_count: bool = True
) -> Iterator[np.ndarray]:
    """Decode every frame of a record as recorded (no linearization).

    Parameters
    ----------
    path : str or Path
        An .avi or .mp4 file, or a folder of .png files (ordered by the number in
        their names, :func:`numbered_pngs`).
    check_count : bool
        At the end of a video, compare the decoded frames with the container's
        count and log a warning when they differ (:func:`frame_count_mismatch`).

    Yields
    ------
    numpy.ndarray
        (h, w) or (h, w, 3) B, G, R frames, uint8 or uint16.

    Raises
    ------
    ExperimentError
        Missing or undecodable file, or a frame whose size or type differs from frame 0.
    """
    path = Path(path)
    if not path.exists():
        raise ExperimentError(f"{path}: file not found")
    if path.is_dir():
        tiffs = tiff.is_tiff_folder(path)
        frames = tiff.iter_tiff_folder(path) if tiffs else _iter_png(path)
    elif path.suffix.lower() in VIDEO_SUFFIXES:
        frames = _iter_video(path)
    elif path.suffix.lower() in tiff.TIFF_SUFFIXES:
        frames = tiff.iter_tiff_stack(path)
    elif path.suffix.lower() in cine.CINE_SUFFIXES:
        frames = cine.iter_cine(path)
    else:
        raise ExperimentError(
            f"{path}: unsupported record type {path.suffix!r} (expected .avi, .mp4,"
            " .tif, .tiff, .cine or a folder of .png or .tif files)"
        )
    shape = dtype = None
    for k, img in enumerate(frames):
        if shape is None:
            shape, dtype = img.shape, img.dtype
        elif img.shape != shape or img.dtype != dtype:
            raise ExperimentError(
                f"{path}: frame {k} is {_describe(img.shape, img.dtype)} but frame 0 is"
                f" {_describe(shape, dtype)}; all frames must have the same size and"
                " type"
            )
        yield img
    if check_count and not path.is_dir():
        line = frame_count_mismatch(path, 0 if shape is None else k + 1)
        if line is not None:
            _log.warning(line)


def _describe(shape: tuple[int, ...], dtype: np.dtype) -> str:
    planes = 1 if len(shape) == 2 else shape[2]
    return f"{shape[1]}x{shape[0]} px, {planes} plane(s), {dtype}"


def read_frames(
    path: str | Path,
    channel: str = "luminance",
    gamma: float = 1.0,
    saturation_level: float | None = None,
) -> Iterator[Frame]:
    """Decode and linearize every frame of a record.

    Parameters
    ----------
    path : str or Path
        An .avi/.mp4 file or a folder of .png frames.
    channel : str
        "luminance", "red", "green" or "blue".
    gamma : float
        recorded / level_max = linear ** (1 / gamma).
    saturation_level : float, optional
        Recorded value counted as saturated (default the type's maximum).

    Yields
    ------
    Frame
        Linear intensity (float32, [0, 1]) and saturation mask of each frame.
    """
    lin = None
    for k, raw in enumerate(iter_raw_frames(path)):
        if lin is None:
            lin = make_linearizer(raw, channel, gamma, saturation_level, source=path)
        intensity, saturated = lin(raw)
        yield Frame(k, intensity, saturated)


def count_frames(path: str | Path) -> int:
    """Number of frames by decoding them all (the container's count is not used;
    :func:`frame_count_mismatch` compares them)."""
    return sum(1 for _ in iter_raw_frames(path, check_count=False))


def frame_times(
    n_frames: int,
    *,
    frames_csv: str | Path | None = None,
    fps: float | None = None,
    start_time_s: float | None = None,
    source: str | Path = "record",
) -> np.ndarray:
    """Time (s, experiment clock) of each decoded frame.

    From ``frames_csv`` (columns ``frame,time_s``; it wins when given), else
    ``t_k = start_time_s + k / fps``.

    Parameters
    ----------
    n_frames : int
        Number of frames decoded from the record.
    frames_csv : str or Path, optional
        Frame-times file.
    fps, start_time_s : float, optional
        Frame rate (1/s) and time of frame 0 (s).
    source : str or Path
        The record, named in error messages.

    Returns
    -------
    numpy.ndarray
        (n,) float times, n = the rows of ``frames_csv`` or ``n_frames``.

    Raises
    ------
    ExperimentError
        The record decodes to fewer frames than ``frames_csv`` lists, malformed file,
        or neither source of times given.
    """
    if frames_csv is not None:
        frames_csv = Path(frames_csv)
        if not frames_csv.exists():
            raise ExperimentError(f"{frames_csv}: file not found")
        try:
            table = pd.read_csv(frames_csv)
        except (ValueError, pd.errors.ParserError) as exc:
            raise ExperimentError(f"{frames_csv}: cannot parse as CSV ({exc})") from exc
        missing = {"frame", "time_s"} - set(table.columns)
        if missing:
            raise ExperimentError(
                f"{frames_csv}: missing column(s) {sorted(missing)}; found"
                f" {list(table.columns)}, expected frame,time_s"
            )
        frames = pd.to_numeric(table["frame"], errors="coerce").to_numpy()
        times = pd.to_numeric(table["time_s"], errors="coerce").to_numpy(float)
        bad = ~np.isfinite(frames) | ~np.isfinite(times)
        if bad.any():
            line = int(np.flatnonzero(bad)[0]) + 2
            raise ExperimentError(f"{frames_csv}: non-numeric value on line {line}")
        if not np.array_equal(frames, np.arange(len(frames))):
            raise ExperimentError(
                f"{frames_csv}: column frame must list 0, 1, 2, ... in order; found"
                f" {frames[:5].tolist()}..."
            )
        if n_frames < len(times):
            raise ExperimentError(
                f"{source}: decoded only {n_frames} frames but {frames_csv.name} lists"
                f" {len(times)}; the record is truncated or corrupt"
            )
        if _has_time_stamps(source):
            check_time_stamps(source, times, frames_csv)
        return times
    if fps is None or start_time_s is None:
        raise ExperimentError(
            f"{source}: no frame times: give a frames file, or fps with start_time_s"
        )
    if not (np.isfinite(fps) and fps > 0):
        raise ExperimentError(f"{source}: fps must be positive, got {fps!r}")
    if _has_time_stamps(source):
        # the record's own clock wins over a nominal rate

        return start_time_s + cine_time_stamps(source)[:n_frames]
    return start_time_s + np.arange(n_frames) / fps


def _has_time_stamps(source: str | Path) -> bool:
    """Whether a record carries its own frame time stamps (Phantom .cine)."""
    return Path(source).suffix.lower() in CINE_SUFFIXES and Path(source).is_file()
