"""Graded conforming meshes and boundary tagging."""

from __future__ import annotations

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.mesh import BLOCK_NAMES, graded_rect, layered_rect
from solver.mixed import MixedProblem

W = 1.0 / 9.0


def edge_lengths(m):
    p, t = m.p, m.t
    return np.max([np.hypot(*(p[:, t[(i + 1) % 3]] - p[:, t[i]])) for i in range(3)], 0)


@pytest.mark.parametrize("h_min", [1e-3, 1e-4], ids=["h1e-3", "h1e-4"])
def test_graded_rect_sizes_follow_the_grading_law(h_min):
    alpha, h_max = 0.3, 0.03
    m = graded_rect(0.5, W, focus=(0.0, W), h_min=h_min, alpha=alpha, h_max=h_max)
    d = edge_lengths(m)
    c = m.p[:, m.t].mean(axis=1)
    r = np.hypot(c[0], c[1] - W)
    target = np.clip(alpha * np.maximum(r - d, 0), h_min, h_max)
    assert np.all(d <= target * (1 + 1e-9))
    # not over-refined: each element is at least a quarter of the target of its parent
    assert np.all(d >= 0.25 * np.clip(alpha * r, h_min, h_max) / 2)
    assert d.min() <= h_min and d.min() > h_min / 4
    # area adds up, no overlaps: sum of |signed areas| is the rectangle
    p, t = m.p, m.t
    a = p[:, t[1]] - p[:, t[0]]
    b = p[:, t[2]] - p[:, t[0]]
    np.testing.assert_allclose(np.sum(np.abs(a[0] * b[1] - a[1] * b[0])) / 2, 0.5 * W)


def test_graded_rect_is_conforming_and_tagged():
    m = graded_rect(0.5, W, focus=(0.0, W), h_min=1e-3, alpha=0.3, h_max=0.03)
    # conforming: every facet has one or two elements, and boundary facets lie on
    # the rectangle sides (a hanging node would leave an interior boundary facet)
    bf = m.boundary_facets()
    mid = m.p[:, m.facets[:, bf]].mean(axis=1)
    on_side = (
        (np.abs(mid[0]) < 1e-12)
        | (np.abs(mid[0] - 0.5) < 1e-12)
        | (np.abs(mid[1]) < 1e-12)
        | (np.abs(mid[1] - W) < 1e-12)
    )
    assert np.all(on_side)
    tagged = np.concatenate(list(m.boundaries.values()))
    np.testing.assert_array_equal(np.sort(tagged), np.sort(bf))
    assert set(m.boundaries) == {"symmetry", "upper", "outer", "end"}
    P = MixedProblem(m, "p2p1")
    X = P.node_X(P.boundary_dofs("upper", 0))
    np.testing.assert_allclose(X[:, 1], W)
    assert np.all(np.diff(X[:, 0]) > 0)
    X = P.node_X(P.boundary_dofs("symmetry", 0))
    np.testing.assert_allclose(X[:, 0], 0.0)
    assert np.all(np.diff(X[:, 1]) > 0)


def test_layered_rect_grades_toward_the_top():
    m = layered_rect(
        1.0, 8.0, nx=8, h_top=1 / 16, growth=1.2, h_max=0.5, names=BLOCK_NAMES
    )
    y = np.unique(m.p[1])
    dy = np.diff(y)[::-1]  # from the top down
    np.testing.assert_allclose(dy[0], 1 / 16)
    assert np.all(dy[1:-1] >= dy[:-2] * (1 - 1e-12))
    assert dy.max() <= 0.5 * 1.5
    assert set(m.boundaries) == {"symmetry", "side", "bottom", "upper"}


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"h_min": 0.2}, "h_min"),
        ({"h_min": -1e-3}, "h_min"),
        ({"alpha": 0.0}, "alpha"),
        ({"h_max": 1e-5}, "h_max"),
        ({"focus": (2.0, 0.0)}, "focus"),
        ({"names": {"left": "a"}}, "names"),
    ],
    ids=[
        "h_min-too-large",
        "h_min-negative",
        "alpha-zero",
        "h_max-small",
        "focus",
        "names",
    ],
)
def test_bad_mesh_parameters_are_named(kwargs, name):
    args = {"focus": (0.0, W), "h_min": 1e-3, "alpha": 0.3, "h_max": 0.03} | kwargs
    with pytest.raises(SolverInputError, match=name):
        graded_rect(0.5, W, **args)
