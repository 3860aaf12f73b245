"""``experiment.toml`` -> frozen dataclasses, with every value checked.

The file format is ``docs/experiment-format.md`` (the contract is the project's
``EXPERIMENT_FORMAT.md``). Units are part of the key names (``step_mm``, ``dwell_s``);
a key with another unit is an unknown key. Each section becomes a frozen dataclass
whose field names are exactly the TOML keys; optional sections are ``None`` when
absent. Every problem found is an :class:`~analysis.errors.ExperimentError` whose
message names the file, the key, the value found and what was expected.

:func:`parse_experiment` collects every problem of the file at once (for
``sulcus-lab validate``); :func:`load_experiment` raises them.

The schema is declared once, in the section dataclasses: each field is a key, its
:func:`key` says how the value is checked, its default makes it optional, and a
``"file"`` key carries the folder's default file names and its input name. The key
schema of the parser, :data:`SECTION_FILES` (default files that make a section
required) and :data:`INPUT_FILES` (what :func:`analysis.folder.inventory` looks for,
what ``validate`` checks is named, what the stages say is missing) are read from them.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

from analysis.errors import ExperimentError

TOML_NAME = "experiment.toml"

#: Channels a colour record may be reduced to.
CHANNELS = ("luminance", "red", "green", "blue")
SCAR_DIRECTIONS = ("vertical", "horizontal")
#: What a value of each kind of key must be (the messages say it).
EXPECTED = {
    "str": "a string",
    "float": "a number",
    "pos": "a positive number",
    "index": "a number >= 1 (refractive index)",
    "choice": "one of {choices}",
    "point": "a [u, v] pair of numbers",
    "line": "two [u, v] end points, [[u1, v1], [u2, v2]], that differ",
    "clock": 'the string "s" (all times in seconds on one clock)',
}


# ---------------------------------------------------------------------- the schema
@dataclass(frozen=True)
class Key:
    """How a key of ``experiment.toml`` is checked: its ``kind`` (a key of
    :data:`EXPECTED`), the ``choices`` of a ``"choice"``; for a ``"file"`` key the
    folder's default ``files`` (used when the key is left out; a default-named file
    in the folder makes the section of a required file key required), the name of
    the input in :class:`analysis.folder.Inventory` (``input``) and how a message
    names what it is (``what``); ``inherit``: a key left out takes the value of the
    same key of that section (``highspeed.channel`` that of ``camera``)."""

    kind: str  # a key of EXPECTED, or "file" (checked as "str")
    choices: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    input: str | None = None
    what: str = ""
    inherit: str | None = None


def key(kind: str, *, default: Any = MISSING, **spec: Any) -> Any:
    """A field of a section dataclass with its :class:`Key` (``spec``); a field with
    a ``default`` is optional in the file."""
    meta = {"key": Key(kind, **spec)}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


# --------------------------------------------------------------------------- sections
# Each section of experiment.toml is a frozen dataclass whose fields are its keys in
# the order the format lists them; the field's Key says how its value is checked and
# its default (if any) makes it optional. Everything else (the key schema, the files
# that make a section required, the inputs of Inventory) is read from these.
@dataclass(frozen=True, kw_only=True)
class Sample:
    length_mm: float = key("pos")
    width_mm: float = key("pos")
    thickness_mm: float = key("pos")
    material: str | None = key("str", default=None)
    refractive_index: float = key("index")
    shear_modulus_kPa: float | None = key("pos", default=None)
    #: the model's skin stiffness B = (l_r / L_s)^3, or its regularization length
    #: l_r; at most one (``solve strip --experiment`` defaults to B = 1e-11)
    skin_B: float | None = key("pos", default=None)
    regularization_length_mm: float | None = key("pos", default=None)


@dataclass(frozen=True, kw_only=True)
class Protocol:
    step_mm: float = key("pos")
    dwell_s: float = key("pos")


@dataclass(frozen=True, kw_only=True)
class Force:
    file: str = key(
        "file", files=("force.csv", "force.csv.gz"), input="force", what="force log"
    )
    window_s: float = key("pos", default=1.0)


@dataclass(frozen=True, kw_only=True)
class Laser:
    profile_file: str = key(
        "file", files=("laser_profile.csv",), input="laser_profile",
        what="laser profile",
    )  # fmt: skip
    wavelength_nm: float | None = key("pos", default=None)
    center_mm: float = key("float", default=0.0)


@dataclass(frozen=True, kw_only=True)
class Camera:
    file: str = key(
        "file", files=("caustic.avi", "caustic.mp4", "caustic"), input="caustic",
        what="caustic record",
    )  # fmt: skip
    frames_file: str | None = key(
        "file", default=None, files=("caustic_frames.csv",), input="frames",
        what="frame-times file",
    )  # fmt: skip
    fps: float | None = key("pos", default=None)
    start_time_s: float | None = key("float", default=None)
    channel: str = key("choice", default="luminance", choices=CHANNELS)
    gamma: float = key("pos", default=1.0)
    saturation_level: float | None = key("pos", default=None)
    mm_per_px: float = key("pos")
    raster_line_px: tuple[tuple[float, float], tuple[float, float]] = key("line")
    axis_px: tuple[float, float] = key("point")
    screen_distance_mm: float = key("pos")


@dataclass(frozen=True, kw_only=True)
class Highspeed:
    file: str = key(
        "file", files=("highspeed.avi", "highspeed.mp4"), input="highspeed",
        what="high-speed record",
    )  # fmt: skip
    fps: float = key("pos")
    start_time_s: float = key("float")
    mm_per_px: float = key("pos")
    channel: str = key(
        "choice", default="luminance", choices=CHANNELS, inherit="camera"
    )


@dataclass(frozen=True, kw_only=True)
class Beads:
    file: str = key("file", files=("beads.png",), input="beads", what="beads image")
    mm_per_px: float = key("pos")
    scar_direction: str = key("choice", default="vertical", choices=SCAR_DIRECTIONS)


#: The sections of experiment.toml in order; the first two are always required.
SECTIONS: dict[str, type] = {
    "sample": Sample,
    "protocol": Protocol,
    "force": Force,
    "laser": Laser,
    "camera": Camera,
    "highspeed": Highspeed,
    "beads": Beads,
}
_ALWAYS_REQUIRED = ("sample", "protocol")


@dataclass(frozen=True)
class Experiment:
    """A parsed ``experiment.toml``; ``root`` is the experiment folder."""

    name: str
    clock: str
    sample: Sample
    protocol: Protocol
    force: Force | None
    laser: Laser | None
    camera: Camera | None
    highspeed: Highspeed | None
    beads: Beads | None
    root: Path

    def path(self, relative: str) -> Path:
        """A file of the folder, given as in ``experiment.toml``."""
        return self.root / relative


@dataclass(frozen=True)
class _Key:
    """A key as :func:`_parse_table` checks it (from a field and its :class:`Key`)."""

    kind: str
    required: bool = True
    default: Any = None
    choices: tuple[str, ...] = ()


def _schema_of(cls: type) -> dict[str, _Key]:
    out = {}
    for f in fields(cls):
        k: Key = f.metadata["key"]
        required = f.default is MISSING
        # an inherited key is parsed as None and filled in after all sections
        default = None if required or k.inherit else f.default
        out[f.name] = _Key("str" if k.kind == "file" else k.kind, required, default,
                           k.choices)  # fmt: skip
    return out


_SCHEMA: dict[str, dict[str, _Key]] = {n: _schema_of(c) for n, c in SECTIONS.items()}
_TOP = {"name": _Key("str"), "clock": _Key("clock")}


@dataclass(frozen=True)
class InputFile:
    """A file of the folder that a ``"file"`` key of ``section`` names: its name in
    :class:`analysis.folder.Inventory` (``input``), the key, its default names and
    what it is (for messages); ``required``: the key is required in its section."""

    input: str
    section: str
    key: str
    files: tuple[str, ...]
    what: str
    required: bool


#: Every input file of the format, in the order of the sections and keys.
INPUT_FILES: tuple[InputFile, ...] = tuple(
    InputFile(k.input, name, f.name, k.files, k.what, f.default is MISSING)
    for name, cls in SECTIONS.items()
    for f in fields(cls)
    if (k := f.metadata["key"]).kind == "file" and k.input is not None
)
#: Default file names whose presence makes a section required.
SECTION_FILES: dict[str, tuple[str, ...]] = {
    i.section: i.files for i in INPUT_FILES if i.required
}


def input_file(name: str) -> InputFile:
    """The :class:`InputFile` whose ``input`` is ``name`` (``"force"``, ...)."""
    return next(i for i in INPUT_FILES if i.input == name)


def default_names(name: str) -> str:
    """The default names of input ``name`` as a message says them (``caustic.avi,
    caustic.mp4 or caustic/``; a name without a suffix is a folder of frames)."""
    names = [n if "." in n else f"{n}/" for n in input_file(name).files]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def _is_number(v: Any) -> bool:
    # TOML booleans are Python ints: reject them explicitly.
    return (
        isinstance(v, (int, float))
        and not isinstance(v, bool)
        and math.isfinite(float(v))
    )


def _pair(v: Any) -> tuple[float, float] | None:
    if isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v):
        return (float(v[0]), float(v[1]))
    return None


def _convert(kind: str, v: Any, choices: tuple[str, ...]) -> tuple[bool, Any]:
    """(ok, converted value)."""
    if kind == "str":
        return isinstance(v, str), v
    if kind == "clock":
        return v == "s", v
    if kind == "choice":
        return isinstance(v, str) and v in choices, v
    if kind in ("float", "pos", "index"):
        if not _is_number(v):
            return False, v
        x = float(v)
        if kind == "pos" and not x > 0:
            return False, v
        if kind == "index" and not x >= 1.0:
            return False, v
        return True, x
    if kind == "point":
        p = _pair(v)
        return p is not None, p
    if kind == "line":
        if not (isinstance(v, list) and len(v) == 2):
            return False, v
        a, b = _pair(v[0]), _pair(v[1])
        if a is None or b is None or a == b:
            return False, v
        return True, (a, b)
    raise ValueError(f"unknown key kind {kind!r}")  # programming error


def _suggest(key: str, known: list[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else ""


def _fmt(v: Any) -> str:
    return repr(v) if not isinstance(v, str) else f'"{v}"'


class _Collector:
    def __init__(self, file: Path) -> None:
        self.file = file
        self.problems: list[ExperimentError] = []

    def add(self, msg: str) -> None:
        self.problems.append(ExperimentError(f"{self.file}: {msg}"))


def _parse_table(
    where: str,
    table: Mapping[str, Any],
    schema: Mapping[str, _Key],
    col: _Collector,
) -> dict[str, Any] | None:
    out: dict[str, Any] = {}
    ok = True
    known = list(schema)
    prefix = f"[{where}] " if where else ""
    for key, val in table.items():
        if key not in schema:
            ok = False
            if isinstance(val, dict):
                col.add(
                    f"unknown section [{where + '.' if where else ''}{key}]"
                    f"{_suggest(key, known)}"
                )
            else:
                col.add(
                    f"unknown key {prefix}{key} = {_fmt(val)}; known keys: "
                    f"{', '.join(known)}{_suggest(key, known)}"
                )
            continue
        spec = schema[key]
        good, conv = _convert(spec.kind, val, spec.choices)
        if not good:
            ok = False
            expected = EXPECTED[spec.kind].format(
                choices=", ".join(f'"{c}"' for c in spec.choices)
            )
            col.add(f"{prefix}{key} = {_fmt(val)}: expected {expected}")
            continue
        out[key] = conv
    for key, spec in schema.items():
        if key in out or key in table:
            continue
        if spec.required:
            ok = False
            col.add(
                f"missing required key {prefix}{key} "
                f"(expected {EXPECTED[spec.kind].format(choices=spec.choices)})"
            )
        else:
            out[key] = spec.default
    return out if ok else None


def _present_default_file(root: Path, section: str) -> str | None:
    for name in SECTION_FILES.get(section, ()):
        if (root / name).exists():
            return name
    return None


def parse_experiment(
    folder: str | Path,
) -> tuple[Experiment | None, list[ExperimentError]]:
    """Parse ``folder/experiment.toml`` collecting every problem.

    Returns
    -------
    (experiment, problems)
        ``experiment`` is ``None`` when any problem was found.
    """
    exp, problems, _ = parse_sections(folder)
    return exp, problems


def parse_sections(
    folder: str | Path,
) -> tuple[Experiment | None, list[ExperimentError], dict[str, Any]]:
    """As :func:`parse_experiment`, plus every section that parsed cleanly (by
    name; ``None`` when absent or bad), so that ``validate`` can go on checking,
    e.g. the raster line against the video, while other keys have problems."""
    root = Path(folder)
    file = root / TOML_NAME
    col = _Collector(file)
    if not root.is_dir():
        col.add("no such experiment folder")
        return None, col.problems, {}
    if not file.is_file():
        col.add(
            "missing: every experiment folder needs an experiment.toml "
            "(see docs/experiment-format.md)"
        )
        return None, col.problems, {}
    try:
        with open(file, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        col.add(f"not valid TOML: {exc}")
        return None, col.problems, {}
    except UnicodeDecodeError as exc:
        col.add(f"not UTF-8 text: {exc}")
        return None, col.problems, {}

    scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    for key in tables:
        if key not in _SCHEMA:
            col.add(
                f"unknown section [{key}]; known sections: "
                f"{', '.join(_SCHEMA)}{_suggest(key, list(_SCHEMA) + list(_TOP))}"
            )
    for key in [k for k in scalars if k in _SCHEMA]:
        col.add(f"{key} = {_fmt(scalars.pop(key))}: expected a [{key}] section")
    top = _parse_table("", scalars, _TOP, col)

    sections: dict[str, Any] = {}
    for name, schema in _SCHEMA.items():
        table = tables.get(name)
        if table is None:
            present = _present_default_file(root, name)
            if name in _ALWAYS_REQUIRED:
                col.add(f"missing required section [{name}]")
            elif present is not None:
                col.add(
                    f"missing section [{name}]: required because {present} is "
                    "in the folder"
                )
            sections[name] = None
            continue
        values = _parse_table(name, table, schema, col)
        if values is None:
            sections[name] = False  # had problems
            continue
        sections[name] = values

    _check_frame_times(sections, col)
    _inherit(sections)
    built = {
        name: (SECTIONS[name](**vals) if vals else None)
        for name, vals in sections.items()
    }
    if col.problems or top is None:
        return None, col.problems, built
    exp = Experiment(name=top["name"], clock=top["clock"], root=root.resolve(), **built)
    return exp, [], built


def _check_frame_times(sections: dict[str, Any], col: _Collector) -> None:
    """A parsed [camera] needs frame times: ``frames_file``, or ``fps`` with
    ``start_time_s``; without them the section counts as bad (False)."""
    cam = sections.get("camera")
    if not cam:
        return
    if cam["frames_file"] is None and cam["fps"] is None:
        col.add(
            "[camera] needs frame times: give frames_file (a frame,time_s "
            "CSV) or fps with start_time_s"
        )
        sections["camera"] = False
    elif (
        cam["frames_file"] is None
        and cam["fps"] is not None
        and cam["start_time_s"] is None
    ):
        col.add(
            f"[camera] fps = {cam['fps']!r} needs start_time_s "
            "(the time of frame 0 on the experiment clock)"
        )
        sections["camera"] = False


def _inherit(sections: dict[str, Any]) -> None:
    """Fill each inherited key left out (None) from its section's source, or with
    the field's default when that section is absent or had problems."""
    for name, cls in SECTIONS.items():
        values = sections.get(name)
        for f in fields(cls):
            src = f.metadata["key"].inherit
            if not values or src is None or values[f.name] is not None:
                continue
            other = sections.get(src)
            values[f.name] = other[f.name] if other else f.default


def load_experiment(folder: str | Path) -> Experiment:
    """Read and check ``folder/experiment.toml``.

    Raises
    ------
    ExperimentError
        naming the file, key, value and what was expected; when several problems
        are found the message lists them all (``exc.problems`` holds each one).
    """
    exp, problems = parse_experiment(folder)
    if problems:
        if len(problems) == 1:
            exc = ExperimentError(str(problems[0]))
        else:
            lines = "\n".join(f"  - {p}" for p in problems)
            exc = ExperimentError(f"{len(problems)} problems:\n{lines}")
        exc.problems = problems  # type: ignore[attr-defined]
        raise exc
    assert exp is not None  # internal invariant: no problems means parsed
    return exp


def check_raster_line(camera: Camera, width: int, height: int) -> None:
    """Raise if a raster end point or the axis point lies outside the frame.

    Pixel centres are 0-based, so a valid point has ``0 <= u <= width - 1`` and
    ``0 <= v <= height - 1``.
    """
    checks: list[tuple[str, tuple[float, float]]] = [
        ("raster_line_px[0]", camera.raster_line_px[0]),
        ("raster_line_px[1]", camera.raster_line_px[1]),
        ("axis_px", camera.axis_px),
    ]
    bad = [
        f"[camera] {name} = [{u:g}, {v:g}] lies outside the {width}x{height} "
        f"frame of {camera.file}: expected 0 <= u <= {width - 1} and "
        f"0 <= v <= {height - 1}"
        for name, (u, v) in checks
        if not (0 <= u <= width - 1 and 0 <= v <= height - 1)
    ]
    if bad:
        raise ExperimentError(f"{TOML_NAME}: " + "; ".join(bad))
