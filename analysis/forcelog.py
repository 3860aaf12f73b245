"""Reading a plate force log (``force.csv`` or ``force.csv.gz``).

Columns ``time_s`` (s, strictly increasing), ``force_N`` (N, compressive positive)
and ``gap_mm`` (mm, plate separation as the motors report it). Line numbers are
1-based file lines, the header being line 1. Blank lines are ignored; rows with a
missing or non-numeric (or non-finite) value are counted, the first one's line is
reported, and they are dropped, never interpolated. A ``time_s`` that does not
increase is an error naming its line.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError
from analysis.forcelog_formats import open_text, read_export

COLUMNS = ("time_s", "force_N", "gap_mm")
_CHUNK_ROWS = 1 << 17


@dataclass(frozen=True)
class DroppedRows:
    """Rows dropped for a missing or non-numeric value."""

    count: int
    first_line: int | None  # 1-based file line of the first dropped row

    def message(self, path: str | Path) -> str:
        if self.count == 0:
            return f"{path}: no rows dropped"
        return (
            f"{path}: dropped {self.count} row(s) with a missing or non-numeric "
            f"value (first at line {self.first_line})"
        )


@dataclass(frozen=True)
class ForceLog:
    """A force log: samples on the experiment clock, bad rows already dropped."""

    path: Path
    time_s: np.ndarray
    force_N: np.ndarray
    gap_mm: np.ndarray
    dropped: DroppedRows
    lines: np.ndarray  # 1-based file line of each kept sample
    # how a testing-machine export was read (columns, unit conversions)
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


def _blank_lines(path: Path, candidates: np.ndarray) -> np.ndarray:
    """Which candidate line numbers are truly blank (not ",,")."""
    raw, src = open_text(path)
    want = set(int(c) for c in candidates)
    blank = set()
    with raw:
        text = io.TextIOWrapper(src, encoding="utf-8", errors="replace")
        for i, line in enumerate(text, start=1):
            if i in want and not line.strip():
                blank.add(i)
    return np.isin(candidates, np.fromiter(blank, dtype=np.int64, count=len(blank)))


def read_force_log(
    path: str | Path,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> ForceLog:
    """Read and check a force log.

    Parameters
    ----------
    path
        ``.csv`` or ``.csv.gz`` file with a header naming ``time_s``, ``force_N``
        and ``gap_mm`` (other columns are ignored).
    progress
        called as ``progress(bytes_read, total_bytes)`` after each chunk (of the
        file on disk, compressed or not).

    Raises
    ------
    ExperimentError
        missing file or column, unreadable CSV, no valid rows, or a ``time_s``
        that does not increase (naming its line).
    """
    path = Path(path)
    if not path.is_file():
        raise ExperimentError(f"{path}: no such force log")
    export = read_export(path)  # Instron-/Zwick-style header block and units row
    if export is not None:
        return _checked_log(path, *export)
    total = path.stat().st_size
    raw, src = open_text(path)
    chunks = []
    try:
        with raw:
            reader = pd.read_csv(
                src,
                engine="c",
                skip_blank_lines=False,
                chunksize=_CHUNK_ROWS,
                low_memory=False,
            )
            for chunk in reader:
                chunks.append(chunk)
                if progress is not None:
                    progress(raw.tell(), total)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ExperimentError(f"{path}: not a readable CSV file: {exc}") from None
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise ExperimentError(f"{path}: cannot be read: {exc}") from None
    if not chunks:
        raise ExperimentError(f"{path}: empty file; expected a header {COLUMNS}")
    df = pd.concat(chunks, ignore_index=True)
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ExperimentError(
            f"{path}: missing column(s) {', '.join(missing)} in the header (line 1); "
            f"found {', '.join(map(str, df.columns))}; expected time_s, force_N, "
            "gap_mm"
        )
    return _checked_log(path, df, np.arange(2, len(df) + 2, dtype=np.int64), ())


def _checked_log(
    path: Path, df: pd.DataFrame, lines: np.ndarray, notes: tuple[str, ...]
) -> ForceLog:
    """The log's rows checked: bad rows counted and dropped, blank lines ignored,
    ``time_s`` strictly increasing; ``lines`` are the rows' 1-based file lines."""
    cols = []
    for c in COLUMNS:
        s = df[c]
        if not pd.api.types.is_float_dtype(s.dtype):
            s = pd.to_numeric(s, errors="coerce")
        cols.append(s.to_numpy(dtype=float, na_value=np.nan))
    values = np.column_stack(cols)
    finite = np.isfinite(values)
    good = finite.all(axis=1)
    empty = ~finite.any(axis=1)
    if empty.any():
        # A truly blank line is ignored; ",," is a row with missing values.
        raw_empty = df.isna().all(axis=1).to_numpy()
        cand = lines[empty & raw_empty]
        if cand.size:
            blank = np.zeros(len(df), dtype=bool)
            blank[np.searchsorted(lines, cand)] = _blank_lines(path, cand)
            good_or_blank = good | blank
        else:
            good_or_blank = good
    else:
        good_or_blank = good
    bad = ~good_or_blank
    n_bad = int(bad.sum())
    dropped = DroppedRows(n_bad, int(lines[bad][0]) if n_bad else None)
    t, f, g = values[good, 0], values[good, 1], values[good, 2]
    kept_lines = lines[good]
    if t.size < 2:
        raise ExperimentError(
            f"{path}: {t.size} valid row(s); a force log needs at least 2 "
            f"({dropped.message(path)})"
        )
    nonincr = np.flatnonzero(np.diff(t) <= 0)
    if nonincr.size:
        i = int(nonincr[0]) + 1
        raise ExperimentError(
            f"{path}: line {kept_lines[i]}: time_s = {float(t[i])!r} does not increase "
            f"(previous valid row, line {kept_lines[i - 1]}, has time_s = "
            f"{float(t[i - 1])!r}); expected strictly increasing times"
        )
    return ForceLog(
        path=path,
        time_s=t,
        force_N=f,
        gap_mm=g,
        dropped=dropped,
        lines=kept_lines,
        notes=notes,
    )
