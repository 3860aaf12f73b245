"""What every benchmark record says about how it was made, and how it is written.

A benchmark script starts a :class:`Run` first thing in ``main``, then writes its
record with :meth:`Run.write_json` and its charts with :func:`save_figure`::

    run = Run.start(__file__, argv)          # argv: main's argument list, or None
    ...
    run.write_json(out / "name.json", {"benchmark": "name", ...})
    save_figure(fig, out / "name.png", dpi=120)

Every record then carries (fields added after the script's own ones):

* ``command`` — the command line that reproduces it from the repository root,
  ``python benchmarks/<script>.py ARGS`` (shell-quoted), and ``argv`` / ``cwd``, the
  exact ``sys.argv`` (or the list given to ``main``) and working folder of the run;
* ``git_commit`` — the source commit when the run started (``+dirty`` with uncommitted
  changes outside ``benchmarks/results/`` and ``docs/``), or null;
* ``created_utc``, ``wall_s_total`` (s, from :meth:`Run.start` to the write);
* ``machine`` — platform, CPU model, logical cores, memory (GB);
* ``versions`` — Python, sulcus-lab and the numerical packages;
* ``load_average_start`` / ``load_average_end`` — the 1, 5 and 15 minute load
  averages when the run started and when the record was written (the machine is
  shared: wall times are only comparable at similar load).

Files are written atomically (a temporary sibling renamed into place): an interrupted
run leaves the previous record, never half of one.

Run the scripts as ``python benchmarks/<script>.py``: Python puts this folder first
on ``sys.path``, so ``from _record import Run`` needs no path edit; the packages come
from the installed project (``pip install -e .``).
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.provenance import git_commit, machine, versions

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _cpu_model() -> str | None:
    """The ``model name`` of the first CPU in ``/proc/cpuinfo`` (None elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                return value.strip()
    except OSError:
        pass
    return None


def _memory_gb() -> float | None:
    """Physical memory in GB (10^9 bytes), from ``sysconf`` (None if unavailable)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (AttributeError, OSError, ValueError):
        return None


def machine_info() -> dict[str, Any]:
    """The machine: :func:`sulcus_lab.provenance.machine` plus CPU model, logical
    cores (``os.cpu_count``, an int) and memory (GB)."""
    return {
        **machine(),
        "cpu_model": _cpu_model(),
        "cores": os.cpu_count(),
        "memory_GB": _memory_gb(),
    }


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (``os.getloadavg``)."""
    return [float(x) for x in os.getloadavg()]


def machine_speed_ms(reps: int = 7, n: int = 120) -> float:
    """Median wall time (ms) of a fixed workload: SciPy's SuperLU factorization and
    solve of the 5-point Poisson matrix on an n x n grid (no project code). The
    machine is shared and its speed drifts (the same solver diagram took 58 s and
    182 s within one hour): a wall time recorded beside this figure, taken just
    before and after it, can be read against the machine's speed at the time."""
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    one = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sp.identity(n)
    A = sp.csc_matrix(sp.kron(one, eye) + sp.kron(eye, one))
    b = np.ones(A.shape[0])
    spla.splu(A).solve(b)  # warm-up: first calls page in the library and memory
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        spla.splu(A).solve(b)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def code_commit() -> str | None:
    """:func:`sulcus_lab.provenance.git_commit`, with ``+dirty`` only when tracked
    files other than the records and the docs (``benchmarks/results/``, ``docs/``)
    differ from it: a record's own outputs do not make the code that wrote it dirty."""
    commit = git_commit()
    if commit is None or not commit.endswith("+dirty"):
        return commit
    try:
        changed = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
             ":(exclude)benchmarks/results", ":(exclude)docs"],
            cwd=ROOT, capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return commit
    return commit if changed else commit.removesuffix("+dirty")


def command_for(script: str | os.PathLike[str], args: Sequence[str]) -> str:
    """``python benchmarks/<script>.py ARGS``: the script relative to the repository
    root when it lies inside it (else as given), the arguments shell-quoted."""
    path = Path(script).resolve()
    try:
        shown = path.relative_to(ROOT).as_posix()
    except ValueError:
        shown = str(script)
    return shlex.join(["python", shown, *args])


@dataclass
class Run:
    """One run of a benchmark script: its command line, start time and load."""

    command: str
    argv: list[str]
    cwd: str
    t0: float = field(default_factory=time.perf_counter)
    load_start: list[float] = field(default_factory=load_average)
    commit: str | None = field(default_factory=code_commit)  # the code that ran

    @classmethod
    def start(cls, script: str | os.PathLike[str], argv: Sequence[str] | None) -> Run:
        """The run of ``script`` with ``main(argv)``'s arguments (None: this
        process's command line, ``sys.argv[1:]``)."""
        args = list(sys.argv[1:] if argv is None else argv)
        exact = list(sys.argv) if argv is None else [str(script), *args]
        return cls(command_for(script, args), exact, os.getcwd())

    def provenance(self) -> dict[str, Any]:
        """The fields every record carries (see the module docstring)."""
        return {
            "command": self.command,
            "argv": self.argv,
            "cwd": self.cwd,
            "git_commit": self.commit,
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "wall_s_total": time.perf_counter() - self.t0,
            "machine": machine_info(),
            "versions": versions(),
            "load_average_start": self.load_start,
            "load_average_end": load_average(),
        }

    def write_json(
        self,
        path: str | os.PathLike[str],
        record: dict[str, Any],
        indent: int = 1,
        default: Callable[[Any], Any] = float,
    ) -> Path:
        """Write ``record`` plus :meth:`provenance` as JSON to ``path`` atomically
        (objects JSON cannot hold through ``default``); returns the path."""
        data = {**record, **self.provenance()}
        return write_json(path, data, indent=indent, default=default)


def write_json(
    path: str | os.PathLike[str],
    data: Any,
    indent: int = 1,
    default: Callable[[Any], Any] = float,
) -> Path:
    """Write ``data`` as JSON (and a final newline) to ``path`` atomically; objects
    JSON cannot hold go through ``default`` (numpy scalars: ``float``)."""
    path = Path(path)
    with atomic_file(path) as fh:
        json.dump(data, fh, indent=indent, default=default)
        fh.write("\n")
    return path


def save_figure(fig: Any, path: str | os.PathLike[str], **savefig: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (format from the suffix),
    then close it; returns the path (:func:`sulcus_lab.figures.save.write_figure`;
    ``bbox_inches="tight"`` crops to the drawing)."""
    from sulcus_lab.figures.save import write_figure

    tight = savefig.pop("bbox_inches", None) == "tight"
    if savefig.keys() - {"dpi"}:
        raise TypeError(f"save_figure: unexpected options {sorted(savefig)}")
    return write_figure(fig, path, dpi=savefig.get("dpi", 150), tight=tight)
