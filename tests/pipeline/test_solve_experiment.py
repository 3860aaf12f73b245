"""``solve strip --experiment DIR``: the lab's slab is the scene."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sulcus_lab.cli.app import main
from sulcus_lab.io.branches import read_branches
from sulcus_lab.pipeline.demo import data_path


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
    from sulcus_lab.compare.mapping import strip_scene_of

    exp = _slab(tmp_path, 40.0, 5.0, "\nregularization_length_mm = 0.4")
    Bs, W = strip_scene_of(exp, None)
    assert Bs == [pytest.approx((0.4 / 40.0) ** 3, rel=1e-12)]
    assert W == pytest.approx(5.0 / 40.0)
    assert strip_scene_of(_slab(tmp_path, 36.0, 4.0), None)[0] == [1e-11]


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


def test_compare_and_fit_force_refuse_a_diagram_of_another_slab(tmp_path, capsys):
    """The bundled diagram is for 36 x 4 mm (L_s/W_s = 9): a 40 x 5 mm folder
    (8) is refused with exit 2 naming both."""
    folder = tmp_path / "exp"
    shutil.copytree(data_path("sample-a"), folder)
    toml = folder / "experiment.toml"
    text = toml.read_text().replace("length_mm = 36.0", "length_mm = 40.0")
    toml.write_text(text.replace("thickness_mm = 4.0", "thickness_mm = 5.0"))
    sim = data_path("strip-1e-11") / "branches.h5"
    assert main(["process", str(folder), "--no-progress"]) == 0
    capsys.readouterr()
    for cmd in (["compare", str(folder), "--sim", str(sim)],
                ["fit-force", str(folder), "--model", str(sim)]):  # fmt: skip
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "L_s/W_s = 9" in err and "40 × 5 mm" in err and "L_s/W_s = 8" in err


def test_a_40_by_5_mm_slab_runs_end_to_end_with_its_own_diagram(tmp_path, capsys):
    """solve strip --experiment (the slab's own diagram, quick mesh), a synth twin of
    that diagram, process and compare: every step exits 0, the twin has the slab's
    shape, and the mapped formation and vanishing lie within a step of the twin's
    truth."""
    import json

    exp = _slab(tmp_path, 40.0, 5.0, "\nskin_B = 1e-7")
    sim = tmp_path / "sim"
    assert main(["solve", "strip", "--experiment", str(exp), "--quick", "--out",
                 str(sim), "--no-progress"]) == 0  # fmt: skip
    twin = tmp_path / "twin"
    assert main(["synth", "--sim", str(sim / "branches.h5"), "--length-mm", "40",
                 "--quick", "--out", str(twin), "--seed", "3"]) == 0  # fmt: skip
    assert "thickness_mm = 5.0" in (twin / "experiment.toml").read_text()
    assert main(["process", str(twin), "--no-progress"]) == 0
    assert main(["compare", str(twin), "--sim", str(sim / "branches.h5")]) == 0
    capsys.readouterr()
    comp = json.loads((twin / "processed" / "compare" / "comparison.json").read_text())
    step = 0.2  # the twin protocol's plate step (SynthParams.step_mm)
    cm = comp["caustic_match"]
    for key in ("formation_gap_diff_mm", "vanishing_gap_diff_mm"):
        diffs = [d for d in cm[key] if d is not None]
        assert diffs and all(abs(d) <= step + 1e-9 for d in diffs), (key, cm[key])
