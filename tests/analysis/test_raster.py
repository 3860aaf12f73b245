"""Raster-line sampling: exact values on tilted lines, screen x, saturation."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_video import caustic_profile, frame_from_profile, write_pngs, write_video

from analysis.errors import ExperimentError
from analysis.raster import extract_raster, raster_line

SHAPE = (120, 160)
# A plane in (u, v) with integer values on the pixel grid: bilinear interpolation of a
# plane is exact, so every sample has an exact expected value.
A, B, C = 1000.0, 97.0, 211.0


def _plane_frame() -> np.ndarray:
    v, u = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]]
    return (A + B * u + C * v).astype(np.uint16)


@pytest.mark.parametrize(
    "line",
    [
        [[10.0, 60.0], [150.0, 60.0]],
        [[12.3, 20.7], [141.2, 95.1]],
        [[80.0, 5.0], [80.0, 110.0]],
        [[150.5, 8.25], [20.75, 100.5]],
    ],
    ids=["horizontal", "tilted-30deg", "vertical", "tilted-reversed"],
)
def test_tilted_line_exact_samples_and_screen_x(tmp_path, line):
    folder = write_pngs(tmp_path / "plane", [_plane_frame()])
    axis = [71.4, 58.9]
    mm_per_px = 0.15
    r = extract_raster(folder, line, axis, mm_per_px, n_lines=5, spacing_px=1.5)
    p0, p1 = np.array(line[0]), np.array(line[1])
    t = (p1 - p0) / np.linalg.norm(p1 - p0)
    n = r.profiles.shape[1]
    q = p0 + np.arange(n)[:, None] * t  # centre-line samples, 1 px apart
    # Parallel lines are symmetric about the centre line: on a plane their mean is the
    # centre-line value.
    want = (A + B * q[:, 0] + C * q[:, 1]) / 65535.0
    np.testing.assert_allclose(r.profiles[0], want, rtol=1e-6)
    # Screen x: signed distance from the foot of the axis on the line, + toward p1.
    foot = p0 + ((np.array(axis) - p0) @ t) * t
    x_want = np.sign((q - foot) @ t) * np.linalg.norm(q - foot, axis=1) * mm_per_px
    np.testing.assert_allclose(r.x_mm, x_want, atol=1e-9)
    assert n == int(np.floor(np.linalg.norm(p1 - p0))) + 1


def test_parallel_lines_average_along_the_normal():
    line = raster_line([[10, 50], [100, 50]], [55, 50], 0.1, SHAPE, n_lines=3)
    np.testing.assert_allclose(line.v[:, 0], [49.0, 50.0, 51.0])
    line = raster_line([[50, 10], [50, 100]], [50, 55], 0.1, SHAPE, n_lines=3)
    # tangent +v, normal (-t_v, t_u) = -u
    np.testing.assert_allclose(line.u[:, 0], [51.0, 50.0, 49.0])


@pytest.mark.parametrize(
    "line",
    [[[-1, 10], [50, 10]], [[10, 10], [10, 120]], [[0, 0], [159, 0]]],
    ids=["u-below-0", "v-past-height", "parallel-lines-leave-frame"],
)
def test_line_outside_frame_is_an_error(line):
    with pytest.raises(ExperimentError, match="leaves the 160x120 px frame"):
        raster_line(line, [50, 10], 0.1, SHAPE, n_lines=3)


def test_saturated_samples_are_nan_and_counted(tmp_path):
    frame = (_plane_frame() // 4).astype(np.uint16)
    frame[:, 40] = 65535  # a saturated column
    folder = write_pngs(tmp_path / "sat", [frame, _plane_frame() // 4])
    r = extract_raster(folder, [[10, 60], [150, 60]], [80, 60], 0.1, n_lines=3)
    # Samples at u = 10, 11, ...: only u = 40 has the column inside its bilinear
    # support (the sample sits on the pixel centre, its neighbours have weight 0).
    nan = np.flatnonzero(np.isnan(r.profiles[0]))
    np.testing.assert_array_equal(nan, [30])
    np.testing.assert_allclose(r.saturated_fraction, [1 / r.profiles.shape[1], 0.0])
    # Off the pixel grid the two samples straddling the column are flagged.
    r = extract_raster(folder, [[10.5, 60], [150.5, 60]], [80, 60], 0.1, n_lines=1)
    np.testing.assert_array_equal(np.flatnonzero(np.isnan(r.profiles[0])), [29, 30])


def test_video_raster_matches_drawn_profile(tmp_path):
    rng = np.random.default_rng(7)
    axis = (80.0, 60.0)
    mm_per_px = 0.05

    def profile(x):
        return caustic_profile(x, shadow=True)

    frames = [
        frame_from_profile(profile, SHAPE, axis, mm_per_px, rng=rng, noise=0.004)
        for _ in range(3)
    ]
    path = write_video(tmp_path / "caustic.avi", frames, "FFV1")
    r = extract_raster(path, [[5, 60], [155, 60]], axis, mm_per_px, n_lines=5)
    assert r.n_frames == 3
    np.testing.assert_allclose(r.x_mm[[0, -1]], [-3.75, 3.75])
    # 5 lines average the noise to 0.004 / sqrt(5); quantization adds 1/255/sqrt(12).
    err = r.profiles - profile(r.x_mm)
    assert np.abs(err).max() < 5 * np.hypot(0.004 / np.sqrt(5), 0.0012), err
