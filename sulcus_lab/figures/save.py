"""Writing a matplotlib figure to disk, for every module of :mod:`sulcus_lab.figures`
(leaf module: matplotlib only here and in its siblings).

Every figure file is written atomically (a temporary name beside the final one, then
a rename: :func:`sulcus_lab.io.atomic.atomic_path`), so an interrupted run leaves the
previous file or none, never a truncated one; the figure is closed afterwards.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from sulcus_lab.io.atomic import atomic_path  # noqa: E402


def _write(fig: Figure, final: Path, fmt: str, dpi: float, tight: bool) -> Path:
    with atomic_path(final) as tmp:
        if tight:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=fmt)
        else:
            fig.savefig(tmp, dpi=dpi, format=fmt)
    return final


def write_figure(
    fig: Figure,
    path: str | os.PathLike[str],
    *,
    dpi: float = 150,
    fmt: str | None = None,
    tight: bool = False,
) -> Path:
    """Write ``fig`` to the one file ``path`` (format ``fmt``, else the one its
    suffix names, else PNG) at ``dpi`` dots per inch, atomically; close it; return
    the path."""
    path = Path(path)
    out = _write(fig, path, fmt or path.suffix.lstrip(".") or "png", dpi, tight)
    plt.close(fig)
    return out


def save_figure(
    fig: Figure,
    path: str | os.PathLike[str],
    pdf: bool = False,
    *,
    formats: Sequence[str] | None = None,
    dpi: float = 150,
) -> list[Path]:
    """Write ``fig`` beside ``path`` once per format (``path`` with the suffix
    ``.png``, and ``.pdf`` when ``pdf``; or each of ``formats``), cropped to its
    drawing (``bbox_inches="tight"``) at ``dpi`` dots per inch, atomically; close it;
    return the paths written."""
    path = Path(path)
    if formats is None:
        formats = ("png", "pdf") if pdf else ("png",)
    out = [_write(fig, path.with_suffix("." + f), f, dpi, True) for f in formats]
    plt.close(fig)
    return out
