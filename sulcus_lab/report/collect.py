"""What a report page shows, gathered from a processed folder (plain data, no HTML).

A processed folder is what ``sulcus-lab process DIR`` writes (``DIR/processed/``:
``summary.json``, ``results.h5``, the figures, ``log.txt``) and, when run,
``compare`` and ``fit-force`` beside it in ``processed/compare/``. Everything comes
from those files; nothing is recomputed. Figures are embedded as ``data:`` URIs, so
the page is one file that opens anywhere; the HDF5, JSON and CSV files are linked
by relative paths.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py

from sulcus_lab.errors import PipelineInputError

#: Figures of the paper's Fig. 4: the simulated-against-measured history and the
#: measured history alone (processed/ before a comparison).
FIG4 = "caustic_comparison.png"
FIG4_MEASURED = "raster_history.png"
#: Data files linked from the page (patterns relative to the processed folder).
_OUTPUT_FILES = (
    "*.h5",
    "*.json",
    "*.csv",
    "log.txt",
    "compare/*.h5",
    "compare/*.json",
    "compare/*.csv",
)
#: Input files of the experiment folder linked from the page.
_INPUT_SUFFIXES = (".csv", ".gz", ".toml", ".txt")


@dataclass(frozen=True)
class Figure:
    """One PNG: its link relative to the page, its embedded data, a caption."""

    name: str
    href: str
    data_uri: str
    caption: str


@dataclass(frozen=True)
class Row:
    """One line of a numbers table: a name, a value and its standard error (or
    None), and the unit."""

    name: str
    value: str
    error: str | None = None
    unit: str = ""
    numeric: bool = True


@dataclass
class FolderReport:
    """The content of one ``report.html``."""

    processed: Path
    title: str
    experiment_dir: Path
    events: list[dict[str, Any]]
    sections: list[tuple[str, list[Row]]]
    fig4: Figure | None
    fig4_measured: Figure | None
    figures: list[Figure]
    warnings: list[str]
    skipped: dict[str, str]
    provenance: list[tuple[str, dict[str, Any]]]
    files: list[tuple[str, str, int]]
    messages: list[str] = field(default_factory=list)


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{digits}g}"
    if isinstance(v, list | tuple):
        if len(v) > 6:
            return f"[{len(v)} values]"
        return ", ".join(_fmt(x, digits) for x in v)
    return str(v)


_SUFFIXES = (
    ("_per_mm2", "1/mm²"),
    ("_mm2", "mm²"),
    ("_mm_s", "mm/s"),
    ("_mm", "mm"),
    ("_N", "N"),
    ("_s", "s"),
    ("_deg", "°"),
    ("_kPa", "kPa"),
    ("_px", "px"),
)


def _split_unit(key: str) -> tuple[str, str, str]:
    """``gap_mm`` -> (``gap``, ``_mm``, ``mm``): a summary key's stem, unit suffix
    and unit."""
    for suffix, unit in _SUFFIXES:
        if key.endswith(suffix) and len(key) > len(suffix):
            return key[: -len(suffix)], suffix, unit
    return key, "", ""


def rows_of(d: dict[str, Any], prefix: str = "") -> list[Row]:
    """A flat table of a (nested) summary dictionary; a value ``x_<unit>`` and its
    standard error ``x_err_<unit>`` (or ``x_err``, ``x_stderr``) share a row."""
    rows = []
    errors = set()
    for key in d:
        stem, suffix, _ = _split_unit(key)
        for cand in (f"{stem}_err{suffix}", f"{key}_err", f"{stem}_stderr{suffix}"):
            if cand in d and cand != key:
                errors.add(cand)
    for key, v in d.items():
        if key in errors:
            continue
        if isinstance(v, dict):
            rows += rows_of(v, f"{prefix}{key.replace('_', ' ')}: ")
            continue
        if isinstance(v, list | tuple) and (
            len(v) > 6 or any(isinstance(x, dict | list) for x in v)
        ):
            continue  # per-step arrays and tables: in the HDF5 and JSON files
        stem, suffix, unit = _split_unit(key)
        err = next(
            (
                d[c]
                for c in (f"{stem}_err{suffix}", f"{key}_err", f"{stem}_stderr{suffix}")
                if c in errors
            ),
            None,
        )
        rows.append(
            Row(
                prefix + stem.replace("_", " "),
                _fmt(v),
                None if err is None else _fmt(err, 2),
                unit,
                numeric=not isinstance(v, str),
            )
        )
    return rows


def _event_row(c: dict[str, Any]) -> dict[str, Any]:
    ev = c.get("sulcus_event") or {}
    ca = c.get("caustic") or {}
    drop = c.get("loading_curve_drop") or {}
    return {
        "cycle": c.get("index"),
        "min_gap_mm": _fmt(c.get("min_gap_mm")),
        "has_event": bool(ev),
        "time_s": _fmt(ev.get("time_s"), 7),
        "time_err_s": _fmt(ev.get("time_err_s"), 2),
        "gap_mm": _fmt(ev.get("gap_mm")),
        "jump_N": _fmt(ev.get("force_jump_N")),
        "jump_err_N": _fmt(ev.get("force_jump_err_N"), 2),
        "significance": _fmt(ev.get("significance"), 3),
        "formation_gap_mm": _fmt(ca.get("formation_gap_mm")),
        "vanishing_gap_mm": _fmt(ca.get("vanishing_gap_mm")),
        "drop_N": _fmt(drop.get("drop_N")),
    }


def _figure(path: Path, processed: Path) -> Figure:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    rel = path.relative_to(processed).as_posix()
    caption = path.stem.replace("_", " ")
    if rel.startswith("compare/"):
        caption += " (compare)"
    return Figure(path.name, rel, f"data:image/png;base64,{data}", caption)


def _h5_provenance(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None

    try:
        with h5py.File(path, "r") as f:
            raw = f.attrs.get("provenance")
    except OSError:
        return None
    if raw is None:
        return None
    try:
        return json.loads(raw if isinstance(raw, str) else raw.decode())
    except (ValueError, AttributeError):
        return None


def _json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def processed_folder(path: str | Path) -> Path:
    """The processed folder of ``path``: ``path`` itself when it holds
    ``summary.json``, else ``path/processed``.

    Raises
    ------
    PipelineInputError
        Neither holds a ``summary.json``.
    """
    p = Path(path)
    for cand in (p, p / "processed"):
        if (cand / "summary.json").is_file():
            return cand
    raise PipelineInputError(
        f"{p}: no summary.json here or in {p / 'processed'}; expected a folder"
        " processed by `sulcus-lab process DIR`"
    )


def collect(path: str | Path) -> FolderReport:
    """Everything one report page shows, from the processed folder of ``path`` (over
    80 lines: the sections read in the order the page shows them)."""
    processed = processed_folder(path)
    summary = _json(processed / "summary.json")
    if summary is None:
        raise PipelineInputError(
            f"{processed / 'summary.json'}: not readable JSON; rerun `sulcus-lab"
            " process`"
        )
    exp_dir = processed.parent
    stages: list[tuple[str, list[Row]]] = []
    for key, title in (
        ("force", "Force log"),
        ("caustic", "Caustic record"),
        ("highspeed", "High-speed record"),
        ("beads", "Bead scar"),
    ):
        if isinstance(summary.get(key), dict):
            stages.append((title, rows_of(summary[key])))
    sections: list[tuple[str, list[Row]]] = []
    compare = processed / "compare"
    provenance = []
    prov = _h5_provenance(processed / "results.h5") or summary.get("provenance")
    if prov:
        provenance.append(("process", prov))
    for name, title in (
        ("force_fit.json", "Force fit (fit-force)"),
        ("comparison.json", "Simulation against measurement"),
        ("dynamics_comparison.json", "Dynamics comparison"),
    ):
        doc = _json(compare / name)
        if doc is None:
            continue
        if isinstance(doc.get("provenance"), dict):
            provenance.append((name.removesuffix(".json"), doc.pop("provenance")))
        sections.append((title, rows_of(doc)))
    sections += stages
    pngs = sorted(processed.glob("*.png")) + sorted(compare.glob("*.png"))
    figures = [_figure(p, processed) for p in pngs]
    by_name = {f.name: f for f in figures}
    files = []
    seen = set()
    for pattern in _OUTPUT_FILES:
        for p in sorted(processed.glob(pattern)):
            if p not in seen and p.is_file():
                seen.add(p)
                files.append(
                    ("output", p.relative_to(processed).as_posix(), p.stat().st_size)
                )
    # the inputs, when the processed folder sits in its experiment folder (not --out)
    inputs = (
        sorted(exp_dir.iterdir()) if (exp_dir / "experiment.toml").is_file() else []
    )
    for p in inputs:
        if p.is_file() and any(p.name.endswith(s) for s in _INPUT_SUFFIXES):
            files.append(("input", f"../{p.name}", p.stat().st_size))
    warnings = [str(w) for w in summary.get("warnings") or []]
    messages = []
    log = processed / "log.txt"
    if log.is_file():
        for line in log.read_text(errors="replace").splitlines():
            parts = line.split(" ", 2)
            if len(parts) == 3 and parts[1] in ("INFO", "WARNING", "ERROR"):
                messages.append(
                    f"{parts[1]}: {parts[2]}" if parts[1] != "INFO" else parts[2]
                )
    return FolderReport(
        processed=processed,
        title=str(summary.get("experiment") or exp_dir.name),
        experiment_dir=exp_dir,
        events=[_event_row(c) for c in summary.get("cycles", [])],
        sections=sections,
        fig4=by_name.get(FIG4),
        fig4_measured=by_name.get(FIG4_MEASURED),
        figures=figures,
        warnings=warnings,
        skipped=dict(summary.get("skipped") or {}),
        provenance=provenance,
        files=files,
        messages=messages,
    )
