"""`compare` on a digital twin made from the bundled strip diagram: the simulation the
twin was made from must be recovered (force scale and offset within two standard
errors; the mapped formation and vanishing within one step of the twin's truth)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_synth import tiny_params

from optics.horseshoe import close_tip_cavity
from sulcus_lab.cli.app import main
from sulcus_lab.compare.comparison import compare_folder
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.synth.sim import sim_from_branches
from sulcus_lab.synth.twin import make_twin

BRANCHES = (
    Path(__file__).resolve().parents[2] / "sulcus_lab/data/strip-demo/branches.h5"
)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    exp = root / "twin"
    sim = sim_from_branches(BRANCHES, 36.0)
    truth = make_twin(exp, sim=sim, params=tiny_params(n_cycles=2), seed=11)
    process_folder(exp, progress=False, say=lambda m: None)
    result = compare_folder(exp, BRANCHES, n_rays=512)
    return exp, truth, result


def test_force_scale_and_offset_recovered(compared):
    _, truth, result = compared
    fit = result.summary["force_fit"]
    fm = truth["force_model"]
    assert fit["n_points"] >= 5
    assert abs(fit["scale"] - fm["scale_N"]) < 2 * fit["scale_err"], fit
    assert abs(fit["offset_N"] - fm["offset_N"]) < 2 * fit["offset_err_N"], fit


def test_mapped_formation_and_vanishing_are_the_twins(compared):
    exp, truth, result = compared
    steps = read_h5(exp / "processed" / "compare" / "comparison.h5")["steps"]
    gap = np.asarray(steps["gap_mm"])
    mapping = result.summary["mapping"]
    step_mm = truth["params"]["step_mm"]
    formed = [gap[k] for k in mapping["formation_steps"]]
    events = [c["sulcus_event"]["gap_mm"] for c in truth["summary"]["cycles"]]
    np.testing.assert_allclose(formed, events, atol=step_mm + 1e-9)
    vanished = [gap[k] for k in mapping["vanishing_steps"]]
    expected = [c["caustic"]["vanishing_gap_mm"] for c in truth["summary"]["cycles"]]
    np.testing.assert_allclose(vanished, expected, atol=step_mm + 1e-9)


def test_outputs_written_with_units(compared):
    exp, _, result = compared
    doc = json.loads((exp / "processed" / "compare" / "comparison.json").read_text())
    for key in ("scale", "scale_err", "offset_N", "offset_err_N", "chi2_red"):
        assert np.isfinite(doc["force_fit"][key])
    assert doc["caustic_match"]["ncc"] and len(doc["caustic_match"]["ncc"]) == len(
        result.step_gap_mm
    )
    tree = read_h5(exp / "processed" / "compare" / "comparison.h5")
    assert tree["simulated"]["image"].shape == tree["measured"]["image"].shape
    assert all(p.exists() for p in result.figures)


def test_fig4_record_and_figures(compared):
    """comparison.json's caustic_history: NCC means per phase, events per cycle
    (simulated from the mapping, i.e. the fold jump and the end of the sulcus
    branch), the shadow width against gap with the full-screen trace wider than
    the camera field; the figure and the shadow-width figure are written."""
    exp, _, result = compared
    doc = json.loads((exp / "processed" / "compare" / "comparison.json").read_text())
    rec = doc["caustic_history"]
    assert "Pearson" in rec["ncc_meaning"] and "unshadowed" in rec["intensity_scale"]
    assert set(rec["ncc_mean_by_phase"]) >= {"before_sulcus", "during_sulcus"}
    lo, hi = rec["camera_field_mm"]
    flo, fhi = rec["full_screen_mm"]
    assert flo < lo and fhi > hi and (fhi - flo) > 3 * (hi - lo)
    mapping = result.summary["mapping"]
    sim = [c["simulated_mapping"] for c in rec["cycles"]]
    assert [s["formation_step"] for s in sim] == mapping["formation_steps"]
    assert [s["vanishing_step"] for s in sim] == mapping["vanishing_steps"]
    assert rec["fold_jump_gap_mm"] < rec["sulcus_end_gap_mm"]
    assert "mapping" in doc["caustic_match"]["simulated_events_source"]
    w = rec["shadow_width"]
    n = len(result.step_gap_mm)
    for key in ("gap_mm", "measured_mm", "simulated_full_screen_mm", "phase"):
        assert len(w[key]) == n, key
    assert any(v is not None for v in w["simulated_full_screen_mm"])
    names = {p.name for p in result.figures}
    assert {"caustic_comparison.png", "shadow_width.png"} <= names
    tree = read_h5(exp / "processed" / "compare" / "comparison.h5")
    assert tree["simulated_full_screen"]["image"].shape[0] == n


def test_tip_cavity_closed_only_between_contact_and_tip():
    # tip on the axis, symmetry edge down, outer and upper surface, contact run on the
    # axis, then a sub-micrometre cavity wall back to the tip
    outline = np.array(
        [
            [0.0, 1.0],
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 2.0],
            [0.2, 2.0],
            [0.0, 1.5],
            [0.0, 1.2],
            [3e-7, 1.1],
            [2e-7, 1.05],
        ]
    )
    closed, widest = close_tip_cavity(outline)
    np.testing.assert_allclose(widest, 3e-7)
    np.testing.assert_array_equal(closed[5:, 0], 0.0)
    np.testing.assert_array_equal(closed[:5], outline[:5])
    smooth = outline[:5]
    same, none = close_tip_cavity(smooth)
    assert none == 0.0
    np.testing.assert_array_equal(same, smooth)


def test_compare_without_processing_says_what_to_run(tmp_path, capsys):
    exp = tmp_path / "twin"
    make_twin(exp, params=tiny_params(n_cycles=1), seed=3)
    assert main(["compare", str(exp), "--sim", str(BRANCHES), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "results.h5 does not exist" in err and "sulcus-lab process" in err
