"""Twins that look like the model (issue 23): the light of the bundled B = 1e-11
diagram as ``sulcus-lab trace`` computes it, drawn in every frame, and the caustic
and high-speed detectors checked on it.

- history level (fast, many labs): the traced rasters of the states a protocol
  visits (:func:`sulcus_lab.synth.traced.traced_rasters`), cropped to camera fields
  of +-10, +-21 and +-41 mm, blurred, on a dark level with noise and 8-bit levels,
  at two screen distances and several seeds: formation and vanishing within one
  step of the mapping's (the jump at the loading fold, the end of the sulcus
  branch), none out of order;
- end to end (``make_twin`` + ``process``) at sample-a's camera (+-21 mm) and
  sample-b's (+-41 mm): the caustic events within one step of the truth, the
  high-speed nucleation within two frames, the caustic agreeing with the force log,
  and the twin's frames the traced light itself (NCC with the trace).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from analysis.caustic import history_events
from sulcus_lab.compare.caustics import cross_check_cycle, ncc_per_step
from sulcus_lab.compare.diagram import branch_data, read_diagram
from sulcus_lab.compare.mapping import map_steps
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.synth.caustic import CausticModel
from sulcus_lab.synth.sim import sim_from_branches
from sulcus_lab.synth.traced import state_ids, traced_rasters
from sulcus_lab.synth.twin import SynthParams, make_twin
from sulcus_lab.synth.video import CameraModel

DIAGRAM = (
    Path(__file__).parents[2] / "sulcus_lab" / "data" / "strip-1e-11" / "branches.h5"
)
L_MM = 36.0

#: sample-b's caustic camera: 620 px of 0.13 mm along the raster line (+-40.3 mm)
SAMPLE_B_CAMERA = CameraModel(
    width_px=640,
    height_px=240,
    mm_per_px=0.13,
    axis_px=(320.0, 120.0),
    line_half_length_px=310.0,
)


def protocol_gaps(cycles: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """The quick twin's plate gaps, 15.8 -> 12.2 -> 15.8 mm in 0.2 mm steps per
    cycle (the next cycle starts below the top), and each step's cycle."""
    down = np.round(np.arange(15.8, 12.2 - 1e-9, -0.2), 6)
    one = np.r_[down, down[-2::-1]]
    gaps = np.r_[one, *[one[1:] for _ in range(cycles - 1)]]
    cycle = np.r_[np.zeros(one.size, int), *[np.full(one.size - 1, c) for c in
                                               range(1, cycles)]]  # fmt: skip
    return gaps, cycle


@pytest.fixture(scope="module")
def traced():
    """Per screen distance: the mapped states of two cycles traced over +-45 mm
    (0.1 mm pixels, sample-a's laser sheet), and the mapping."""
    bd = branch_data(read_diagram(DIAGRAM))
    gaps, cycle = protocol_gaps()
    smap = map_steps(gaps, bd, L_MM)
    sheet = CausticModel()
    px = np.linspace(-1.6, 1.6, 241)
    out = {}
    for screen in (110.0, 150.0):
        r = traced_rasters(
            DIAGRAM,
            L_MM,
            gaps,
            smap.branch == "sulcus",
            profile_x_mm=px,
            profile_intensity=sheet.laser(px),
            refractive_index=1.41,
            screen_distance_mm=screen,
            x_range_mm=(-45.0, 45.0),
            pixel_mm=0.1,
            blur_mm=0.15,
            n_rays=1024,
        )
        out[screen] = r
    return gaps, cycle, smap, out


def camera_history(r: dict, smap, half_mm: float, seed: int) -> tuple:
    """The traced light of each step on a camera of field +-half_mm: 0.15 mm
    pixels, exposure on the unshadowed sheet, dark level 0.07, read and shot
    noise, 8-bit levels, flanks saturating."""
    rng = np.random.default_rng(seed)
    x = np.arange(-half_mm, half_mm + 1e-9, 0.15)
    state = {int(s): k for k, s in enumerate(r["state"])}
    rows = np.array([r["irradiance"][state[int(p)]] for p in smap.point])
    peak = r["irradiance"][r["branch"] == "smooth"].max()
    img = np.array([np.interp(x, r["x_mm"], row) for row in rows]) * 0.8 / peak
    img = 0.07 + img
    img += rng.normal(0, 0.012, img.shape) + rng.normal(0, 0.02, img.shape) * np.sqrt(
        np.clip(img, 0, None)
    )
    img = np.round(np.clip(img, 0, 1) * 255) / 255
    img[img >= 1.0] = np.nan  # saturated
    return x, img


@pytest.mark.parametrize("half_mm", [10.0, 21.0, 41.0])
@pytest.mark.parametrize("screen", [110.0, 150.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_detectors_find_the_models_events_in_its_light(traced, half_mm, screen, seed):
    gaps, cycle, smap, out = traced
    x, img = camera_history(out[screen], smap, half_mm, seed)
    _, events = history_events(x, img, gaps, cycle)
    assert len(smap.formation_steps) == len(smap.vanishing_steps) == 2
    for ev, f, v in zip(
        events.itertuples(), smap.formation_steps, smap.vanishing_steps, strict=True
    ):
        assert abs(ev.formation_step - f) <= 1, (ev.formation_gap_mm, gaps[f])
        assert abs(ev.vanishing_step - v) <= 1, (ev.vanishing_gap_mm, gaps[v])
        assert ev.vanishing_step > ev.formation_step
        assert ev.formation_kind == "abrupt"


def test_the_traced_light_is_what_the_issue_measured(traced):
    """sulcus-lab trace at 150 mm: the smooth band 4-10 mm RMS wide on the
    protocol's steps (the issue: 4-9 mm), the shadow just after the fold tens of mm
    wide, a few mm at the end of the sulcus branch."""
    r = traced[-1][150.0]
    x, irr = r["x_mm"], r["irradiance"]
    rms = np.sqrt((irr * x**2).sum(1) / irr.sum(1))
    smooth = r["branch"] == "smooth"
    assert 3.5 < rms[smooth].min() < 5.0 and 8.0 < rms[smooth].max() < 11.0
    # the sulcus states' dark centre: wide after formation, narrow at the end
    sul = np.flatnonzero(~smooth)
    widths = []
    for k in sul:
        _, ev = history_events(
            x, np.stack([irr[np.argmax(r["gap_mm"] * smooth)], irr[k]]), [16.0, 12.0]
        )
        widths.append(float(ev.formation_width_mm.iloc[0]))
    order = np.argsort(r["gap_mm"][sul])
    widths = np.array(widths)[order]
    assert widths[0] > 30.0  # near the loading fold
    assert 2.0 < widths[-1] < 10.0  # near the end of the sulcus branch


@pytest.mark.parametrize(
    ("camera", "seed"),
    [(CameraModel(), 3), (SAMPLE_B_CAMERA, 4)],
    ids=["sample-a-camera-21mm", "sample-b-camera-41mm"],
)
def test_twin_of_the_diagram_end_to_end(tmp_path, camera, seed, caplog):
    sim = sim_from_branches(DIAGRAM, L_MM)
    lab = SynthParams.quick(camera=camera, write_beads=False)
    truth = make_twin(tmp_path / "exp", sim=sim, params=lab, seed=seed)
    with caplog.at_level(logging.WARNING, logger="sulcus_lab"):
        result = process_folder(tmp_path / "exp", progress=False, say=lambda m: None)
    summary = result.summary
    step = lab.step_mm
    for want, got in zip(truth["summary"]["cycles"], summary["cycles"], strict=True):
        w, g = want["caustic"], got["caustic"]
        assert w is not None and g is not None
        assert abs(g["formation_gap_mm"] - w["formation_gap_mm"]) <= step + 1e-9
        assert abs(g["vanishing_gap_mm"] - w["vanishing_gap_mm"]) <= step + 1e-9
        assert g["vanishing_frame"] > g["formation_frame"]
        assert g["force_check"]["agrees"]
    assert not [r for r in caplog.records if "caustic" in r.getMessage()]
    hs = summary["highspeed"]
    assert abs(hs["nucleation_frame"] - truth["highspeed"]["nucleation_frame"]) <= 2
    # every frame is the traced light: the processed history against the trace
    h = read_h5(tmp_path / "exp" / "processed" / "results.h5")["caustic"]["history"]
    image, x = np.asarray(h["image"]), np.asarray(h["x_mm"]).astype(float)
    gaps = np.asarray(h["gap_mm"]).astype(float)
    frames = truth["caustic_frames"]
    sulcus = np.array([f["shadow"] for f in frames])
    px = np.linspace(-1.6, 1.6, 241)
    r = traced_rasters(
        DIAGRAM,
        L_MM,
        gaps,
        sulcus,
        profile_x_mm=px,
        profile_intensity=CausticModel().laser(px),
        refractive_index=1.41,
        screen_distance_mm=150.0,
        x_range_mm=(x[0] - 1, x[-1] + 1),
        pixel_mm=0.05,
        blur_mm=camera.mm_per_px,
    )
    ids = state_ids(gaps, sulcus, branch_data(read_diagram(DIAGRAM)), L_MM)
    state = {int(s): k for k, s in enumerate(r["state"])}
    sim_rows = np.array(
        [np.interp(x, r["x_mm"], r["irradiance"][state[int(i)]]) for i in ids]
    )
    # steps whose traced light reaches the field (a dark field has nothing to
    # correlate), saturated pixels at the saturation level
    lit = sim_rows.max(axis=1) > 0.2 * sim_rows.max()
    ncc = ncc_per_step(np.nan_to_num(image, nan=1.0)[lit], sim_rows[lit])
    assert lit.sum() > 0.5 * lit.size
    assert np.median(ncc) > 0.9, ncc


def test_cross_check_warns_with_both_values(caplog):
    caustic = {
        "formation_step": 12,
        "formation_gap_mm": 14.6,
        "formation_frame": 12,
        "vanishing_step": 16,
        "vanishing_gap_mm": 12.6,
        "vanishing_frame": 16,
    }
    with caplog.at_level(logging.WARNING, logger="sulcus_lab"):
        far = cross_check_cycle(0, caustic, {"step": 17, "gap_mm": 12.6})
        near = cross_check_cycle(1, {**caustic, "formation_step": 16}, {"step": 17})
        back = cross_check_cycle(
            2, {**caustic, "vanishing_frame": 11}, {"step": 12, "gap_mm": 14.6}
        )
        none = cross_check_cycle(3, None, {"step": 17, "gap_mm": 12.6})
    assert not far["agrees"] and far["formation_minus_force_steps"] == -5
    assert far["force_event_gap_mm"] == 12.6 and far["force_event_step"] == 17
    assert near["agrees"] and near["formation_minus_force_steps"] == -1
    assert not back["agrees"] and "before it forms" in back["warnings"][0]
    assert not none["agrees"]
    logged = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(logged) == 3
    assert "step 12 (gap 14.6 mm)" in logged[0] and "step 17 (gap 12.6 mm)" in logged[0]
    assert "force log shows a sulcus forming at step 17" in logged[2]
