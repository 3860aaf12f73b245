"""``sulcus-lab plan``: the predicted caustic against the camera's field and the
screen distance that keeps it in view, checked by tracing there."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sulcus_lab.cli.app import main
from sulcus_lab.compare.planning import camera_field_mm, plan_camera

DATA = Path(__file__).resolve().parents[2] / "sulcus_lab" / "data"
DIAGRAM = DATA / "strip-1e-11" / "branches.h5"


@pytest.fixture(scope="module")
def plan_a():
    return plan_camera(DATA / "sample-a", DIAGRAM, n_rays=192)


def test_camera_field_of_sample_a():
    from analysis.config import load_experiment

    lo, hi = camera_field_mm(load_experiment(DATA / "sample-a").camera)
    # raster line 20..300 px through the axis at 160 px, 0.15 mm per px
    assert (lo, hi) == pytest.approx((-21.0, 21.0))


def test_the_suggested_screen_distance_keeps_the_pattern_in_view(plan_a):
    """Traced again at the suggested distance, the widest light lies at the edge of
    the field (the affine model of straight rays beyond the slab, within 5 %)."""
    h = plan_a["half_field_mm"]
    assert plan_a["widest_extent_at_that_distance_mm"] == pytest.approx(h, rel=0.05)
    # the widest light sits next to the loading fold, just after the formation
    assert plan_a["widest_extent_branch"] == "sulcus"
    assert plan_a["widest_extent_gap_mm"] < plan_a["loading_fold_gap_mm"] + 0.5
    # the shadow just after the fold is wider than the camera's field
    assert plan_a["shadow_width_at_lowest_gap_mm"] > 2 * h * 0.9


def test_plan_cli_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "plan.json"
    argv = ["plan", str(DATA / "sample-b"), "--sim", str(DIAGRAM), "--n-rays", "128"]
    assert main([*argv, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["camera_field_mm"] == pytest.approx([-40.3, 40.3])
    assert f"{doc['screen_distance_for_full_view_mm']:.0f} mm" in text
    assert "camera field -40.3 .. 40.3 mm" in text


def test_plan_without_a_diagram_is_a_one_line_error(tmp_path, capsys):
    assert main(["plan", str(DATA / "sample-b"), "--sim", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "x.h5" in err[0]
