"""``experiment.toml`` -> frozen dataclasses, with every value checked.

The file format is ``docs/experiment-format.md`` (the contract is the project's
``EXPERIMENT_FORMAT.md``). Units are part of the key names (``step_mm``, ``dwell_s``);
a key with another unit is an unknown key. Each section becomes a frozen dataclass
whose field names are exactly the TOML keys; optional sections are ``None`` when
absent. Every problem found is an :class:`~analysis.errors.ExperimentError` whose
message names the file, the key, the value found and what was expected.

:func:`parse_experiment` collects every problem of the file at once (for
``sulcus-lab validate``); :func:`load_experiment` raises them.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analysis.errors import ExperimentError

TOML_NAME = "experiment.toml"

#: Channels a colour record may be reduced to.
CHANNELS = ("luminance", "red", "green", "blue")
SCAR_DIRECTIONS = ("vertical", "horizontal")

#: Default file names whose presence makes a section required.
SECTION_FILES: dict[str, tuple[str, ...]] = {
    "force": ("force.csv", "force.csv.gz"),
    "laser": ("laser_profile.csv",),
    "camera": ("caustic.avi", "caustic.mp4", "caustic"),
    "highspeed": ("highspeed.avi", "highspeed.mp4"),
    "beads": ("beads.png",),
}


# --------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class Sample:
    length_mm: float
    width_mm: float
    thickness_mm: float
    refractive_index: float
    material: str | None = None
    shear_modulus_kPa: float | None = None
    #: the model's skin stiffness B = (l_r / L_s)^3, or its regularization length
    #: l_r; at most one (``solve strip --experiment`` defaults to B = 1e-11)
    skin_B: float | None = None
    regularization_length_mm: float | None = None


@dataclass(frozen=True)
class Protocol:
    step_mm: float
    dwell_s: float


@dataclass(frozen=True)
class Force:
    file: str
    window_s: float = 1.0


@dataclass(frozen=True)
class Laser:
    profile_file: str
    wavelength_nm: float | None = None
    center_mm: float = 0.0


@dataclass(frozen=True)
class Camera:
    file: str
    mm_per_px: float
    raster_line_px: tuple[tuple[float, float], tuple[float, float]]
    axis_px: tuple[float, float]
    screen_distance_mm: float
    frames_file: str | None = None
    fps: float | None = None
    start_time_s: float | None = None
    channel: str = "luminance"
    gamma: float = 1.0
    saturation_level: float | None = None


@dataclass(frozen=True)
class Highspeed:
    file: str
    fps: float
    start_time_s: float
    mm_per_px: float
    channel: str = "luminance"


@dataclass(frozen=True)
class Beads:
    file: str
    mm_per_px: float
    scar_direction: str = "vertical"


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


# ------------------------------------------------------------------------ key schema
@dataclass(frozen=True)
class _Key:
    kind: str  # "str", "float", "pos", "choice", "point", "line", "clock"
    required: bool = True
    default: Any = None
    choices: tuple[str, ...] = ()


_SCHEMA: dict[str, dict[str, _Key]] = {
    "sample": {
        "length_mm": _Key("pos"),
        "width_mm": _Key("pos"),
        "thickness_mm": _Key("pos"),
        "material": _Key("str", required=False),
        "refractive_index": _Key("index"),
        "shear_modulus_kPa": _Key("pos", required=False),
        "skin_B": _Key("pos", required=False),
        "regularization_length_mm": _Key("pos", required=False),
    },
    "protocol": {"step_mm": _Key("pos"), "dwell_s": _Key("pos")},
    "force": {
        "file": _Key("str"),
        "window_s": _Key("pos", required=False, default=1.0),
    },
    "laser": {
        "profile_file": _Key("str"),
        "wavelength_nm": _Key("pos", required=False),
        "center_mm": _Key("float", required=False, default=0.0),
    },
    "camera": {
        "file": _Key("str"),
        "frames_file": _Key("str", required=False),
        "fps": _Key("pos", required=False),
        "start_time_s": _Key("float", required=False),
        "channel": _Key(
            "choice", required=False, default="luminance", choices=CHANNELS
        ),
        "gamma": _Key("pos", required=False, default=1.0),
        "saturation_level": _Key("pos", required=False),
        "mm_per_px": _Key("pos"),
        "raster_line_px": _Key("line"),
        "axis_px": _Key("point"),
        "screen_distance_mm": _Key("pos"),
    },
    "highspeed": {
        "file": _Key("str"),
        "fps": _Key("pos"),
        "start_time_s": _Key("float"),
        "mm_per_px": _Key("pos"),
        "channel": _Key("choice", required=False, choices=CHANNELS),
    },
    "beads": {
        "file": _Key("str"),
        "mm_per_px": _Key("pos"),
        "scar_direction": _Key(
            "choice", required=False, default="vertical", choices=SCAR_DIRECTIONS
        ),
    },
}
_TOP = {"name": _Key("str"), "clock": _Key("clock")}
_ALWAYS_REQUIRED = ("sample", "protocol")
_CLASSES: dict[str, type] = {
    "sample": Sample,
    "protocol": Protocol,
    "force": Force,
    "laser": Laser,
    "camera": Camera,
    "highspeed": Highspeed,
    "beads": Beads,
}
_EXPECTED = {
    "str": "a string",
    "float": "a number",
    "pos": "a positive number",
    "index": "a number >= 1 (refractive index)",
    "choice": "one of {choices}",
    "point": "a [u, v] pair of numbers",
    "line": "two [u, v] end points, [[u1, v1], [u2, v2]], that differ",
    "clock": 'the string "s" (all times in seconds on one clock)',
}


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
            expected = _EXPECTED[spec.kind].format(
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
                f"(expected {_EXPECTED[spec.kind].format(choices=spec.choices)})"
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

    cam = sections.get("camera")
    if cam:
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
    hs = sections.get("highspeed")
    if hs and hs["channel"] is None:
        hs["channel"] = cam["channel"] if cam else "luminance"

    built = {
        name: (_CLASSES[name](**vals) if vals else None)
        for name, vals in sections.items()
    }
    if col.problems or top is None:
        return None, col.problems, built
    exp = Experiment(name=top["name"], clock=top["clock"], root=root.resolve(), **built)
    return exp, [], built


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
