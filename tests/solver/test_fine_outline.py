"""The fine outline of a P2 displacement (issue 23): each boundary edge drawn as the
P2 field puts it, at sub-points; exact for a quadratic displacement, stored in the
branches file and used by the tracer when present."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import skfem

from solver.errors import SolverInputError
from solver.mixed import MixedProblem
from solver.scenes.strip.branch import p2_outline


def block(nx: int, ny: int, w: float, d: float) -> skfem.MeshTri:
    xs, ys = np.linspace(0, w, nx + 1), np.linspace(0, d, ny + 1)
    return skfem.MeshTri.init_tensor(xs, ys)


def quadratic(X: np.ndarray) -> np.ndarray:
    """A quadratic displacement (exact in P2), X of shape (2, k)."""
    x, y = X
    return np.array(
        [0.1 * x**2 - 0.05 * x * y + 0.02 * y, -0.08 * y**2 + 0.03 * x * y - 0.1 * x]
    )


@pytest.mark.parametrize("element", ["p2p1", "p2b-p1dg-aug"])
@pytest.mark.parametrize("n_sub", [2, 4, 7])
def test_fine_outline_is_the_p2_field_on_the_edges(element, n_sub):
    """Sub-points of a reference edge moved by the exact quadratic field: the
    deformed boundary the P2 solution has there (to round-off)."""
    P = MixedProblem(block(3, 4, 1.0, 2.0), element)
    z = P.state(quadratic, lambda X: np.zeros(X.shape[1:]))
    zero = P.state(lambda X: np.zeros_like(X), lambda X: np.zeros(X.shape[1:]))
    ref = p2_outline(P.outline(zero), n_sub)  # straight edges at sub-points
    fine = p2_outline(P.outline(z), n_sub)
    np.testing.assert_allclose(fine, ref + quadratic(ref.T).T, atol=1e-13)
    # an even n_sub keeps every stored point
    if n_sub % 2 == 0:
        np.testing.assert_array_equal(fine[:: n_sub // 2], P.outline(z))


def test_half_section_outline_stays_on_its_side_of_the_symmetry_plane():
    """Two nodes on x1 = 0 with the midpoint between them at x1 = 0 too, the edge's
    neighbour bulging past it: the quadratic's dip below x1 = 0 is cut at the plane,
    every other point kept."""
    from solver.scenes.strip.branch import half_section_outline

    # vertices and midpoints of a closed curve; the edge (v1, m1, v2) hugs x = 0
    o = np.array(
        [
            [0.5, 1.0],
            [0.2, 1.0],
            [0.0, 1.0],
            [0.0, 0.5],
            [0.1, 0.0],
            [-0.0, 0.5],
            [0.6, 0.0],
            [0.6, 0.5],
        ]  # fmt: skip
    )
    o[5] = [0.01, 0.5]  # the midpoint of edge (v2, m2, v3): x = 0.01
    raw = p2_outline(o, 8)
    cut = half_section_outline(o, 8)
    assert raw[:, 0].min() < 0  # the quadratic (0.1 -> 0.01 -> 0.6) dips below 0
    np.testing.assert_array_equal(cut[:, 0], np.maximum(raw[:, 0], 0.0))
    np.testing.assert_array_equal(cut[:, 1], raw[:, 1])


def test_fine_outline_rejects_an_outline_without_midpoints():
    with pytest.raises(SolverInputError, match="alternating vertices"):
        p2_outline(np.zeros((7, 2)))


def test_branches_file_keeps_the_fine_outline_and_the_tracer_uses_it(tmp_path):
    from solver.branch import Branch, StatePoint
    from sulcus_lab.io.branches import read_branches, write_branches
    from sulcus_lab.pipeline.trace import read_branch_outlines

    P = MixedProblem(block(3, 4, 1.0, 2.0), "p2p1")
    outline = P.outline(P.state(quadratic, lambda X: np.zeros(X.shape[1:])))
    scalars = dict.fromkeys(
        ("delta", "h", "energy", "energy_bulk", "energy_skin", "plate_force"), 0.5
    )
    coarse = StatePoint(
        **scalars,
        index=0,
        n_active_self=0,
        n_active_plate=1,
        strain_x0=0.1,
        max_strain_free=0.1,
        label="regular",
        surface_X1=np.linspace(0, 0.5, 3),
        surface_strain=np.zeros(3),
        outline=outline,
    )
    fine = dataclasses.replace(coarse, outline_fine=p2_outline(outline))
    write_branches(tmp_path / "old.h5", [Branch(1e-7, 9.0, [coarse, coarse])])
    write_branches(tmp_path / "new.h5", [Branch(1e-7, 9.0, [fine, fine])])
    old = read_branches(tmp_path / "old.h5")[0].points[0]
    new = read_branches(tmp_path / "new.h5")[0].points[0]
    assert old.outline_fine is None  # an older file: no dataset, no fine outline
    np.testing.assert_array_equal(new.outline_fine, p2_outline(outline))
    np.testing.assert_array_equal(new.outline, outline)
    assert read_branch_outlines(tmp_path / "old.h5")[0].shape == outline.shape
    np.testing.assert_array_equal(
        read_branch_outlines(tmp_path / "new.h5")[0], p2_outline(outline)
    )
