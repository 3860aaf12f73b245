"""One record per job, beside its outputs: the parameters it was asked for, how it
ended, and the SHA-256 of each file it wrote.

A re-run of a sweep reads the records to decide, per job (:func:`plan_job`):

- ``skip``: the record's parameters equal this run's, its status is ``complete`` and
  every output file still has its recorded hash;
- ``resume``: the same, but the status is ``stopped`` (a wall-time or step cap), so
  the job continues from its stored last point;
- ``run``: anything else (no record, other parameters, a missing or changed output,
  a failed job, ``--force``).

The record (``job.json``) is written atomically after the outputs, so a job stopped
while writing leaves either its previous record or none.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.provenance import file_sha256

FORMAT = "sulcus-lab job 1"
RECORD = "job.json"

Action = Literal["skip", "resume", "run"]


def normalized(key: Mapping[str, Any]) -> dict[str, Any]:
    """``key`` as it reads back from JSON (tuples become lists), for comparison."""
    return json.loads(json.dumps(dict(key), sort_keys=True))


def write_record(
    job_dir: str | os.PathLike[str],
    key: Mapping[str, Any],
    status: str,
    outputs: Sequence[str],
    **extra: Any,
) -> dict[str, Any]:
    """Write ``job_dir/job.json`` (atomically) with ``key``, ``status``, the hashes of
    the ``outputs`` (names relative to ``job_dir``) and ``extra``; return it."""
    job_dir = Path(job_dir)
    record = {
        "format": FORMAT,
        "key": normalized(key),
        "status": status,
        "outputs": {name: file_sha256(job_dir / name) for name in outputs},
        **extra,
    }
    with atomic_file(job_dir / RECORD) as fh:
        json.dump(record, fh, indent=1, default=float)
    return record


def read_record(job_dir: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The record in ``job_dir``, or None if there is none or it is not one."""
    try:
        record = json.loads((Path(job_dir) / RECORD).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        return None
    return record


def outputs_intact(job_dir: str | os.PathLike[str], record: Mapping[str, Any]) -> bool:
    """Every output named in ``record`` exists in ``job_dir`` with its hash."""
    outputs = record.get("outputs") or {}
    for name, digest in outputs.items():
        path = Path(job_dir) / name
        if not path.is_file() or file_sha256(path) != digest:
            return False
    return bool(outputs)


@dataclass(frozen=True)
class Plan:
    """What a re-run does with one job, and why."""

    action: Action
    reason: str


def plan_job(
    job_dir: str | os.PathLike[str], key: Mapping[str, Any], *, force: bool = False
) -> Plan:
    """Skip, resume or run the job with parameters ``key`` whose outputs live in
    ``job_dir`` (see the module docstring)."""
    if force:
        return Plan("run", "--force")
    record = read_record(job_dir)
    if record is None:
        return Plan("run", "no record of an earlier run")
    if record["key"] != normalized(key):
        return Plan("run", "recorded with other parameters")
    if not outputs_intact(job_dir, record):
        return Plan("run", "an output is missing or does not match its hash")
    if record["status"] == "complete":
        return Plan("skip", "complete, outputs match their hashes")
    if record["status"] == "stopped":
        return Plan("resume", f"stopped: {record.get('message', '')}")
    return Plan("run", f"earlier run ended {record['status']!r}")
