"""The self-overlap check of the strip flow's upper surface
(solver.flow.surface_overlap) on polylines whose crossings are known exactly."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.flow.strip_flow import overlap_message
from solver.flow.surface_overlap import deepest_abscissa, polyline_crossings


def test_two_crossing_segments_give_their_pair():
    # segment 0: (0,0)-(1,1); segment 1 joins; segment 2: (1,0)-(0,1) crosses 0
    x = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    i, j = polyline_crossings(x)
    assert i.tolist() == [0] and j.tolist() == [2]


def test_adjacent_and_touching_segments_do_not_count():
    # a closed square touches itself only at its start (an endpoint, not a crossing)
    x = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    assert polyline_crossings(x)[0].size == 0


def test_a_sulcus_along_the_mirror_line_is_not_an_overlap():
    # the contact zone runs down x1 = 0 (collinear segments), then the free surface
    s = np.linspace(0.0, 1.0, 40)
    contact = np.column_stack([np.zeros(20), -1.0 + s[:20]])
    free = np.column_stack([s[1:] ** 2, s[20 - 1] - 1.0 + 0.0 * s[1:] + s[1:]])
    x = np.vstack([contact, free])
    assert polyline_crossings(x)[0].size == 0


@pytest.mark.parametrize("n_loops, block", [(1, 4096), (2, 1), (5, 97), (5, 10**7)])
def test_a_prolate_trochoid_crosses_itself_once_per_loop(n_loops, block):
    # x = s - k sin s, y = -k cos s with k > 1: one loop (one crossing) per period,
    # sampled so that no vertex sits on a crossing
    k = 2.0
    s = np.linspace(-np.pi, -np.pi + 2 * np.pi * n_loops, 400 * n_loops + 1) + 1e-3
    x = np.column_stack([s - k * np.sin(s), -k * np.cos(s)])
    assert polyline_crossings(x, block=block)[0].size == n_loops


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=60),
    st.integers(1, 500),
)
def test_the_graph_of_a_function_never_crosses_itself(heights, block):
    # x1 strictly increasing: no two segments can cross
    x = np.column_stack([np.arange(len(heights), dtype=float), heights])
    assert polyline_crossings(x, block=block)[0].size == 0


def test_bad_shape_is_refused():
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        polyline_crossings(np.zeros((4, 3)))


def test_deepest_abscissa_and_the_stop_message():
    X1 = np.array([0.0, 1.0, 2.0, 3.0])
    smooth = np.array([[0.0, -1.0], [1.0, -0.5], [2.0, 0.0], [3.0, 0.5]])
    assert deepest_abscissa(X1, smooth) == 0.0
    assert overlap_message(3, X1, smooth) is None
    crossed = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert deepest_abscissa(X1, crossed) in (0.0, 2.0)
    msg = overlap_message(7, X1, crossed)
    assert msg.startswith("left the model at step 7") and "X1 = 0 and 2" in msg


def test_the_watch_records_an_early_crossing_and_stops_one_in_the_window():
    from types import SimpleNamespace

    from solver.flow.strip_flow import _OverlapWatch

    X1 = np.array([0.0, 1.0, 2.0, 3.0])
    crossed = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    smooth = np.array([[0.0, -1.0], [1.0, -0.5], [2.0, 0.0], [3.0, 0.5]])
    watch = _OverlapWatch(SimpleNamespace(B=1e-3), X1, 15.0)  # l_stop = 1.5
    rows = [{"h": 10.0}]
    for n, (h, x) in enumerate([(9.5, crossed), (9.0, smooth), (8.4, crossed)], 1):
        rows.append({"h": h})
        msg = watch.check(n, 0.1 * n, rows, x)
        assert (msg is not None) == (n == 3)
    rec = watch.record
    assert rec["crossed"] and rec["stopped"] and rec["n_steps"] == 2
    assert rec["first_step"] == 1 and rec["first_l"] == pytest.approx(0.5)
    assert rec["last_step"] == 3 and rec["last_l"] == pytest.approx(1.6)
    never = _OverlapWatch(SimpleNamespace(B=1e-3), X1, None)
    assert never.check(1, 0.1, [{"h": 10.0}, {"h": 0.0}], crossed) is None
