"""Progress bars for long work (tqdm), as the ``progress`` callables the numerical
packages accept: ``progress(done, total, message)``."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

ProgressFn = Callable[[int, "int | None", str], None]


@contextmanager
def progress_bar(desc: str, enabled: bool = True) -> Iterator[ProgressFn]:
    """A tqdm bar driven by ``progress(done, total, message)`` calls (to stderr)."""
    bar = tqdm(desc=desc, total=None, disable=not enabled, file=sys.stderr, leave=True)

    def update(done: int, total: int | None, message: str = "") -> None:
        if total is not None and bar.total != total:
            bar.total = total
        bar.n = done
        if message:
            bar.set_postfix_str(message, refresh=False)
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
