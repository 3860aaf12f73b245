"""The horseshoe section: mirroring, bonded fold and slit, labels and families,
rasters (symmetry, pair vs histogram convergence, ledger), raster histories."""

from __future__ import annotations

import numpy as np
import pytest

from optics.errors import OpticsInputError
from optics.geometry import signed_area
from optics.horseshoe import full_section
from optics.render import render_history, render_raster
from optics.scene import (
    LABEL_LEG_END,
    LABEL_SULCUS,
    PolygonBody,
    Scene,
    Slit,
)
from optics.shapes import horseshoe_half
from optics.trace import trace

SHAPES = {
    "smooth": {},
    "notch": {"notch_halfwidth": 0.8, "notch_depth": 0.5},
    "fold": {"fold_depth": 1.0},
    "narrow": {"r_inner": 1.0},
}


def gauss_profile(sigma=0.5, half=1.6, k=161):
    x = np.linspace(-half, half, k)
    return x, np.exp(-0.5 * (x / sigma) ** 2)


@pytest.mark.parametrize("shape", list(SHAPES), ids=list(SHAPES))
def test_mirrored_section_is_symmetric_closed_and_twice_the_half(shape):
    half = horseshoe_half(**SHAPES[shape])
    sec = full_section(half)
    p = sec.polygon
    assert signed_area(p) > 0
    np.testing.assert_allclose(signed_area(p), 2 * abs(signed_area(half)), rtol=1e-12)
    mirrored = p * [-1, 1]
    key = np.lexsort((p[:, 1], p[:, 0]))
    keym = np.lexsort((mirrored[:, 1], mirrored[:, 0]))
    np.testing.assert_allclose(p[key], mirrored[keym], atol=1e-12)
    # the axis is crossed only at the inner point and the outer bottom
    on_axis = np.abs(p[:, 0]) < 1e-12
    assert on_axis.sum() == 2


def test_bonded_fold_has_no_interface_and_the_slit_is_the_fold():
    half = horseshoe_half(fold_depth=1.0)
    bonded = full_section(half, fold="bonded")
    slit = full_section(half, fold="slit")
    assert bonded.slit is None
    np.testing.assert_array_equal(bonded.polygon, slit.polygon)
    np.testing.assert_allclose(slit.slit[:, 0], 0.0, atol=0)
    np.testing.assert_allclose(np.ptp(slit.slit[:, 1]), 1.0, rtol=1e-12)
    np.testing.assert_allclose(slit.fold, 1.0, rtol=1e-12)
    # tip = the first point of the half outline
    np.testing.assert_allclose(slit.slit[-1], half[0], atol=1e-15)


def test_sulcus_labels_follow_the_notch_and_the_fold_shoulder():
    notch = full_section(horseshoe_half(notch_halfwidth=0.8, notch_depth=0.5))
    np.testing.assert_allclose(notch.sulcus_halfwidth, 0.8, rtol=1e-12)
    fold = full_section(horseshoe_half(fold_depth=1.0, shoulder=0.6, n_shoulder=24))
    # the convex shoulder ends within two samples of x = 0.6 (the last shoulder
    # vertex carries the concave kink onto the cylinder)
    assert 0.6 - 2 * 0.6 / 24 - 1e-12 <= fold.sulcus_halfwidth <= 0.6 + 1e-12
    smooth = full_section(horseshoe_half())
    assert smooth.sulcus_halfwidth == 0.0
    assert not np.any(smooth.labels & LABEL_SULCUS)
    assert np.sum((smooth.labels & LABEL_LEG_END) > 0) == 8  # two ends, 4 facets each


@pytest.mark.parametrize(
    ("mutate", "match"),
    [("shift", "x >= 0"), ("first", "first point"), ("touch", "more than one run")],
)
def test_bad_half_sections_are_explained(mutate, match):
    h = horseshoe_half()
    if mutate == "shift":
        h[10, 0] = -0.5
    elif mutate == "first":
        h = np.roll(h, 3, axis=0)
    else:
        h = h.copy()
        k = len(h) - 3
        h[k, 0] = 0.0
    with pytest.raises(OpticsInputError, match=match):
        full_section(h)


@pytest.mark.parametrize(
    ("angle_deg", "event"), [(5.0, 0), (80.0, 2)], ids=["through", "tir"]
)
def test_air_slit_passes_steep_rays_and_totally_reflects_grazing_ones(angle_deg, event):
    sec = full_section(horseshoe_half(fold_depth=1.0), fold="slit")
    sc = Scene(
        bodies=[PolygonBody(sec.polygon, 1.41, labels=sec.labels)],
        slits=[Slit(sec.slit)],
        screen_y=-30,
    )
    y = 0.5 * (sec.slit[0, 1] + sec.slit[-1, 1])
    a = np.deg2rad(angle_deg)  # from the slit normal (the x axis)
    o = np.array([[0.05, y]])
    d = np.array([[-np.cos(a), -np.sin(a)]])
    res = trace(sc, o, d, media=[0], record=True, fresnel="s")
    first = np.flatnonzero(res.interactions["kind"] == 1)
    assert len(first)
    ev = res.interactions["event"][first]
    if event == 2:
        assert set(ev.tolist()) == {2}
        np.testing.assert_allclose(
            res.interactions["d_out"][first[0]], [np.cos(a), -np.sin(a)], atol=1e-14
        )
    else:
        k = first[ev == 0][0]
        np.testing.assert_allclose(res.interactions["d_out"][k], d[0], atol=1e-15)


def test_families_sulcus_lens_and_leg_ends():
    x, i = gauss_profile(sigma=0.8)
    kw = dict(n=1.41, screen_distance_mm=100.0, x_range=(-80, 80, 320), n_rays=800)
    notch = render_raster(
        horseshoe_half(**SHAPES["notch"]), x, i, half_section=True, **kw
    )
    narrow = render_raster(
        horseshoe_half(**SHAPES["narrow"]), x, i, half_section=True, **kw
    )
    smooth = render_raster(horseshoe_half(), x, i, half_section=True, **kw)

    def power(r, fam):
        return np.sum(r.family_irradiance[fam] * np.diff(r.x_edges_mm))

    assert power(notch, "sulcus") > 0 and power(notch, "lens") > 0
    assert power(narrow, "ends") > 0 and power(narrow, "sulcus") == 0
    assert power(smooth, "sulcus") == 0 and power(smooth, "ends") == 0
    np.testing.assert_allclose(
        power(smooth, "lens"), smooth.ledger.transmitted, rtol=1e-12
    )


@pytest.mark.parametrize("fresnel", [None, "unpolarized"], ids=["plain", "fresnel"])
@pytest.mark.parametrize("shape", ["notch", "fold", "narrow"])
def test_flux_ledger_balances_and_the_raster_holds_the_transmitted_power(
    shape, fresnel
):
    x, i = gauss_profile()
    # no pixels given: the raster spans every screen hit
    r = render_raster(
        horseshoe_half(**SHAPES[shape]),
        x,
        i,
        n=1.41,
        screen_distance_mm=50.0,
        n_rays=300,
        half_section=True,
        fresnel=fresnel,
        max_interactions=30,
        min_weight=1e-5,
    )
    led = r.ledger
    np.testing.assert_allclose(led.launched, np.trapezoid(i, x), rtol=1e-3)
    np.testing.assert_allclose(led.accounted, led.launched, rtol=1e-13)
    assert led.leaked == 0.0 and r.status == "ok"
    np.testing.assert_allclose(r.raster_power, led.transmitted, rtol=1e-12)
    if fresnel:
        assert led.reflected > 0.01 * led.launched


def test_raster_of_a_symmetric_scene_is_symmetric():
    x, i = gauss_profile()
    r = render_raster(
        horseshoe_half(**SHAPES["fold"]),
        x,
        i,
        n=1.41,
        screen_distance_mm=150.0,
        x_range=(-60, 60, 240),
        n_rays=801,
        half_section=True,
    )
    np.testing.assert_allclose(
        r.irradiance, r.irradiance[::-1], rtol=0, atol=1e-9 * r.irradiance.max()
    )


def raster_error(shape, n_rays, method, ref):
    x, i = gauss_profile(sigma=0.5)
    r = render_raster(
        horseshoe_half(**SHAPES[shape]),
        x,
        i,
        n=1.41,
        screen_distance_mm=150.0,
        x_range=(-30, 30, 200),
        n_rays=n_rays,
        half_section=True,
        method=method,
    )
    return np.sum(np.abs(r.irradiance - ref)) / np.sum(np.abs(ref))


@pytest.mark.parametrize("shape", ["smooth", "notch"])
def test_pair_deposition_converges_at_second_order_histogram_at_first(shape):
    x, i = gauss_profile(sigma=0.5)
    ref = render_raster(
        horseshoe_half(**SHAPES[shape]),
        x,
        i,
        n=1.41,
        screen_distance_mm=150.0,
        x_range=(-30, 30, 200),
        n_rays=64000,
        half_section=True,
    ).irradiance
    ns = np.array([500, 1000, 2000, 4000])
    e_pair = [raster_error(shape, n, "pairs", ref) for n in ns]
    e_hist = [raster_error(shape, n, "histogram", ref) for n in ns]
    rate_pair = -np.polyfit(np.log(ns), np.log(e_pair), 1)[0]
    rate_hist = -np.polyfit(np.log(ns), np.log(e_hist), 1)[0]
    assert rate_pair > 1.6, f"pair deposition rate {rate_pair:.2f} ({e_pair})"
    assert rate_hist < 1.4, f"histogram rate {rate_hist:.2f} ({e_hist})"
    assert e_pair[-1] < e_hist[-1] / 10


def test_history_stacks_one_raster_per_state():
    x, i = gauss_profile()
    states = [
        horseshoe_half(notch_halfwidth=0.8, notch_depth=dd) for dd in (0.1, 0.3, 0.5)
    ]
    kw = dict(
        n=1.41,
        screen_distance_mm=150.0,
        x_range=(-40, 40, 100),
        n_rays=400,
        half_section=True,
    )
    calls = []
    hist = render_history(states, x, i, progress=lambda k, n: calls.append(k), **kw)
    arr = np.asarray(hist)
    assert arr.shape == (3, 100)
    assert calls == [1, 2, 3]
    np.testing.assert_array_equal(
        arr[1], render_raster(states[1], x, i, **kw).irradiance
    )
    with pytest.raises(OpticsInputError, match="no geometries"):
        render_history([], x, i, **kw)


def test_plates_absorb_the_light_that_misses_the_legs():
    # uniform sheet wider than the horseshoe (outer half-width 8); plates beside it
    x = np.linspace(-8.8, 8.8, 89)
    i = np.ones_like(x)
    plate = np.array([[8.001, -2.0], [9.0, -2.0], [9.0, 8.0], [8.001, 8.0]])
    n_rays = 1761  # spacing 0.01: rays at |x| = 8.00 and 8.01 straddle each gap
    r = render_raster(
        horseshoe_half(),
        x,
        i,
        n=1.41,
        screen_distance_mm=100.0,
        n_rays=n_rays,
        half_section=True,
        opaque=[plate, plate * [-1, 1]],
        refine_levels=0,
        corner_rays=False,
    )
    led = r.ledger
    h = 17.6 / (n_rays - 1)
    # rays with |x| >= 8.01 land on a plate top: 2 (0.79 + h/2) of power
    np.testing.assert_allclose(led.absorbed, 2 * (0.79 + h / 2), rtol=1e-9)
    np.testing.assert_allclose(led.accounted, led.launched, rtol=1e-13)


def test_power_sampling_keeps_the_exact_launched_power():
    from optics.source import make_profile, ray_fan

    x, i = gauss_profile()
    prof = make_profile(x, i)
    for n in (50, 401):
        uni = ray_fan(prof, n, 1.0)
        pw = ray_fan(prof, n, 1.0, sampling="power")
        np.testing.assert_allclose(pw.power, uni.power, rtol=1e-13)
        assert np.all(np.diff(pw.x) > 0)
        # denser in the bright core than the uniform fan
        assert np.sum(np.abs(pw.x) < 0.5) > np.sum(np.abs(uni.x) < 0.5)


def test_history_keeps_the_first_states_screen():
    x, i = gauss_profile()
    states = [horseshoe_half(r_inner=r) for r in (4.0, 3.0)]  # outer bottom moves up
    kw = dict(
        n=1.41,
        screen_distance_mm=100.0,
        x_range=(-40, 40, 50),
        n_rays=200,
        half_section=True,
    )
    hist = render_history(states, x, i, **kw)
    ys = [r.screen_y_mm for r in hist.results]
    np.testing.assert_allclose(ys, [-108.0, -108.0], rtol=1e-12)
    alone = render_raster(states[1], x, i, **kw)
    np.testing.assert_allclose(alone.screen_y_mm, -107.0, rtol=1e-12)


def test_plate_helper_gives_disjoint_plates_in_contact_with_the_legs():
    from optics.horseshoe import plate_polygons

    half = horseshoe_half()  # outer half-width 8 = delta / 2
    plates = plate_polygons(16.0, -2.0, 8.0)
    np.testing.assert_allclose(plates[0][:, 0].min(), 8.0 + 1e-6)
    np.testing.assert_allclose(plates[1], plates[0][::-1] * [-1, 1])
    x, i = gauss_profile()
    r = render_raster(
        half,
        x,
        i,
        n=1.41,
        screen_distance_mm=50.0,
        n_rays=100,
        x_range=(-30, 30, 10),
        half_section=True,
        opaque=plates,
    )
    assert r.ledger.absorbed == 0.0  # the narrow sheet misses the plates
    with pytest.raises(OpticsInputError, match="delta"):
        plate_polygons(0.0, 0.0, 1.0)


@pytest.mark.parametrize("sigma", [0.0, 2e-4], ids=["clean", "noisy"])
def test_sulcus_label_survives_a_fine_noisy_outline(sigma):
    # 2000-point half outline with seeded position noise of 2% of the spacing
    h = horseshoe_half(
        n_arc=800, n_leg=200, fold_depth=0.8, shoulder=0.6, n_shoulder=100, n_fold=40
    )
    rng = np.random.default_rng(5)
    off = np.abs(h[:, 0]) > 1e-12
    h[off] += rng.normal(0.0, sigma, (off.sum(), 2))
    sec = full_section(h)
    assert 0.55 <= sec.sulcus_halfwidth <= 0.61
    smooth = horseshoe_half(n_arc=800, n_leg=200)
    smooth[np.abs(smooth[:, 0]) > 1e-12] += rng.normal(
        0.0, sigma, (int(np.sum(np.abs(smooth[:, 0]) > 1e-12)), 2)
    )
    assert full_section(smooth).sulcus_halfwidth == 0.0
