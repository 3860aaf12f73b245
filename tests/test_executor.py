"""The executor: every backend, a failure isolated, a dead local worker survived, the
Dask flags without dask, and the SLURM configuration file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from dying_jobs import always_kill_own_worker, kill_own_worker_once

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.jobs.executor import (
    ExecutorSpec,
    InProcessExecutor,
    RestartingProcessPool,
    run_jobs,
    slurm_options,
)


def _square_or_fail(x: int) -> int:
    if x == 3:
        raise ValueError("three is bad")
    return x * x


@pytest.mark.parametrize("jobs", [1, 2], ids=["in-process", "two-processes"])
def test_every_result_once_and_a_failure_isolated(jobs):
    out = list(run_jobs(_square_or_fail, [1, 2, 3, 4], ExecutorSpec(jobs=jobs)))
    assert sorted(o.index for o in out) == [0, 1, 2, 3]
    by_index = {o.index: o for o in out}
    assert [by_index[k].params for k in range(4)] == [1, 2, 3, 4]
    assert [by_index[k].result for k in (0, 1, 3)] == [1, 4, 16]
    assert [o.error for o in out if not o.ok] == ["ValueError: three is bad"]


def test_in_process_executor_is_a_concurrent_futures_executor():
    with InProcessExecutor() as ex:
        assert list(ex.map(_square_or_fail, [1, 2])) == [1, 4]
        fut = ex.submit(_square_or_fail, 3)
    assert isinstance(fut.exception(), ValueError)


def test_a_killed_local_worker_is_replaced_and_its_job_retried(tmp_path):
    jobs = [(str(tmp_path), x) for x in (1, 2, 3, 4)]
    out = list(run_jobs(kill_own_worker_once, jobs, ExecutorSpec(jobs=2)))
    assert (tmp_path / "killed-2").exists(), "the job never killed its worker"
    assert all(o.ok for o in out), [o.error for o in out]
    assert sorted(o.result for o in out) == [1, 4, 9, 16]


def test_a_job_that_always_kills_its_worker_is_reported_and_the_others_kept():
    with RestartingProcessPool(2, max_attempts=2) as pool:
        futs = {x: pool.submit(always_kill_own_worker, x) for x in (1, 2, 3)}
        assert "BrokenProcessPool" in type(futs[2].exception()).__name__
        assert [futs[x].result() for x in (1, 3)] == [1, 9]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"jobs": 0}, "--jobs 0: expected a positive"),
        ({"scheduler": "tcp://127.0.0.1:1", "cluster": "slurm"}, "give one"),
        ({"cluster": "pbs"}, "--cluster 'pbs': expected one of slurm"),
        ({"scheduler": "tcp://127.0.0.1:1", "jobs": 2}, "leave --jobs out"),
        ({"cluster_config": Path("c.toml")}, "only used with --cluster"),
    ],
    ids=["zero-jobs", "both", "unknown-cluster", "jobs-with-scheduler", "config-only"],
)
def test_bad_executor_options(kwargs, match):
    with pytest.raises(PipelineInputError, match=match):
        ExecutorSpec(**kwargs)


@pytest.mark.parametrize(
    "argv",
    [
        ["process", "x", "y", "--scheduler", "tcp://127.0.0.1:1"],
        ["solve", "strip", "--out", "o", "--cluster", "slurm"],
    ],
    ids=["process-scheduler", "solve-slurm"],
)
def test_dask_flags_without_dask_say_how_to_install_it(
    argv, monkeypatch, capsys, tmp_path
):
    from sulcus_lab.cli.app import main

    for name in ("distributed", "dask_jobqueue"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert 'pip install -e ".[cluster]"' in err[0]
    assert argv[-2] in err[0]


def test_importing_the_package_does_not_import_dask():
    import subprocess

    code = (
        "import sys, sulcus_lab.cli.app, sulcus_lab.jobs.executor\n"
        "import sulcus_lab.jobs.strip_sweep\n"
        "from sulcus_lab.cli.app import build_parser\n"
        "build_parser()\n"
        "print([m for m in ('dask', 'distributed') if m in sys.modules])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


def test_slurm_options_from_a_file_and_from_the_environment(tmp_path, monkeypatch):
    cfg = tmp_path / "cluster.toml"
    cfg.write_text(
        '[slurm]\nqueue = "short"\ncores = 4\nmemory = "16GB"\n'
        'walltime = "02:00:00"\n[scale]\njobs = 3\n'
    )
    expected = (
        {"queue": "short", "cores": 4, "memory": "16GB", "walltime": "02:00:00"},
        {"jobs": 3},
    )
    assert slurm_options(cfg) == expected
    monkeypatch.setenv("SULCUS_LAB_CLUSTER_CONFIG", str(cfg))
    assert slurm_options() == expected
    monkeypatch.delenv("SULCUS_LAB_CLUSTER_CONFIG")
    assert slurm_options() == ({}, {})


@pytest.mark.parametrize(
    "text, match",
    [
        ("[slurm\n", "cannot read it as TOML"),
        ("[pbs]\nqueue = 'x'\n", r"unknown table\(s\) \['pbs'\]"),
        ("[scale]\nworkers = 2\n", r"\[scale\] has \['workers'\]"),
    ],
    ids=["not-toml", "unknown-table", "unknown-scale-key"],
)
def test_bad_slurm_config_names_the_file_and_the_problem(tmp_path, text, match):
    cfg = tmp_path / "cluster.toml"
    cfg.write_text(text)
    with pytest.raises(PipelineInputError, match=match) as info:
        slurm_options(cfg)
    assert str(cfg) in str(info.value)


def test_slurm_without_sbatch_is_one_line_not_a_hang(tmp_path, monkeypatch, capsys):
    pytest.importorskip("dask_jobqueue")
    from sulcus_lab.cli.app import main

    monkeypatch.setenv("PATH", str(tmp_path))  # no sbatch here
    argv = ["process", str(tmp_path / "a"), str(tmp_path / "b"), "--cluster", "slurm"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cluster slurm: sbatch is not on PATH" in err[0]


def test_the_slurm_options_make_a_job_script(tmp_path):
    pytest.importorskip("dask_jobqueue")
    from dask_jobqueue.slurm import SLURMJob

    cfg = tmp_path / "cluster.toml"
    cfg.write_text(
        '[slurm]\nqueue = "short"\ncores = 2\nmemory = "4GB"\n'
        'walltime = "00:30:00"\naccount = "lab42"\n'
    )
    kwargs, _ = slurm_options(cfg)
    # the job script alone: no scheduler is started, nothing is submitted
    script = SLURMJob(scheduler="tcp://127.0.0.1:8786", **kwargs).job_script()
    assert "#SBATCH -p short" in script
    assert "#SBATCH -t 00:30:00" in script
    assert "#SBATCH -A lab42" in script
