"""The Dask backend against a real ``LocalCluster`` (two worker processes, loopback
only): a strip sweep and a 3-folder ``process`` batch give exactly the local pool's
numbers, and a worker killed by its job costs only a retry.

Skipped when the ``cluster`` extra (dask, distributed) is not installed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import dying_jobs  # noqa: E402
from dying_jobs import always_kill_own_worker, kill_own_worker_once  # noqa: E402

from sulcus_lab.cli.app import main  # noqa: E402
from sulcus_lab.io.branches import SCALARS, read_branches  # noqa: E402
from sulcus_lab.jobs.executor import ExecutorSpec, run_jobs  # noqa: E402

pytestmark = pytest.mark.slow

SAMPLE = Path(__file__).resolve().parents[1] / "sulcus_lab" / "data" / "sample-a"


@pytest.fixture(scope="module")
def scheduler():
    """A two-worker cluster on 127.0.0.1 whose tasks may fail once (so a job that
    kills its worker twice is reported, not retried forever); closed at the end."""
    import cloudpickle
    import dask

    # the workers cannot import the tests' modules: send their functions by value
    cloudpickle.register_pickle_by_value(dying_jobs)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()
        cloudpickle.unregister_pickle_by_value(dying_jobs)


def _no_wall_times(tree):
    """``tree`` without the keys that hold wall times (they differ run to run)."""
    if isinstance(tree, dict):
        return {k: _no_wall_times(v) for k, v in tree.items() if "wall_time" not in k}
    if isinstance(tree, list):
        return [_no_wall_times(v) for v in tree]
    return tree


def _summary(path: Path) -> dict:
    doc = json.loads(path.read_text())
    doc.pop("provenance", None)
    return _no_wall_times(doc.get("summary", doc))


def test_a_strip_sweep_on_dask_equals_the_local_pool(tmp_path, scheduler):
    base = ["solve", "strip", "--quick", "--B", "1e-5", "--B", "1e-6"]
    base += ["--max-steps", "1", "--no-progress"]
    local, dask_out = tmp_path / "local", tmp_path / "dask"
    assert main([*base, "--out", str(local), "--jobs", "2"]) == 0
    assert main([*base, "--out", str(dask_out), "--scheduler", scheduler]) == 0
    assert _summary(local / "summary.json") == _summary(dask_out / "summary.json")
    for name in ("branches.h5", "B=1e-05/branches.h5", "B=1e-06/branches.h5"):
        a, b = read_branches(local / name), read_branches(dask_out / name)
        assert [x.B for x in a] == [x.B for x in b]
        for x, y in zip(a, b, strict=True):
            assert (x.status, len(x.points)) == (y.status, len(y.points))
            for field in SCALARS:
                np.testing.assert_array_equal(
                    [getattr(p, field) for p in x.points],
                    [getattr(p, field) for p in y.points],
                    err_msg=f"{name} B={x.B} {field}",
                )
    cat = json.loads((dask_out / "catalog.json").read_text())["jobs"]
    assert [e["action"] for e in cat] == ["run", "run"]


def test_a_process_batch_on_dask_equals_the_local_pool(tmp_path, scheduler):
    runs = {}
    for backend, opts in (("local", ["--jobs", "2"]), ("dask", ["--scheduler"])):
        dirs = []
        for k in range(3):
            d = tmp_path / backend / f"exp-{k}"
            shutil.copytree(SAMPLE, d)
            dirs.append(str(d))
        if backend == "dask":
            opts = [*opts, scheduler]
        assert main(["process", *dirs, *opts, "--no-progress"]) == 0
        runs[backend] = [_summary(Path(d) / "processed" / "summary.json") for d in dirs]
        for d in dirs:
            assert " INFO force: " in (Path(d) / "processed" / "log.txt").read_text()
            assert not (Path(d) / "processed.log").exists()  # raw folder untouched
    assert runs["local"] == runs["dask"]
    assert runs["dask"][0]["cycles"], "no cycles found: the comparison is empty"


def test_a_killed_worker_s_job_is_retried_and_the_others_kept(tmp_path, scheduler):
    jobs = [(str(tmp_path), x) for x in (1, 2, 3)]
    spec = ExecutorSpec(scheduler=scheduler)
    out = list(run_jobs(kill_own_worker_once, jobs, spec, progress=False))
    assert (tmp_path / "killed-2").exists(), "the job never killed its worker"
    assert all(o.ok for o in out), [o.error for o in out]
    assert sorted(o.result for o in out) == [1, 4, 9]


def test_a_job_that_keeps_killing_workers_is_reported(scheduler):
    spec = ExecutorSpec(scheduler=scheduler)
    out = {o.params: o for o in run_jobs(always_kill_own_worker, [1, 2, 3], spec)}
    assert [out[x].result for x in (1, 3)] == [1, 9]
    assert not out[2].ok and out[2].error.startswith("KilledWorker"), out[2].error


def test_an_unreachable_scheduler_is_one_line(capsys, tmp_path):
    import dask

    argv = ["process", str(tmp_path / "a"), str(tmp_path / "b")]
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        assert main([*argv, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler tcp://127.0.0.1:9: cannot connect" in err[0]
