"""Logging of the ``sulcus-lab`` commands (leaf module).

Diagnostics (what each stage did, what it skipped and why, timings with ``-v``) go
through the ``sulcus_lab`` logger to stderr; results stay on stdout. ``-q`` keeps
warnings and errors only, ``-v`` adds debug lines. :class:`RunLog` keeps a run's lines
with timestamps for a per-folder ``log.txt``.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from sulcus_lab.io.atomic import atomic_file

LOGGER_NAME = "sulcus_lab"
_HANDLER_NAME = "sulcus-lab-cli"


def logger(name: str = "") -> logging.Logger:
    """The package logger, or its child ``sulcus_lab.<name>``."""
    return logging.getLogger(f"{LOGGER_NAME}.{name}" if name else LOGGER_NAME)


def level_for(verbose: int = 0, quiet: int = 0) -> int:
    """Logging level of ``-v`` / ``-q`` counts: INFO by default, each ``-v`` one level
    more detailed, each ``-q`` one less (at most ERROR)."""
    return min(max(logging.INFO + 10 * (quiet - verbose), logging.DEBUG), logging.ERROR)


def configure(level: int = logging.INFO) -> None:
    """Send the package's log lines at ``level`` and above to stderr as plain lines
    (idempotent: a second call only changes the level)."""
    log = logger()
    log.setLevel(level)
    handler = next((h for h in log.handlers if h.get_name() == _HANDLER_NAME), None)
    if handler is None:
        handler = _StderrHandler()
        handler.set_name(_HANDLER_NAME)
        handler.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(handler)
    handler.setLevel(level)


class _StderrHandler(logging.StreamHandler):
    """A handler that writes to the current ``sys.stderr`` (which tests and
    redirections may replace after the handler was made)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


@dataclass
class RunLog:
    """Lines of one run, each logged and kept with its UTC timestamp and level.

    With ``say``, INFO lines go to ``say`` instead of the logger (a caller that
    collects them itself); every line is kept either way.
    """

    name: str = ""
    say: Callable[[str], None] | None = None
    lines: list[str] = field(default_factory=list)

    def log(self, level: int, message: str) -> None:
        """Log ``message`` (or pass it to ``say``) and keep it."""
        if self.say is not None and level == logging.INFO:
            self.say(message)
        else:
            logger(self.name).log(level, message)
        stamp = datetime.now(UTC).isoformat(timespec="milliseconds")
        self.lines.append(f"{stamp} {logging.getLevelName(level)} {message}")

    def info(self, message: str) -> None:
        """Log and keep an INFO line."""
        self.log(logging.INFO, message)

    def debug(self, message: str) -> None:
        """Log and keep a DEBUG line (kept even when the console hides it)."""
        self.log(logging.DEBUG, message)

    def write(self, path: str | os.PathLike[str]) -> None:
        """Write the kept lines to ``path`` (atomically)."""
        with atomic_file(path) as fh:
            fh.write("\n".join(self.lines) + ("\n" if self.lines else ""))
