"""``demo --out`` writes only into a new or empty folder or a previous demo's: a lab
folder given by mistake (which may hold a ``sample-a`` of its own) is refused before
anything is written."""

from __future__ import annotations

import json

import pytest

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.output_path import MARKER, is_project_output
from sulcus_lab.pipeline.demo import DEMO_KIND, run_demo


def test_demo_refuses_a_folder_it_did_not_write(tmp_path):
    lab = tmp_path / "lab"
    (lab / "sample-a").mkdir(parents=True)
    raw = lab / "sample-a" / "force.csv"
    raw.write_bytes(b"time_s,gap_mm,force_N\n0,20,0\n")
    with pytest.raises(PipelineInputError, match="did not write") as info:
        run_demo(lab, quick=True, progress=False, say=lambda _: None)
    assert str(lab) in str(info.value)
    assert raw.read_bytes() == b"time_s,gap_mm,force_N\n0,20,0\n"
    assert sorted(p.name for p in lab.rglob("*")) == ["force.csv", "sample-a"]


def test_a_previous_demo_folder_is_accepted(tmp_path):
    out = tmp_path / "demo-out"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"tool": "sulcus-lab", "kind": DEMO_KIND}))
    assert is_project_output(out, DEMO_KIND)
    other = tmp_path / "processed-like"
    other.mkdir()
    (other / MARKER).write_text('{"tool": "sulcus-lab", "kind": "process"}\n')
    with pytest.raises(PipelineInputError, match="not of demo"):
        run_demo(other, quick=True, progress=False, say=lambda _: None)
