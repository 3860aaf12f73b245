"""``solve strip`` as a sweep: per-B files, the driver's index and catalog, a re-run
that skips complete diagrams, continues stopped ones and runs missing or failed ones.

Quick meshes and a 1 s wall-time cap (each diagram stops at its first points)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from sulcus_lab.cli.app import main
from sulcus_lab.io.branches import read_branches, write_branches
from sulcus_lab.io.job_record import read_record, write_record
from sulcus_lab.io.provenance import file_sha256

pytestmark = pytest.mark.slow

BS = ("1e-5", "1e-6")


def _argv(out: Path, *more: str) -> list[str]:
    argv = ["solve", "strip", "--quick", "--out", str(out), "--no-progress"]
    for b in BS:
        argv += ["--B", b]
    return argv + list(more)


def _catalog(out: Path) -> dict[str, dict]:
    return {e["dir"]: e for e in json.loads((out / "catalog.json").read_text())["jobs"]}


def _mark_complete(job: Path) -> None:
    """Make a stopped diagram look complete, as its job writes a complete one (a
    quick diagram takes longer than the 1 s cap; the re-run's decision is the
    test)."""
    (branch,) = read_branches(job / "branches.h5")
    branch.status, branch.message = "complete", "traversed the S-curve (test)"
    write_branches(job / "branches.h5", [branch])
    rec = read_record(job)
    extra = {k: v for k, v in rec.items() if k not in ("format", "key", "outputs")}
    extra["status"] = "complete"
    write_record(job, rec["key"], outputs=["branches.h5"], **extra)


def test_a_capped_sweep_stops_and_its_rerun_finishes_only_what_is_missing(tmp_path):
    out = tmp_path / "strip"
    argv = _argv(out, "--jobs", "2", "--max-wall-s", "1")
    assert main(argv) == 0
    cat = _catalog(out)
    assert set(cat) == {"B=1e-05", "B=1e-06"}
    for e in cat.values():
        assert (e["action"], e["status"]) == ("run", "stopped"), e
        assert "max_wall_s=1" in e["message"]
    for d in cat:
        assert (out / d / "branches.h5").is_file() and (out / d / "log.txt").is_file()
        assert "point 1:" in (out / d / "log.txt").read_text()
    first = {d: read_branches(out / d / "branches.h5")[0] for d in cat}

    _mark_complete(out / "B=1e-05")
    done_hash = file_sha256(out / "B=1e-05" / "branches.h5")
    assert main(argv) == 0
    cat = _catalog(out)
    assert cat["B=1e-05"]["action"] == "skipped"
    assert file_sha256(out / "B=1e-05" / "branches.h5") == done_hash
    assert cat["B=1e-06"]["action"] == "resumed", cat["B=1e-06"]
    resumed = read_branches(out / "B=1e-06" / "branches.h5")[0]
    before = first["B=1e-06"]
    assert len(resumed.points) > len(before.points)
    np.testing.assert_array_equal(
        [p.delta for p in resumed.points[: len(before.points)]],
        [p.delta for p in before.points],
    )
    assert (out / "B=1e-06" / "log.txt").read_text().count("== resume") == 1

    # the driver's index: every diagram, descending B, as figures/compare read it
    index = read_branches(out / "branches.h5")
    assert [b.B for b in index] == [1e-5, 1e-6]
    assert [len(b.points) for b in index] == [len(first["B=1e-05"].points)] + [
        len(resumed.points)
    ]
    summary = json.loads((out / "summary.json").read_text())["summary"]
    # the resumed diagram ran another second: stopped again, or (the solver being
    # fast enough) complete; the summary says which, as its branch does
    assert resumed.status in ("stopped", "complete")
    assert summary["B"] == [1e-5, 1e-6]
    assert summary["status"] == ["complete", resumed.status]

    # a missing diagram is run, the others untouched; --force runs all
    shutil.rmtree(out / "B=1e-06")
    assert main(argv) == 0
    cat = _catalog(out)
    assert (cat["B=1e-05"]["action"], cat["B=1e-06"]["action"]) == ("skipped", "run")
    assert main([*argv, "--force"]) == 0
    assert [e["action"] for e in _catalog(out).values()] == ["run", "run"]


def test_a_failed_diagram_loses_only_itself_and_is_retried(
    tmp_path, monkeypatch, capsys
):
    from sulcus_lab.jobs import strip_sweep

    real = strip_sweep._fresh

    def fail_for_1e6(job, progress):
        if job.B == 1e-6:
            raise RuntimeError("solver exploded")
        return real(job, progress)

    out = tmp_path / "strip"
    argv = _argv(out, "--max-steps", "1")
    monkeypatch.setattr(strip_sweep, "_fresh", fail_for_1e6)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "failed: B=1e-06 (parameters {'scene': 'strip', 'B': 1e-06" in err
    assert "RuntimeError: solver exploded" in err
    cat = _catalog(out)
    assert (cat["B=1e-05"]["action"], cat["B=1e-06"]["action"]) == ("run", "failed")
    assert [b.B for b in read_branches(out / "branches.h5")] == [1e-5]

    monkeypatch.setattr(strip_sweep, "_fresh", real)
    assert main(argv) == 0
    cat = _catalog(out)
    assert (cat["B=1e-05"]["action"], cat["B=1e-06"]["action"]) == ("resumed", "run")
    assert [b.B for b in read_branches(out / "branches.h5")] == [1e-5, 1e-6]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--B", "1e-7", "--B", "1e-7"], "--B 1e-07 is given twice"),
        (["--B", "1e-7", "--max-wall-s", "0"], "--max-wall-s: '0': expected seconds"),
        (["--B", "1e-7", "--max-steps", "0"], "'0': expected an integer >= 1"),
    ],
    ids=["twice", "wall", "steps"],
)
def test_bad_sweep_options(tmp_path, capsys, argv, match):
    assert main(["solve", "strip", "--out", str(tmp_path), *argv]) == 2
    assert match in capsys.readouterr().err


def test_sweep_options_are_for_the_strip_only(tmp_path, capsys):
    assert main(["solve", "biot", "--out", str(tmp_path), "--jobs", "2"]) == 2
    assert "--jobs is for the strip scene" in capsys.readouterr().err
