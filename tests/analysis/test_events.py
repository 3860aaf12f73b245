"""Sulcification events on seeded synthetic logs: found to within 0.5 s and the right
step at other rates, noise levels, step sizes, drifts, relaxations and samplings; no
false events where there is none; the reported uncertainties are honest."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from synthetic_force import Spec, make_log

from analysis.events import cycle_events, find_events
from analysis.steps import find_steps

SHORT = Spec(
    n_down=4, dwell_s=16.0, rest_s=8.0, critical_gap_mm=(15.2, 15.4), vanish_gap_mm=15.6
)

VARIANTS = {
    "100Hz-6mN": SHORT,
    "500Hz": replace(SHORT, rate_hz=500.0),
    "20Hz-2mN": replace(SHORT, rate_hz=20.0, noise_N=0.002),
    "noise-30mN": replace(SHORT, noise_N=0.03),
    "drift": replace(SHORT, drift_N_per_sqrt_s=0.002),
    "relax-big-slow": replace(SHORT, relax_N=0.05, relax_tau_s=5.0),
    "relax-big-fast": replace(SHORT, relax_N=0.05, relax_tau_s=0.5),
    "step-0.5mm": replace(
        SHORT,
        step_mm=0.5,
        gap0_mm=20.0,
        critical_gap_mm=(18.5, 19.0),
        vanish_gap_mm=19.5,
    ),
    "step-0.05mm": replace(
        SHORT,
        step_mm=0.05,
        k_N_per_mm=2.0,
        critical_gap_mm=(15.65, 15.7),
        vanish_gap_mm=15.8,
    ),
    "jitter-and-gaps": replace(SHORT, jitter=0.9, missing=4),
    "gap-reading-noise": replace(SHORT, gap_noise_mm=0.005, gap_quantum_mm=0.0),
    "slow-moves": replace(SHORT, move_s=4.0),
    "slow-drop": replace(SHORT, event_s=1.0),
    "small-jump": replace(SHORT, jump_N=-0.015),
    "long-window": replace(SHORT, dwell_s=40.0),
}


def analyse(spec: Spec, window_s: float = 1.0):
    syn = make_log(spec)
    steps = find_steps(syn.time_s, syn.gap_mm, spec.step_mm).table
    return syn, find_events(syn.time_s, syn.force_N, steps, window_s=window_s)


@pytest.mark.parametrize("name", list(VARIANTS), ids=list(VARIANTS))
def test_events_found_at_the_right_time_and_step(name):
    spec = replace(VARIANTS[name], seed=sorted(VARIANTS).index(name))
    syn, search = analyse(spec, window_s=2.0 if name == "long-window" else 1.0)
    ev = search.events
    truth = syn.events
    assert len(ev) == len(truth), (ev[["step", "time_s", "significance"]], truth)
    for row, t in zip(ev.itertuples(index=False), truth, strict=True):
        assert row.step == t["step"] and row.cycle == t["cycle"]
        assert abs(row.time_s - t["time_s"]) < 0.5, (row.time_s, t["time_s"])
        assert row.gap_mm == pytest.approx(t["gap_mm"], abs=spec.step_mm / 10)
        assert row.force_jump_N < 0
        # Jump to within its reported noise (plus 5 % for the drop's shape and the
        # relaxation left in a window).
        tol = 5 * row.force_jump_err_N + 0.05 * abs(t["jump_N"])
        assert abs(row.force_jump_N - t["jump_N"]) < tol, (row.force_jump_N, tol)


def test_event_timing_error_is_honest():
    """|t - t_true| / time_err_s over many events: a z-score."""
    z = []
    for seed in range(6):
        syn, search = analyse(replace(SHORT, seed=seed, noise_N=0.02))
        for row, t in zip(search.events.itertuples(), syn.events, strict=True):
            z.append(abs(row.time_s - t["time_s"]) / row.time_err_s)
    z = np.array(z)
    assert z.size == 12
    # |N(0, 1)| has median 0.67 and is below 4 with probability 0.99994.
    assert 0.2 < np.median(z) < 1.0 and z.max() < 4.0, z


@pytest.mark.parametrize(
    "spec",
    [
        replace(SHORT, critical_gap_mm=(None, None)),
        replace(
            SHORT,
            critical_gap_mm=(None, None),
            relax_N=0.05,
            relax_tau_s=0.5,
            drift_N_per_sqrt_s=0.002,
        ),
        replace(SHORT, critical_gap_mm=(None, None), rate_hz=500.0, noise_N=0.02),
        replace(SHORT, critical_gap_mm=(None, None), jitter=0.9, missing=6),
    ],
    ids=["plain", "relaxation-and-drift", "500Hz-noisy", "jitter-and-gaps"],
)
def test_no_false_events_without_a_jump(spec):
    for seed in range(8):
        _, search = analyse(replace(spec, seed=100 + seed))
        assert search.events.empty, (seed, search.events)
        # The best candidate of every dwell stays below the threshold.
        z = search.scans["significance"].fillna(0.0)
        assert (z < search.threshold_sigma).all(), z.max()


def test_a_cycle_that_never_reaches_the_critical_gap_has_no_event():
    syn, search = analyse(replace(SHORT, seed=4, critical_gap_mm=(15.2, None)))
    per_cycle = cycle_events(search.events)
    assert set(per_cycle) == {0}
    assert per_cycle[0]["step"] == syn.events[0]["step"]


def test_reported_noise_matches_injected_noise():
    """White noise: sigma_D = sigma sqrt(2 / n) for windows of n samples."""
    spec = replace(SHORT, seed=9, noise_N=0.01)
    _, search = analyse(spec)
    expected = 0.01 * np.sqrt(2 / 100)
    np.testing.assert_allclose(search.scans["noise_N"].median(), expected, rtol=0.1)


def test_threshold_follows_the_false_alarm_rate():
    syn = make_log(replace(SHORT, seed=3))
    steps = find_steps(syn.time_s, syn.gap_mm, 0.2).table
    loose = find_events(syn.time_s, syn.force_N, steps, false_alarm_rate=0.1)
    strict = find_events(syn.time_s, syn.force_N, steps, false_alarm_rate=1e-4)
    assert loose.threshold_sigma < strict.threshold_sigma
    with pytest.raises(ValueError, match="false_alarm_rate = 0"):
        find_events(syn.time_s, syn.force_N, steps, false_alarm_rate=0)
