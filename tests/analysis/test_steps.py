"""Plate steps, dwells and cycles from synthetic gap records with known schedules."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from synthetic_force import Spec, make_log

from analysis.errors import ExperimentError
from analysis.steps import (
    STEP_COLUMNS,
    cycle_min_gaps,
    dwell_index,
    find_steps,
    step_at,
)

SHORT = Spec(n_down=4, dwell_s=12.0, rest_s=6.0, n_cycles=3)

VARIANTS = {
    "100Hz-quantised": SHORT,
    "20Hz": replace(SHORT, rate_hz=20.0),
    "1kHz": replace(SHORT, rate_hz=1000.0, n_cycles=1),
    "step-0.5mm": replace(SHORT, step_mm=0.5, gap0_mm=20.0),
    "step-0.02mm": replace(SHORT, step_mm=0.02, gap_quantum_mm=0.0005),
    "jitter": replace(SHORT, jitter=0.9),
    "reading-noise": replace(SHORT, gap_noise_mm=0.005, gap_quantum_mm=0.0),
    "noise-and-quantum": replace(SHORT, gap_noise_mm=0.01),
    "slow-moves": replace(SHORT, move_s=5.0),
    "fast-moves": replace(SHORT, move_s=0.05),
}


def edge_tolerance(spec: Spec) -> float:
    """How late a reading can show a half-cosine ramp's start: the time the ramp
    takes to leave the level by one quantum (or 6 noise sigma), plus two samples."""
    dev = max(spec.gap_quantum_mm, 6 * spec.gap_noise_mm)
    x = np.arccos(1 - 2 * min(dev / spec.step_mm, 0.5)) / np.pi
    return float(spec.move_s * x + 2 / spec.rate_hz)


@pytest.mark.parametrize("name", list(VARIANTS), ids=list(VARIANTS))
def test_steps_cycles_and_move_edges(name):
    spec = VARIANTS[name]
    edge_tol = edge_tolerance(spec)
    syn = make_log(replace(spec, seed=len(name)))
    det = find_steps(syn.time_s, syn.gap_mm, spec.step_mm)
    got, truth = det.table, syn.steps
    assert tuple(got.columns) == STEP_COLUMNS
    assert len(got) == len(truth) and det.n_moves == len(truth) - 1
    np.testing.assert_array_equal(got["step"], truth["step"])
    np.testing.assert_array_equal(got["cycle"], truth["cycle"])
    assert list(got["branch"]) == list(truth["branch"])
    np.testing.assert_allclose(got["gap_mm"], truth["gap_mm"], atol=spec.step_mm / 20)
    np.testing.assert_allclose(
        got["gap_before_mm"][1:], truth["gap_before_mm"][1:], atol=spec.step_mm / 20
    )
    # Late starts and early ends put part of a move into a dwell: they must stay
    # within the tolerance; the other way only shortens a dwell (up to 0.5 s).
    for col, sign in (("move_start_s", 1), ("move_end_s", -1), ("dwell_end_s", 1)):
        err = sign * (got[col][1:] - truth[col][1:]).to_numpy()
        assert err.max() <= edge_tol, f"{col}: {err.max():.3f} s into the dwell"
        assert -err.min() <= max(edge_tol, 0.5), f"{col}: {-err.min():.3f} s early"


def test_initial_rest_is_step_zero():
    syn = make_log(replace(SHORT, seed=1))
    s0 = find_steps(syn.time_s, syn.gap_mm, 0.2).table.iloc[0]
    assert s0.step == 0 and s0.cycle == 0 and s0.branch == "loading"
    assert np.isnan(s0.move_start_s) and np.isnan(s0.gap_before_mm)
    assert s0.move_end_s == syn.time_s[0]
    assert s0.gap_mm == pytest.approx(SHORT.gap0_mm)


def test_cycles_start_at_each_run_of_decreasing_gap():
    syn = make_log(replace(SHORT, seed=2))
    st = find_steps(syn.time_s, syn.gap_mm, 0.2).table
    n = SHORT.n_down
    # rest + per cycle n loading and n unloading steps
    expected = [0] + [c for c in range(SHORT.n_cycles) for _ in range(2 * n)]
    np.testing.assert_array_equal(st["cycle"], expected)
    assert cycle_min_gaps(st) == pytest.approx(
        {c: SHORT.gap0_mm - n * 0.2 for c in range(SHORT.n_cycles)}
    )


def test_nominal_step_is_only_a_scale():
    """Moves of 0.15 mm are found with a nominal step of 0.2 mm (and vice versa)."""
    syn = make_log(replace(SHORT, seed=3, step_mm=0.15, n_cycles=1))
    st = find_steps(syn.time_s, syn.gap_mm, 0.2).table
    np.testing.assert_allclose(st["gap_mm"], syn.steps["gap_mm"], atol=0.005)


def test_record_ending_mid_move_ends_the_last_dwell_where_the_move_starts():
    syn = make_log(replace(SHORT, seed=4, n_cycles=1))
    cut = syn.steps["move_start_s"].iloc[-1] + 0.4 * SHORT.move_s
    keep = syn.time_s < cut
    st = find_steps(syn.time_s[keep], syn.gap_mm[keep], 0.2).table
    assert len(st) == len(syn.steps) - 1
    assert st["dwell_end_s"].iloc[-1] == pytest.approx(
        syn.steps["move_start_s"].iloc[-1], abs=0.03
    )


def test_pause_inside_a_move_is_not_a_step():
    t = np.arange(0, 60, 0.01)
    g = np.where(t < 20, 15.0, 14.8)
    ramp = (t >= 20) & (t < 21.5)
    # half-way, pause for 1.5 s, then finish
    g[ramp] = np.where(t[ramp] < 20.5, 15.0 - 0.1 * (t[ramp] - 20) / 0.5, 14.9)
    fin = (t >= 21.5) & (t < 22.0)
    g[fin] = 14.9 - 0.1 * (t[fin] - 21.5) / 0.5
    st = find_steps(t, np.round(g, 3), 0.2).table
    assert len(st) == 2
    assert st["gap_mm"].tolist() == pytest.approx([15.0, 14.8])
    assert st["move_start_s"].iloc[1] == pytest.approx(20.0, abs=0.02)
    assert st["move_end_s"].iloc[1] == pytest.approx(22.0, abs=0.02)


def test_constant_gap_is_one_dwell_and_step_at():
    t = np.arange(0, 10, 0.01)
    st = find_steps(t, np.full(t.size, 15.0), 0.2).table
    assert len(st) == 1 and st["dwell_end_s"].iloc[0] == t[-1]
    assert step_at(st, 5.0) == 0 and step_at(st, 11.0) is None
    assert isinstance(st, pd.DataFrame)


def test_no_dwell_is_an_error():
    t = np.arange(0, 10, 0.01)
    with pytest.raises(ExperimentError, match="gap_mm: no dwell found"):
        find_steps(t, 15.0 - 0.1 * t, 0.2)
    with pytest.raises(ExperimentError, match="step_mm = -1"):
        find_steps(t, np.full(t.size, 15.0), -1)


def test_dwell_index_maps_times_to_dwells_and_moves_to_minus_one():
    syn = make_log(replace(SHORT, seed=6, n_cycles=1))
    st = find_steps(syn.time_s, syn.gap_mm, 0.2).table
    mid_dwell = 0.5 * (st["move_end_s"] + st["dwell_end_s"]).to_numpy()
    mid_move = 0.5 * (st["move_start_s"] + st["move_end_s"]).to_numpy()[1:]
    np.testing.assert_array_equal(dwell_index(st, mid_dwell), st["step"])
    np.testing.assert_array_equal(dwell_index(st, mid_move), -1)
    assert dwell_index(st, [-1.0, syn.time_s[-1] + 1.0]).tolist() == [-1, -1]
    assert [step_at(st, t) for t in mid_dwell] == st["step"].tolist()
