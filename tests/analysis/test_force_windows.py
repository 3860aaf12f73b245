"""Averaging windows: exact statistics, alignment to the record start, gaps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.errors import ExperimentError
from analysis.windows import window_stats


def test_windows_match_direct_statistics_with_a_gap():
    rng = np.random.default_rng(3)
    t = 1000.37 + np.arange(0, 20, 0.01)
    t = t[(t < 1005.0) | (t >= 1008.2)]  # a gap: windows 5, 6 and 7 empty
    v = 4.0 + rng.normal(0, 0.006, t.size)
    w = window_stats(t, v, 1.0)
    assert 5 not in set(w["window"]) and 6 not in set(w["window"])
    for row in w.itertuples(index=False):
        sel = (t >= t[0] + row.window) & (t < t[0] + row.window + 1.0)
        np.testing.assert_allclose(row.mean, v[sel].mean(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(row.std, v[sel].std(ddof=1), rtol=1e-9)
        assert row.count == sel.sum()
    np.testing.assert_allclose(w["t_start_s"], t[0] + w["window"].to_numpy())


def test_windows_are_aligned_to_the_record_start_not_the_clock():
    t = 7.25 + np.arange(0, 3, 0.5)
    w = window_stats(t, np.arange(t.size, dtype=float), 1.0)
    np.testing.assert_allclose(w["t_start_s"], [7.25, 8.25, 9.25])
    np.testing.assert_allclose(w["mean"], [0.5, 2.5, 4.5])


@pytest.mark.parametrize("noise", [0.001, 0.006, 0.05], ids=["1mN", "6mN", "50mN"])
def test_reported_std_matches_injected_noise(noise):
    rng = np.random.default_rng(11)
    t = np.arange(0, 200, 0.01)
    w = window_stats(t, 3.0 + rng.normal(0, noise, t.size), 1.0)
    # The mean of 200 window variances (99 dof each) is within ~1 % of sigma^2.
    np.testing.assert_allclose(np.sqrt(np.mean(w["std"] ** 2)), noise, rtol=0.03)


def test_single_sample_window_has_nan_std_and_bad_width_raises():
    w = window_stats(np.array([0.0, 5.0]), np.array([1.0, 2.0]), 1.0)
    assert list(w["count"]) == [1, 1] and w["std"].isna().all()
    with pytest.raises(ExperimentError, match="window_s = 0"):
        window_stats(np.array([0.0]), np.array([1.0]), 0)


@given(
    st.lists(st.floats(0.001, 3.0), min_size=1, max_size=200),
    st.floats(0.05, 5.0),
)
@settings(max_examples=60, deadline=None)
def test_windows_partition_the_samples(steps, width):
    t = 100.0 + np.cumsum(steps)
    v = np.sin(t)
    w = window_stats(t, v, width)
    assert w["count"].sum() == t.size and (w["count"] > 0).all()
    assert np.all(np.diff(w["window"]) > 0)
    # Window sums add up to the total.
    np.testing.assert_allclose((w["mean"] * w["count"]).sum(), v.sum(), atol=1e-9)
    k = np.floor((t - t[0]) / width).astype(int)
    np.testing.assert_array_equal(np.unique(k), w["window"])
