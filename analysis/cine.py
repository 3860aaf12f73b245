"""Reading Phantom ``.cine`` records (Vision Research high-speed cameras).

A cine file is a 44-byte ``CINEFILEHEADER``, a 40-byte ``BITMAPINFOHEADER``, the
camera ``SETUP`` block, tagged information blocks (among them the per-frame time
stamps, block type 1002, and exposures, 1003), a table of 64-bit offsets of the
frames, and the frames (an annotation, then the pixels, rows bottom-up). The file is
read through ``pims.Cine`` (the reader the project chose by a test on files it writes
itself, ``benchmarks/cine_readers.py``; the writer is
:func:`sulcus_lab.synth.formats.write_cine`). Uncompressed grey (8 or 16 bit) and
interpolated colour (B, G, R triplets) files are supported; packed 10/12-bit and
raw-Bayer files are refused with a message.

Frame times: a time stamp is a ``TIME64`` (seconds since 1970 in the high 32 bits,
fractions of 2**-32 s in the low 32), so :func:`cine_time_stamps` returns each frame's
time relative to frame 0, exact to 2**-32 s; the pipeline puts frame 0 at the frames
file's first time (or ``start_time_s``) and checks the rest
(:func:`check_time_stamps`).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from analysis.errors import ExperimentError

CINE_SUFFIXES = (".cine",)
#: Largest disagreement (s) between a frame's own time stamp and the frames file
#: before the two are called inconsistent (frames files carry milliseconds).
STAMP_TOLERANCE_S = 1e-3


def _open(path: Path):
    import pims  # pims (slow to import) only when a .cine record is opened

    if not path.is_file():
        raise ExperimentError(f"{path}: file not found")
    try:
        return pims.Cine(str(path))
    except Exception as exc:  # pims raises struct.error, KeyError, TypeError, ...
        raise ExperimentError(
            f"{path}: not a readable Phantom cine file ({type(exc).__name__}: {exc});"
            " expected an uncompressed cine with time-stamp blocks; read 0 frames"
        ) from None


def iter_cine(path: str | Path) -> Iterator[np.ndarray]:
    """Every frame of a cine file, as recorded.

    Yields
    ------
    numpy.ndarray
        (h, w) grey or (h, w, 3) B, G, R frames, uint8 or uint16, top row first.
    """
    path = Path(path)
    cine = _open(path)
    try:
        for k in range(len(cine)):
            try:
                img = np.asarray(cine.get_frame(k))
            except (ValueError, OSError) as exc:
                raise ExperimentError(
                    f"{path}: cannot decode frame {k} ({exc}); read {k} frames"
                ) from None
            if img.ndim == 3:
                img = img[..., ::-1]  # pims gives R, G, B; the house uses B, G, R
            yield np.ascontiguousarray(img)
    finally:
        cine.close()


def cine_time_stamps(path: str | Path) -> np.ndarray:
    """Each frame's own time stamp (s) relative to frame 0's.

    Raises
    ------
    ExperimentError
        Unreadable file, or stamps that do not increase.
    """
    path = Path(path)
    cine = _open(path)
    try:
        stamps = cine.frame_time_stamps
        if not stamps or len(stamps) != len(cine):
            raise ExperimentError(
                f"{path}: {len(stamps or [])} frame time stamps for {len(cine)} frames"
            )
        whole = np.array([s[0].timestamp() for s in stamps])
        frac = np.array([s[1] for s in stamps])
    finally:
        cine.close()
    rel = (whole - whole[0]) + (frac - frac[0])
    bad = np.flatnonzero(np.diff(rel) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ExperimentError(
            f"{path}: frame {k}'s time stamp ({rel[k]:.6f} s after frame 0) does not"
            f" increase (frame {k - 1}: {rel[k - 1]:.6f} s)"
        )
    return rel


def check_time_stamps(
    path: str | Path, times_s: np.ndarray, frames_file: str | Path
) -> None:
    """Raise unless the record's own time stamps agree with the frames file's times
    (both relative to frame 0) within :data:`STAMP_TOLERANCE_S`."""
    rel = cine_time_stamps(path)
    listed = np.asarray(times_s, float) - float(times_s[0])
    n = min(rel.size, listed.size)
    diff = np.abs(rel[:n] - listed[:n])
    bad = np.flatnonzero(diff > STAMP_TOLERANCE_S)
    if bad.size:
        k = int(bad[0])
        raise ExperimentError(
            f"{path}: frame {k}'s own time stamp is {rel[k]:.4f} s after frame 0 but"
            f" {Path(frames_file).name} puts it {listed[k]:.4f} s after (differ by"
            f" {diff[k]:.4g} s > {STAMP_TOLERANCE_S:g} s); the frames file does not"
            " belong to this record"
        )
