"""Caustic features: shadow width, peaks, scale-free decision, formation, vanishing."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from synthetic_video import (
    caustic_profile,
    frame_from_profile,
    shadow_width_mm,
    steps_table,
    write_pngs,
    write_video,
)

from analysis.caustic import (
    assign_frames,
    caustic_events,
    raster_history,
    reference_profile,
)
from analysis.errors import ExperimentError
from analysis.raster import extract_raster
from analysis.shadow import (
    ShadowCriteria,
    quantization_step,
    shadow_features,
    shadow_table,
)


@pytest.mark.parametrize(
    ("peak_mm", "sigma_mm"),
    [(1.5, 0.3), (0.8, 0.15), (2.5, 0.4)],
    ids=["w2.3mm", "w1.25mm", "w4.06mm"],
)
def test_width_and_peaks_converge_with_sampling(peak_mm, sigma_mm):
    """Noise-free profiles: width and peak errors fall at least as dx**1.5."""
    steps = np.array([0.08, 0.04, 0.02, 0.01]) * sigma_mm / 0.3
    width_err, peak_err = [], []
    for dx in steps:
        # Grid offset from the peaks so that no sample sits on a peak.
        x = np.arange(-6.0, 6.0, dx) + 0.37 * dx
        f = shadow_features(
            caustic_profile(x, shadow=True, peak_mm=peak_mm, peak_sigma_mm=sigma_mm), x
        )
        assert f["shows_shadow"]
        width_err.append(abs(f["width_mm"] - shadow_width_mm(peak_mm, sigma_mm)))
        peak_err.append(
            max(abs(f["left_peak_mm"] + peak_mm), abs(f["right_peak_mm"] - peak_mm))
        )
    for name, err in (("width", width_err), ("peaks", peak_err)):
        rate = np.polyfit(np.log(steps), np.log(err), 1)[0]
        assert rate >= 1.5, f"{name} error {err} converges at rate {rate:.2f} < 1.5"
        assert err[-1] < 1e-3 * sigma_mm, f"{name} error {err[-1]:.2e} mm"


def test_decision_and_features_are_scale_free():
    rng = np.random.default_rng(11)
    x = np.arange(-8.0, 8.0, 0.05)
    base = caustic_profile(x, shadow=True, height=0.5, background=0.04)
    noisy = base + rng.normal(0, 0.01, x.size)
    ref = shadow_features(noisy, x)
    for gain in (0.02, 0.3, 7.0):
        f = shadow_features(gain * noisy, x)
        for key in (
            "width_mm",
            "left_peak_mm",
            "right_peak_mm",
            "contrast",
            "significance",
        ):
            np.testing.assert_allclose(f[key], ref[key], rtol=1e-9, err_msg=key)
        assert f["shows_shadow"] == ref["shows_shadow"] is True


def test_no_false_shadow_on_noisy_single_band():
    rng = np.random.default_rng(12)
    x = np.arange(-10.0, 10.0, 0.15)
    false = []
    for k in range(200):
        gain = rng.uniform(0.05, 1.0)
        snr = rng.uniform(5.0, 100.0)  # band height over noise
        p = caustic_profile(x, shadow=False, band_sigma_mm=rng.uniform(0.8, 3.0))
        p = gain * (p + rng.normal(0, 0.6 / snr, x.size))
        if shadow_features(p, x)["shows_shadow"]:
            false.append(k)
    assert false == []


def test_shadow_detected_down_to_low_snr():
    rng = np.random.default_rng(13)
    x = np.arange(-10.0, 10.0, 0.15)
    missed = []
    for k in range(200):
        snr = rng.uniform(20.0, 100.0)
        p = caustic_profile(
            x, shadow=True, peak_mm=rng.uniform(0.5, 2.0), peak_sigma_mm=0.2
        )
        p = p + rng.normal(0, 0.6 / snr, x.size)
        if not shadow_features(p, x)["shows_shadow"]:
            missed.append(k)
    assert missed == []


def _experiment(tmp_path, rng):
    """Two cycles of steps 15.0 -> 13.0 -> 15.0 mm; shadow from 13.8 on loading until
    14.6 on unloading (first frame without it). One frame per dwell, plus frames
    during moves that show a shadow and must be ignored."""
    down = np.round(np.arange(15.0, 12.99, -0.2), 6)
    up = down[::-1][1:]
    gaps = np.r_[down, up, down[1:], up]
    cycles = np.r_[np.zeros(down.size + up.size), np.ones(down.size - 1 + up.size)]
    steps = steps_table(gaps, cycles.astype(int))
    shows, times, widths = [], [], []
    for _, s in steps.iterrows():
        loading = s["branch"] == "loading"
        on = s["gap_mm"] <= 13.8 + 1e-9 if loading else s["gap_mm"] < 14.6 - 1e-9
        shows.append(bool(on))
        times.append(s["move_end_s"] + 30.0)
        widths.append(0.3 + 0.8 * (15.0 - s["gap_mm"]) / 2.0)
    # Frames taken while the plates move: a shadow that must not count.
    move_frames = steps["move_start_s"].to_numpy()[[3, 30]] + 0.5
    axis, mm_per_px, shape = (80.0, 60.0), 0.05, (60, 160)
    frames, frame_times, truth = [], [], []
    for t, on, w in sorted(
        [
            *zip(times, shows, widths, strict=True),
            *[(t, True, 1.0) for t in move_frames],
        ]
    ):
        sigma = 0.12
        peak = w / 2 + sigma * np.sqrt(2 * np.log(2))
        gain = rng.uniform(0.3, 1.0)  # exposure changes between frames

        def prof(x, on=on, peak=peak, gain=gain, sigma=sigma):
            return gain * caustic_profile(
                x, shadow=on, peak_mm=peak, peak_sigma_mm=sigma, band_sigma_mm=1.2
            )

        frames.append(
            frame_from_profile(prof, shape, axis, mm_per_px, rng=rng, noise=0.01)
        )
        frame_times.append(t)
        truth.append((on, w))
    path = write_video(tmp_path / "caustic.avi", frames, "MJPG")
    return path, steps, np.array(frame_times), truth, axis, mm_per_px, move_frames


def test_formation_and_vanishing_steps_from_a_video(tmp_path):
    rng = np.random.default_rng(14)
    path, steps, times, truth, axis, mm_per_px, move_t = _experiment(tmp_path, rng)
    r = extract_raster(path, [[2, 30], [157, 30]], axis, mm_per_px)
    table = shadow_table(r.profiles, r.x_mm)
    np.testing.assert_array_equal(table["shows_shadow"], [t[0] for t in truth])
    on = table["shows_shadow"].to_numpy()
    want_w = np.array([t[1] for t in truth])[on]
    # MJPG and noise: width within a pixel, peaks symmetric within a pixel.
    np.testing.assert_allclose(table["width_mm"][on], want_w, atol=mm_per_px)
    np.testing.assert_allclose(table["center_mm"][on], 0.0, atol=mm_per_px)
    frames = assign_frames(times, steps)
    in_move = np.isin(times, move_t)
    assert (frames["step"][in_move] == -1).all()
    assert frames["gap_mm"][in_move].isna().all()
    events = caustic_events(table["shows_shadow"], frames)
    np.testing.assert_array_equal(events["cycle"], [0, 1])
    np.testing.assert_allclose(events["formation_gap_mm"], [13.8, 13.8])
    np.testing.assert_allclose(events["vanishing_gap_mm"], [14.6, 14.6])
    assert (events["formation_step"] < events["vanishing_step"]).all()

    hist = raster_history(r.profiles, r.x_mm, frames, steps)
    assert hist.image.shape == (len(steps), r.x_mm.size)
    pd.testing.assert_series_equal(
        hist.steps["gap_mm"], steps["gap_mm"], check_names=False
    )
    assert (hist.steps["n_frames"] == 1).all()


def test_events_without_shadow_or_vanishing():
    steps = steps_table([15.0, 14.8, 14.6, 14.8], [0, 0, 0, 0])
    frames = assign_frames(steps["move_end_s"].to_numpy() + 10.0, steps)
    ev = caustic_events(np.array([False, False, False, False]), frames)
    assert np.isnan(ev["formation_gap_mm"][0]) and ev["formation_step"][0] == -1
    ev = caustic_events(np.array([False, True, True, True]), frames)
    np.testing.assert_allclose(ev["formation_gap_mm"], [14.8])
    assert np.isnan(ev["vanishing_gap_mm"][0])


def test_history_rows_in_cycle_order_with_empty_steps():
    steps = steps_table([15.0, 14.8, 14.6, 14.8, 15.0], [0, 0, 0, 0, 0])
    steps = steps.iloc[[3, 0, 4, 1, 2]]  # any input order
    times = np.array([10.0, 61.0 + 10.0, 4 * 51.0 + 10.0])  # steps 0, 1 and 4
    profiles = np.arange(3)[:, None] * np.ones((3, 5))
    frames = assign_frames(times, steps)
    hist = raster_history(profiles, np.linspace(-1, 1, 5), frames, steps)
    np.testing.assert_array_equal(hist.steps["step"], [0, 1, 2, 3, 4])
    np.testing.assert_allclose(hist.image[[0, 1, 4], 0], [0, 1, 2])
    assert np.isnan(hist.image[[2, 3]]).all()


def test_saturated_peaks_still_show_the_shadow():
    x = np.arange(-6.0, 6.0, 0.05)
    p = caustic_profile(x, shadow=True, peak_mm=1.5, peak_sigma_mm=0.3)
    clipped = np.where(p > 0.5, np.nan, p)  # peak tops saturated -> NaN
    f = shadow_features(clipped, x)
    assert f["shows_shadow"]
    np.testing.assert_allclose(f["center_mm"], 0.0, atol=0.05)
    # The half level now lies between the floor and the saturation level, so the
    # shadow is narrower than the unsaturated one but still brackets the floor.
    assert 0.0 < f["width_mm"] < shadow_width_mm(1.5, 0.3)


def test_search_window_picks_the_dip_near_the_axis():
    x = np.arange(-10.0, 10.0, 0.05)
    near = caustic_profile(x, shadow=True, peak_mm=0.8, peak_sigma_mm=0.15)
    far = caustic_profile(x - 6.0, shadow=True, peak_mm=1.2, peak_sigma_mm=0.15)
    p = np.maximum(near, 1.5 * far - 0.03)  # the far dip is deeper
    wide = shadow_features(p, x)
    narrow = shadow_features(p, x, ShadowCriteria(search_halfwidth_mm=2.0))
    np.testing.assert_allclose(wide["center_mm"], 6.0, atol=0.05)
    np.testing.assert_allclose(narrow["center_mm"], 0.0, atol=0.05)
    np.testing.assert_allclose(
        narrow["width_mm"], shadow_width_mm(0.8, 0.15), atol=0.01
    )


@pytest.mark.parametrize(
    "tilt_deg", [0.0, 17.0, -35.0], ids=["0deg", "17deg", "-35deg"]
)
def test_tilted_raster_line_gives_the_drawn_width(tmp_path, tilt_deg):
    rng = np.random.default_rng(15)
    shape, axis, mm_per_px = (160, 200), (100.0, 80.0), 0.05
    peak, sigma = 1.0, 0.12

    def prof(x):
        return caustic_profile(x, shadow=True, peak_mm=peak, peak_sigma_mm=sigma)

    frames = [
        frame_from_profile(
            prof,
            shape,
            axis,
            mm_per_px,
            rng=rng,
            noise=0.01,
            dtype=np.uint16,
            tilt_deg=tilt_deg,
        )
        for _ in range(3)
    ]
    path = write_video(tmp_path / "tilted.avi", frames, "FFV1")
    t = np.radians(tilt_deg)
    d = 80.0 * np.array([np.cos(t), np.sin(t)])
    line = [list(np.array(axis) - d), list(np.array(axis) + d)]
    r = extract_raster(path, line, axis, mm_per_px)
    table = shadow_table(r.profiles, r.x_mm)
    assert table["shows_shadow"].all()
    np.testing.assert_allclose(
        table["width_mm"], shadow_width_mm(peak, sigma), atol=0.2 * mm_per_px
    )
    np.testing.assert_allclose(table["left_peak_mm"], -peak, atol=0.2 * mm_per_px)
    np.testing.assert_allclose(table["right_peak_mm"], peak, atol=0.2 * mm_per_px)


def test_settle_time_excludes_early_frames():
    steps = steps_table([15.0, 14.8], [0, 0])
    end = steps["move_end_s"].to_numpy()
    times = np.array([end[0] + 1.0, end[0] + 20.0, end[1] + 2.0])
    frames = assign_frames(times, steps, settle_s=5.0)
    np.testing.assert_array_equal(frames["step"], [-1, 0, -1])
    frames = assign_frames(times, steps)
    np.testing.assert_array_equal(frames["step"], [0, 0, 1])


@pytest.mark.parametrize(
    ("level_max", "gamma", "n"),
    [(255.0, 1.0, 6), (255.0, 1.8, 6), (4095.0, 1.0, 100), (65535.0, 2.2, 3000)],
    ids=["8bit-g1", "8bit-g1.8", "12bit-g1", "16bit-g2.2"],
)
def test_quantization_step_is_one_recorded_level(level_max, gamma, n):
    # exactly the linear difference between recorded values n and n + 1, anywhere in
    # the level's interval
    want = ((n + 1) / level_max) ** gamma - (n / level_max) ** gamma
    for frac in (0.0, 0.3, 0.99):
        inside = ((n + frac) / level_max) ** gamma
        np.testing.assert_allclose(
            quantization_step(inside, level_max, gamma), want, rtol=1e-9
        )


def _mjpg_like(p: np.ndarray, gamma: float, rng: np.random.Generator) -> np.ndarray:
    """8-bit record of a linear profile whose dark part the codec flattened.

    Recorded values ``round(255 p ** (1 / gamma))``; below a quarter of full scale
    (the background) every sample takes the background's level, except a bump of
    2 levels over 0.6 mm at x = -8 mm (the codec's blocks); the bright band keeps a
    +-1 level dither. Returned linearized, ``(n / 255) ** gamma``.
    """
    n = np.round(255.0 * p ** (1.0 / gamma))
    dark = n < 0.25 * 255
    bright = ~dark
    n[bright] += rng.integers(-1, 2, int(bright.sum()))
    n[dark] = np.median(n[dark])
    return (np.clip(n, 0, 255) / 255.0) ** gamma


@pytest.mark.parametrize("gamma", [1.0, 1.8], ids=["gamma1", "gamma1.8"])
def test_codec_flattened_background_bump_is_no_shadow(gamma):
    # The twins' MJPG bug: a flat (noise-free) dark background makes the median
    # |diff| noise ~0, a 2-level bump 8 mm off axis becomes a "caustic peak" and its
    # dip against the laser band passed as a shadow (contrast ~1 against the bump).
    rng = np.random.default_rng(21)
    x = np.arange(-14.0, 14.0, 0.09)
    band = caustic_profile(x, shadow=False, band_sigma_mm=1.5, background=0.025)
    rec = _mjpg_like(band, gamma, rng)
    n_bg = np.round(255.0 * 0.025 ** (1.0 / gamma))
    bump = np.abs(x + 8.0) <= 0.3
    rec[bump] = ((n_bg + 2.0) / 255.0) ** gamma
    crit = ShadowCriteria(level_max=255.0, gamma=gamma)
    f = shadow_features(rec, x, crit)
    assert not f["shows_shadow"], f
    # without the quantization floor the contrast test alone rejects it: the dip is
    # a few levels against the whole caustic band
    g = shadow_features(rec, x)
    assert not g["shows_shadow"], g
    assert g["contrast"] < 0.1, g
    # the same record with a true shadow (two caustic peaks at +-1.2 mm) shows it,
    # with the exact width of the drawn profile within a sample
    sh = caustic_profile(x, shadow=True, background=0.025)
    f = shadow_features(_mjpg_like(sh, gamma, rng), x, crit)
    assert f["shows_shadow"], f
    np.testing.assert_allclose(f["width_mm"], shadow_width_mm(1.2, 0.3), atol=0.09)


def test_contrast_is_against_the_brightest_caustic_light():
    # two noise bumps flanking a dip far off the axis, beside a bright laser band:
    # depth / (smaller flank - background) would be ~1; against the band it is the
    # exact ratio of the drawn heights
    x = np.arange(-14.0, 14.0, 0.05)
    p = caustic_profile(x, shadow=False, band_sigma_mm=1.0, background=0.02)
    g = lambda c: 0.01 * np.exp(-0.5 * ((x - c) / 0.2) ** 2)  # noqa: E731
    p = p + g(-9.0) + g(-7.0)
    f = shadow_features(p, x)
    assert not f["shows_shadow"]
    # depth ~ 0.01 (the bumps over the flat floor), height = 0.6 (the band)
    np.testing.assert_allclose(f["contrast"], 0.01 / 0.6, rtol=0.02)


# ------------------------------------------------ against the unshadowed reference
QUARTIC_HALF = np.log(2.0) ** 0.25  # 1 - exp(-(u / w)**4) = 1/2 at u = 0.9124 w


def _sheet(x, centre=1.0, sigma=1.2, height=0.6, background=0.03):
    """Unshadowed laser sheet on the screen, centred off the fold's axis."""
    return background + height * np.exp(-0.5 * ((x - centre) / sigma) ** 2)


def _shadowed(x, sheet, x0, w, flanks=("right",), q=0.1, gap=0.3, background=0.03):
    """``sheet(x)`` with a quartic band of half-width ``w`` at ``x0`` whose missing
    light lands in Gaussian flank(s) of width ``q`` ``gap`` beyond the band: the band's
    transmission crosses 1/2 at ``x0 +- QUARTIC_HALF w`` (flanks far enough not to
    move it)."""

    def band(u):
        return np.exp(-(((u - x0) / w) ** 4))

    fine = np.linspace(x0 - 4 * w, x0 + 4 * w, 4001)
    missing = np.trapezoid((sheet(fine) - background) * band(fine), fine)
    out = background + (sheet(x) - background) * (1 - band(x))
    for side in flanks:
        c = x0 + (w + gap if side == "right" else -w - gap)
        g = np.exp(-0.5 * ((x - c) / q) ** 2) / (q * np.sqrt(2 * np.pi))
        out = out + missing / len(flanks) * g
    return out


def test_one_flank_shadow_is_found_against_the_reference():
    """The sheet 1.4 mm beside the fold: all the deflected light lands on one side.
    Known band edges (transmission 1/2) and flank position; without the reference the
    dim side looks like the sheet's own edge and the shadow is missed."""
    rng = np.random.default_rng(31)
    x = np.arange(-8.0, 8.0, 0.02)
    ref = _sheet(x)
    x0, w = -0.4, 0.5
    frame = _shadowed(x, _sheet, x0, w) + rng.normal(0, 0.002, x.size)
    ref_noisy = ref + rng.normal(0, 0.002, x.size)
    f = shadow_features(frame, x, reference=ref_noisy)
    assert f["shows_shadow"], f
    assert f["n_flanks"] == 1 and np.isnan(f["left_peak_mm"]), f
    np.testing.assert_allclose(f["right_peak_mm"], x0 + w + 0.3, atol=0.03)
    np.testing.assert_allclose(f["center_mm"], x0, atol=0.01)
    np.testing.assert_allclose(f["width_mm"], 2 * QUARTIC_HALF * w, atol=0.02)
    assert not shadow_features(frame, x)["shows_shadow"]


@pytest.mark.parametrize(
    "case", ["unshadowed", "dimmer", "absorbing-speck", "broadened"], ids=str
)
def test_no_shadow_without_deflected_light(case):
    """No band, a uniformly dimmer frame, a dark band with no light beside it (a
    speck on the screen), or the same sheet 2.4 times wider (the smooth lens changed
    with the gap: its centre below half the reference, its wings brighter, but no
    dip): none is a sulcus shadow."""
    rng = np.random.default_rng(32)
    x = np.arange(-8.0, 8.0, 0.02)

    def sheet(u):
        return _sheet(u, centre=0.3)

    ref = sheet(x)
    frame = {
        "unshadowed": ref,
        "dimmer": 0.03 + 0.4 * (ref - 0.03),
        "absorbing-speck": _shadowed(x, sheet, 0.0, 0.6, flanks=()),
        "broadened": _sheet(x, centre=0.3, sigma=2.4 * 1.2, height=0.6 / 2.4),
    }[case] + rng.normal(0, 0.002, x.size)
    f = shadow_features(frame, x, reference=ref + rng.normal(0, 0.002, x.size))
    assert not f["shows_shadow"], f
    if case == "broadened":  # a band by transmission alone, with no flank
        assert f["n_flanks"] == 0 and f["contrast"] > 0.5, f
    if case == "absorbing-speck":
        assert f["n_flanks"] == 0
        np.testing.assert_allclose(f["width_mm"], 2 * QUARTIC_HALF * 0.6, atol=0.02)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16], ids=["8bit", "16bit"])
def test_tilted_raster_line_and_off_axis_laser(tmp_path, dtype):
    """The screen's sheet along the image rows, the raster line drawn 4 degrees off
    them, the laser 1.2 mm beside the fold (one flank bright): along the line every
    length is the screen's over cos(4 deg). Frames 0 and 1 are unshadowed (the
    reference), 2..5 shadowed with known half-widths."""
    rng = np.random.default_rng(33)
    shape, axis, mm_per_px = (120, 240), (120.0, 60.0), 0.05
    tilt = np.radians(4.0)
    x0, widths = -0.3, [0.0, 0.0, 0.45, 0.7, 0.95, 0.6]

    def sheet(u):
        return _sheet(u, centre=x0 + 1.2, sigma=1.0)

    def prof(w):
        return sheet if w == 0 else (lambda u: _shadowed(u, sheet, x0, w))

    frames = [
        frame_from_profile(
            prof(w), shape, axis, mm_per_px, rng=rng, noise=0.004, dtype=dtype
        )
        for w in widths
    ]
    path = write_pngs(tmp_path / "rec", frames)
    d = 100.0 * np.array([np.cos(tilt), np.sin(tilt)])
    line = [list(np.array(axis) - d), list(np.array(axis) + d)]
    r = extract_raster(path, line, axis, mm_per_px)
    level = float(np.iinfo(dtype).max)
    crit = ShadowCriteria(level_max=level)
    table = shadow_table(r.profiles, r.x_mm, crit, reference=r.profiles[0])
    np.testing.assert_array_equal(table["shows_shadow"], [w > 0 for w in widths])
    on = table["shows_shadow"].to_numpy()
    want = 2 * QUARTIC_HALF * np.array(widths)[on] / np.cos(tilt)
    np.testing.assert_allclose(table["width_mm"][on], want, atol=mm_per_px)
    np.testing.assert_allclose(table["center_mm"][on], x0 / np.cos(tilt), atol=0.02)
    assert (table["n_flanks"][on] >= 1).all()


def test_unpadded_frame_names_give_the_formation_and_vanishing_steps(tmp_path):
    """frame_0 ... frame_N (not zero-padded) read in number order: the frames of
    _experiment keep their steps, so formation and vanishing are the known gaps (read
    as text, frame_10 would come before frame_2)."""
    rng = np.random.default_rng(14)
    path, steps, times, truth, axis, mm_per_px, _ = _experiment(tmp_path, rng)
    import cv2

    cap = cv2.VideoCapture(str(path))
    folder = tmp_path / "unpadded"
    folder.mkdir()
    k = 0
    while (got := cap.read())[0]:
        assert cv2.imwrite(str(folder / f"frame_{k}.png"), got[1])
        k += 1
    assert k == len(truth) > 11  # frame_10 sorts before frame_2 as text
    r = extract_raster(folder, [[2, 30], [157, 30]], axis, mm_per_px)
    frames = assign_frames(times, steps)
    # the frames' exposures differ (see _experiment): the two-flank decision alone
    table = shadow_table(r.profiles, r.x_mm)
    events = caustic_events(table["shows_shadow"], frames)
    np.testing.assert_allclose(events["formation_gap_mm"], [13.8, 13.8])
    np.testing.assert_allclose(events["vanishing_gap_mm"], [14.6, 14.6])


def test_reference_is_the_median_of_the_first_dwell():
    steps = steps_table([15.0, 14.8, 14.6], [0, 0, 0])
    end = steps["move_end_s"].to_numpy()
    # a frame during the first move, three in dwell 0 (out of time order), one later
    times = np.array([end[0] + 30.0, end[0] + 10.0, end[0] + 20.0, end[1] + 5.0])
    times = np.r_[times, end[1] - 0.5]  # during the move into step 1
    profiles = np.array([[3.0, 1.0], [1.0, np.nan], [2.0, 5.0], [9.0, 9.0], [7, 7]])
    frames = assign_frames(times, steps)
    ref, used = reference_profile(profiles, frames)
    np.testing.assert_array_equal(sorted(used), [0, 1, 2])
    np.testing.assert_allclose(ref, [2.0, 3.0])  # NaN (saturated) left out
    with pytest.raises(ExperimentError, match="none of the 1 frames lies in a dwell"):
        reference_profile(profiles[:1], assign_frames(np.array([-5.0]), steps))
