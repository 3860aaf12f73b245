"""An experiment folder as a whole: which files are present, and every problem in it.

:func:`inventory` says which of the format's inputs exist (by the names that
``experiment.toml`` gives, or the default names; both, like the fields of
:class:`Inventory`, from the schema of :mod:`analysis.config`).
:func:`validate_folder` checks everything and collects every problem at once, each
once: the TOML (every key), the files it names (also while other keys have
problems), the force log (and that its gap record has dwells), the laser profile,
the caustic frame times (and that they fall in the force log's dwells, as
``process`` needs), every frame of each record (decoded and counted against the
container's count and the frames file; the first frame only with ``quick``) and the
first frame's size against the raster line. A file that ``experiment.toml`` names
but the folder lacks is an error naming the key and any near match (``force.csv.gz``
for ``force.csv``). Problems are *errors* (the folder cannot be processed as it is,
or would give a wrong answer) or *notes* (rows were dropped, the protocol disagrees
with the record); each has a code of :data:`PROBLEMS` (the table of
``docs/experiment-format.md``, made by :func:`problem_table`). Nothing in the folder
is modified.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd

from analysis.caustic import assign_frames
from analysis.cine import CINE_SUFFIXES
from analysis.config import (
    INPUT_FILES,
    TOML_NAME,
    Experiment,
    check_raster_line,
    parse_sections,
)
from analysis.errors import ExperimentError
from analysis.forcelog import ForceLog, read_force_log
from analysis.steps import find_steps
from analysis.tiff import TIFF_SUFFIXES, is_tiff_folder
from analysis.video import (
    container_frame_count,
    count_frames,
    iter_raw_frames,
    numbered_pngs,
)

_OWN_FORMATS = TIFF_SUFFIXES + CINE_SUFFIXES

#: The (section, key) pairs of experiment.toml that name a file of the folder.
NAMED_FILES: tuple[tuple[str, str], ...] = tuple(
    (i.section, i.key) for i in INPUT_FILES
)


def _present(self: Any) -> dict[str, str]:
    return {
        k: str(v) for k, v in self.__dict__.items() if k != "root" and v is not None
    }


#: Input files present in a folder (``None`` when absent): ``root``, ``toml`` and
#: one field per input of :data:`analysis.config.INPUT_FILES` (``force``,
#: ``laser_profile``, ``caustic``, ``frames``, ``highspeed``, ``beads``), made from
#: the schema so that a new input needs no edit here; ``present()`` maps the
#: present ones to their paths.
Inventory = make_dataclass(
    "Inventory",
    [("root", Path), ("toml", "Path | None")]
    + [(i.input, "Path | None") for i in INPUT_FILES],
    frozen=True,
    namespace={
        "present": _present,
        "__module__": __name__,
        "__doc__": "Input files present in a folder (None when absent), one field "
        "per input of analysis.config.INPUT_FILES.",
    },
)


#: Every kind of problem ``validate`` reports: code -> (severity, when). The table
#: in ``docs/experiment-format.md`` is :func:`problem_table` (a test checks it).
PROBLEMS: dict[str, tuple[str, str]] = {
    "toml": (
        "error",
        "experiment.toml is missing or not TOML, or a section or key is unknown, "
        "missing or has a bad value (one line per key)",
    ),
    "named-file": (
        "error",
        "a file that experiment.toml names is not in the folder (with its near "
        "matches)",
    ),
    "force-log": (
        "error",
        "the force log cannot be read (columns, a time that does not increase, "
        "too few rows, a truncated file)",
    ),
    "force-dropped-rows": (
        "note",
        "force-log rows with a missing or non-numeric value are dropped (their "
        "count and the first line; process warns)",
    ),
    "force-units": (
        "note",
        "a testing-machine export's columns were converted to N, mm and s (one "
        "line per converted column)",
    ),
    "force-dwells": ("error", "the gap record has no plate steps with dwells"),
    "protocol": (
        "note",
        "the median plate step or dwell differs from [protocol] by more than half",
    ),
    "laser-profile": (
        "error",
        "the laser profile is not an x_mm,intensity CSV of at least 3 rows, "
        "distinct x, intensities >= 0 not all 0",
    ),
    "frames-file": (
        "error",
        "the frames file is not a frame,time_s CSV with frames 0, 1, 2, ... and "
        "increasing times",
    ),
    "raster-line": (
        "error",
        "a [camera] raster_line_px end point or axis_px lies outside the frame",
    ),
    "record": (
        "error",
        "a record or image cannot be decoded (no frame, a frame of another size "
        "or type, PNG frame names out of order)",
    ),
    "frame-count": (
        "error",
        "a video decodes to another number of frames than its container announces"
        " (truncated or corrupt; process warns and analyses the decoded frames)",
    ),
    "frames-listed": (
        "error",
        "the caustic record decodes to fewer frames than the frames file lists",
    ),
    "frames-unlisted": (
        "note",
        "the caustic record decodes to more frames than the frames file lists "
        "(process ignores the rest, with a warning)",
    ),
    "frame-times": (
        "error",
        "no caustic frame time lies in a dwell of the force log (times in ms, or "
        "on another clock): process would stop",
    ),
    "frame-times-outside": (
        "note",
        "caustic frames before the force log starts or after it ends (they get no "
        "gap; process warns)",
    ),
}


@dataclass(frozen=True)
class Problem:
    severity: str  # "error" or "note"
    message: str
    code: str  # a key of PROBLEMS

    def __post_init__(self) -> None:
        if PROBLEMS.get(self.code, ("",))[0] != self.severity:
            raise ValueError(f"problem code {self.code!r} is not a {self.severity}")

    def __str__(self) -> str:
        return f"{self.severity}: {self.message}"


def problem_table() -> str:
    """The Markdown table of :data:`PROBLEMS` (for ``docs/experiment-format.md``)."""
    rows = ["| code | severity | reported when |", "| --- | --- | --- |"]
    rows += [f"| `{c}` | {sev} | {when} |" for c, (sev, when) in PROBLEMS.items()]
    return "\n".join(rows) + "\n"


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

    def add(self, code: str, message: str) -> None:
        """Add a problem of kind ``code`` (:data:`PROBLEMS`), unless the same line
        is there already."""
        problem = Problem(PROBLEMS[code][0], message, code)
        if problem not in self.problems:
            self.problems.append(problem)


def _first(root: Path, names: tuple[str, ...]) -> Path | None:
    for n in names:
        if (root / n).exists():
            return root / n
    return None


def inventory(folder: str | Path, exp: Experiment | Any = None) -> Inventory:
    """Which inputs are present; file names from ``exp`` when given (an
    :class:`Experiment`, or any object with its section attributes), else the
    defaults of :data:`analysis.config.INPUT_FILES`."""
    root = Path(folder)
    found = {}
    for i in INPUT_FILES:
        section = getattr(exp, i.section, None) if exp is not None else None
        name = getattr(section, i.key, None) if section is not None else None
        if name:
            found[i.input] = root / name if (root / name).exists() else None
        else:
            found[i.input] = _first(root, i.files)
    return Inventory(root=root, toml=_first(root, (TOML_NAME,)), **found)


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


def missing_named_files(root: Path, exp: Experiment | Any) -> list[str]:
    """One line per file that ``experiment.toml`` names but the folder lacks: the
    key, the file and its near matches in the folder (empty when all are there).
    ``exp``: an :class:`Experiment` or any object with its section attributes."""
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


def count_record(path: Path, listed: int | None = None) -> int:
    """Decode every frame of a record and return how many; an error when fewer
    decode than ``listed`` (the frames file's count), the one ``process`` gives."""
    n = count_frames(path)
    if listed is not None and n < listed:
        raise ExperimentError(
            f"{path}: decoded only {n} frames but the frames file lists {listed};"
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
    return int(listed_frame_times(path).size)


def listed_frame_times(path: Path) -> np.ndarray:
    """The frame times (s) of a ``frame,time_s`` CSV, checked as
    :func:`check_frames_file` says."""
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
    return ts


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


def _protocol_notes(steps: pd.DataFrame, protocol: Any) -> list[str]:
    """Where the gap record disagrees with [protocol] by more than half."""
    notes = []
    moves = steps.dropna(subset=["move_start_s"])
    if len(moves):
        size = float(np.median(np.abs(moves["gap_mm"] - moves["gap_before_mm"])))
        nominal = protocol.step_mm
        if abs(size - nominal) > 0.5 * nominal:
            notes.append(
                f"the median plate step is {size:.3g} mm, [protocol] step_mm = "
                f"{nominal:g}"
            )
    dwells = (steps["dwell_end_s"] - steps["move_end_s"]).to_numpy()[1:-1]
    if dwells.size:
        dwell, nominal = float(np.median(dwells)), protocol.dwell_s
        if abs(dwell - nominal) > 0.5 * nominal:
            notes.append(
                f"the median dwell is {dwell:.3g} s, [protocol] dwell_s = {nominal:g}"
            )
    return notes


def frame_coverage(
    times_s: np.ndarray, steps: pd.DataFrame, log_time_s: np.ndarray, source: Path
) -> tuple[str | None, str | None]:
    """Frame times against the force log: ``(error, note)``, the error when no frame
    lies in a dwell (times in ms, another clock: ``process`` cannot go on), the note
    when frames lie before the log starts or after it ends (they get no gap)."""
    t = np.asarray(times_s, float)
    if t.size == 0 or np.size(log_time_s) == 0:
        return None, None
    a, b = float(log_time_s[0]), float(log_time_s[-1])
    span = f"frames at t = {t[0]:g} to {t[-1]:g} s, the force log {a:g} to {b:g} s"
    if not (assign_frames(t, steps)["step"] >= 0).any():
        ms = (assign_frames(t / 1000.0, steps)["step"] >= 0).mean() > 0.5
        hint = " (they fit it when read as ms)" if ms else ""
        return (
            f"{source}: none of the {t.size} frames lies in a dwell of the force log"
            f" ({span}){hint}; expected frame times in s on the force log's clock",
            None,
        )
    before, after = int((t < a).sum()), int((t > b).sum())
    if not (before or after):
        return None, None
    where = " and ".join(
        w
        for w, k in (
            (f"{before} before it starts", before),
            (f"{after} after it ends", after),
        )
        if k
    )
    return None, (
        f"{source}: {before + after} of {t.size} frames lie outside the force log "
        f"({where}; {span}): they have no plate gap"
    )


def validate_folder(folder: str | Path, *, quick: bool = False) -> ValidationReport:
    """Check a whole experiment folder, collecting every problem, each once (never
    raising for bad input).

    Every frame of the caustic and high-speed records is decoded and counted
    (against the container's count, and the caustic record against its frames
    file), so that a record ``process`` would reject or misread is reported here;
    ``quick`` decodes only the first frame of each.
    """
    root = Path(folder)
    exp, toml_problems, sections = parse_sections(root)
    # the sections that parsed, also when other keys have problems
    named = exp if exp is not None else SimpleNamespace(**_all_sections(sections))
    inv = inventory(root, named)
    report = ValidationReport(root=root, experiment=exp, inventory=inv)
    for p in toml_problems:
        report.add("toml", str(p))
    for msg in missing_named_files(root, named):
        report.add("named-file", msg)
    protocol = sections.get("protocol")
    det, log = (None, None)
    if inv.force is not None:
        det, log = _check_force(report, inv.force, protocol)
    if inv.laser_profile is not None:
        _attempt(report, "laser-profile", check_laser_profile, inv.laser_profile)
    listed = None
    if inv.frames is not None:
        listed = _attempt(report, "frames-file", listed_frame_times, inv.frames)
    camera = sections.get("camera")
    if inv.caustic is not None:
        n = _check_record(report, inv.caustic, quick)
        if n is not None and camera is not None:
            size = _attempt(report, "record", first_frame_size, inv.caustic)
            if size is not None:
                try:
                    check_raster_line(camera, *size)
                except ExperimentError as exc:
                    msg = str(exc).removeprefix(f"{TOML_NAME}: ")
                    report.add("raster-line", f"{root / TOML_NAME}: {msg}")
        times = _caustic_times(report, inv, camera, listed, n, quick)
        if times is not None and det is not None and log is not None:
            error, note = frame_coverage(times, det.table, log.time_s, inv.caustic)
            if error is not None:
                report.add("frame-times", error)
            if note is not None:
                report.add("frame-times-outside", note)
    if inv.highspeed is not None:
        _check_record(report, inv.highspeed, quick)
    if inv.beads is not None:
        _attempt(report, "record", first_frame_size, inv.beads)
    return report


def _all_sections(sections: dict[str, Any]) -> dict[str, Any]:
    """The sections that name input files, by name (None when absent or bad)."""
    return {i.section: sections.get(i.section) for i in INPUT_FILES}


def _check_record(report: ValidationReport, path: Path, quick: bool) -> int | None:
    """Decode a record (every frame, or the first with ``quick``) and compare the
    count with its container's; the number of frames decoded (1 with ``quick``), or
    None when it cannot be decoded."""
    if quick:
        return None if _attempt(report, "record", first_frame_size, path) else 1
    n = _attempt(report, "record", count_frames, path)
    if n is None:
        return None
    announced = container_frame_count(path)
    if announced is not None and announced != n:
        report.add(
            "frame-count",
            f"{path}: decoded {n} frames but the container announces {announced};"
            " the record is truncated or corrupt",
        )
    return n


def _caustic_times(
    report: ValidationReport,
    inv: Inventory,
    camera: Any,
    listed: np.ndarray | None,
    n: int | None,
    quick: bool,
) -> np.ndarray | None:
    """The caustic frames' times (from the frames file, or fps and start_time_s for
    the decoded frames), after comparing the decoded count with the listed one."""
    if camera is None:
        return None
    if camera.frames_file is not None:
        if listed is None:
            return None
        if n is not None and not quick:
            if n < listed.size:
                report.add(
                    "frames-listed",
                    f"{inv.caustic}: decoded only {n} frames but {inv.frames.name} "
                    f"lists {listed.size}; the record is truncated or corrupt",
                )
            elif n > listed.size:
                report.add(
                    "frames-unlisted",
                    f"{inv.caustic}: decodes to {n} frames but {inv.frames.name} "
                    f"lists {listed.size}; process ignores the last {n - listed.size}",
                )
        return listed
    count = n if not quick else container_frame_count(inv.caustic)
    if count is None or camera.fps is None or camera.start_time_s is None:
        return None
    return camera.start_time_s + np.arange(count) / camera.fps


def _attempt(report: ValidationReport, code: str, fn, *args):
    """``fn(*args)``, or None with its input error added to ``report`` as ``code``."""
    try:
        return fn(*args)
    except ExperimentError as exc:
        report.add(code, str(exc))
        return None


def _check_force(
    report: ValidationReport, path: Path, protocol: Any
) -> tuple[Any, ForceLog | None]:
    """The force log reads, and its gap record has dwells (notes: dropped rows, a
    protocol that disagrees with the record); returns (step detection, log)."""
    log = _attempt(report, "force-log", read_force_log, path)
    if log is None:
        return None, None
    if log.dropped.count:
        report.add("force-dropped-rows", log.dropped.message(path))
    for note in log.notes:
        report.add("force-units", note)
    if protocol is None:
        return None, log
    try:
        det = find_steps(log.time_s, log.gap_mm, protocol.step_mm)
    except ExperimentError as exc:
        report.add("force-dwells", f"{path}: {exc}")
        return None, log
    for msg in _protocol_notes(det.table, protocol):
        report.add("protocol", f"{path}: {msg}")
    return det, log
