"""Input hashes: files and folders (a PNG sequence is a folder)."""

from __future__ import annotations

import hashlib

from sulcus_lab.provenance import file_sha256, provenance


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
