"""Outputs that are never half-written: write into a temporary sibling, then rename.

An interrupted run leaves the previous good output, or none, never a mixture. A
folder written by :func:`atomic_dir` carries the project's output marker
(:mod:`sulcus_lab.io.output_path`), and an existing folder is replaced only if it
carries it (or is empty): nothing the project did not write is ever removed.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from sulcus_lab.io.output_path import check_replaceable, write_marker


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_dir(
    final: str | os.PathLike[str],
    *,
    command: str | None = None,
    kind: str | None = None,
) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``final``; on success it replaces ``final``
    whole (an existing ``final`` is removed only after the new one is complete).

    The new folder gets the output marker (with ``command``, default the recorded
    command line, and ``kind``). An existing ``final`` that is neither empty nor
    marked (of ``kind``, when given) is refused before anything is written
    (:func:`~sulcus_lab.io.output_path.check_replaceable`,
    :class:`~sulcus_lab.errors.PipelineInputError`).
    """
    final = Path(final)
    check_replaceable(final, kind=kind)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private (0700)
    try:
        yield tmp
        write_marker(tmp, command, kind)
        check_replaceable(final, kind=kind)  # still ours (nothing appeared meanwhile)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{os.getpid()}")
        if old.exists():
            shutil.rmtree(old)
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_file(final: str | os.PathLike[str], mode: str = "w") -> Iterator:
    """Open a temporary file beside ``final`` for writing; rename it onto ``final`` when
    the block ends without an exception."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.tmp-", dir=final.parent)
    os.close(fd)
    try:
        with open(tmp, mode) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private (0600)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_path(final: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``final`` for a writer that wants a file name
    (h5py, matplotlib); rename it onto ``final`` on success."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{final.stem}.tmp-", suffix=final.suffix, dir=final.parent
    )
    os.close(fd)
    try:
        yield Path(tmp)
        if os.path.exists(tmp):
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
