"""Tracer edge cases with exact answers."""

from __future__ import annotations

import numpy as np
import pytest

from optics.scene import OpaqueBody, PolygonBody, Scene
from optics.trace import ABSORBED, trace

SQUARE = np.array([[-1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 1.0]])


@pytest.mark.parametrize(
    "kw", [{}, {"fresnel": "unpolarized"}, {"record": True, "record_paths": True}]
)
def test_rays_that_all_end_on_an_opaque_plate_are_absorbed_where_they_hit_it(kw):
    # a plate y in [2, 2.5] above a glass block: vertical rays from y = 3 over the
    # plate's width all end on its top face at their own x, with their whole power
    plate = OpaqueBody(np.array([[-3.0, 2.0], [3.0, 2.0], [3.0, 2.5], [-3.0, 2.5]]))
    scene = Scene(bodies=[PolygonBody(SQUARE, 1.5)], opaque=[plate], screen_y=-5.0)
    x = np.linspace(-2.5, 2.5, 11)
    r = trace(
        scene,
        np.column_stack([x, np.full(11, 3.0)]),
        np.tile([0.0, -1.0], (11, 1)),
        **kw,
    )
    assert r.success
    np.testing.assert_array_equal(r.outcome, np.full(11, ABSORBED))
    np.testing.assert_array_equal(r.launch, np.arange(11))
    np.testing.assert_array_equal(r.weight, np.ones(11))
    np.testing.assert_allclose(r.end_point, np.column_stack([x, np.full(11, 2.5)]),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(r.n_interactions, np.ones(11, dtype=int))
    if kw.get("record_paths"):
        assert [p.shape for p in r.paths] == [(2, 2)] * 11
        np.testing.assert_allclose(np.array(r.paths)[:, 1], r.end_point, atol=1e-12)
