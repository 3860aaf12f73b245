"""Reading TIFF records: a multi-page TIFF stack, or a folder of numbered TIFF files.

Scientific and high-speed cameras write 8-, 12- or 16-bit TIFF, grey or colour, one
page per frame. Frames are decoded by ``tifffile`` as stored (no rescaling): 12-bit
data come out as ``uint16`` values up to 4095, so such a record needs
``saturation_level = 4095`` in ``experiment.toml`` for its saturation flags (the
linear intensity ``recorded / 65535`` is then a constant factor 4095 / 65535 of the
full-scale one, which no analysis of the pipeline depends on). Colour pages (RGB, or
RGBA with the alpha dropped) are returned as B, G, R planes, the order of
:mod:`analysis.video`. Frame k of a stack is its k-th page; frame k of a folder is its
k-th file in the order of the number in the names
(:func:`analysis.frame_names.numbered_pngs` with the TIFF suffixes).

TIFF carries no standard sub-second time stamp (``DateTime`` has a resolution of one
second), so frame times come from the frames file or ``fps`` + ``start_time_s``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import tifffile

from analysis.errors import ExperimentError
from analysis.frame_names import numbered_pngs

TIFF_SUFFIXES = (".tif", ".tiff")


def _as_frame(img: np.ndarray, source: Path, photometric: str) -> np.ndarray:
    """A decoded page as (h, w) grey or (h, w, 3) B, G, R, uint8 or uint16."""
    if img.dtype not in (np.uint8, np.uint16):
        raise ExperimentError(
            f"{source}: TIFF pixel type {img.dtype} is not supported (expected 8-,"
            " 12- or 16-bit unsigned integers)"
        )
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] in (3, 4) and photometric == "RGB":
        return np.ascontiguousarray(img[..., 2::-1])  # R, G, B(, A) -> B, G, R
    raise ExperimentError(
        f"{source}: a TIFF page of shape {img.shape} ({photometric}) is not a frame;"
        " expected one grey or RGB image per page"
    )


def _pages(path: Path) -> Iterator[np.ndarray]:
    try:
        tif = tifffile.TiffFile(path)
    except (tifffile.TiffFileError, OSError, ValueError) as exc:
        raise ExperimentError(f"{path}: not a readable TIFF file ({exc})") from None
    with tif:
        if not tif.pages:
            raise ExperimentError(f"{path}: TIFF file holds no pages (read 0 frames)")
        for k, page in enumerate(tif.pages):
            try:
                img = page.asarray()
            except Exception as exc:  # tifffile raises many types for a bad page
                raise ExperimentError(
                    f"{path}: cannot decode TIFF page {k} ({exc}); read {k} frames"
                ) from None
            yield _as_frame(img, path, page.photometric.name)


def iter_tiff_stack(path: str | Path) -> Iterator[np.ndarray]:
    """Every page of a (multi-page) TIFF file, as recorded.

    Yields
    ------
    numpy.ndarray
        (h, w) grey or (h, w, 3) B, G, R frames, uint8 or uint16.
    """
    return _pages(Path(path))


def is_tiff_folder(folder: str | Path) -> bool:
    """Whether a folder holds TIFF frames (and no PNG frames)."""
    names = [p.suffix.lower() for p in Path(folder).iterdir()]
    return any(s in TIFF_SUFFIXES for s in names) and ".png" not in names


def iter_tiff_folder(folder: str | Path) -> Iterator[np.ndarray]:
    """The frames of a folder of numbered single-page TIFF files, in number order."""
    for file in numbered_pngs(folder, suffixes=TIFF_SUFFIXES):
        pages = _pages(file)
        yield next(pages)
        if next(pages, None) is not None:
            raise ExperimentError(
                f"{file}: TIFF file of a frame folder holds several pages; expected"
                " one frame per file (or give the stack itself as the record)"
            )
