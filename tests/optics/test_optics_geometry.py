"""Polygons, smoothed normals, scenes, sources and their input errors."""

from __future__ import annotations

import numpy as np
import pytest

from optics.errors import OpticsInputError
from optics.geometry import circle_polygon, smooth_boundary
from optics.horseshoe import full_section
from optics.intersect import intersect, intersect_brute
from optics.render import make_scene, render_raster
from optics.scene import CircleBody, PolygonBody, Scene, compile_scene
from optics.shapes import horseshoe_half
from optics.source import make_profile, ray_fan, read_profile
from optics.trace import trace

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_vertex_normals_are_exact_on_a_circle_at_any_spacing():
    rng = np.random.default_rng(3)
    a = np.sort(rng.uniform(0, 2 * np.pi, 60))
    p = 2.0 * np.column_stack([np.cos(a), np.sin(a)])
    sb = smooth_boundary(p, corner_deg=45)
    np.testing.assert_allclose(sb.normal_start, p / 2.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sb.normal_end, np.roll(p, -1, axis=0) / 2.0, atol=1e-13)
    assert not sb.corner.any()


def test_corners_keep_facet_normals_and_split_pieces():
    sb = smooth_boundary(SQUARE)
    facet = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], dtype=float)
    np.testing.assert_array_equal(sb.normal_start, facet)
    np.testing.assert_array_equal(sb.normal_end, facet)
    assert sorted(sb.piece.tolist()) == [0, 1, 2, 3]


def test_chunked_intersection_equals_brute_force():
    sec = full_section(horseshoe_half(fold_depth=0.8))
    cs = compile_scene(make_scene(sec, 1.41, screen_distance_mm=100.0))
    rng = np.random.default_rng(11)
    p = rng.uniform([-10, -10], [10, 10], size=(3000, 2))
    a = rng.uniform(0, 2 * np.pi, 3000)
    d = np.column_stack([np.cos(a), np.sin(a)])
    d[:50] = [0.0, -1.0]  # axis-parallel rays too
    d[50:100] = [1.0, 0.0]
    ex = rng.integers(-1, cs.n_segments, 3000)
    h1 = intersect(cs, p, d, ex, 1e-9)
    h2 = intersect_brute(cs, p, d, ex, 1e-9)
    np.testing.assert_array_equal(h1.seg, h2.seg)
    np.testing.assert_allclose(h1.t, h2.t, rtol=1e-15)
    assert h1.tests < h2.tests / 4


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "intersects itself"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "coincide"),
        ([[0, 0], [1, 0], [np.nan, 1]], "not finite"),
        ([[0, 0], [1, 0], [2, 0]], "zero area"),
        ([0, 1, 2], "shape"),
    ],
    ids=["open", "self-intersecting", "repeated", "nan", "collinear", "shape"],
)
def test_bad_polygons_are_named(points, match):
    with pytest.raises(OpticsInputError, match=match) as exc:
        compile_scene(
            Scene(bodies=[PolygonBody(np.array(points, float), 1.41, "slab")])
        )
    assert "slab" in str(exc.value)


@pytest.mark.parametrize("n", [0.0, -1.41, np.nan, "x"], ids=str)
def test_non_positive_index_is_an_error(n):
    with pytest.raises(OpticsInputError, match="refractive index"):
        compile_scene(Scene(bodies=[PolygonBody(SQUARE, n, "slab")]))


def test_overlapping_bodies_are_an_error():
    sc = Scene(
        bodies=[PolygonBody(SQUARE, 1.4, "a"), PolygonBody(SQUARE + 0.5, 1.4, "b")]
    )
    with pytest.raises(OpticsInputError, match="overlap"):
        compile_scene(sc)


def test_screen_above_the_scene_or_behind_the_source_is_an_error():
    with pytest.raises(OpticsInputError, match="below every part"):
        compile_scene(Scene(bodies=[PolygonBody(SQUARE, 1.4)], screen_y=0.5))
    sec = full_section(horseshoe_half())
    for d in (0.0, -5.0):
        with pytest.raises(OpticsInputError, match="screen_distance_mm"):
            make_scene(sec, 1.41, screen_distance_mm=d)


def test_rays_that_start_inside_a_body_are_named():
    sc = Scene(bodies=[CircleBody((0, 0), 1.0, 1.41)], screen_y=-5)
    o = np.array([[0.0, 3.0], [0.2, 0.1]])
    with pytest.raises(OpticsInputError, match="ray 1 starts"):
        trace(sc, o, np.tile([0.0, -1.0], (2, 1)))


@pytest.mark.parametrize(
    ("x", "i", "match"),
    [
        ([], [], "at least 2"),
        ([0, 1, 2], [1, -0.5, 1], ">= 0"),
        ([0, 1], [0, 0], "no power"),
        ([0, 0, 1], [1, 1, 1], "twice"),
        ([0, 1, 2], [1, np.inf, 0], "not finite"),
    ],
    ids=["empty", "negative", "dark", "duplicate-x", "inf"],
)
def test_bad_laser_profiles_are_named(x, i, match):
    with pytest.raises(OpticsInputError, match=match):
        make_profile(x, i, "laser_profile.csv")


def test_profile_csv_errors_and_exact_launched_power(tmp_path):
    f = tmp_path / "laser_profile.csv"
    f.write_text("x_mm,intensity\n")
    with pytest.raises(OpticsInputError, match="no samples"):
        read_profile(f)
    f.write_text("x,I\n0,1\n")
    with pytest.raises(OpticsInputError, match="header"):
        read_profile(f)
    # unsorted grid, piecewise-linear data: PCHIP is exact on a linear ramp
    f.write_text("x_mm,intensity\n1,2\n-1,0\n0,1\n")
    prof = read_profile(f)
    for n in (2, 3, 17, 1000):
        fan = ray_fan(prof, n, y0=5.0, center_mm=0.25)
        np.testing.assert_allclose(fan.power, 2.0, rtol=1e-14)
        np.testing.assert_allclose(fan.ray_power.sum(), 2.0, rtol=1e-14)
        np.testing.assert_allclose(fan.x[[0, -1]], [-0.75, 1.25])


def test_render_rejects_a_half_section_across_the_axis():
    h = horseshoe_half()
    h[5, 0] = -0.3
    with pytest.raises(OpticsInputError, match="x >= 0"):
        render_raster(
            h,
            [0, 1],
            [1, 1],
            n=1.41,
            screen_distance_mm=10.0,
            x_range=(-5, 5, 10),
            half_section=True,
        )


def test_circle_polygon_is_counter_clockwise():
    p = circle_polygon(1.0, 12)
    assert np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) > 0
