"""Caustic events by what the light does: a broadening band, the precursor's dark
centre growing over several steps, a shadow wider than the field, the field going
dark, the central sheet's return; all on profiles whose events are known by
construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.caustic import history_events, light_events
from analysis.shadow import LightCriteria, light_features, light_table

X = np.arange(-21.0, 21.0, 0.15)  # sample-a's field: +-21 mm, 0.15 mm pixels


def band(x: np.ndarray, rms_mm: float, power: float = 1.0) -> np.ndarray:
    """A smooth-branch band: a Gaussian of the given RMS width carrying ``power``."""
    return power * np.exp(-0.5 * (x / rms_mm) ** 2) / (rms_mm * np.sqrt(2 * np.pi))


def shadowed(x: np.ndarray, rms_mm: float, half_mm: float, flank_mm: float = 0.6):
    """The band with the light of |x| < half_mm moved into two flanks just outside
    it (power conserved), as a sulcus does."""
    b = band(x, rms_mm)
    dx = float(x[1] - x[0])
    inside = np.abs(x) < half_mm
    moved = b[inside].sum() * dx
    flanks = np.exp(-0.5 * ((np.abs(x) - half_mm - flank_mm) / flank_mm) ** 2)
    flanks *= 0.5 * moved / (flank_mm * np.sqrt(2 * np.pi))  # each: half, wherever
    return np.where(inside, 0.0, b) + flanks


def dipped(x: np.ndarray, rms_mm: float, depth: float, width_mm: float):
    """The band with a central dip of relative ``depth`` (the precursor)."""
    return band(x, rms_mm) * (1 - depth * np.exp(-0.5 * (x / width_mm) ** 2))


def noisy(rows: list[np.ndarray], seed: int, level: float = 0.01) -> np.ndarray:
    """Rows on a dark level with camera noise, scaled to a peak of ~0.6."""
    rng = np.random.default_rng(seed)
    h = np.array(rows)
    h = 0.07 + 0.6 * h / h[0].max()
    return h + level * rng.standard_normal(h.shape)


def loading_cycle() -> tuple[list[np.ndarray], np.ndarray, dict]:
    """Rows in time order: the band broadens (rms 3 -> 8 mm) over 10 steps, a
    precursor dip deepens over 4 steps (depth 0.2 -> 0.72), then the sulcus: a
    field-wide shadow (flanks at +-24 mm, outside the +-21 mm field) that shrinks
    on unloading to 2 mm and vanishes."""
    rows, gap = [], []
    g = 16.0
    for rms in np.linspace(3.0, 8.0, 10):
        rows.append(band(X, rms))
        gap.append(g)
        g -= 0.2
    for depth in (0.2, 0.3, 0.65, 0.72):
        rows.append(dipped(X, 8.0, depth, 1.2))
        gap.append(g)
        g -= 0.2
    formation = len(rows)
    halves = [24.0, 22.0, 18.0, 12.0, 8.0, 5.0, 3.0, 2.0]
    for half in halves:
        rows.append(shadowed(X, 8.0, half))
        gap.append(g)
        g += 0.4
    vanishing = len(rows)
    for rms in (4.0, 3.5, 3.0):
        rows.append(band(X, rms))
        gap.append(g)
        g += 0.2
    return rows, np.round(gap, 6), {"formation": formation, "vanishing": vanishing}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("scale", [1.0, 0.3])
def test_precursor_is_told_from_the_sulcus_and_the_shadow_is_wider_than_the_field(
    seed, scale
):
    rows, gap, want = loading_cycle()
    h = scale * noisy(rows, seed)
    features, events = history_events(X, h, gap)
    ev = events.iloc[0]
    assert int(ev.formation_step) == want["formation"]
    assert int(ev.vanishing_step) == want["vanishing"]
    assert ev.formation_kind == "abrupt"
    # the precursor deeper than half its sides (depth 0.65, 0.72): two rows, reported
    assert int(ev.n_precursor) == 2
    assert ev.precursor_gap_mm == pytest.approx(gap[want["formation"] - 2])
    # flanks outside the field: the width is the field's, a lower bound
    assert bool(ev.formation_width_lower_bound)
    assert ev.formation_width_mm == pytest.approx(X[-1] - X[0], abs=0.2)
    # the broadening band (its centre dims to 3/8 of the reference) is no shadow
    assert not features["dark_centre"].iloc[:10].any()
    c = np.argmin(np.abs(X))
    assert rows[9][c] / rows[0][c] == pytest.approx(3 / 8)
    inside = np.zeros(len(rows), bool)
    inside[want["formation"] : want["vanishing"]] = True
    np.testing.assert_array_equal(features["shows_shadow"].to_numpy(), inside)


def test_flanks_in_the_field_give_the_shadow_width():
    """A shadow of half-width 8 mm with flanks at +-8.6 mm: the band's edges are
    where the light reaches half of each flank (within a pixel)."""
    ref = band(X, 3.0)
    row = shadowed(X, 3.0, 8.0)
    f = light_features(row, X, ref)
    assert f["sheet_gone"] and f["dark_centre"] and not f["width_lower_bound"]
    # the half level of a Gaussian flank (sigma 0.6 mm) centred 0.6 mm outside
    half = 8.0 + 0.6 - 0.6 * np.sqrt(2 * np.log(2))
    assert f["width_mm"] == pytest.approx(2 * half, abs=0.15)
    assert f["left_peak_mm"] == pytest.approx(-8.6, abs=0.15)
    assert f["right_peak_mm"] == pytest.approx(8.6, abs=0.15)


@pytest.mark.parametrize("offset_px", [-3, 0, 2])
def test_a_three_sample_shadow_in_a_saturated_core_is_a_dark_centre(offset_px):
    """The narrowest shadow a camera resolves: three dark samples (10 % of the
    light) between the saturated samples of a sheet whose core is wider than the
    shadow (an 8-bit record of a vanishing sulcus). The core's edge, at half the
    sheet's peak, holds less light than a wide mean over the shadow; the centre is
    where the frame keeps the least of the sheet's light, and that is the shadow.
    The same row without the shadow has no dark centre."""
    x = np.arange(-12.0, 12.0, 0.16)
    sheet = np.exp(-0.5 * (x / 2.0) ** 2)
    level = 0.9  # the camera saturates above it: NaN
    ref = np.where(sheet > level, np.nan, sheet)
    row = ref.copy()
    c = int(np.argmin(np.abs(x))) + offset_px
    row[c - 1 : c + 2] = 0.1 * sheet[c - 1 : c + 2]
    f = light_features(row, x, ref)
    assert f["dark_centre"]
    assert f["centre_mm"] == pytest.approx(x[c], abs=0.17)
    assert f["centre_transmission"] < LightCriteria().relit_transmission
    plain = light_features(ref, x, ref)
    assert not plain["dark_centre"] and plain["centre_transmission"] > 0.9


def test_field_going_dark_is_a_formation_and_the_return_a_vanishing():
    """All the light leaves a narrow field: the frames are the dark level alone."""
    rows = [band(X, 3.0)] * 3 + [np.zeros_like(X)] * 4 + [band(X, 3.0)] * 2
    h = noisy([r + 1e-9 for r in rows], seed=5)
    features, events = history_events(X, h, 14.0 + 0.2 * np.arange(len(rows)))
    assert int(events.formation_step.iloc[0]) == 3
    assert int(events.vanishing_step.iloc[0]) == 7
    assert features["sheet_gone"].iloc[3:7].all()
    assert features["width_lower_bound"].iloc[3:7].all()


def test_a_sheet_that_fades_continuously_is_a_gradual_formation():
    """The dip deepens by less than a factor 2 per step down to a dark centre: no
    abrupt change; the first row dark beside its light is reported as gradual."""
    depths = [0.0, 0.3, 0.5, 0.62, 0.72, 0.8, 0.86, 0.9, 0.93]
    rows = [dipped(X, 4.0, d, 1.5) for d in depths]
    gap = 16 - 0.2 * np.arange(9)
    features, events = history_events(X, noisy(rows, 3, 0.002), gap)
    ev = events.iloc[0]
    gone = np.flatnonzero(features["sheet_gone"].to_numpy())
    assert gone.size and ev.formation_kind == "gradual"
    assert int(ev.formation_step) == gone[0]
    dark = features["dark_centre"].to_numpy()
    # the dark centre grew over several steps before the sheet was gone
    assert int(ev.n_precursor) == int(dark[: gone[0]].sum()) >= 3
    assert dark[int(np.argmax(dark)) : gone[0]].all()


def test_cycles_are_separate_and_no_vanishing_precedes_its_formation():
    rows, gap, want = loading_cycle()
    h = noisy(rows + rows, seed=9)
    cycle = np.r_[np.zeros(len(rows), int), np.ones(len(rows), int)]
    _, events = history_events(X, h, np.r_[gap, gap], cycle)
    assert list(events.cycle) == [0, 1]
    n = len(rows)
    assert list(events.formation_step) == [want["formation"], n + want["formation"]]
    assert list(events.vanishing_step) == [want["vanishing"], n + want["vanishing"]]
    assert (events.vanishing_step > events.formation_step).all()


def test_light_events_follow_time_not_row_order():
    """Frames given out of time order: the events are those of the time order."""
    rows, gap, want = loading_cycle()
    h = noisy(rows, seed=4)
    n = len(rows)
    perm = np.random.default_rng(0).permutation(n)
    frames = pd.DataFrame(
        {
            "frame": np.arange(n),
            "time_s": np.arange(n, dtype=float)[perm],
            "step": perm,
            "cycle": 0,
            "gap_mm": gap[perm],
        }
    )
    table = light_table(h[perm], X, h[0], light=LightCriteria())
    inside, events = light_events(table, frames)
    assert int(events.formation_step.iloc[0]) == want["formation"]
    assert int(events.vanishing_step.iloc[0]) == want["vanishing"]
    sulcus = (perm >= want["formation"]) & (perm < want["vanishing"])
    np.testing.assert_array_equal(inside, sulcus)
