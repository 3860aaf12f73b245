"""The line-space search against brute force: same nearest segment, t and s to the
last bit on random polygons and random rays, rays aimed exactly at vertices or
running along an edge; and the whole tracer and raster with each search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from optics.errors import OpticsInputError
from optics.horseshoe import full_section
from optics.intersect import intersect, intersect_brute, intersect_lines
from optics.linespace import build_line_table, line_cells
from optics.render import make_scene, render_raster
from optics.scene import CircleBody, PolygonBody, Scene, compile_scene
from optics.shapes import horseshoe_half
from optics.trace import trace

DIAMOND = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def star_polygon(rng: np.random.Generator, m: int) -> np.ndarray:
    """A simple (star-shaped) polygon: sorted angles, radii in [0.4, 1] about a
    random centre, scaled by a random size."""
    a = np.sort(rng.uniform(0, 2 * np.pi, m))
    a = a[np.r_[True, np.diff(a) > 1e-3]]
    r = rng.uniform(0.4, 1.0, len(a)) * rng.uniform(0.5, 20.0)
    c = rng.uniform(-5, 5, 2)
    return c + np.column_stack([r * np.cos(a), r * np.sin(a)])


def assert_same_hits(cs, p, d, ex, tmin=1e-9):
    h_ref = intersect_brute(cs, p, d, ex, tmin)
    h = intersect_lines(cs, p, d, ex, tmin)
    np.testing.assert_array_equal(h.seg, h_ref.seg)
    np.testing.assert_array_equal(h.t, h_ref.t)
    hit = h_ref.seg >= 0
    np.testing.assert_array_equal(h.s[hit], h_ref.s[hit])
    return h, h_ref


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 300))
def test_line_search_equals_brute_force_on_random_polygons(seed, m):
    rng = np.random.default_rng(seed)
    poly = star_polygon(rng, m)
    if len(poly) < 3:
        return
    cs = compile_scene(Scene(bodies=[PolygonBody(poly, 1.5)]), validate=False)
    n = 600
    scale = cs.scale
    lo, hi = np.array(cs.bounds[:2]), np.array(cs.bounds[2:])
    p = rng.uniform(lo - 0.3 * scale, hi + 0.3 * scale, (n, 2))
    a = rng.uniform(0, 2 * np.pi, n)
    d = np.column_stack([np.cos(a), np.sin(a)])
    d[:40] = [0.0, -1.0]  # axis-parallel rays too
    d[40:80] = [-1.0, 0.0]
    # rays aimed exactly at vertices (the line passes within rounding of one), and
    # rays starting on a segment (excluding it, as the tracer does)
    k = rng.integers(0, len(poly), 150)
    p[100:250] = poly[k] - rng.uniform(0.01, 2.0, (150, 1)) * scale * d[100:250]
    j = rng.integers(0, len(poly), 100)
    s = rng.uniform(0, 1, 100)
    p[250:350] = cs.A[j] + s[:, None] * cs.E[j]
    ex = np.full(n, -1)
    ex[250:350] = j
    h, _ = assert_same_hits(cs, p, d, ex, 1e-9 * scale)
    # the look-up pays off: far fewer pairs than every ray against every segment
    assert h.tests < n * len(poly)


def test_rays_through_vertices_and_along_edges_find_the_brute_force_hit():
    cs = compile_scene(Scene(bodies=[PolygonBody(DIAMOND, 1.5)]))
    s2 = np.sqrt(0.5)
    cases = {
        # (origin, direction): head-on into the top vertex
        "vertex head-on": ([0.0, 3.0], [0.0, -1.0]),
        # tangent to the rightmost vertex (touches it, does not enter)
        "vertex tangent": ([1.0, 3.0], [0.0, -1.0]),
        # along the edge (1, 0)-(0, 1): parallel to it, through both its ends
        "along edge": ([-1.0, 2.0], [s2, -s2]),
        # through the left vertex into the body
        "into vertex": ([-3.0, 1.0], [2 / np.sqrt(5), -1 / np.sqrt(5)]),
        # horizontal through the bottom vertex, from far away
        "far horizontal": ([-1e3, -1.0], [1.0, 0.0]),
    }
    p = np.array([c[0] for c in cases.values()])
    d = np.array([c[1] for c in cases.values()])
    h, _ = assert_same_hits(cs, p, d, np.full(len(p), -1))
    X = p + h.t[:, None] * d
    # every one of them meets the diamond at a vertex (or, along the edge, first at
    # the end (0, 1) where the edge's neighbour starts)
    ends = {
        "vertex head-on": [0.0, 1.0],
        "vertex tangent": [1.0, 0.0],
        "along edge": [0.0, 1.0],
        "into vertex": [-1.0, 0.0],
        "far horizontal": [0.0, -1.0],
    }
    np.testing.assert_allclose(X, np.array(list(ends.values())), atol=1e-12)
    assert np.all(h.seg >= 0)


@pytest.mark.parametrize("fresnel", [None, "unpolarized"])
def test_tracer_leaves_are_identical_with_every_search(fresnel):
    # a circle and a horseshoe: exact normals and polygon ones; rays down through
    # every vertex abscissa of the horseshoe (grazing its vertical legs) and slanted
    sec = full_section(horseshoe_half(notch_halfwidth=0.8, notch_depth=0.5))
    sc = make_scene(sec, 1.41, screen_distance_mm=50.0)
    sc.bodies.append(CircleBody((0.0, 14.0), 2.0, 1.5))
    cs = compile_scene(sc)
    x = np.r_[np.unique(cs.A[:, 0]), np.linspace(-9, 9, 301)]
    o = np.column_stack([x, np.full(len(x), 20.0)])
    rng = np.random.default_rng(2)
    a = -np.pi / 2 + rng.uniform(-0.4, 0.4, len(x))
    for d in (
        np.tile([0.0, -1.0], (len(x), 1)),
        np.column_stack([np.cos(a), np.sin(a)]),
    ):
        runs = {
            s: trace(cs, o, d, fresnel=fresnel, search=s)
            for s in ("lines", "chunks", "brute")
        }
        ref = runs["brute"]
        for name, r in runs.items():
            for f in ("launch", "key", "weight", "outcome", "x_screen", "end_point",
                      "end_dir", "n_interactions"):  # fmt: skip
                np.testing.assert_array_equal(
                    getattr(r, f), getattr(ref, f), err_msg=f"{name}: {f}"
                )
            assert r.n_events == ref.n_events


@pytest.mark.parametrize(
    "geometry",
    [
        horseshoe_half(notch_halfwidth=0.8, notch_depth=0.5),
        horseshoe_half(r_inner=3.0, fold_depth=1.0),
    ],
    ids=["sulcus", "fold"],
)
def test_rasters_are_identical_with_the_line_and_chunk_searches(geometry):
    xp = np.linspace(-2.5, 2.5, 201)
    kw = dict(n=1.41, screen_distance_mm=150.0, x_range=(-30.0, 30.0, 400),
              half_section=True, n_rays=2048)  # fmt: skip
    fast = render_raster(geometry, xp, np.exp(-0.5 * xp**2), search="lines", **kw)
    ref = render_raster(geometry, xp, np.exp(-0.5 * xp**2), search="chunks", **kw)
    np.testing.assert_array_equal(fast.irradiance, ref.irradiance)
    assert fast.n_events == ref.n_events
    assert fast.n_tests < ref.n_tests


def test_cells_of_a_line_and_its_reverse_agree():
    rng = np.random.default_rng(4)
    poly = star_polygon(rng, 80)
    tab = build_line_table(poly, np.roll(poly, -1, axis=0) - poly)
    p = rng.uniform(-3, 3, (500, 2))
    a = rng.uniform(0, 2 * np.pi, 500)
    d = np.column_stack([np.cos(a), np.sin(a)])
    # the same line from a point on it: one cell, whichever way it is travelled,
    # unless one of the two rays has passed every segment of it (cell -1)
    c1 = line_cells(tab, p, d)
    c2 = line_cells(tab, p, -d)
    both = (c1 >= 0) & (c2 >= 0)
    assert both.sum() > 100
    np.testing.assert_array_equal(c1[both], c2[both])


def test_unknown_search_is_an_error():
    cs = compile_scene(Scene(bodies=[PolygonBody(DIAMOND, 1.5)]))
    with pytest.raises(OpticsInputError, match="search must be one of"):
        trace(cs, [[0.0, 3.0]], [[0.0, -1.0]], search="grid")


def test_chunk_search_is_kept_as_a_reference():
    cs = compile_scene(Scene(bodies=[PolygonBody(DIAMOND, 1.5)]))
    p = np.array([[0.0, 3.0], [0.5, 3.0]])
    d = np.array([[0.0, -1.0], [0.0, -1.0]])
    h = intersect(cs, p, d, np.full(2, -1), 1e-9)
    np.testing.assert_allclose(h.t, [2.0, 2.5], rtol=1e-15)


@pytest.mark.parametrize("cell_scale", [1.0, 4.0, 64.0])
def test_every_table_resolution_gives_the_brute_force_hits(cell_scale):
    # coarse tables (small fans) and fine ones (large fans) list different
    # candidates; the nearest hit must not depend on it
    rng = np.random.default_rng(int(cell_scale))
    cs = compile_scene(Scene(bodies=[PolygonBody(star_polygon(rng, 400), 1.5)]))
    table = build_line_table(cs.A, cs.E, cell_scale)
    n = 2000
    p = rng.uniform(-25, 25, (n, 2))
    a = rng.uniform(0, 2 * np.pi, n)
    d = np.column_stack([np.cos(a), np.sin(a)])
    k = rng.integers(0, cs.n_segments, 500)
    p[:500] = cs.A[k] - rng.uniform(0.1, 5.0, (500, 1)) * d[:500]  # at vertices
    ex = np.full(n, -1)
    h = intersect_lines(cs, p, d, ex, 1e-9, table=table)
    h_ref = intersect_brute(cs, p, d, ex, 1e-9)
    np.testing.assert_array_equal(h.seg, h_ref.seg)
    np.testing.assert_array_equal(h.t, h_ref.t)
    assert (h_ref.seg >= 0).sum() > 500


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_exact_ties_at_vertices_go_to_the_lowest_index_like_brute_force(seed):
    # integer vertices and axis-parallel rays through them: both segments at a
    # vertex give exactly the same t; candidates of a ray are ordered by their reach
    # along its line first, so the tie must be resolved by index explicitly
    rng = np.random.default_rng(seed)
    poly = np.round(star_polygon(rng, 60) * 3)
    keep = np.r_[True, np.any(np.diff(poly, axis=0) != 0, axis=1)]
    poly = poly[keep]
    if len(poly) < 3 or np.all(poly[0] == poly[-1]):
        return
    cs = compile_scene(Scene(bodies=[PolygonBody(poly, 1.5)]), validate=False)
    dirs = np.array([[0.0, -1.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]])
    p = np.repeat(poly, 4, axis=0) - 200.0 * np.tile(dirs, (len(poly), 1))
    d = np.tile(dirs, (len(poly), 1))
    h, h_ref = assert_same_hits(cs, p, d, np.full(len(p), -1))
    assert np.all(h_ref.seg >= 0)
