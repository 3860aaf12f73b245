"""Outputs are never half-written."""

from __future__ import annotations

import pytest

from sulcus_lab.io.atomic import atomic_dir, atomic_file


def _previous_output(out):
    """A folder written by atomic_dir (so it carries the marker) holding old.txt."""
    with atomic_dir(out, command="test") as tmp:
        (tmp / "old.txt").write_text("old")


def test_atomic_dir_replaces_whole(tmp_path):
    out = tmp_path / "processed"
    _previous_output(out)
    with atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
        assert (out / "old.txt").exists()  # still the last good output
    assert (out / "new.txt").read_text() == "new"
    assert not (out / "old.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["processed"]


def test_atomic_dir_interrupted_keeps_last_good(tmp_path):
    out = tmp_path / "processed"
    _previous_output(out)
    with pytest.raises(RuntimeError), atomic_dir(out) as tmp:
        (tmp / "partial.txt").write_text("x")
        raise RuntimeError("crash")
    assert (out / "old.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["processed"]


def test_atomic_file_interrupted_leaves_nothing(tmp_path):
    target = tmp_path / "a.json"
    with pytest.raises(RuntimeError), atomic_file(target) as fh:
        fh.write("{")
        raise RuntimeError("crash")
    assert list(tmp_path.iterdir()) == []


def test_outputs_get_ordinary_permissions(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        with atomic_dir(tmp_path / "d") as tmp:
            (tmp / "x").write_text("1")
        with atomic_file(tmp_path / "f.txt") as fh:
            fh.write("1")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "f.txt").stat().st_mode) == 0o644


def test_atomic_dir_marks_its_output(tmp_path):
    import json

    from sulcus_lab.io.output_path import MARKER, is_project_output

    with atomic_dir(tmp_path / "d", command="sulcus-lab x") as tmp:
        (tmp / "x").write_text("1")
    record = json.loads((tmp_path / "d" / MARKER).read_text())
    assert record["tool"] == "sulcus-lab" and record["command"] == "sulcus-lab x"
    assert is_project_output(tmp_path / "d")


@pytest.mark.parametrize("kind", ["folder", "file", "symlink", "bad-marker"])
def test_atomic_dir_refuses_what_it_did_not_write(tmp_path, kind):
    from sulcus_lab.errors import PipelineInputError
    from sulcus_lab.io.output_path import MARKER

    out = tmp_path / "data"
    if kind == "file":
        out.write_bytes(b"raw")
    elif kind == "symlink":
        (tmp_path / "target").mkdir()
        out.symlink_to(tmp_path / "target")
    else:
        out.mkdir()
        (out / "raw.csv").write_bytes(b"raw")
        if kind == "bad-marker":
            (out / MARKER).write_text('{"tool": "other"}')
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(PipelineInputError, match=str(out)), atomic_dir(out) as tmp:
        (tmp / "new").write_text("never written")
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary left
    if kind in ("folder", "bad-marker"):
        assert (out / "raw.csv").read_bytes() == b"raw"
    elif kind == "file":
        assert out.read_bytes() == b"raw"


def test_atomic_dir_replaces_an_empty_folder(tmp_path):
    (tmp_path / "d").mkdir()
    with atomic_dir(tmp_path / "d") as tmp:
        (tmp / "x").write_text("1")
    assert (tmp_path / "d" / "x").read_text() == "1"
