"""Digital twin, a lab's own file formats: TIFF stacks and folders, Phantom .cine, and
testing-machine force exports (Instron- and ZwickRoell-style).

The twin renders its frames and force samples once (:mod:`sulcus_lab.synth.twin`);
these writers store the same values in another container, so that a folder in any
format has the truth of its AVI/CSV twin.

Phantom cine layout written here (little endian, from Vision Research's "Cine File
Format" description; the offsets below agree with two independent readers' tables,
pims' ``SETUP_FIELDS`` and pycine's ctypes ``SETUP``):

====================  ======  =====================================================
block                 bytes   content
====================  ======  =====================================================
CINEFILEHEADER        44      "CI", header size 44, compression 0 (uncompressed;
                              1 is JPEG, 2 raw Bayer), version 1, first movie
                              image, total image count, first image no., image
                              count, offsets of
                              the bitmap header (44), the setup (84) and the image
                              offsets, trigger time (TIME64)
BITMAPINFOHEADER      40      size 40, width, height (> 0: rows bottom-up), planes 1,
                              bits per pixel (8, 16 grey; 24, 48 B,G,R), compression
                              0, image size, pixels per metre, colours 0, 0
SETUP                 13484   zeros but: Length (offset 142, uint16), ImWidth (737),
                              ImHeight (739), FrameRate (768, uint32), bEnableColor
                              (788), SoftwareVersion (800), CFA (808), RealBPP (896),
                              Decimation (1556) = 1, ShutterNs (1568), Description
                              (1596, 4096 chars), BlackLevel (5732) = 0, WhiteLevel
                              (5736) = 2**RealBPP - 1, fDecimation (13460) = 1.0
tagged block 1002     8+8n    block size, type 1002, "more blocks" 1; TIME64 per
                              frame (seconds since 1970 << 32 | fraction * 2**32)
tagged block 1003     8+4n    block size, type 1003, 0; exposure per frame (2**-32 s)
image offsets         8n      int64 file offset of each frame
frames                        per frame: annotation size (uint32, >= 8), annotation,
                              image size (uint32), pixels bottom-up
====================  ======  =====================================================

Force exports: a header block of ``key,value`` lines, a blank line, a row of column
names, a row of units, then the data (:mod:`analysis.forcelog_formats` reads them).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tifffile

from sulcus_lab.errors import PipelineInputError

VIDEO_FORMATS = ("avi", "tiff", "tiff-folder", "cine")
FORCE_FORMATS = ("csv", "instron", "zwick")

_SETUP_SIZE = 13484
_SETUP_OFFSETS = {  # name: (byte offset in SETUP, struct format)
    "Length": (142, "H"),
    "ImWidth": (737, "H"),
    "ImHeight": (739, "H"),
    "FrameRate": (768, "I"),
    "bEnableColor": (788, "i"),
    "SoftwareVersion": (800, "I"),
    "CFA": (808, "I"),
    "RealBPP": (896, "I"),
    "ShutterNs": (1568, "I"),
    "Decimation": (1556, "I"),
    "BlackLevel": (5732, "i"),
    "WhiteLevel": (5736, "i"),
    "fDecimation": (13460, "f"),
}
_DESCRIPTION_OFFSET = 1596
_EPOCH_S = 1_267_660_800  # 2010-03-04 00:00 UTC: the twin's recording day


def check_formats(video_format: str, force_format: str) -> None:
    """Raise :class:`PipelineInputError` for a format the twin does not write."""
    if video_format not in VIDEO_FORMATS:
        raise PipelineInputError(
            f"synth: video format {video_format!r}; expected one of"
            f" {', '.join(VIDEO_FORMATS)}"
        )
    if force_format not in FORCE_FORMATS:
        raise PipelineInputError(
            f"synth: force format {force_format!r}; expected one of"
            f" {', '.join(FORCE_FORMATS)}"
        )


def _grey_or_rgb(frame: np.ndarray) -> tuple[np.ndarray, bool]:
    """A twin frame (h, w, 3 B,G,R) as (h, w) when its planes are equal, else R,G,B."""
    if frame.ndim == 3 and (
        np.array_equal(frame[..., 0], frame[..., 1])
        and np.array_equal(frame[..., 1], frame[..., 2])
    ):
        return frame[..., 0], False
    return (frame[..., ::-1], True) if frame.ndim == 3 else (frame, False)


def write_tiff_stack(frames: Sequence[np.ndarray], path: Path) -> str:
    """One multi-page TIFF, a page per frame (grey pages when the planes are equal,
    else RGB); returns the file name."""
    with tifffile.TiffWriter(path) as tw:
        for fr in frames:
            img, rgb = _grey_or_rgb(fr)
            tw.write(
                np.ascontiguousarray(img),
                photometric="rgb" if rgb else "minisblack",
                contiguous=False,
                metadata=None,
            )
    return path.name


def write_tiff_folder(frames: Sequence[np.ndarray], folder: Path) -> str:
    """A folder of ``frame_00000.tif``, ... (one page each); returns its name."""
    folder.mkdir(parents=True, exist_ok=False)
    for k, fr in enumerate(frames):
        img, rgb = _grey_or_rgb(fr)
        tifffile.imwrite(
            folder / f"frame_{k:05d}.tif",
            np.ascontiguousarray(img),
            photometric="rgb" if rgb else "minisblack",
            metadata=None,
        )
    return folder.name


def _time64(t_s: float) -> int:
    whole = int(np.floor(t_s))
    frac = int(round((t_s - whole) * 2**32))
    if frac == 2**32:
        whole, frac = whole + 1, 0
    return (whole << 32) | frac


def write_cine(
    frames: Sequence[np.ndarray],
    path: Path,
    times_s: Sequence[float],
    *,
    real_bpp: int | None = None,
    exposure_s: float = 1e-3,
    annotation: bytes = b"",
    description: str = "sulcus-lab digital twin",
) -> str:
    """Write frames (h, w) grey or (h, w, 3) B, G, R, uint8 or uint16) as an
    uncompressed Phantom cine file with per-frame time stamps ``times_s`` (s on the
    experiment clock; stored as 2010-03-04 + t). Returns the file name. (Over 80
    lines: the cine header, setup and time-stamp blocks packed field by field in the
    file's order.)

    ``real_bpp`` is the sensor's depth (12 for a 12-bit camera in 16-bit words);
    ``annotation`` is stored before each frame's pixels (Phantom cameras may write
    one), which a reader must skip by its size.
    """
    if len(frames) != len(times_s):
        raise PipelineInputError(
            f"{path.name}: {len(frames)} frames but {len(times_s)} times"
        )
    imgs = []
    for fr in frames:
        img, rgb = _grey_or_rgb(fr)
        imgs.append(img[..., ::-1] if rgb else img)  # cine colour is B, G, R
    first = imgs[0]
    colour = first.ndim == 3
    h, w = first.shape[:2]
    depth = 8 * first.dtype.itemsize
    bpp = depth * (3 if colour else 1)
    n = len(imgs)
    image_size = h * w * (3 if colour else 1) * first.dtype.itemsize
    times = np.asarray(times_s, float) + _EPOCH_S
    fps = n / (times[-1] - times[0]) * (n - 1) / n if n > 1 else 1.0

    setup = bytearray(_SETUP_SIZE)
    values = {
        "Length": _SETUP_SIZE,
        "ImWidth": w,
        "ImHeight": h,
        "FrameRate": max(int(round(fps)), 1),
        "bEnableColor": int(colour),
        "SoftwareVersion": 771,
        "CFA": 3 if colour else 0,  # interpolated colour (Bayer sensor) or grey
        "RealBPP": real_bpp or depth,
        "ShutterNs": int(round(exposure_s * 1e9)),
        "Decimation": 1,  # every frame the sensor took
        "BlackLevel": 0,  # recorded = sensor counts: no offset, full scale at
        "WhiteLevel": 2 ** (real_bpp or depth) - 1,  # the sensor's depth
        "fDecimation": 1.0,
    }
    for name, (off, fmt) in _SETUP_OFFSETS.items():
        struct.pack_into("<" + fmt, setup, off, values[name])
    desc = description.encode()[:4095]
    setup[_DESCRIPTION_OFFSET : _DESCRIPTION_OFFSET + len(desc)] = desc

    stamps = struct.pack(f"<{n}Q", *(_time64(t) for t in times))
    tag_time = struct.pack("<IHH", 8 + len(stamps), 1002, 1) + stamps
    expo = struct.pack(f"<{n}I", *([int(round(exposure_s * 2**32))] * n))
    tag_expo = struct.pack("<IHH", 8 + len(expo), 1003, 0) + expo

    off_setup = 44 + 40
    off_offsets = off_setup + _SETUP_SIZE + len(tag_time) + len(tag_expo)
    first_image = off_offsets + 8 * n
    per_frame = 8 + len(annotation) + image_size
    offsets = [first_image + k * per_frame for k in range(n)]
    header = struct.pack(
        "<2sHHHiIiIIIIQ",
        b"CI",
        44,
        0,  # uncompressed (1 is JPEG, 2 raw Bayer)
        1,
        0,
        n,
        0,
        n,
        44,
        off_setup,
        off_offsets,
        _time64(times[0]),
    )
    bitmap = struct.pack("<IiiHHIIiiII", 40, w, h, 1, bpp, 0, image_size, 0, 0, 0, 0)
    with open(path, "wb") as fh:
        fh.write(header + bitmap + bytes(setup) + tag_time + tag_expo)
        fh.write(struct.pack(f"<{n}q", *offsets))
        for img in imgs:
            fh.write(struct.pack("<I", 8 + len(annotation)) + annotation)
            fh.write(struct.pack("<I", image_size))
            fh.write(
                np.ascontiguousarray(img[::-1])
                .astype("<" + img.dtype.str[1:])
                .tobytes()
            )
    return path.name


def write_video(
    frames: Sequence[np.ndarray],
    path_stem: Path,
    video_format: str,
    times_s: Sequence[float],
    real_bpp: int | None = None,
) -> str:
    """Write ``frames`` as ``<stem>.tif``, ``<stem>/`` of TIFFs or ``<stem>.cine``;
    returns the name for experiment.toml."""
    if video_format == "tiff":
        return write_tiff_stack(frames, path_stem.with_suffix(".tif"))
    if video_format == "tiff-folder":
        return write_tiff_folder(frames, path_stem)
    if video_format == "cine":
        return write_cine(
            frames, path_stem.with_suffix(".cine"), times_s, real_bpp=real_bpp
        )
    raise PipelineInputError(
        f"synth: video format {video_format!r}; this writer takes tiff, tiff-folder"
        " or cine (avi is the twin's own)"
    )


# ------------------------------------------------------------------- force exports
_LBF_N = 4.4482216152605
_IN_MM = 25.4


def _fields(line: str) -> list[float | str]:
    """A twin CSV line's fields, numbers where they parse (a garbled field stays
    text, so the export keeps the twin's bad rows)."""
    out: list[float | str] = []
    for part in line.split(","):
        try:
            out.append(float(part))
        except ValueError:
            out.append(part)
    return out


def _fmt(v: float | str, scale: float, digits: int | None, comma: bool = False) -> str:
    """``v * scale`` with ``digits`` decimals (None: the shortest text that reads
    back as the same double)."""
    if isinstance(v, str):
        return v
    text = repr(v * scale) if digits is None else f"{v * scale:.{digits}f}"
    return text.replace(".", ",") if comma else text


def _minus(a: float, b: float | str) -> float | str:
    return b if isinstance(b, str) else a - b


def force_export(lines: Sequence[str], force_format: str) -> str:
    """The text of a testing-machine export of the twin's force-log lines
    (``time_s,force_N,gap_mm``, 4/4/3 decimals).

    ``instron``: quoted, comma separated, a header block, ``Time, Extension, Load,
    Plate gap`` in s / mm / kN / mm. ``zwick``: semicolon separated with decimal
    commas, a header block, ``Prüfzeit; Standardkraft; Traversenweg absolut; Spalt``
    in ms / lbf / mm / in. The crosshead columns are decoys: the gap is the column
    named so. The digits keep every value of the CSV (kN to 1e-7, ms to 0.1, lbf
    and in as the shortest text of the double).
    """
    rows = [_fields(line) for line in lines]
    if force_format == "instron":
        head = [
            '"Sample I.D.","digital twin"',
            '"Method","Compression dwell"',
            '"Test date","2010-03-04"',
            '"Sample rate","100 Hz"',
            "",
            '"Time","Extension","Load","Plate gap"',
            '"(s)","(mm)","(kN)","(mm)"',
        ]
        g0 = next((r[2] for r in rows if isinstance(r[2], float)), 0.0)
        body = (
            ",".join(
                f'"{_fmt(v, sc, d)}"'
                for v, sc, d in zip(
                    (t, _minus(g0, g), f, g),
                    (1.0, 1.0, 1e-3, 1.0),
                    (4, 3, 7, 3),
                    strict=True,
                )
            )
            for t, f, g in rows
        )
        return "\n".join(head) + "\n" + "\n".join(body) + "\n"
    if force_format == "zwick":
        head = [
            "testXpert II export;digital twin",
            "Prüfer;sulcus-lab",
            "Datum;04.03.2010",
            "",
            "Prüfzeit;Standardkraft;Traversenweg absolut;Spalt",
            "ms;lbf;mm;in",
        ]
        body = (
            ";".join(
                (
                    _fmt(t, 1e3, 1, True),
                    _fmt(f, 1 / _LBF_N, None, True),
                    _fmt(g, -1.0, 3, True),
                    _fmt(g, 1 / _IN_MM, None, True),
                )
            )
            for t, f, g in rows
        )
        return "\n".join(head) + "\n" + "\n".join(body) + "\n"
    raise PipelineInputError(
        f"synth: force format {force_format!r}; this writer takes instron or zwick"
    )
