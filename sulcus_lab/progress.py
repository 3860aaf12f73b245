"""Progress bars for long work (tqdm), on stderr and only when stderr is a terminal.

Every bar of the CLI goes through this module: :func:`bars_wanted` decides whether a
bar is drawn (asked for, and stderr a terminal, so redirected logs stay clean),
:func:`iter_bar` wraps an iterable and :func:`progress_bar` gives the
``progress(done, total, message)`` callable the numerical packages accept.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from tqdm import tqdm

ProgressFn = Callable[[int, "int | None", str], None]
_T = TypeVar("_T")


def bars_wanted(requested: bool = True) -> bool:
    """True when bars are ``requested`` and stderr is a terminal."""
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(requested and isatty is not None and isatty())


def new_bar(desc: str, enabled: bool = True, **kwargs: Any) -> tqdm:
    """A tqdm bar on stderr, drawn only when :func:`bars_wanted` (``enabled``)."""
    return tqdm(desc=desc, disable=not bars_wanted(enabled), file=sys.stderr, **kwargs)


def iter_bar(
    items: Iterable[_T], desc: str, enabled: bool = True, **kwargs: Any
) -> Iterable[_T]:
    """``items`` with a bar while they are consumed (the items themselves when no
    bar is wanted)."""
    if not bars_wanted(enabled):
        return items
    return tqdm(items, desc=desc, file=sys.stderr, **kwargs)


@contextmanager
def progress_bar(desc: str, enabled: bool = True) -> Iterator[ProgressFn]:
    """A tqdm bar driven by ``progress(done, total, message)`` calls (to stderr)."""
    bar = new_bar(desc, enabled, total=None, leave=True)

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
