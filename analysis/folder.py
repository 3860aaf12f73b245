"""An experiment folder as a whole: which files are present, and every problem in it.

:func:`inventory` says which of the format's inputs exist (by the names that
``experiment.toml`` gives, or the default names). :func:`validate_folder` checks
everything and collects every problem at once: the TOML, the force log (and that its
gap record has dwells), the laser profile, the caustic frame times, every frame of
each record (decoded and counted; the first frame only with ``quick``) and the first
frame's size against the raster line. A file that ``experiment.toml`` names but the
folder lacks is an error naming the key and any near match (``force.csv.gz`` for
``force.csv``). Problems are *errors* (the folder cannot be processed as it is) or
*notes* (rows were dropped, the protocol disagrees with the record). Nothing in the
folder is modified.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.cine import CINE_SUFFIXES
from analysis.config import (
    TOML_NAME,
    Experiment,
    check_raster_line,
    parse_sections,
)
from analysis.errors import ExperimentError
from analysis.forcelog import read_force_log
from analysis.steps import find_steps
from analysis.tiff import TIFF_SUFFIXES, is_tiff_folder
from analysis.video import count_frames, iter_raw_frames, numbered_pngs

_OWN_FORMATS = TIFF_SUFFIXES + CINE_SUFFIXES

#: The (section, key) pairs of experiment.toml that name a file of the folder.
NAMED_FILES: tuple[tuple[str, str], ...] = (
    ("force", "file"),
    ("laser", "profile_file"),
    ("camera", "file"),
    ("camera", "frames_file"),
    ("highspeed", "file"),
    ("beads", "file"),
)


@dataclass(frozen=True)
class Inventory:
    """Input files present in a folder (``None`` when absent)."""

    root: Path
    toml: Path | None
    force: Path | None
    caustic: Path | None
    frames: Path | None
    laser_profile: Path | None
    highspeed: Path | None
    beads: Path | None

    def present(self) -> dict[str, str]:
        return {
            k: str(v) for k, v in self.__dict__.items() if k != "root" and v is not None
        }


@dataclass(frozen=True)
class Problem:
    severity: str  # "error" or "note"
    message: str

    def __str__(self) -> str:
        return f"{self.severity}: {self.message}"


@dataclass
class ValidationReport:
    root: Path
    experiment: Experiment | None
    inventory: Inventory
    problems: list[Problem] = field(default_factory=list)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]

    @property
    def ok(self) -> bool:
        return not self.errors


def _first(root: Path, names: tuple[str, ...]) -> Path | None:
    for n in names:
        if (root / n).exists():
            return root / n
    return None


def inventory(folder: str | Path, exp: Experiment | None = None) -> Inventory:
    """Which inputs are present; file names from ``exp`` when given."""
    root = Path(folder)

    def named(section, key: str, defaults: tuple[str, ...]) -> Path | None:
        if section is not None and getattr(section, key, None):
            p = root / getattr(section, key)
            return p if p.exists() else None
        return _first(root, defaults)

    e = exp
    return Inventory(
        root=root,
        toml=_first(root, (TOML_NAME,)),
        force=named(e and e.force, "file", ("force.csv", "force.csv.gz")),
        caustic=named(
            e and e.camera, "file", ("caustic.avi", "caustic.mp4", "caustic")
        ),
        frames=named(e and e.camera, "frames_file", ("caustic_frames.csv",)),
        laser_profile=named(e and e.laser, "profile_file", ("laser_profile.csv",)),
        highspeed=named(e and e.highspeed, "file", ("highspeed.avi", "highspeed.mp4")),
        beads=named(e and e.beads, "file", ("beads.png",)),
    )


def near_matches(root: Path, name: str, limit: int = 3) -> list[str]:
    """Entries of ``root`` a user may have meant by ``name``: the same name with
    another case or a compression suffix (``force.csv.gz`` for ``force.csv``, or the
    reverse), then the closest names by :func:`difflib.get_close_matches`."""
    if not root.is_dir():
        return []
    entries = sorted(p.name for p in root.iterdir() if p.name != TOML_NAME)
    low = name.lower()
    close = [
        e
        for e in entries
        if e.lower() == low
        or e.lower().startswith(low + ".")
        or low.startswith(e.lower() + ".")
    ]
    close += [
        e
        for e in difflib.get_close_matches(name, entries, n=limit, cutoff=0.6)
        if e not in close
    ]
    return close[:limit]


def missing_named_files(root: Path, exp: Experiment) -> list[str]:
    """One line per file that ``experiment.toml`` names but the folder lacks: the
    key, the file and its near matches in the folder (empty when all are there)."""
    out = []
    for sec_name, key in NAMED_FILES:
        sec = getattr(exp, sec_name)
        name = getattr(sec, key, None) if sec is not None else None
        if not name or (root / name).exists():
            continue
        near = near_matches(root, name)
        hint = (
            f"; the folder has {', '.join(near)}: rename the file or set {key} ="
            f' "{near[0]}"'
            if near
            else ""
        )
        out.append(
            f'{root / TOML_NAME}: [{sec_name}] {key} = "{name}": no such file in'
            f" {root}{hint} (expected the file named, or the key left out)"
        )
    return out


def check_named_files(root: Path, exp: Experiment) -> None:
    """Raise :class:`ExperimentError` when a file named in ``experiment.toml`` is
    absent (:func:`missing_named_files`): a skipped analysis is a wrong answer."""
    missing = missing_named_files(root, exp)
    if missing:
        raise ExperimentError("; ".join(missing))


def count_record(path: Path, frames_file: Path | None = None) -> int:
    """Decode every frame of a record and return how many; an error (the one
    ``process`` gives) when fewer decode than ``frames_file`` lists."""
    n = count_frames(path)
    listed = check_frames_file(frames_file) if frames_file is not None else None
    if listed is not None and n < listed:
        raise ExperimentError(
            f"{path}: decoded only {n} frames but {frames_file.name} lists {listed};"
            " the record is truncated or corrupt"
        )
    return n


def _numeric_columns(
    path: Path, columns: tuple[str, ...], expected: str
) -> list[np.ndarray]:
    """The named columns of a CSV with a header as float arrays; an error names the
    file, the missing column or the first bad line (1-based, header = line 1)."""
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, OSError) as exc:
        raise ExperimentError(f"{path}: not a readable CSV file: {exc}") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ExperimentError(
            f"{path}: missing column(s) {', '.join(missing)}; found "
            f"{', '.join(map(str, df.columns))}; expected {','.join(columns)}"
        )
    arrays = [pd.to_numeric(df[c], errors="coerce").to_numpy(float) for c in columns]
    bad = np.flatnonzero(~np.logical_and.reduce([np.isfinite(a) for a in arrays]))
    if bad.size:
        raise ExperimentError(
            f"{path}: line {bad[0] + 2}: non-numeric or missing value "
            f"({bad.size} such row(s)); expected {expected}"
        )
    return arrays


def check_laser_profile(path: Path) -> None:
    """Raise unless ``path`` is an ``x_mm,intensity`` CSV with at least 3 rows,
    distinct x and non-negative intensities that are not all zero."""
    x, v = _numeric_columns(path, ("x_mm", "intensity"), "numbers x_mm,intensity")
    if x.size < 3:
        raise ExperimentError(f"{path}: {x.size} row(s); expected at least 3")
    if np.unique(x).size != x.size:
        raise ExperimentError(f"{path}: repeated x_mm values; expected distinct x")
    neg = np.flatnonzero(v < 0)
    if neg.size:
        raise ExperimentError(
            f"{path}: line {neg[0] + 2}: intensity = {v[neg[0]]!r}; expected >= 0"
        )
    if not np.any(v > 0):
        raise ExperimentError(f"{path}: every intensity is 0; expected a profile")


def check_frames_file(path: Path) -> int:
    """Raise unless ``path`` is a ``frame,time_s`` CSV with frames 0, 1, 2, ... and
    increasing times; return the number of frames listed."""
    fr, ts = _numeric_columns(
        path, ("frame", "time_s"), "an integer frame and a time in s"
    )
    if fr.size == 0:
        raise ExperimentError(f"{path}: no frames listed")
    expect = np.arange(fr.size)
    wrong = np.flatnonzero(fr != expect)
    if wrong.size:
        i = wrong[0]
        raise ExperimentError(
            f"{path}: line {i + 2}: frame = {fr[i]:g}; expected {i} (0-based "
            "frame indices in order)"
        )
    nonincr = np.flatnonzero(np.diff(ts) <= 0)
    if nonincr.size:
        i = nonincr[0] + 1
        raise ExperimentError(
            f"{path}: line {i + 2}: time_s = {ts[i]!r} does not increase; expected "
            "increasing frame times"
        )
    return int(fr.size)


def first_frame_size(path: Path) -> tuple[int, int]:
    """(width, height) of the first frame of a video, a PNG folder or an image."""
    import cv2  # OpenCV only where a record is actually opened

    if path.suffix.lower() in _OWN_FORMATS or (path.is_dir() and is_tiff_folder(path)):
        first = next(iter_raw_frames(path))  # TIFF and cine: their own readers
        return int(first.shape[1]), int(first.shape[0])
    if path.is_dir():
        path = numbered_pngs(path)[0]
    if path.suffix.lower() == ".png":
        im = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if im is None:
            raise ExperimentError(f"{path}: cannot be decoded as an image")
        return int(im.shape[1]), int(im.shape[0])
    cap = cv2.VideoCapture(str(path))
    try:
        ok, frame = cap.read() if cap.isOpened() else (False, None)
    finally:
        cap.release()
    if not ok or frame is None:
        raise ExperimentError(f"{path}: cannot be decoded: 0 frames read")
    return int(frame.shape[1]), int(frame.shape[0])


def _protocol_notes(steps: pd.DataFrame, exp: Experiment) -> list[str]:
    """Where the gap record disagrees with [protocol] by more than half."""
    notes = []
    moves = steps.dropna(subset=["move_start_s"])
    if len(moves):
        size = float(np.median(np.abs(moves["gap_mm"] - moves["gap_before_mm"])))
        nominal = exp.protocol.step_mm
        if abs(size - nominal) > 0.5 * nominal:
            notes.append(
                f"the median plate step is {size:.3g} mm, [protocol] step_mm = "
                f"{nominal:g}"
            )
    dwells = (steps["dwell_end_s"] - steps["move_end_s"]).to_numpy()[1:-1]
    if dwells.size:
        dwell, nominal = float(np.median(dwells)), exp.protocol.dwell_s
        if abs(dwell - nominal) > 0.5 * nominal:
            notes.append(
                f"the median dwell is {dwell:.3g} s, [protocol] dwell_s = {nominal:g}"
            )
    return notes


def validate_folder(folder: str | Path, *, quick: bool = False) -> ValidationReport:
    """Check a whole experiment folder, collecting every problem (never raising for
    bad input).

    Every frame of the caustic and high-speed records is decoded and counted (the
    caustic record against its frames file), so that a record ``process`` would
    reject is reported here; ``quick`` decodes only the first frame of each.
    """
    root = Path(folder)
    exp, toml_problems, sections = parse_sections(root)
    inv = inventory(root, exp)
    report = ValidationReport(root=root, experiment=exp, inventory=inv)
    add = report.problems.append
    for p in toml_problems:
        add(Problem("error", str(p)))
    if exp is not None:
        for msg in missing_named_files(root, exp):
            add(Problem("error", msg))
    if inv.force is not None:
        _check_force(report, inv.force, exp)
    if inv.laser_profile is not None:
        _attempt(report, check_laser_profile, inv.laser_profile)
    if inv.frames is not None:
        _attempt(report, check_frames_file, inv.frames)
    if inv.caustic is not None:
        size = _attempt(report, first_frame_size, inv.caustic)
        camera = sections.get("camera")
        if size is not None and camera is not None:
            try:
                check_raster_line(camera, *size)
            except ExperimentError as exc:
                msg = str(exc).removeprefix(f"{TOML_NAME}: ")
                add(Problem("error", f"{root / TOML_NAME}: {msg}"))
        if size is not None and not quick:
            _attempt(report, count_record, inv.caustic, inv.frames)
    if inv.highspeed is not None:
        check = first_frame_size if quick else count_record
        _attempt(report, check, inv.highspeed)
    if inv.beads is not None:
        _attempt(report, first_frame_size, inv.beads)
    return report


def _attempt(report: ValidationReport, fn, *args):
    """``fn(*args)``, or None with its input error added to ``report``."""
    try:
        return fn(*args)
    except ExperimentError as exc:
        report.problems.append(Problem("error", str(exc)))
        return None


def _check_force(report: ValidationReport, path: Path, exp: Experiment | None) -> None:
    """The force log reads, and its gap record has dwells (notes: dropped rows, a
    protocol that disagrees with the record)."""
    log = _attempt(report, read_force_log, path)
    if log is None:
        return
    if log.dropped.count:
        report.problems.append(Problem("note", log.dropped.message(path)))
    report.problems.extend(Problem("note", n) for n in log.notes)
    if exp is None:
        return
    try:
        det = find_steps(log.time_s, log.gap_mm, exp.protocol.step_mm)
    except ExperimentError as exc:
        report.problems.append(Problem("error", f"{path}: {exc}"))
    else:
        for msg in _protocol_notes(det.table, exp):
            report.problems.append(Problem("note", f"{path}: {msg}"))
