"""Outputs are never half-written."""

from __future__ import annotations

import pytest

from sulcus_lab.io.atomic import atomic_dir, atomic_file


def test_atomic_dir_replaces_whole(tmp_path):
    out = tmp_path / "processed"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
        assert (out / "old.txt").exists()  # still the last good output
    assert (out / "new.txt").read_text() == "new"
    assert not (out / "old.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["processed"]


def test_atomic_dir_interrupted_keeps_last_good(tmp_path):
    out = tmp_path / "processed"
    out.mkdir()
    (out / "old.txt").write_text("old")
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
