"""High-speed shadow: segmentation inside the caustic ring, nucleation, growth speed."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synthetic_video import write_video

from analysis.errors import ExperimentError
from analysis.highspeed import (
    analyse_frames,
    analyse_highspeed,
    growth_onset,
    segment_shadow,
)

SHAPE = (110, 90)
U0, V0 = 45.0, 55.0


def _scene(
    half_length_px: float, half_width_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """Linear intensity of the caustic with an elliptic shadow, and the shadow mask.

    The band is a Gaussian across u, flat along v with soft ends; the unrefracted laser
    shows above and below it. The light missing in the shadow is folded onto a bright
    rim just outside it (the caustic ring).
    """
    h, w = SHAPE
    v, u = np.mgrid[0:h, 0:w].astype(float)
    along = 1.0 / (1.0 + np.exp((np.abs(v - V0) - 40.0) / 1.5))
    band = 0.55 * np.exp(-0.5 * ((u - U0) / 9.0) ** 2) * along
    laser = ((np.abs(u - U0) <= 1.5) & (np.abs(v - V0) > 42)) * 0.95
    img = 0.06 + band + laser
    mask = np.zeros(SHAPE, bool)
    if half_length_px > 0:
        r = np.hypot((u - U0) / half_width_px, (v - V0 - 6.0) / half_length_px)
        mask = r <= 1.0
        rim = (r > 1.0) & (r <= 1.0 + 2.5 / half_width_px)
        img = np.where(mask, 0.06, img)
        img = img + rim * 0.3
    return img, mask


def _record(rng, n=40, k0=12, rate_px=2.0, cap_px=30.0, noise=0.01):
    frames, masks = [], []
    for k in range(n):
        b = 0.0 if k < k0 else min(5.0 + rate_px * (k - k0), cap_px)
        img, mask = _scene(b, max(b / 6.0, 2.0) if b else 0.0)
        frames.append(np.clip(img + rng.normal(0, noise, img.shape), 0, 1))
        masks.append(mask)
    return frames, masks


def test_segmentation_finds_the_drawn_shadow_not_the_background():
    rng = np.random.default_rng(21)
    bg, _ = _scene(0, 0)
    img, mask = _scene(20.0, 4.0)
    noisy = np.clip(img + rng.normal(0, 0.01, img.shape), 0, 1)
    seg = segment_shadow(noisy, bg)
    near = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert seg.mask.any()
    assert not (seg.mask & ~near).any(), "shadow leaks out of the caustic"
    np.testing.assert_allclose(seg.mask.sum(), mask.sum(), rtol=0.1)
    # A global Otsu threshold of the frame puts the shadow in the background class.
    t = _otsu_global(noisy)
    dark = noisy < t
    assert dark.sum() > 10 * mask.sum()


def _otsu_global(img: np.ndarray) -> float:
    t, _ = cv2.threshold(
        np.round(img * 255).astype(np.uint8),
        0,
        255,
        cv2.THRESH_BINARY + cv2.THRESH_OTSU,
    )
    return t / 255.0


def test_nucleation_area_length_and_growth_speed():
    rng = np.random.default_rng(22)
    fps, mm_per_px, k0, rate = 50.0, 0.2, 12, 2.0
    frames, masks = _record(rng, k0=k0, rate_px=rate)
    res = analyse_frames(frames, mm_per_px=mm_per_px, fps=fps, start_time_s=100.0)
    assert res.success, res.message
    assert res.detection_frame == k0
    # The drawn length 2 (5 + rate (k - k0)) px extrapolates to 0 at k0 - 2.5 frames;
    # the segmented young shadow is up to 4 px (one frame of growth) short.
    assert k0 - 3 <= res.nucleation_frame <= k0 - 1, res.message
    onset_frames = (res.nucleation_time_s - 100.0) * fps
    assert k0 - 3.5 <= onset_frames <= k0 - 1.5, res.message
    tab = res.table
    assert not tab["has_shadow"][:k0].any()
    assert tab["has_shadow"][k0:].all()
    drawn_area = np.array([m.sum() for m in masks]) * mm_per_px**2
    drawn_len = (
        np.array([np.ptp(np.nonzero(m)[0]) + 1 if m.any() else 0 for m in masks])
        * mm_per_px
    )
    # Once the shadow is >= 6 px wide (frame k0 + 7); a narrower one loses a relatively
    # larger part of its edge to the blur and the bright rim.
    late = slice(k0 + 7, None)
    np.testing.assert_allclose(tab["area_mm2"][late], drawn_area[late], rtol=0.12)
    np.testing.assert_allclose(
        tab["length_mm"][late], drawn_len[late], atol=2 * mm_per_px
    )
    np.testing.assert_allclose(tab["centroid_x_mm"][late], 0.0, atol=0.5 * mm_per_px)
    # Shadow centre 6 px below V0; the default origin is the image centre.
    want_z = (V0 + 6.0 - (SHAPE[0] - 1) / 2) * mm_per_px
    np.testing.assert_allclose(tab["centroid_z_mm"][late], want_z, atol=0.5 * mm_per_px)
    # Length grows by 2 * rate px per frame.
    np.testing.assert_allclose(
        res.growth_speed_mm_per_s, 2 * rate * mm_per_px * fps, rtol=0.1
    )
    assert set(res.outlines_mm) == set(range(k0, len(frames)))


@pytest.mark.xfail(
    strict=True,
    reason="a shadow narrower than ~6 px loses its slender tips to the blur and the"
    " bright rim: the half-loss length is up to 4 px short while it is that thin",
)
def test_length_of_a_slender_young_shadow():
    rng = np.random.default_rng(22)
    frames, masks = _record(rng, k0=12, rate_px=2.0)
    res = analyse_frames(frames, mm_per_px=1.0, fps=50.0)
    drawn = [np.ptp(np.nonzero(m)[0]) + 1 for m in masks[12:19]]
    np.testing.assert_allclose(res.table["length_mm"][12:19], drawn, atol=2.0)


def test_record_without_shadow():
    rng = np.random.default_rng(23)
    frames, _ = _record(rng, n=15, k0=100)
    res = analyse_frames(frames, mm_per_px=0.2, fps=50.0)
    assert res.status == 1 and not res.success
    assert res.nucleation_frame == -1 and np.isnan(res.nucleation_time_s)
    assert not res.table["has_shadow"].any()


def test_highspeed_video_end_to_end(tmp_path):
    rng = np.random.default_rng(24)
    frames, _ = _record(rng, n=30, k0=9)
    path = write_video(
        tmp_path / "highspeed.avi",
        [np.round(f * 255).astype(np.uint8) for f in frames],
        "MJPG",
    )
    res = analyse_highspeed(path, mm_per_px=0.2, fps=100.0, start_time_s=5.0)
    assert res.detection_frame == 9
    np.testing.assert_allclose(res.table["time_s"][9], 5.09)
    # onset extrapolated to length 0: 2.5 frames before the drawn shadow appears
    assert 6 <= res.nucleation_frame <= 8, res.message


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"mm_per_px": 0.0, "fps": 50.0}, "mm_per_px must be positive"),
        ({"mm_per_px": 0.2, "fps": -1.0}, "fps must be positive"),
    ],
    ids=["scale", "fps"],
)
def test_bad_parameters(kw, match):
    with pytest.raises(ExperimentError, match=match):
        analyse_frames([np.zeros(SHAPE)], **kw)


def test_tilted_camera_length_along_z():
    """A record rotated by 20 deg: with the raster line's direction, length and
    centroid are those of the upright record."""
    rng = np.random.default_rng(25)
    frames, masks = _record(rng, n=30, k0=5, noise=0.005)
    angle = 20.0
    centre = ((SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2)
    rot = cv2.getRotationMatrix2D(centre, angle, 1.0)  # counter-clockwise on screen
    pad = [
        cv2.warpAffine(
            f.astype(np.float32),
            rot,
            SHAPE[::-1],
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        for f in frames
    ]
    a = np.radians(angle)
    line = [[0.0, 0.0], [np.cos(a), -np.sin(a)]]  # image x axis after the rotation
    upright = analyse_frames(frames, mm_per_px=1.0, fps=50.0)
    tilted = analyse_frames(pad, mm_per_px=1.0, fps=50.0, line_px=line)
    assert tilted.detection_frame == upright.detection_frame == 5
    assert abs(tilted.nucleation_frame - upright.nucleation_frame) <= 1
    late = slice(20, None)
    for key, tol in (
        ("length_mm", 2.0),
        ("centroid_x_mm", 0.5),
        ("centroid_z_mm", 0.5),
    ):
        np.testing.assert_allclose(
            tilted.table[key][late], upright.table[key][late], atol=tol, err_msg=key
        )


@pytest.mark.parametrize(
    ("t0", "c", "n"),
    [(0.013, 0.05, 12), (-0.031, 0.0, 8), (0.0, 0.12, 20)],
    ids=["lag2.5frames", "no-lag", "lag6frames"],
)
def test_growth_onset_recovers_the_lens_model_exactly(t0, c, n):
    # L_d = v sqrt((t - t0)(t - t0 - c)) sampled at 50 fps from the first frame
    # after t0 + c: onset, speed and lag exactly. At c = 0 (a bound) the model is
    # v (tau - c / 2) to first order, so t0 and c are told apart only by the
    # curvature: there the solver stops within ~1e-4 s (0.005 frames).
    v, fps = 120.0, 50.0
    t = np.ceil((t0 + c) * fps + 1e-6) / fps + np.arange(n) / fps
    length = v * np.sqrt((t - t0) * (t - t0 - c))
    onset, speed, lag, method = growth_onset(t, length)
    assert method == "lens fit"
    atol = 1e-4 if c == 0 else 1e-7
    np.testing.assert_allclose([onset, lag], [t0, c], atol=atol)
    np.testing.assert_allclose(speed, v, rtol=1e-6 if c else 1e-4)


def test_growth_onset_falls_back_to_a_line_then_to_detection():
    t = np.array([0.1, 0.12, 0.14])
    onset, speed, lag, method = growth_onset(t, 50.0 * (t - 0.07))
    assert method == "line fit" and lag == 0.0
    np.testing.assert_allclose([onset, speed], [0.07, 50.0])
    onset, speed, _, method = growth_onset(t[:1], np.array([3.0]))
    assert method == "detection" and onset == 0.1 and np.isnan(speed)


def _lens_record(rng, t0_frames, fps, n=40, v_px=3.0, w_px=0.4, blur=1.0):
    """Frames of a lens-shaped shadow growing from nothing at frame t0_frames:
    length v_px (k - t0) px, width w_px (k - t0) px (half-width (W/2)(1 - (2z/L)^2)),
    inside the caustic of :func:`_scene`, blurred by ``blur`` px, noise 0.01."""
    h, w = SHAPE
    v, u = np.mgrid[0:h, 0:w].astype(float)
    bg, _ = _scene(0, 0)
    frames = []
    for k in range(n):
        tau = max(k - t0_frames, 0.0)
        length, width = min(v_px * tau, 60.0), min(w_px * tau, 8.0)
        img = bg.copy()
        if length > 0:
            z = v - V0
            half = 0.5 * width * (1 - (2 * z / length) ** 2)
            dark = (np.abs(z) < 0.5 * length) & (np.abs(u - U0) < half)
            img = np.where(dark, 0.06, img)
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), blur)
        frames.append(np.clip(img + rng.normal(0, 0.01, img.shape), 0, 1))
    return frames


@pytest.mark.parametrize("t0_frames", [8.3, 10.0, 11.7], ids=["t8.3", "t10", "t11.7"])
def test_nucleation_frame_is_the_onset_not_the_detection(t0_frames):
    # A self-similar lens-shaped shadow becomes detectable only once it is ~2 px
    # wide, several frames after its onset; the fitted onset and the nucleation
    # frame are within the 2 frames of the drawn ones (the first frame after
    # the onset), while the detection frame lags by 3 or more
    rng = np.random.default_rng(26)
    fps = 100.0
    res = analyse_frames(_lens_record(rng, t0_frames, fps), mm_per_px=0.2, fps=fps)
    assert res.success, res.message
    want = int(np.floor(t0_frames)) + 1
    assert res.detection_frame - want >= 3, res.message
    np.testing.assert_allclose(res.nucleation_time_s * fps, t0_frames, atol=2.0)
    assert abs(res.nucleation_frame - want) <= 2, res.message


def test_a_shadow_slowing_from_its_first_frame_nucleates_when_seen():
    # first seen 5 mm long and slowing at once (the bundled sample's growth):
    # nothing was hidden below the resolution, the onset is the detection
    t = 12 / 50 + np.arange(8) / 50
    length = 5.0 + 16.0 * (1 - np.exp(-np.arange(8) / 3.0))
    onset, speed, lag, method = growth_onset(t, length)
    assert method == "detection" and lag == 0.0
    assert onset == t[0] and speed > 0
