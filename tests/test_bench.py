"""`bench --quick` must not overwrite the recorded full benchmark results."""

from __future__ import annotations

from pathlib import Path

from sulcus_lab.jobs import bench


def test_quick_outputs_go_aside_and_recorded_files_come_back(tmp_path):
    results = tmp_path / "results"
    quick = results / "quick"
    results.mkdir()
    quick.mkdir()
    (results / "a.json").write_text("recorded")
    (results / "b.png").write_bytes(b"recorded chart")
    snapshot = {p: p.read_bytes() for p in results.glob("*") if p.is_file()}
    # what a quick run does: rewrite one file, add another, leave one alone
    (results / "a.json").write_text("quick")
    (results / "c.json").write_text("new quick")
    bench.keep_recorded(Path(results), snapshot, quick)
    assert (results / "a.json").read_text() == "recorded"
    assert (results / "b.png").read_bytes() == b"recorded chart"
    assert not (results / "c.json").exists()
    assert (quick / "a.json").read_text() == "quick"
    assert (quick / "c.json").read_text() == "new quick"
    assert not (quick / "b.png").exists()
