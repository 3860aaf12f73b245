"""Force–gap curves: equilibrated force per dwell against the synthetic model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from synthetic_force import Spec, make_log

from analysis.curves import CURVE_COLUMNS, force_gap_curve
from analysis.events import find_events
from analysis.steps import find_steps

SPEC = Spec(
    n_down=4,
    dwell_s=30.0,
    rest_s=25.0,
    critical_gap_mm=(15.2, None),
    vanish_gap_mm=15.6,
)


@pytest.mark.parametrize("noise", [0.002, 0.006, 0.02], ids=["2mN", "6mN", "20mN"])
def test_equilibrated_force_and_its_noise(noise):
    spec = replace(SPEC, seed=5, noise_N=noise)
    syn = make_log(spec)
    steps = find_steps(syn.time_s, syn.gap_mm, spec.step_mm).table
    events = find_events(syn.time_s, syn.force_N, steps).events
    curve = force_gap_curve(syn.time_s, syn.force_N, steps, events=events)
    assert tuple(curve.columns) == CURVE_COLUMNS
    assert (curve["n_windows"] == 10).all()
    # Model without sulcus: f0 + k (gap0 - gap) (the relaxation has decayed by
    # exp(-10 s / 3 s) to 0.3 mN at the start of the last 10 s).
    expected = spec.f0_N + spec.k_N_per_mm * (spec.gap0_mm - curve["gap_mm"])
    on_sulcus = np.zeros(len(curve), dtype=bool)
    ev = syn.events[0]
    c0 = curve["cycle"] == 0
    on_sulcus[c0 & (curve["step"] >= ev["step"])] = True
    on_sulcus &= ~(
        (curve["branch"] == "unloading") & (curve["gap_mm"] >= spec.vanish_gap_mm)
    )
    expected = expected + np.where(on_sulcus, spec.jump_N, 0.0)
    # Each point to 5 of its standard errors (plus 0.5 mN of leftover relaxation).
    tol = 5 * curve["force_sem_N"] + 5e-4
    assert (np.abs(curve["force_N"] - expected) < tol).all(), (
        curve["force_N"] - expected
    )
    # The error bar is the injected noise (10 windows of 100 samples: ~2 %).
    np.testing.assert_allclose(curve["force_std_N"].median(), noise, rtol=0.05)
    # The standard error is that of a mean of 1000 samples.
    np.testing.assert_allclose(
        curve["force_sem_N"].median(), noise / np.sqrt(1000), rtol=0.35
    )


def test_short_dwell_gives_nan_not_a_wrong_number():
    t = np.arange(0, 3, 0.01)
    steps = pd.DataFrame(
        {
            "step": [0],
            "cycle": [0],
            "branch": ["loading"],
            "move_start_s": [np.nan],
            "move_end_s": [0.0],
            "dwell_end_s": [0.9],
            "gap_mm": [15.0],
            "gap_before_mm": [np.nan],
        }
    )
    curve = force_gap_curve(t, np.ones(t.size), steps)
    assert curve["n_windows"].iloc[0] == 0 and np.isnan(curve["force_N"].iloc[0])
