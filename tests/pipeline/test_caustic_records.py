"""``process`` on caustic records a lab makes every day (issue 12, point 4 and 5):
unpadded 16-bit PNG frame names, the laser sheet off the slab's axis (one flank
bright, one dim) seen along a raster line tilted off the screen's axis. Each twin's
truth.json holds the formation and vanishing gaps the record must give."""

from __future__ import annotations

import numpy as np
import pytest

from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.synth.caustic import CausticModel
from sulcus_lab.synth.twin import SynthParams, make_twin
from sulcus_lab.synth.video import CameraModel


def _camera(bit_depth: int = 8, **changes: float) -> CameraModel:
    """A 240 x 120 px camera at 0.15 mm/px whose raster line spans 200 px."""
    return CameraModel(
        width_px=240,
        height_px=120,
        axis_px=(120.0, 60.0),
        line_half_length_px=100.0,
        bit_depth=bit_depth,
        saturation_level=255 if bit_depth == 8 else 65535,
        **changes,
    )


def _lab(camera: CameraModel, caustic: CausticModel) -> SynthParams:
    """Two quick cycles, no high-speed record or beads."""
    return SynthParams.quick(
        camera=camera, caustic=caustic, write_beads=False, write_highspeed=False
    )


def _caustic_gaps(summary: dict) -> list[tuple[float, float]]:
    return [
        (c["caustic"]["formation_gap_mm"], c["caustic"]["vanishing_gap_mm"])
        for c in summary["cycles"]
    ]


def _processed(folder) -> dict:
    return process_folder(folder, progress=False, say=lambda m: None).summary


def test_unpadded_16bit_png_names_give_the_true_gaps(tmp_path):
    lab = _lab(_camera(bit_depth=16), CausticModel())
    truth = make_twin(tmp_path / "exp", params=lab, seed=4)
    folder = tmp_path / "exp" / "caustic"
    names = sorted(p.name for p in folder.iterdir())
    assert names[0] == "frame_00000.png" and len(names) > 11
    for k, name in enumerate(names):
        (folder / name).rename(folder / f"frame_{k}.png")
    want = _caustic_gaps(truth["summary"])
    assert len(want) == 2
    assert _caustic_gaps(_processed(tmp_path / "exp")) == want


@pytest.mark.parametrize(
    ("offset_mm", "line_tilt_deg", "bit_depth"),
    [(0.9, 4.0, 8), (-1.0, -5.0, 16), (0.6, 2.5, 8)],
    ids=[
        "laser+0.9mm-line+4deg-8bit",
        "laser-1mm-line-5deg-16bit",
        "laser+0.6mm-line+2.5deg-8bit",
    ],
)
def test_off_axis_laser_on_a_tilted_line_gives_the_true_gaps(
    tmp_path, offset_mm, line_tilt_deg, bit_depth
):
    """The sheet (half-width 0.45 x 2.2 mm on the screen) up to 1 mm beside the fold:
    the far flank gets a fraction of the deflected light; the raster line is drawn
    a few degrees off the screen's axis."""
    cam = _camera(bit_depth, line_tilt_deg=line_tilt_deg)
    model = CausticModel(laser_offset_mm=offset_mm)
    x = np.linspace(-6, 6, 2401)
    w = model.w_min_mm
    img = model.irradiance(x, w)
    q = model.peak_fraction * w + model.peak_min_mm
    near, far = (w + q, -(w + q)) if offset_mm > 0 else (-(w + q), w + q)
    bright = img[np.argmin(np.abs(x - near))]
    dim = img[np.argmin(np.abs(x - far))]
    assert dim < 0.6 * bright  # the vanishing shadow's far flank is the dim one
    truth = make_twin(tmp_path / "exp", params=_lab(cam, model), seed=8)
    summary = _processed(tmp_path / "exp")
    assert summary["caustic"]["n_frames_with_shadow"] > 0
    assert _caustic_gaps(summary) == _caustic_gaps(truth["summary"])
