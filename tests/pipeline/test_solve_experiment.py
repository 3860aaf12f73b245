"""``solve strip --experiment DIR``: the lab's slab is the scene."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sulcus_lab.branch_io import read_branches
from sulcus_lab.cli import main
from sulcus_lab.demo import data_path


def _slab(tmp_path: Path, length: float, thickness: float, extra: str = "") -> Path:
    """A copy of the bundled sample's experiment.toml with another slab."""
    d = tmp_path / f"slab-{length:g}x{thickness:g}"
    d.mkdir()
    text = (data_path("sample-a") / "experiment.toml").read_text()
    text = text.replace("length_mm = 36.0", f"length_mm = {length}")
    text = text.replace("thickness_mm = 4.0", f"thickness_mm = {thickness}{extra}")
    (d / "experiment.toml").write_text(text)
    for name in ("force.csv.gz", "laser_profile.csv"):
        shutil.copy(data_path("sample-a") / name, d / name)
    for section in ("camera", "highspeed", "beads"):  # not needed to solve
        text = (d / "experiment.toml").read_text()
        start = text.index(f"[{section}]")
        end = text.find("\n[", start + 1)
        text = text[:start] + (text[end + 1 :] if end >= 0 else "")
        (d / "experiment.toml").write_text(text)
    return d


def test_the_slab_aspect_ratio_and_B_come_from_the_experiment(tmp_path):
    exp = _slab(tmp_path, 40.0, 5.0, "\nskin_B = 1e-6")
    out = tmp_path / "out"
    rc = main(["solve", "strip", "--experiment", str(exp), "--quick",
               "--max-steps", "2", "--out", str(out), "--no-progress"])  # fmt: skip
    assert rc == 0
    (br,) = read_branches(out / "branches.h5")
    assert br.aspect_ratio == pytest.approx(8.0, rel=1e-12)
    assert br.B == pytest.approx(1e-6, rel=1e-12)


def test_B_from_the_regularization_length(tmp_path):
    from sulcus_lab.commands.solve import _slab_of

    exp = _slab(tmp_path, 40.0, 5.0, "\nregularization_length_mm = 0.4")
    Bs, W = _slab_of(exp, None)
    assert Bs == [pytest.approx((0.4 / 40.0) ** 3, rel=1e-12)]
    assert W == pytest.approx(5.0 / 40.0)
    assert _slab_of(_slab(tmp_path, 36.0, 4.0), None)[0] == [1e-11]


@pytest.mark.parametrize(
    ("length", "thickness", "extra", "match"),
    [
        (36.0, 12.0, "", "aspect ratios 4 … 20"),
        (36.0, 4.0, "\nskin_B = 1e-9\nregularization_length_mm = 0.1", "give one"),
    ],
)
def test_bad_slabs_exit_2_naming_the_keys(tmp_path, capsys, length, thickness,
                                          extra, match):  # fmt: skip
    exp = _slab(tmp_path, length, thickness, extra)
    rc = main(["solve", "strip", "--experiment", str(exp), "--out",
               str(tmp_path / "o")])  # fmt: skip
    assert rc == 2
    assert match in capsys.readouterr().err
