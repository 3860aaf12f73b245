"""Bead detection and the scar width profile on synthetic bead images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from analysis.beads import (
    analyse_beads,
    bead_radius,
    detect_beads,
    half_sample_mode,
    local_background,
    scar_width_profile,
)
from analysis.errors import ExperimentError

MM_PER_PX = 0.025
#: Equivalent-disc radius (px) of _render's Gaussian beads of sigma 1 px: sqrt(2) sigma.
BEAD_R_PX = np.sqrt(2.0)


def _render(shape, u, v, rng, sigma=1.0, noise=0.01) -> np.ndarray:
    """Gaussian beads (amplitudes 0.4-0.8) on a 0.1 background with pixel noise."""
    img = np.full(shape, 0.1)
    amp = rng.uniform(0.4, 0.8, u.size)
    for uu, vv, a in zip(u, v, amp, strict=True):
        i0, i1 = int(max(uu - 5, 0)), int(min(uu + 6, shape[1]))
        j0, j1 = int(max(vv - 5, 0)), int(min(vv + 6, shape[0]))
        jj, ii = np.mgrid[j0:j1, i0:i1]
        img[j0:j1, i0:i1] += a * np.exp(
            -((ii - uu) ** 2 + (jj - vv) ** 2) / (2 * sigma**2)
        )
    return img + rng.normal(0, noise, shape)


def test_detector_finds_isolated_beads_exactly():
    rng = np.random.default_rng(31)
    shape = (200, 240)
    gu, gv = np.meshgrid(np.arange(12, 230, 11.0), np.arange(12, 190, 11.0))
    u = gu.ravel() + rng.uniform(-0.5, 0.5, gu.size)
    v = gv.ravel() + rng.uniform(-0.5, 0.5, gv.size)
    beads = detect_beads(_render(shape, u, v, rng))
    assert len(beads) == u.size
    # Match each true bead to its nearest detection.
    d = np.hypot(
        beads["u_px"].to_numpy()[:, None] - u, beads["v_px"].to_numpy()[:, None] - v
    )
    np.testing.assert_allclose(d.min(axis=0), 0.0, atol=0.15)


def test_detector_ignores_pure_noise():
    rng = np.random.default_rng(32)
    img = 0.1 + rng.normal(0, 0.01, (300, 300))
    assert len(detect_beads(img)) == 0


def _width_mm(z_mm):
    return np.clip(1.0 * (1.0 - (z_mm / 8.0) ** 2), 0.0, None)


def _scar_image(rng, density=0.02, tilt_deg=1.0, shape=(800, 300)):
    h, w = shape
    n = rng.poisson(density * h * w)
    u = rng.uniform(0, w - 1, n)
    v = rng.uniform(0, h - 1, n)
    zc = (h - 1) / 2
    z_mm = (v - zc) * MM_PER_PX
    centre = (w - 1) / 2 + np.tan(np.radians(tilt_deg)) * (v - zc)
    # Bead centres are swept out of the band |u - centre| < width / 2: the band of
    # bead centres, measured with bead_radius_px=0 (the bead-free scar, one radius
    # narrower on each side, is tested below).
    keep = np.abs(u - centre) * MM_PER_PX >= _width_mm(z_mm) / 2
    return _render(shape, u[keep], v[keep], rng), density


@pytest.mark.parametrize("tilt_deg", [0.0, 1.5], ids=["straight", "tilted-1.5deg"])
def test_scar_width_profile_within_counting_error(tilt_deg):
    rng = np.random.default_rng(33)
    img, density = _scar_image(rng, tilt_deg=tilt_deg)
    res = scar_width_profile(
        img, MM_PER_PX, window_mm=2.0, step_mm=0.5, bead_radius_px=0.0
    )
    np.testing.assert_allclose(res.tilt_deg, tilt_deg, atol=0.3)
    tab = res.table.set_index("z_mm")
    # The flat middle of the scar, where the width changes little along a window.
    z = np.arange(-2.0, 2.01, 0.5)
    got = tab.loc[z, "width_mm"].to_numpy()
    want = _width_mm(z)
    # Ideal counting limit: each hard edge is known to one bead spacing 1 / (rho H) px;
    # the estimator scatters about twice that (strays allowed for, spacing correction).
    rho_h = density * 2.0 / MM_PER_PX
    sigma_mm = np.sqrt(2.0) / rho_h * MM_PER_PX
    err = got - want
    assert abs(err.mean()) < sigma_mm, f"biased: mean error {err.mean():.3f} mm"
    assert np.abs(err).max() < 5 * sigma_mm, f"errors {np.round(err, 3)} mm"


def test_horizontal_scar_matches_vertical():
    rng = np.random.default_rng(34)
    img, _ = _scar_image(rng)
    vert = scar_width_profile(img, MM_PER_PX)
    horiz = scar_width_profile(img.T.copy(), MM_PER_PX, scar_direction="horizontal")
    assert (vert.table["width_mm"] > 0).sum() >= 20
    np.testing.assert_allclose(
        horiz.table["width_mm"], vert.table["width_mm"], atol=1e-6
    )


def test_bead_png_16bit(tmp_path):
    rng = np.random.default_rng(35)
    img, _ = _scar_image(rng)
    path = tmp_path / "beads.png"
    cv2.imwrite(str(path), np.round(np.clip(img, 0, 1) * 65535).astype(np.uint16))
    res = analyse_beads(path, MM_PER_PX, bead_radius_px=0.0)
    centre = res.table.set_index("z_mm").loc[0.0, "width_mm"]
    np.testing.assert_allclose(centre, 1.0, rtol=0.1)


def test_bad_input(tmp_path):
    with pytest.raises(ExperimentError, match="beads.png: file not found"):
        analyse_beads(tmp_path / "beads.png", MM_PER_PX)
    img = np.zeros((50, 50))
    with pytest.raises(ExperimentError, match="scar_direction 'diagonal'"):
        scar_width_profile(img, MM_PER_PX, scar_direction="diagonal")
    with pytest.raises(ExperimentError, match="only 0 beads detected"):
        scar_width_profile(img, MM_PER_PX)


def test_half_sample_mode_finds_the_background_under_many_beads():
    # 60 % of the pixels are background N(10, 1), 40 % bead light spread over
    # 10..200: the median moves into the beads (~10.9), the mode stays at 10
    rng = np.random.default_rng(36)
    bg = rng.normal(10.0, 1.0, 6000)
    beads = 10.0 + rng.uniform(0.0, 190.0, 4000)
    v = np.r_[bg, beads]
    assert np.median(v) > 10.5
    # the half-sample mode converges slowly (its error on 10^4 samples is a few
    # tenths of sigma); half a sigma is far from the median's bias
    np.testing.assert_allclose(half_sample_mode(v), 10.0, atol=0.5)


def test_local_background_follows_a_lighting_gradient():
    # the twin's illumination 40 + 15 u/w + 10 cos(pi v/h) under noise 6 and dense
    # beads, smoothed as detect_beads does (Gaussian of 1 px: the noise becomes
    # 6 / (2 sqrt(pi)) = 1.69): background within 1.5 noise sigma everywhere and
    # 0.5 sigma typically (a global median is off by up to ~20 levels), noise within
    # 10 %
    rng = np.random.default_rng(37)
    h, w = 600, 400
    vv, uu = np.mgrid[0:h, 0:w]
    light = 40 + 15 * uu / w + 10 * np.cos(np.pi * vv / h)
    n = rng.poisson(0.012 * h * w)
    u, v = rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)
    spots = _render((h, w), u, v, rng, sigma=1.33, noise=0.0) - 0.1
    img = light + 170 * spots + rng.normal(0, 6.0, (h, w))
    smooth = cv2.GaussianBlur(img, (0, 0), 1.0)
    b, s = local_background(smooth, 32)
    inner = (slice(32, h - 32), slice(32, w - 32))
    sigma = 6.0 / (2 * np.sqrt(np.pi))
    np.testing.assert_allclose(b[inner], light[inner], atol=1.5 * sigma)
    assert np.median(np.abs(b - light)[inner]) <= 0.5 * sigma
    np.testing.assert_allclose(np.median(s[inner]), sigma, rtol=0.1)


@pytest.mark.parametrize(
    ("sigma", "density"),
    [(1.0, 0.004), (1.33, 0.012), (2.0, 0.012)],
    ids=["r1.4-sparse", "r1.9-dense", "r2.8-dense"],
)
def test_detector_finds_most_beads_under_uneven_light(sigma, density):
    # Gaussian beads of amplitude 170 grey levels on the twin's uneven illumination:
    # at least half found (overlapping beads merge), and the equivalent-disc radius
    # sqrt(2) sigma measured within 10 % where beads are sparse, 25 % where dense
    rng = np.random.default_rng(38)
    h, w = 500, 400
    vv, uu = np.mgrid[0:h, 0:w]
    light = 40 + 15 * uu / w + 10 * np.cos(np.pi * vv / h)
    n = rng.poisson(density * h * w)
    u, v = rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)
    spots = np.zeros((h, w))
    for uu0, vv0 in zip(u, v, strict=True):
        i0, i1 = int(max(uu0 - 8, 0)), int(min(uu0 + 9, w))
        j0, j1 = int(max(vv0 - 8, 0)), int(min(vv0 + 9, h))
        jj, ii = np.mgrid[j0:j1, i0:i1]
        spots[j0:j1, i0:i1] += np.exp(
            -((ii - uu0) ** 2 + (jj - vv0) ** 2) / (2 * sigma**2)
        )
    img = np.round(light + 170 * np.clip(spots, 0, 1.3) + rng.normal(0, 6.0, (h, w)))
    found = detect_beads(np.clip(img, 0, 255))
    assert len(found) >= 0.5 * n, f"{len(found)} of {n} beads"
    r = bead_radius(img, found)
    tol = 0.1 if density < 0.01 else 0.25
    np.testing.assert_allclose(r, np.sqrt(2) * sigma, rtol=tol)


def test_scar_width_is_the_bead_free_band():
    # the same beads with centres swept out of |u - c| < w / 2 + R: the default
    # (radius measured) equals the centre band minus 2 R exactly, and it recovers
    # the drawn bead-free width at the flat middle to the counting error
    rng = np.random.default_rng(33)
    img, _ = _scar_image(rng)
    r = bead_radius(img, detect_beads(img))
    np.testing.assert_allclose(r, np.sqrt(2.0), rtol=0.05)
    centres = scar_width_profile(img, MM_PER_PX, bead_radius_px=0.0).table
    scar = scar_width_profile(img, MM_PER_PX).table
    pos = centres["width_mm"].to_numpy() > 2 * r * MM_PER_PX
    np.testing.assert_allclose(
        scar["width_mm"].to_numpy()[pos],
        centres["width_mm"].to_numpy()[pos] - 2 * r * MM_PER_PX,
        rtol=1e-12,
    )


def test_a_field_without_scar_has_no_stripe():
    rng = np.random.default_rng(39)
    h, w = 600, 300
    n = rng.poisson(0.01 * h * w)
    img = _render((h, w), rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n), rng)
    with pytest.raises(ExperimentError, match="no bead-depleted stripe found"):
        scar_width_profile(img, MM_PER_PX)


def test_a_narrow_lens_shaped_scar_is_found():
    # A scar 0.4 mm wide at its middle tapering to its tips (the twin's lens,
    # w(z) = w_max (1 - (z / z_e)^2)^0.75 over 93 % of the length), tilted by
    # 2.5 deg: averaged over the image (smoothed as scar_width_profile does) the
    # density across it never falls to half its median (the old locating rule), but
    # its dip is many counting sigmas deep: the scar is located (tilt, centre line)
    # and a significant band found along its middle
    rng = np.random.default_rng(40)
    h, w = 900, 300
    n = rng.poisson(0.01 * h * w)
    u, v = rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)
    z_e = 0.93 * (h * MM_PER_PX) / 2
    z = (v - (h - 1) / 2) * MM_PER_PX
    width = 0.4 * np.clip(1 - (z / z_e) ** 2, 0, None) ** 0.75
    centre = (w - 1) / 2 + np.tan(np.radians(2.5)) * (v - (h - 1) / 2)
    keep = np.abs(u - centre) * MM_PER_PX >= width / 2 + BEAD_R_PX * MM_PER_PX
    img = _render((h, w), u[keep], v[keep], rng)
    cols = np.bincount(np.round(u[keep]).astype(int), minlength=w)
    prof = gaussian_filter1d(cols / h, 6.0, mode="nearest")
    assert prof.min() > 0.5 * np.median(prof)
    res = scar_width_profile(img, MM_PER_PX)
    np.testing.assert_allclose(res.tilt_deg, 2.5, atol=0.3)
    np.testing.assert_allclose(res.center_mm, 0.0, atol=2 * MM_PER_PX)
    middle = res.table[np.abs(res.table["z_mm"]) <= 5.0]
    assert (middle["width_mm"] > 0).all(), middle
