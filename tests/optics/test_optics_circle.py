"""Exact checks on a refracting circular cylinder (radius R, index n, in air).

A ray at height h (|h| < R) travelling down enters at incidence θ1 = asin(h/R),
refracts to θ2 = asin(h/(nR)), leaves deviated by δ = 2(θ1 - θ2) and, by symmetry,
at distance |h| from the centre; it crosses the axis at D(h) = h / sin δ below the
centre, whose paraxial limit is the focus f = nR / (2(n - 1)) (1.7195 R at n = 1.41).
The exit lines n(φ)·X = h with φ = -δ(h) have the envelope (caustic)
X = h n + (1/φ'(h)) n⊥, φ' = -δ' = -2 (1/sqrt(R² - h²) - 1/sqrt(n²R² - h²)).
"""

from __future__ import annotations

import numpy as np
import pytest

from optics.geometry import circle_polygon
from optics.ledger import ledger
from optics.scene import CircleBody, PolygonBody, Scene
from optics.trace import REFLECTED, SCREEN, TRAPPED, trace

R = 1.0
N_PDMS = 1.41


def circle_scene(n=N_PDMS, polygon=0, smooth=True):
    body = (
        CircleBody((0.0, 0.0), R, n)
        if polygon == 0
        else PolygonBody(circle_polygon(R, polygon), n, smooth=smooth)
    )
    return Scene(bodies=[body], screen_y=-10.0)


def down_rays(h, y0=3.0):
    h = np.atleast_1d(np.asarray(h, dtype=float))
    return np.column_stack([h, np.full(len(h), y0)]), np.tile([0.0, -1.0], (len(h), 1))


def axis_crossing(res):
    """Distance below the centre where each exit ray crosses x = 0."""
    p, d = res.end_point, res.end_dir
    t = -p[:, 0] / d[:, 0]
    return -(p[:, 1] + t * d[:, 1])


def exact_crossing(h, n=N_PDMS):
    t1 = np.arcsin(h / R)
    t2 = np.arcsin(h / (n * R))
    return h / np.sin(2 * (t1 - t2))


def test_paraxial_focus_is_nR_over_2_n_minus_1():
    o, d = down_rays([1e-5, 1e-4])
    res = trace(circle_scene(), o, d)
    f = N_PDMS * R / (2 * (N_PDMS - 1))
    np.testing.assert_allclose(f, 1.7195121951219512, rtol=1e-15)
    # the aberration is O(h²): 1e-8 relative at h = 1e-4 R
    np.testing.assert_allclose(axis_crossing(res), f, rtol=1e-8)


@pytest.mark.parametrize("n", [1.33, 1.41, 1.42, 1.9], ids=lambda n: f"n={n}")
def test_marginal_ray_crossings_are_exact(n):
    h = np.array([0.05, 0.2, 0.4, 0.6, 0.8, 0.9, 0.97])
    o, d = down_rays(np.r_[h, -h])
    res = trace(circle_scene(n), o, d)
    # (at n = 1.9 the outermost rays are deviated past 90° and leave upward)
    assert np.all(np.isin(res.outcome, [SCREEN, REFLECTED]))
    np.testing.assert_allclose(
        axis_crossing(res), exact_crossing(np.r_[h, h], n), rtol=1e-12
    )


def test_polygon_with_smoothed_normals_converges_at_second_order():
    h = np.array([0.1, 0.3, 0.5, 0.7])
    o, d = down_rays(h)
    sizes = np.array([64, 128, 256, 512, 1024])
    errs = {}
    for smooth in (True, False):
        e = []
        for m in sizes:
            res = trace(circle_scene(polygon=m, smooth=smooth), o, d)
            e.append(np.max(np.abs(axis_crossing(res) - exact_crossing(h))))
        errs[smooth] = np.array(e)
    rate = -np.polyfit(np.log(sizes), np.log(errs[True]), 1)[0]
    assert rate > 1.8, f"smoothed-normal crossing error rate {rate:.2f}, expected 2"
    # facet normals: each facet acts as a prism, the error does not fall as fast
    assert np.all(errs[False] > 10 * errs[True]), (errs[False], errs[True])


def envelope(h, n=N_PDMS):
    t1 = np.arcsin(h / R)
    t2 = np.arcsin(h / (n * R))
    phi = -2 * (t1 - t2)
    dphi = -2 * (1 / np.sqrt(R**2 - h**2) - 1 / np.sqrt((n * R) ** 2 - h**2))
    nn = np.array([np.cos(phi), np.sin(phi)])
    nt = np.array([-np.sin(phi), np.cos(phi)])
    return h * nn + nt / dphi


def line_intersection(p1, d1, p2, d2):
    A = np.column_stack([d1, -d2])
    s = np.linalg.solve(A, p2 - p1)
    return p1 + s[0] * d1


@pytest.mark.parametrize("h_mid", [0.3, 0.6, 0.85], ids=lambda h: f"h={h}")
def test_caustic_envelope_of_the_exit_rays(h_mid):
    steps = np.array([0.04, 0.02, 0.01, 0.005])
    err = []
    for dh in steps:
        o, d = down_rays([h_mid - dh / 2, h_mid + dh / 2])
        res = trace(circle_scene(), o, d)
        x = line_intersection(
            res.end_point[0], res.end_dir[0], res.end_point[1], res.end_dir[1]
        )
        err.append(np.linalg.norm(x - envelope(h_mid)))
    rate = np.polyfit(np.log(steps), np.log(err), 1)[0]
    assert 1.8 < rate < 2.3, f"envelope error rate {rate:.2f}, expected 2 ({err})"
    assert err[-1] < 1e-4


@pytest.mark.parametrize(
    "fresnel", [None, "s", "p", "unpolarized"], ids=lambda f: f"fresnel={f}"
)
def test_snell_invariant_at_every_interface(fresnel):
    o, d = down_rays(np.linspace(-0.95, 0.95, 41))
    res = trace(circle_scene(polygon=200), o, d, fresnel=fresnel, record=True)
    log = res.interactions
    cross_in = (
        log["d_in"][:, 0] * log["normal"][:, 1]
        - log["d_in"][:, 1] * log["normal"][:, 0]
    )
    cross_out = (
        log["d_out"][:, 0] * log["normal"][:, 1]
        - log["d_out"][:, 1] * log["normal"][:, 0]
    )
    np.testing.assert_allclose(
        log["n1"] * cross_in, log["n2"] * cross_out, rtol=0, atol=1e-14
    )
    assert len(log["n1"]) >= 82


def test_no_total_internal_reflection_entering_a_circle_from_outside():
    o, d = down_rays(np.linspace(-0.999, 0.999, 301))
    res = trace(
        circle_scene(), o, d, fresnel="unpolarized", record=True, min_weight=1e-9
    )
    assert len(res.interactions["event"]) > 600
    assert not np.any(res.interactions["event"] == 2)


@pytest.mark.parametrize("b_over_R", [0.72, 0.8, 0.95], ids=lambda b: f"b={b}R")
def test_ray_launched_inside_past_R_over_n_is_trapped_by_the_bounce_cap(b_over_R):
    assert b_over_R > 1 / N_PDMS
    o = np.array([[0.0, -b_over_R * R]])
    d = np.array([[1.0, 0.0]])  # impact parameter b
    res = trace(
        circle_scene(),
        o,
        d,
        media=[0],
        max_interactions=40,
        record=True,
        fresnel="unpolarized",
    )
    assert res.outcome.tolist() == [TRAPPED]
    assert res.n_interactions.tolist() == [40]
    assert np.all(res.interactions["event"] == 2)
    np.testing.assert_allclose(res.weight, 1.0, rtol=0, atol=1e-15)
    led = ledger(res, np.array([2.5]))
    np.testing.assert_allclose(led.trapped, 2.5, rtol=1e-15)


def test_ray_launched_inside_below_R_over_n_leaves():
    o = np.array([[0.0, -0.5 * R]])
    res = trace(circle_scene(), o, np.array([[1.0, 0.0]]), media=[0])
    assert res.n_interactions.tolist() == [1]
    assert res.outcome[0] in (SCREEN, REFLECTED)


@pytest.mark.parametrize("scene_kind", ["circle", "polygon"])
def test_reversibility_of_an_exit_ray(scene_kind):
    sc = circle_scene(polygon=0 if scene_kind == "circle" else 300)
    h = np.array([-0.9, -0.41, 0.13, 0.55, 0.77])
    o, d = down_rays(h)
    fwd = trace(sc, o, d)
    # start the reversed rays a little beyond the exit point, back along the exit ray
    start = fwd.end_point + 0.7 * fwd.end_dir
    back = trace(sc, start, -fwd.end_dir)
    np.testing.assert_allclose(back.end_dir, -d, rtol=0, atol=1e-12)
    # the returning line passes through the original launch point
    v = o - back.end_point
    offset = v[:, 0] * back.end_dir[:, 1] - v[:, 1] * back.end_dir[:, 0]
    np.testing.assert_allclose(offset, 0.0, rtol=0, atol=1e-12)
