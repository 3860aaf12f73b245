"""Where an output may go: never onto an input, never over a folder that is not ours.

Every output folder the project replaces whole carries a marker file,
:data:`MARKER` (``.sulcus-lab-output``, a small JSON record: tool, version and the
command line that wrote it). Two rules keep a lab's raw data safe:

1. :func:`check_not_input`: an output path that *is* an input (the experiment
   folder, ``experiment.toml``, a record), *contains* one (a parent of the
   experiment folder) or lies *inside* an input file or record folder is refused.
   A new folder inside the experiment folder (its ``processed/``, the default) is
   allowed: it holds no input.
2. :func:`check_replaceable`: an existing path is replaced only when it is an empty
   folder or a folder that carries the marker (a previous output of the project,
   and of the same kind when one is asked for: ``process`` replaces only what
   ``process`` wrote, never e.g. a synthetic experiment folder of ``synth``); a
   file, or a folder of anything else, is refused.

Both raise :class:`~sulcus_lab.errors.PipelineInputError` (exit status 2) naming the
path, before anything is read or written. Paths are compared after resolving
symbolic links and ``..``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.provenance import command_line
from sulcus_lab.version import __version__

#: The marker file of every folder the project writes (and may later replace).
MARKER = ".sulcus-lab-output"
TOOL = "sulcus-lab"


def _real(path: str | os.PathLike[str]) -> Path:
    return Path(os.path.realpath(os.path.abspath(path)))


def check_not_input(
    out: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str]],
    *,
    container: str | os.PathLike[str] | None = None,
    option: str = "--out",
) -> None:
    """Refuse an output path that is, contains or lies inside an input.

    Parameters
    ----------
    out : path
        The output folder asked for.
    inputs : paths
        Every input file and record folder of the run.
    container : path, optional
        The experiment folder: ``out`` may not be it or contain it, but may lie
        inside it (``DIR/processed``), unlike inside the other inputs.
    option : str
        The option named in the message.
    """
    real_out = _real(out)
    checks = [(p, True) for p in inputs]
    if container is not None:
        checks.insert(0, (container, False))  # a new folder inside it is fine
        real_box = _real(container)
        checks = [c for c in checks if c[0] is container or _real(c[0]) != real_box]
    for p, inside_refused in checks:
        real_in = _real(p)
        if real_out == real_in:
            why = "is an input of this run"
        elif inside_refused and real_in in real_out.parents:
            why = f"lies inside the input {p}"
        elif real_out in real_in.parents:
            why = f"contains the input {p}"
        else:
            continue
        raise PipelineInputError(
            f"{option} {out}: {why}; the raw data is never written: choose an output "
            "folder outside the inputs (a new folder, or DIR/processed, the default)"
        )


def is_project_output(folder: str | os.PathLike[str], kind: str | None = None) -> bool:
    """Whether ``folder`` carries the marker of a previous output of the project
    (of ``kind``, e.g. ``"process"``, when given)."""
    marker = Path(folder) / MARKER
    try:
        record = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (
        isinstance(record, dict)
        and record.get("tool") == TOOL
        and (kind is None or record.get("kind") == kind)
    )


def check_replaceable(
    final: str | os.PathLike[str],
    option: str = "--out",
    kind: str | None = None,
    shown: str | os.PathLike[str] | None = None,
) -> None:
    """Refuse to replace ``final`` unless it is absent, an empty folder or a
    previous output of the project (of ``kind`` when given,
    :func:`is_project_output`); the message names ``shown`` (default ``final``)."""
    final = Path(final)
    if not os.path.lexists(final):
        return
    if final.is_symlink() or not final.is_dir():
        what = "a symbolic link" if final.is_symlink() else "a file"
        why = f"is {what}, not an output folder of {TOOL}"
    elif not any(final.iterdir()) or is_project_output(final, kind):
        return
    elif is_project_output(final):
        why = (
            f"is an output of {TOOL} but not of {kind} (see its {MARKER}); it would "
            "be replaced whole"
        )
    else:
        why = (
            f"is a folder that {TOOL} did not write (no {MARKER} marker in it); it "
            "would be replaced whole"
        )
    name = str(final) if shown is None or Path(shown) == final else f"{shown} ({final})"
    raise PipelineInputError(
        f"{option} {name}: {why}; choose a new folder, or remove it yourself if "
        "nothing in it is needed"
    )


def marker_record(
    command: str | None = None, kind: str | None = None
) -> dict[str, str]:
    """The marker's content: tool, version, the command line and (when given) the
    kind of output."""
    record = {
        "tool": TOOL,
        "version": __version__,
        "command": command if command is not None else command_line(),
    }
    if kind is not None:
        record["kind"] = kind
    return record


def write_marker(
    folder: str | os.PathLike[str],
    command: str | None = None,
    kind: str | None = None,
) -> Path:
    """Write the marker into ``folder`` (which the caller is building)."""
    path = Path(folder) / MARKER
    record = marker_record(command, kind)
    path.write_text(json.dumps(record) + "\n", encoding="utf-8")
    return path
