"""Helpers of the camera-record stages (caustic, high-speed, beads): an input error
re-raised with the record's path, a progress bar over frames, and the summary's
``None`` for a missing value."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import numpy as np

from analysis.errors import ExperimentError
from sulcus_lab.progress import iter_bar

_T = TypeVar("_T")


@contextmanager
def about(path: Path) -> Iterator[None]:
    """Re-raise an ExperimentError with ``path`` in front unless it names it."""
    try:
        yield
    except ExperimentError as exc:
        msg = str(exc)
        if str(path) in msg:
            raise
        # A message that starts with the bare file name gets the full path instead.
        msg = msg.removeprefix(f"{path.name}: ")
        raise type(exc)(f"{path}: {msg}") from None


def frames_bar(
    items: Iterable[_T], desc: str, enabled: bool, total: int | None = None
) -> Iterable[_T]:
    return iter_bar(items, desc, enabled, total=total, unit="frame", leave=False)


def none_if_nan(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def none_if_negative(k: int) -> int | None:
    return None if k < 0 else int(k)
