"""The video figures are written (atomically, as PNG and PDF) from analysis results,
and show what they say: the raster history as an image with its events marked, one
outline per 20 ms of shadow growth, the scar's edges and width profile."""

from __future__ import annotations

import numpy as np
import pandas as pd
from synthetic_video import caustic_profile, steps_table

from analysis.beads import ScarProfile
from analysis.caustic import assign_frames, caustic_events, raster_history
from analysis.highspeed import analyse_frames
from sulcus_lab.figures.video import (
    beads_figure,
    raster_history_figure,
    shadow_outlines_figure,
)


def _is_png(path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_raster_history_figure(tmp_path, saved_figures):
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
    ax = saved_figures[0][0].axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == (
        "screen x (mm)",
        "plate gap (mm), steps in cycle order",
    )
    (im,) = ax.get_images()
    np.testing.assert_array_equal(im.get_array(), hist.image)
    # formation at the first shadowed step's row, vanishing at the first clear one
    marks = {
        ln.get_marker(): ln.get_ydata()[0]
        for ln in ax.get_lines()
        if ln.get_marker() in (">", "o")
    }
    assert marks == {">": 1, "o": 3}
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "shadow forms",
        "shadow vanishes",
    ]


def test_shadow_and_beads_figures(tmp_path, saved_figures, png_size):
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
    ax = saved_figures[-1][0].axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (mm)", "z (mm)")
    # one closed outline per frame from nucleation on (50 fps: every 20 ms)
    assert len(ax.get_lines()) == len(res.outlines_mm)
    for line in ax.get_lines():
        xy = line.get_xydata()
        np.testing.assert_array_equal(xy[0], xy[-1])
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
    w, h = png_size(png)
    assert w > h > 0  # the image beside the width profile
    image_ax, width_ax = saved_figures[-1][0].axes
    (im,) = image_ax.get_images()
    assert im.get_array().shape == (120, 80)
    left, right = image_ax.get_lines()
    np.testing.assert_array_equal(left.get_xdata(), table["left_mm"])
    np.testing.assert_array_equal(right.get_xdata(), table["right_mm"])
    (width,) = width_ax.get_lines()
    np.testing.assert_array_equal(width.get_ydata(), table["width_mm"])
    assert width_ax.get_ylabel() == "scar width (mm)"
