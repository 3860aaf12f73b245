"""Provenance attached to every result: versions, parameters, input hashes, the
command line and the source commit (when the package runs from a git checkout)."""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from sulcus_lab.version import __version__

_PACKAGES = (
    "numpy",
    "scipy",
    "scikit-fem",
    "opencv-python-headless",
    "pandas",
    "h5py",
    "pypardiso",
    "mkl",
)
_COMMAND_LINE: list[str] = []


def set_command_line(argv: Sequence[str]) -> None:
    """Record the ``sulcus-lab`` arguments of this process (the CLI calls this)."""
    _COMMAND_LINE[:] = ["sulcus-lab", *argv]


def command_line() -> str:
    """The command line that produced a result: the recorded ``sulcus-lab ...``
    arguments, else this process's ``sys.argv`` (shell-quoted)."""
    return shlex.join(_COMMAND_LINE or sys.argv)


def _git(*args: str) -> str:
    """Output of ``git ARGS`` in the package's folder (raises if git fails)."""
    return subprocess.run(
        ["git", *args],
        cwd=Path(__file__).resolve().parents[1],
        capture_output=True,
        text=True,
        timeout=5,
        check=True,
    ).stdout.strip()


@functools.cache
def git_commit() -> str | None:
    """The commit of the source checkout the package runs from (``+dirty`` when it
    has uncommitted changes), or None (no git, an installed package): never fails."""
    package = Path(__file__).resolve().parents[1]
    try:
        top = Path(_git("rev-parse", "--show-toplevel")).resolve()
        if top / package.name != package:  # an installed copy inside another repo
            return None
        head = _git("rev-parse", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}+dirty" if dirty else head or None


def file_sha256(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of a file's bytes; of a folder (a PNG sequence), the digest
    of its files' relative names and bytes in sorted order."""
    h = hashlib.sha256()
    root = Path(path)
    files = (
        sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else [root]
    )
    for f in files:
        if root.is_dir():
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
        with open(f, "rb") as fh:
            while block := fh.read(chunk):
                h.update(block)
    return h.hexdigest()


def versions() -> dict[str, str]:
    """Versions of Python, sulcus-lab and the numerical dependencies."""
    out = {"python": sys.version.split()[0], "sulcus-lab": __version__}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> dict[str, str]:
    """The machine a result or a benchmark was produced on."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": str(os.cpu_count()),
    }


def provenance(
    parameters: Mapping[str, Any] | None = None,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> dict[str, Any]:
    """A JSON-serialisable record: when, on what, by which command and commit, with
    which versions, parameters and inputs (by SHA-256)."""
    return {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command_line": command_line(),
        "git_commit": git_commit(),
        "versions": versions(),
        "machine": machine(),
        "parameters": dict(parameters or {}),
        "inputs": {str(Path(p)): file_sha256(p) for p in inputs},
    }
