"""Job records: what a re-run skips, resumes or runs again, and why."""

from __future__ import annotations

import hashlib
import json

import pytest

from sulcus_lab.io.job_record import RECORD, plan_job, read_record, write_record

KEY = {"scene": "strip", "B": 1e-7, "quick": True, "element": None}


def _job(tmp_path, status: str):
    job = tmp_path / "B=1e-07"
    job.mkdir()
    (job / "branches.h5").write_bytes(b"diagram")
    write_record(job, KEY, status, ["branches.h5"], message="max_wall_s=1 reached")
    return job


@pytest.mark.parametrize(
    "status, action",
    [("complete", "skip"), ("stopped", "resume"), ("failed", "run")],
    ids=["complete", "stopped", "failed"],
)
def test_the_recorded_status_decides(tmp_path, status, action):
    assert plan_job(_job(tmp_path, status), dict(KEY)).action == action


def test_force_runs_a_complete_job(tmp_path):
    plan = plan_job(_job(tmp_path, "complete"), KEY, force=True)
    assert (plan.action, plan.reason) == ("run", "--force")


def test_other_parameters_run_again(tmp_path):
    plan = plan_job(_job(tmp_path, "complete"), {**KEY, "quick": False})
    assert (plan.action, plan.reason) == ("run", "recorded with other parameters")


@pytest.mark.parametrize("damage", ["changed", "missing"])
def test_a_changed_or_missing_output_runs_again(tmp_path, damage):
    job = _job(tmp_path, "complete")
    if damage == "changed":
        (job / "branches.h5").write_bytes(b"diagrax")
    else:
        (job / "branches.h5").unlink()
    plan = plan_job(job, KEY)
    assert plan.action == "run" and "hash" in plan.reason


@pytest.mark.parametrize("text", ["{", '{"format": "other"}', "[]"])
def test_no_record_or_not_a_record_runs(tmp_path, text):
    job = _job(tmp_path, "complete")
    (job / RECORD).write_text(text)
    assert read_record(job) is None
    assert plan_job(job, KEY).action == "run"


def test_the_record_holds_the_hash_and_the_extras(tmp_path):
    job = _job(tmp_path, "stopped")
    rec = json.loads((job / RECORD).read_text())
    assert rec["outputs"] == {"branches.h5": hashlib.sha256(b"diagram").hexdigest()}
    assert rec["message"] == "max_wall_s=1 reached" and rec["key"] == KEY
