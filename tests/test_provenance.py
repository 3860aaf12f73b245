"""Input hashes: files and folders (a PNG sequence is a folder)."""

from __future__ import annotations

import hashlib

from sulcus_lab.io.provenance import file_sha256, provenance


def test_file_hash_is_sha256_of_its_bytes(tmp_path):
    f = tmp_path / "a.bin"
    f.write_bytes(b"sulcus")
    assert file_sha256(f) == hashlib.sha256(b"sulcus").hexdigest()


def test_folder_hash_sees_names_and_bytes(tmp_path):
    d = tmp_path / "caustic"
    d.mkdir()
    (d / "000.png").write_bytes(b"a")
    (d / "001.png").write_bytes(b"b")
    first = file_sha256(d)
    (d / "001.png").write_bytes(b"c")
    assert file_sha256(d) != first
    (d / "001.png").write_bytes(b"b")
    assert file_sha256(d) == first
    (d / "001.png").rename(d / "002.png")
    assert file_sha256(d) != first
    assert provenance(inputs=[d])["inputs"][str(d)] == file_sha256(d)


def test_command_line_and_commit_are_recorded(monkeypatch):
    from sulcus_lab.io import provenance as prov

    monkeypatch.setattr(prov, "_COMMAND_LINE", [])
    prov.set_command_line(["process", "a dir", "-v"])
    record = provenance()
    assert record["command_line"] == "sulcus-lab process 'a dir' -v"
    commit = record["git_commit"]
    assert commit is None or len(commit.removesuffix("+dirty")) == 40


def test_no_git_gives_no_commit_and_no_error(monkeypatch):
    from sulcus_lab.io import provenance as prov

    monkeypatch.setenv("PATH", "")  # git cannot be found
    prov.git_commit.cache_clear()
    try:
        assert prov.git_commit() is None
        assert provenance()["git_commit"] is None
    finally:
        prov.git_commit.cache_clear()
