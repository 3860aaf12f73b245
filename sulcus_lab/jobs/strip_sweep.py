"""A family of strip diagrams (one job per skin stiffness B), resumable.

Layout of the output folder ``OUT`` (``sulcus-lab solve strip --B ... --out OUT``)::

    OUT/B=1e-07/branches.h5   the diagram of one B (written by its job, atomically)
    OUT/B=1e-07/job.json      its record: parameters, status, hash of branches.h5
                              (:mod:`sulcus_lab.io.job_record`)
    OUT/B=1e-07/log.txt       its progress, one line per continuation point
    OUT/branches.h5           the index: every diagram, descending B (driver only)
    OUT/summary.json          the family's summary (driver only)
    OUT/catalog.json          per B: what this run did (run, resumed, skipped,
                              failed), why, and how the diagram ended (driver only)

Jobs run through :func:`sulcus_lab.jobs.executor.run_jobs`; each writes only its own
folder, so no two processes ever open one HDF5 file. A re-run of the same command
skips complete diagrams, continues stopped ones (``max_wall_s`` / ``max_steps``) from
their last stored point with :func:`solver.scenes.strip.resume_strip`, and runs the
rest again. The caps are not part of a job's parameters: re-running with a larger
cap continues the same diagrams.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from solver.scenes import strip
from solver.scenes.strip import StripResult, resume_strip
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.branches import read_branches, write_branches
from sulcus_lab.io.job_record import plan_job, read_record, write_record
from sulcus_lab.io.provenance import provenance
from sulcus_lab.jobs.executor import ExecutorSpec, run_jobs

BRANCHES = "branches.h5"
LOG = "log.txt"
CATALOG = "catalog.json"
CATALOG_FORMAT = "sulcus-lab catalog 1"


def job_dirname(B: float) -> str:
    """``B=1e-07``: the folder of one diagram (``repr`` keeps every B distinct)."""
    return f"B={float(B)!r}"


@dataclass(frozen=True)
class StripJob:
    """One diagram to compute (``action`` "run") or to continue ("resume") into
    ``job_dir``; ``options`` are the solver options that define the diagram,
    ``controls`` the caps of this run (``max_wall_s``, ``max_steps``)."""

    B: float
    job_dir: str
    action: str
    options: dict[str, Any] = field(default_factory=dict)
    controls: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> dict[str, Any]:
        """The parameters a stored diagram must have been computed with."""
        return {"scene": "strip", "B": self.B, **self.options}


def _log_progress(log: TextIO) -> Callable[[int, int | None, str], None]:
    """A solver ``progress`` callback writing one time-stamped line per point."""

    def progress(done: int, total: int | None, message: str = "") -> None:
        stamp = datetime.now(UTC).strftime("%H:%M:%S")
        log.write(f"{stamp} point {done}: {message}\n")
        log.flush()

    return progress


def _fresh(job: StripJob, progress) -> tuple[Any, dict[str, Any]]:
    """A new diagram (the solver's own ``solve`` for one B); with its parameters."""
    opts = {k: v for k, v in job.options.items() if v is not None}
    res = strip.solve(B=job.B, progress=progress, **opts, **job.controls)
    return res.branches[0], res.parameters


def _resume(job: StripJob, progress) -> tuple[Any, dict[str, Any]]:
    """The stored diagram continued from its last point, joined to it."""
    prior = read_branches(Path(job.job_dir) / BRANCHES)[0]
    if prior.restart is None:
        progress(0, None, "no restart data stored: computing the diagram again")
        return _fresh(job, progress)
    opts = {"ds_max": job.options["ds_max"]} if job.options.get("ds_max") else {}
    branch = resume_strip(
        prior,
        -1,
        prior=prior,
        progress=progress,
        **opts,
        **job.controls,
    )
    record = read_record(job.job_dir) or {}
    return branch, record.get("solver_parameters", {})


def solve_strip_job(job: StripJob) -> dict[str, Any]:
    """Compute or continue one diagram; write ``branches.h5``, then ``job.json``, in
    ``job.job_dir``; return the record (small: no arrays). Runs on a worker."""
    out = Path(job.job_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(out / LOG, "a") as log:
        log.write(
            f"== {job.action} B={job.B!r} on {platform.node()} (pid {os.getpid()}) "
            f"controls {job.controls}\n"
        )
        step = _resume if job.action == "resume" else _fresh
        branch, solver_params = step(job, _log_progress(log))
        log.write(f"== ended {branch.status}: {branch.message}\n")
    prov = provenance(
        parameters={"job": job.key, "action": job.action, "controls": job.controls}
    )
    write_branches(out / BRANCHES, [branch], provenance=prov)
    return write_record(
        out,
        job.key,
        branch.status,
        [BRANCHES],
        message=branch.message,
        action=job.action,
        n_points=len(branch.points),
        job_wall_time_s=time.perf_counter() - t0,
        solver_parameters=solver_params,
    )


# ------------------------------------------------------------------- driver


@dataclass
class SweepReport:
    """What a sweep did: one catalog entry per B (descending), and the failures."""

    entries: list[dict[str, Any]]
    wall_time_s: float

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [e for e in self.entries if e["action"] == "failed"]


def plan_sweep(
    Bs: Sequence[float],
    out: Path,
    options: dict[str, Any],
    controls: dict[str, Any],
    force: bool = False,
) -> list[tuple[StripJob, str]]:
    """One job per B (descending) with what to do and why (:func:`plan_job`)."""
    planned = []
    for B in sorted((float(b) for b in Bs), reverse=True):
        job_dir = out / job_dirname(B)
        probe = StripJob(B, str(job_dir), "run", options, controls)
        plan = plan_job(job_dir, probe.key, force=force)
        job = StripJob(B, str(job_dir), plan.action, options, controls)
        planned.append((job, plan.reason))
    return planned


def _entry(
    job: StripJob, reason: str, record: dict | None, error: str | None
) -> dict[str, Any]:
    """The catalog entry of one B."""
    action = {"run": "run", "resume": "resumed", "skip": "skipped"}[job.action]
    entry: dict[str, Any] = {
        "B": job.B,
        "dir": Path(job.job_dir).name,
        "action": "failed" if error else action,
        "reason": reason,
        "parameters": job.key,
    }
    if error:
        entry["error"] = error
    if record:
        for k in ("status", "message", "n_points", "job_wall_time_s"):
            if k in record:
                entry[k] = record[k]
    return entry


def run_sweep(
    planned: list[tuple[StripJob, str]],
    spec: ExecutorSpec,
    progress: bool = True,
) -> SweepReport:
    """Run the jobs that are not skipped; a failed job is an entry, not an error."""
    t0 = time.perf_counter()
    # smallest B first: its finer mesh makes it the longest job, and starting the
    # longest first keeps every worker busy to the end
    todo = sorted(
        (job for job, _ in planned if job.action != "skip"), key=lambda j: j.B
    )
    results: dict[str, tuple[dict | None, str | None]] = {}
    for o in run_jobs(solve_strip_job, todo, spec, desc="diagrams", progress=progress):
        results[o.params.job_dir] = (o.result, o.error)
    entries = []
    for job, reason in planned:
        if job.action == "skip":
            entries.append(_entry(job, reason, read_record(job.job_dir), None))
        else:
            record, error = results[job.job_dir]
            entries.append(_entry(job, reason, record, error))
    return SweepReport(entries, time.perf_counter() - t0)


def write_index(
    out: Path, report: SweepReport, run_params: dict[str, Any]
) -> dict[str, Any] | None:
    """The driver's outputs: ``catalog.json`` always; ``branches.h5`` and
    ``summary.json`` from every diagram that has one (None if none has)."""
    with atomic_file(out / CATALOG) as fh:
        json.dump(
            {
                "format": CATALOG_FORMAT,
                "command": sys.argv,
                "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                "wall_time_s": report.wall_time_s,
                "jobs": report.entries,
            },
            fh,
            indent=1,
            default=float,
        )
    have = [e for e in report.entries if e["action"] != "failed"]
    if not have:
        return None
    branches = [read_branches(out / e["dir"] / BRANCHES)[0] for e in have]
    records = [read_record(out / e["dir"]) or {} for e in have]
    params = dict(records[0].get("solver_parameters", {}))
    params["B"] = [b.B for b in branches]
    summary = StripResult(branches, params, report.wall_time_s).summary()
    summary["scene"] = "strip"
    prov = provenance(parameters={"scene": "strip", "runs": [run_params]})
    prov["jobs"] = {e["dir"]: e["action"] for e in report.entries}
    write_branches(out / BRANCHES, branches, provenance=prov)
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1, default=float)
    return summary


def failure_lines(report: SweepReport) -> list[str]:
    """One line per failed job, with its parameters."""
    return [
        f"failed: {e['dir']} (parameters {e['parameters']}): {e['error']}"
        for e in report.failed
    ]
