"""Logging of the ``sulcus-lab`` commands (leaf module).

Diagnostics (what each stage did, what it skipped and why, timings with ``-v``) go
through the ``sulcus_lab`` logger to stderr; results stay on stdout. ``-q`` keeps
warnings and errors only, ``-v`` adds debug lines. :class:`RunLog` keeps a run's lines
with timestamps for a per-folder ``log.txt``.

Data quality (dropped rows, a record that decodes to fewer frames than it announces,
disagreeing records, ...) is WARNING level: it changes what a result means, so ``-q``
shows it. The packages' loggers (:data:`PACKAGE_LOGGERS`: ``sulcus_lab`` and the
``analysis``, ``solver`` and ``optics`` libraries, which log through
``logging.getLogger(__name__)``) all reach stderr, and :meth:`RunLog.capture` collects
every WARNING record they emit during a run (for the ``warnings`` list of a
``summary.json``): a warning needs only ``logger.warning(...)``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime

from sulcus_lab.io.atomic import atomic_file

LOGGER_NAME = "sulcus_lab"
#: The loggers whose lines reach stderr and whose warnings a run collects.
PACKAGE_LOGGERS = (LOGGER_NAME, "analysis", "solver", "optics")
_HANDLER_NAME = "sulcus-lab-cli"


def logger(name: str = "") -> logging.Logger:
    """The package logger, or its child ``sulcus_lab.<name>``."""
    return logging.getLogger(f"{LOGGER_NAME}.{name}" if name else LOGGER_NAME)


def level_for(verbose: int = 0, quiet: int = 0) -> int:
    """Logging level of ``-v`` / ``-q`` counts: INFO by default, each ``-v`` one level
    more detailed, each ``-q`` one less (at most ERROR)."""
    return min(max(logging.INFO + 10 * (quiet - verbose), logging.DEBUG), logging.ERROR)


def configure(level: int = logging.INFO) -> None:
    """Send the packages' log lines (:data:`PACKAGE_LOGGERS`) at ``level`` and above
    to stderr as plain lines (idempotent: a second call only changes the level).

    The loggers themselves pass warnings on at any ``level`` (``-qq`` hides them on
    stderr only), so that :meth:`RunLog.capture` still collects them.
    """
    for name in PACKAGE_LOGGERS:
        log = logging.getLogger(name)
        log.setLevel(min(level, logging.WARNING))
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


class _WarningCollector(logging.Handler):
    """Collects the WARNING (and worse) records of one thread into a :class:`RunLog`."""

    def __init__(self, runlog: RunLog) -> None:
        super().__init__(logging.WARNING)
        self.runlog = runlog
        self.thread = threading.get_ident()

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread != self.thread:
            return  # another run in another thread
        message = record.getMessage()
        self.runlog.warnings.append(message)
        if getattr(record, "runlog", None) is not self.runlog:
            self.runlog.keep(record.levelno, message)


@dataclass
class RunLog:
    """Lines of one run, each logged and kept with its UTC timestamp and level.

    With ``say``, INFO lines go to ``say`` instead of the logger (a caller that
    collects them itself); every line is kept either way. Within :meth:`capture`,
    ``warnings`` collects every warning of the run (its own and those of the
    packages' loggers, which are kept as lines too).
    """

    name: str = ""
    say: Callable[[str], None] | None = None
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def log(self, level: int, message: str) -> None:
        """Log ``message`` (or pass it to ``say``) and keep it."""
        if self.say is not None and level == logging.INFO:
            self.say(message)
        else:
            logger(self.name).log(level, message, extra={"runlog": self})
        self.keep(level, message)

    def keep(self, level: int, message: str) -> None:
        """Keep a line (with its UTC timestamp and level) without logging it."""
        stamp = datetime.now(UTC).isoformat(timespec="milliseconds")
        self.lines.append(f"{stamp} {logging.getLevelName(level)} {message}")

    @contextlib.contextmanager
    def capture(self) -> Iterator[list[str]]:
        """Collect into ``warnings`` every WARNING record that the packages' loggers
        (:data:`PACKAGE_LOGGERS`) emit in this thread while the block runs."""
        handler = _WarningCollector(self)
        loggers = [logging.getLogger(n) for n in PACKAGE_LOGGERS]
        for log in loggers:
            log.addHandler(handler)
        try:
            yield self.warnings
        finally:
            for log in loggers:
                log.removeHandler(handler)

    def warning(self, message: str) -> None:
        """Log and keep a WARNING line (data quality: it changes what a result
        means)."""
        self.log(logging.WARNING, message)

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
