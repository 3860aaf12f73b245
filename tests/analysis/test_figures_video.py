"""The video figures are written (atomically, as PNG and PDF) from analysis results."""

from __future__ import annotations

import numpy as np
import pandas as pd
from synthetic_video import caustic_profile, steps_table

from analysis.beads import ScarProfile
from analysis.caustic import assign_frames, caustic_events, raster_history
from analysis.highspeed import analyse_frames
from sulcus_lab.figures_video import (
    beads_figure,
    raster_history_figure,
    shadow_outlines_figure,
)


def _is_png(path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_raster_history_figure(tmp_path):
    steps = steps_table([15.0, 14.8, 14.6, 14.8, 15.0], [0] * 5)
    x = np.linspace(-5, 5, 101)
    shows = np.array([False, True, True, False, False])
    profiles = np.array([caustic_profile(x, shadow=s) for s in shows])
    frames = assign_frames(steps["move_end_s"].to_numpy() + 5.0, steps)
    hist = raster_history(profiles, x, frames, steps)
    events = caustic_events(shows, frames)
    out = raster_history_figure(hist, events, tmp_path / "fig4", formats=("png", "pdf"))
    assert [p.name for p in out] == ["fig4.png", "fig4.pdf"]
    assert _is_png(out[0]) and out[1].read_bytes()[:4] == b"%PDF"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig4.pdf", "fig4.png"]


def test_shadow_and_beads_figures(tmp_path):
    v, u = np.mgrid[0:60, 0:40]
    bg = 0.1 + 0.5 * np.exp(-0.5 * ((u - 20) / 5.0) ** 2)
    frames = [bg]
    for k in range(1, 6):
        img = bg.copy()
        img[np.hypot((u - 20) / 2.0, (v - 30) / (3.0 * k)) <= 1] = 0.1
        frames.append(img)
    res = analyse_frames(frames, mm_per_px=0.2, fps=50.0)
    assert res.success
    (png,) = shadow_outlines_figure(res, tmp_path / "growth")
    assert _is_png(png)
    table = pd.DataFrame(
        {
            "z_mm": [-1.0, 0.0, 1.0],
            "width_mm": [0.5, 0.9, 0.5],
            "left_mm": [-0.25, -0.45, -0.25],
            "right_mm": [0.25, 0.45, 0.25],
        }
    )
    prof = ScarProfile(table, 8.0, pd.DataFrame(), "vertical", 0.0, 0.0)
    (png,) = beads_figure(np.zeros((120, 80)), prof, 0.025, tmp_path / "beads")
    assert _is_png(png)
