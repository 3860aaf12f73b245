"""Experiment <-> simulation mapping: units and the one-way hysteresis."""

from __future__ import annotations

import numpy as np
import pytest

from sulcus_lab.compare.mapping import (
    BranchData,
    delta_to_gap_mm,
    force_scale_N,
    gap_mm_to_delta,
    map_steps,
    plate_force_to_N,
)
from sulcus_lab.errors import PipelineInputError

L_MM = 36.0
FOLD = 0.355  # smallest delta of the stable smooth branch
VANISH = 0.42  # largest delta of the stable sulcus branch


def _diagram() -> BranchData:
    """An S-shaped diagram: smooth stable for delta in [FOLD, 0.46], an unstable
    connection, sulcus stable for delta in [0.30, VANISH]; h and f linear in delta
    with different coefficients, so interpolation has an exact answer."""
    ds = np.linspace(0.46, FOLD, 23)
    du = np.linspace(FOLD, VANISH, 9)[1:-1]
    dq = np.linspace(0.30, VANISH, 25)
    delta = np.r_[ds, du, dq]
    branch = np.r_[["smooth"] * ds.size, ["unstable"] * du.size, ["sulcus"] * dq.size]
    index = np.r_[np.zeros(ds.size), np.ones(du.size), np.zeros(dq.size)].astype(int)
    h = np.where(branch == "sulcus", 0.1 * delta - 0.01, 0.2 * delta)
    f = np.where(branch == "sulcus", 0.05 - 0.08 * delta, 0.06 - 0.09 * delta)
    return BranchData.from_arrays(delta, index, h, f, branch)


def test_units():
    np.testing.assert_allclose(delta_to_gap_mm(0.4, L_MM), 14.4)
    np.testing.assert_allclose(gap_mm_to_delta(14.4, L_MM), 0.4)
    # 300 kPa * 0.036 m * 0.026 m
    np.testing.assert_allclose(force_scale_N(300.0, 36.0, 26.0), 280.8, rtol=1e-14)
    np.testing.assert_allclose(
        plate_force_to_N([0.01, 0.02], 300.0, 36.0, 26.0), [2.808, 5.616], rtol=1e-14
    )
    with pytest.raises(PipelineInputError, match="width_mm"):
        force_scale_N(300.0, 36.0, 0.0)


def test_fold_and_vanishing_points():
    br = _diagram()
    np.testing.assert_allclose(br.loading_fold_delta, FOLD)
    np.testing.assert_allclose(br.vanishing_delta, VANISH)


def _protocol(start=16.0, stop=11.4, step=0.2):
    down = np.round(np.arange(start, stop - 1e-9, -step), 6)
    return np.r_[down, down[-2::-1]]


def test_one_way_hysteresis_over_two_cycles():
    br = _diagram()
    cycle = _protocol()
    gaps = np.r_[cycle, cycle[1:]]
    sm = map_steps(gaps, br, L_MM)
    assert sm.status == 0, sm.message
    d = gaps / L_MM
    n = cycle.size
    # formation: first loading step below the fold, in each cycle
    first0 = int(np.flatnonzero(d < FOLD)[0])
    assert sm.formation_steps == [first0, n - 1 + first0]
    # vanishing: first unloading step above the sulcus end
    half = n // 2
    van0 = half + int(np.flatnonzero(d[half:n] > VANISH)[0])
    assert sm.vanishing_steps == [van0, n - 1 + van0]
    expected = np.where(
        ((np.arange(gaps.size) >= first0) & (np.arange(gaps.size) < van0))
        | (
            (np.arange(gaps.size) >= n - 1 + first0)
            & (np.arange(gaps.size) < n - 1 + van0)
        ),
        "sulcus",
        "smooth",
    )
    np.testing.assert_array_equal(sm.branch, expected)
    on_sulcus = sm.branch == "sulcus"
    np.testing.assert_allclose(sm.h[on_sulcus], 0.1 * d[on_sulcus] - 0.01, rtol=1e-12)
    np.testing.assert_allclose(sm.h[~on_sulcus], 0.2 * d[~on_sulcus], rtol=1e-12)
    np.testing.assert_allclose(
        sm.plate_force[on_sulcus], 0.05 - 0.08 * d[on_sulcus], rtol=1e-12
    )
    # nearest computed point of the right branch
    assert np.all(br.branch[sm.point] == sm.branch)
    assert np.all(br.index[sm.point] == 0)


def test_partial_unloading_keeps_the_sulcus_and_no_jump_before_the_fold():
    br = _diagram()
    gaps = np.array([15.0, 13.0, 12.6, 14.0, 12.6, 13.0])  # fold at 12.78 mm
    sm = map_steps(gaps, br, L_MM)
    np.testing.assert_array_equal(
        sm.branch, ["smooth", "smooth", "sulcus", "sulcus", "sulcus", "sulcus"]
    )
    assert sm.formation_steps == [2] and sm.vanishing_steps == []


def test_steps_beyond_the_computed_range_are_clamped_and_reported():
    br = _diagram()
    sm = map_steps([16.0, 17.5], br, L_MM)  # 17.5 mm > 0.46 L_s
    assert sm.status == 1 and "clamped" in sm.message
    np.testing.assert_allclose(sm.h[1], 0.2 * 0.46)


def test_refuses_a_diagram_without_a_stable_sulcus_branch():
    with pytest.raises(PipelineInputError, match="'sulcus'"):
        BranchData.from_arrays(
            [0.4, 0.3], [0, 1], [0.1, 0.1], [0.01, 0.02], ["smooth", "sulcus"]
        )
    with pytest.raises(PipelineInputError, match="shape"):
        BranchData.from_arrays([0.4, 0.3], [0, 1], [0.1], [0.01, 0.02], ["a", "b"])


def test_scene_parameters_apply_the_definition_of_B():
    from sulcus_lab.compare.mapping import scene_parameters

    sc = scene_parameters(36.0, 4.0, B=1e-11)
    np.testing.assert_allclose(sc.aspect_ratio, 9.0)
    np.testing.assert_allclose(sc.regularization_length_mm, 36.0 * 1e-11 ** (1 / 3))
    back = scene_parameters(
        36.0, 4.0, regularization_length_mm=sc.regularization_length_mm
    )
    np.testing.assert_allclose(back.B, 1e-11, rtol=1e-12)
    with pytest.raises(PipelineInputError, match="exactly one"):
        scene_parameters(36.0, 4.0)
