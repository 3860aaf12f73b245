"""Parallel jobs: order kept, one failure isolated."""

from __future__ import annotations

import pytest

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs import run_jobs


def _square_or_fail(x: int) -> int:
    if x == 3:
        raise ValueError("three is bad")
    return x * x


@pytest.mark.parametrize("jobs", [1, 2], ids=["serial", "two-processes"])
def test_results_in_order_and_a_failure_isolated(jobs):
    out = run_jobs(_square_or_fail, [1, 2, 3, 4], jobs=jobs, progress=False)
    assert [o.item for o in out] == [1, 2, 3, 4]
    assert [o.result for o in out if o.ok] == [1, 4, 16]
    assert [o.error for o in out if not o.ok] == ["ValueError: three is bad"]


def test_bad_job_count():
    with pytest.raises(PipelineInputError, match="--jobs 0"):
        run_jobs(_square_or_fail, [1], jobs=0)
