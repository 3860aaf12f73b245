"""Fixtures shared by the test packages."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest


@pytest.fixture
def saved_figures(monkeypatch) -> list:
    """Every matplotlib figure saved during the test, as ``(figure, path)`` pairs in
    the order written, so a test can check the axes, labels and artists drawn.

    ``path`` is the final name: the temporary ``.NAME.tmp-XXXX.png`` of an atomic
    write is reported as ``NAME.png``.
    """
    from matplotlib.figure import Figure

    saved: list = []
    original = Figure.savefig

    def record(self, fname, *args, **kwargs):
        path = Path(fname)
        if path.name.startswith(".") and ".tmp-" in path.name:
            stem = path.name[1 : path.name.index(".tmp-")]
            path = path.with_name(stem + path.suffix)
        saved.append((self, path))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    return saved


def _png_size(path: Path) -> tuple[int, int]:
    head = Path(path).read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture
def png_size():
    """``png_size(path) -> (width, height)`` in pixels, from the PNG's IHDR chunk
    (fails when the file is not a PNG)."""
    return _png_size
