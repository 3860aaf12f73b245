"""``compare`` never writes into the experiment folder's raw data and warns when the
diagram's skin is not the sample's (issue 22, cases 1 and 6, for ``compare``)."""

from __future__ import annotations

import hashlib
import logging
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from sulcus_lab.compare.comparison import compare_folder, warn_skin_mismatch
from sulcus_lab.errors import PipelineInputError

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
DIAGRAM = ROOT / "sulcus_lab" / "data" / "strip-1e-11"


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("where", ["itself", "parent", "record"])
def test_compare_refuses_an_output_on_the_inputs(tmp_path, where):
    exp = tmp_path / "lab" / "exp"
    shutil.copytree(SAMPLE, exp)
    before = _digest(tmp_path)
    out = {"itself": exp, "parent": tmp_path / "lab", "record": exp / "force.csv.gz"}
    sim = next(DIAGRAM.glob("*.h5"))
    with pytest.raises(PipelineInputError, match="--out") as info:
        compare_folder(exp, sim, out_dir=out[where])
    assert str(out[where]) in str(info.value)
    assert _digest(tmp_path) == before


def _exp(skin_B=None, l_r=None, length_mm=36.0):
    return SimpleNamespace(
        sample=SimpleNamespace(
            skin_B=skin_B, regularization_length_mm=l_r, length_mm=length_mm
        )
    )


def test_a_diagram_of_another_skin_is_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="sulcus_lab"):
        line = warn_skin_mismatch(_exp(skin_B=1e-9), 1e-11, Path("d.h5"))
    assert line is not None and "B = 1e-11" in line and "B = 1e-09" in line
    assert [r.getMessage() for r in caplog.records] == [line]


def test_the_sample_regularization_length_gives_its_B():
    # l_r = 0.36 mm on a 36 mm slab: B = (0.01)^3 = 1e-6 exactly
    assert warn_skin_mismatch(_exp(l_r=0.36), 1e-6, Path("d.h5")) is None
    assert warn_skin_mismatch(_exp(l_r=0.36), 1e-11, Path("d.h5")) is not None


def test_no_warning_without_the_sample_skin_or_when_equal():
    assert warn_skin_mismatch(_exp(), 1e-11, Path("d.h5")) is None
    assert warn_skin_mismatch(_exp(skin_B=1e-11), 1e-11 * (1 + 1e-3), Path("d")) is None
