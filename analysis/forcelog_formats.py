"""Testing-machine force exports (Instron Bluehill- and ZwickRoell testXpert-style).

Such a file has a header block (sample, method, date lines, any number), a row of
column names, a row of units, then one row per sample::

    "Sample I.D.","pdms-a"            "Time","Extension","Load","Plate gap"
    ""                                "(s)","(mm)","(kN)","(mm)"
    "Time","Load","Plate gap"         ...
    "(s)","(kN)","(mm)"
    "0.0000","0.0011950","15.800"

Comma, semicolon or tab separated; with a semicolon or tab a decimal comma is
accepted (``0,0012``). The three columns are found by name (case and spaces
ignored, :data:`NAMES`), each one exactly once; other columns are ignored (a
crosshead "Extension" is not the plate gap). Units are converted to the log's
``time_s``, ``force_N``, ``gap_mm``::

    value_SI = value * factor(unit),   factor from :data:`UNITS`

(lbf = 4.4482216152605 N, in = 25.4 mm), and each conversion is reported as a note.
An unknown unit is an error naming it, its column and the line. Rows are then checked
exactly as those of a plain ``force.csv`` (:func:`analysis.forcelog.read_force_log`),
with the file's own line numbers.
"""

from __future__ import annotations

import csv
import gzip
import io
import re
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError

#: Accepted column names (lower case, single spaces) of each quantity.
NAMES: dict[str, tuple[str, ...]] = {
    "time_s": (
        "time_s",
        "time",
        "test time",
        "elapsed time",
        "zeit",
        "prüfzeit",
        "testzeit",
        "versuchszeit",
    ),
    "force_N": ("force_n", "force", "load", "standard force", "kraft", "standardkraft"),
    "gap_mm": (
        "gap_mm",
        "gap",
        "plate gap",
        "plate separation",
        "spalt",
        "plattenabstand",
    ),
}
#: Accepted units of each quantity and their factor to the log's unit.
UNITS: dict[str, dict[str, float]] = {
    "time_s": {"s": 1.0, "ms": 1e-3},
    "force_N": {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605},
    "gap_mm": {"mm": 1.0, "in": 25.4},
}
_CANONICAL = ("time_s", "force_N", "gap_mm")
_DELIMITERS = (",", ";", "\t")
_SCAN_LINES = 200


def open_text(path: Path) -> tuple[BinaryIO, BinaryIO]:
    """``(file, stream)``: the file opened for binary reading and the stream of its
    text (the same file, or a gzip stream over it for ``.gz``); the caller closes
    ``file``."""
    raw = open(path, "rb")  # noqa: SIM115 - closed by the caller
    if path.suffix == ".gz":
        return raw, gzip.GzipFile(fileobj=raw, mode="rb")
    return raw, raw


def _norm(cell: str) -> str:
    return " ".join(cell.strip().strip('"').lower().split())


def _unit(cell: str) -> str:
    """A units cell without quotes, brackets and spaces (``"(kN)"`` -> ``kN``)."""
    return re.sub(r"^[\s\"'(\[]+|[\s\"')\]]+$", "", cell).strip()


def _head_lines(path: Path) -> tuple[list[str], str]:
    """The first lines of the (possibly gzipped) file and its text encoding."""
    raw, src = open_text(path)
    with raw:
        data = src.read(1 << 16)
    for enc in ("utf-8", "cp1252"):
        try:
            text = data.decode(enc)
        except UnicodeDecodeError:
            continue
        # a multi-byte character may be cut at the end of the sample
        return text.splitlines()[:_SCAN_LINES], enc
    return data.decode("utf-8", errors="replace").splitlines()[:_SCAN_LINES], "utf-8"


def _find_columns(cells: list[str]) -> dict[str, list[int]]:
    """The columns whose names are those of each quantity."""
    names = [_norm(c) for c in cells]
    return {
        key: [i for i, n in enumerate(names) if n in accepted]
        for key, accepted in NAMES.items()
    }


def _locate(
    path: Path, lines: list[str]
) -> tuple[int, str, list[str], dict[str, int]] | None:
    """(0-based index of the names row, delimiter, its cells, column of each
    quantity), or None when no row names two of the three quantities; an error when
    the best row misses one or names one twice."""
    best = None
    for i, line in enumerate(lines):
        for delim in _DELIMITERS:
            if delim not in line:
                continue
            cells = next(csv.reader([line], delimiter=delim))
            cols = _find_columns(cells)
            n_found = sum(bool(v) for v in cols.values())
            if n_found == 3:
                twice = [k for k, v in cols.items() if len(v) > 1]
                if twice:
                    k = twice[0]
                    shown = ", ".join(repr(cells[c].strip()) for c in cols[k])
                    raise ExperimentError(
                        f"{path}: line {i + 1}: columns {shown} all name {k};"
                        " expected one column per quantity"
                    )
                return i, delim, cells, {k: v[0] for k, v in cols.items()}
            if n_found == 2 and best is None:
                best = (i, cells, cols)
    if best is not None:
        i, cells, cols = best
        missing = next(k for k, v in cols.items() if not v)
        raise ExperimentError(
            f"{path}: line {i + 1} names the columns"
            f" {', '.join(repr(c.strip()) for c in cells)} but none of them is"
            f" {missing} (accepted names: {', '.join(NAMES[missing])})"
        )
    return None


def read_export(
    path: Path,
) -> tuple[pd.DataFrame, np.ndarray, tuple[str, ...]] | None:
    """Parse a testing-machine export, or return None for a plain ``force.csv``
    (first line naming ``time_s``, ``force_N``, ``gap_mm``).

    Returns
    -------
    frame : pandas.DataFrame
        Columns ``time_s``, ``force_N``, ``gap_mm`` as floats in s, N, mm (NaN where
        a value is missing or not a number).
    lines : numpy.ndarray
        1-based file line of each row.
    notes : tuple of str
        One line per unit conversion.

    Raises
    ------
    ExperimentError
        A names row without a units row, a unit not in :data:`UNITS`, a quantity
        named by two columns.
    """
    lines, encoding = _head_lines(path)
    first = next((ln for ln in lines if ln.strip()), "")
    plain = [_norm(c) for c in first.split(",")]
    if all(c.lower() in plain for c in _CANONICAL):
        return None
    found = _locate(path, lines)
    if found is None:
        return None
    row, delim, cells, cols = found
    units_row = row + 1
    if units_row >= len(lines):
        raise ExperimentError(
            f"{path}: line {row + 1} names the columns but no units row follows;"
            " expected a row of units (s, ms; N, kN, lbf; mm, in)"
        )
    unit_cells = next(csv.reader([lines[units_row]], delimiter=delim))
    if row == 0 and any(_is_number(c) for c in unit_cells):
        return None  # names then data: a plain CSV (its own checks name the columns)
    notes = []
    factors = {}
    for key, c in cols.items():
        cell = _unit(unit_cells[c]) if c < len(unit_cells) else ""
        # case-blind (KN, Lbf), reported in the accepted spelling
        unit = next((u for u in UNITS[key] if u.lower() == cell.lower()), cell)
        if unit not in UNITS[key]:
            accepted = ", ".join(UNITS[key])
            raise ExperimentError(
                f"{path}: line {units_row + 1}: column {cells[c].strip()!r} has unit"
                f" {unit!r}, which is not a known unit of {key} (expected one of"
                f" {accepted})"
            )
        factors[key] = UNITS[key][unit]
        if factors[key] != 1.0:
            notes.append(
                f"{path.name}: column {cells[c].strip()!r} in {unit} converted to"
                f" {key} (x {factors[key]:.12g})"
            )
        else:
            notes.append(f"{path.name}: column {cells[c].strip()!r} read as {key}")
    data_start = units_row + 2  # 1-based file line of the first data row
    raw, src = open_text(path)
    try:
        with raw:
            df = pd.read_csv(
                io.TextIOWrapper(src, encoding=encoding, errors="replace"),
                sep=delim,
                header=None,
                skiprows=data_start - 1,
                usecols=[cols[k] for k in _CANONICAL],
                dtype=str,
                skip_blank_lines=False,
                quotechar='"',
                engine="c",
            )
    except (pd.errors.ParserError, ValueError) as exc:
        raise ExperimentError(f"{path}: not a readable export: {exc}") from None
    except pd.errors.EmptyDataError:
        df = pd.DataFrame({cols[k]: pd.Series(dtype=str) for k in _CANONICAL})
    comma = delim != "," and _decimal_comma(df)
    out = {}
    for key in _CANONICAL:
        s = df[cols[key]]
        if comma:
            s = s.str.replace(",", ".", regex=False)
        values = pd.to_numeric(s, errors="coerce").to_numpy(float)
        f = factors[key]
        # ms -> s as a division by 1000 (exact decimal 0.001 is not a double)
        out[key] = values / round(1 / f) if f < 1 else values * f
    frame = pd.DataFrame(out)
    return (
        frame,
        np.arange(data_start, data_start + len(frame), dtype=np.int64),
        tuple(notes),
    )


def _is_number(cell: str) -> bool:
    try:
        float(cell.strip().strip('"').replace(",", "."))
    except ValueError:
        return False
    return True


def _decimal_comma(df: pd.DataFrame) -> bool:
    sample = df.head(200).stack()
    return bool(sample.str.contains(r"^\s*-?\d+,\d", regex=True).any())
