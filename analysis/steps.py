"""Plate steps, dwells and loading cycles from the motors' ``gap_mm`` record.

A *step* is one plate move followed by the dwell that holds its gap. The steps table
(a pandas DataFrame) has exactly the columns

========================  ===================================================
``step``                  0-based index
``cycle``                 0-based loading cycle
``branch``                ``"loading"`` (gap decreased) or ``"unloading"``
``move_start_s``          last sample at the previous gap (s)
``move_end_s``            first sample at the new gap (s)
``dwell_end_s``           the next move's start, or the record's last time (s)
``gap_mm``                gap held during the dwell (median of the dwell, mm)
``gap_before_mm``         gap held before the move (mm)
========================  ===================================================

The initial rest before the first move is step 0: it has no move, so
``move_start_s`` and ``gap_before_mm`` are NaN, ``move_end_s`` is the time of the first
sample at its gap (the record's start unless the record starts mid-move), and its
branch is ``"loading"`` (the rest before the first decrease belongs to cycle 0's
loading). A dwell is ``[move_end_s, dwell_end_s]`` for every step.

Cycle k runs from the start of its run of decreasing gap to the start of the next
such run (``EXPERIMENT_FORMAT.md``).

Method
------
1. ``g~`` = running median of ``gap_mm`` (removes isolated reporting spikes; a median
   keeps a ramp's edges where they are).
2. A sample is *stationary* when ``|g~(t + tau) - g~(t - tau)| <= delta`` (``g~``
   interpolated in time, so sampling jitter and gaps do not matter), ``tau = 0.5 s``,
   ``delta = max(0.05 step_mm, 6 sigma)``, sigma the robust noise of ``g~``.
3. Stationary runs of at least ``2 tau`` are plateaus; neighbours whose median gaps
   differ by less than ``step_mm / 4`` are one plateau (a pause or a wobble is not a
   move). The nominal ``step_mm`` is used only as this scale.
4. Each move's edges: the last sample within the noise band of the old plateau's
   local level, and the first within the band of the new one. When the reading is
   noisy (the band is wider than the quantisation), a line through the first and
   last quarter of the ramp, extrapolated to the levels, moves the edges outward
   (a dwell is then shortened rather than contaminated by the move).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError

#: The columns that place each dwell in time and gap (what a caller mapping frames
#: or samples to steps needs), then the rest of the steps table.
DWELL_COLUMNS = (
    "step",
    "cycle",
    "branch",
    "move_start_s",
    "move_end_s",
    "dwell_end_s",
    "gap_mm",
)
STEP_COLUMNS = (*DWELL_COLUMNS, "gap_before_mm")


@dataclass(frozen=True)
class StepDetection:
    """Result of :func:`find_steps`."""

    table: pd.DataFrame
    gap_noise_mm: float  # robust noise of the smoothed gap record
    threshold_mm: float  # stationarity threshold delta
    n_moves: int
    message: str


def _running_median(x: np.ndarray, n: int) -> np.ndarray:
    return pd.Series(x).rolling(n, center=True, min_periods=1).median().to_numpy(float)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of True runs."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _extrapolate(
    t: np.ndarray,
    gs: np.ndarray,
    idx: np.ndarray,
    lev_a: float,
    lev_b: float,
    at_start: bool,
) -> float:
    """Time where a line through the first (or last) quarter of a move's ramp meets
    the old (or new) level; +-inf when the ramp is too short to fit."""
    frac = (gs[idx] - lev_a) / (lev_b - lev_a)
    sel = (frac > 0.02) & (frac < 0.25) if at_start else (frac > 0.75) & (frac < 0.98)
    if at_start:
        sel &= np.cumsum(frac > 0.5) == 0  # before the ramp's middle
    else:
        sel &= np.cumsum((frac < 0.5)[::-1])[::-1] == 0  # after it
    if sel.sum() < 3:
        return np.inf if at_start else -np.inf
    slope, icpt = np.polyfit(t[idx[sel]], frac[sel], 1)
    if slope <= 0:
        return np.inf if at_start else -np.inf
    return float(((0.0 if at_start else 1.0) - icpt) / slope)


def find_steps(
    time_s: np.ndarray,
    gap_mm: np.ndarray,
    step_mm: float,
    *,
    tau_s: float = 0.5,
) -> StepDetection:
    """Find plate moves, dwells and cycles in a gap record.

    Parameters
    ----------
    time_s, gap_mm
        samples (s, mm); ``time_s`` strictly increasing.
    step_mm
        nominal gap change per step (mm), used only as a scale: a move is a level
        change of at least ``step_mm / 4``.
    tau_s
        half-width of the stationarity test (s).

    Returns
    -------
    StepDetection with the steps table (see the module docstring).
    """
    t = np.asarray(time_s, dtype=float)
    g = np.asarray(gap_mm, dtype=float)
    if not (np.isfinite(step_mm) and step_mm > 0):
        raise ExperimentError(f"step_mm = {step_mm!r}: expected a positive number")
    if t.size < 2:
        raise ExperimentError("gap_mm: fewer than 2 samples, no dwell can be found")
    dt = float(np.median(np.diff(t)))
    n_med = int(np.clip(round(0.1 / dt) | 1, 3, 51))
    gs = _running_median(g, n_med)
    resid = g - gs
    sigma_raw = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
    sigma = 1.25 * sigma_raw / np.sqrt(n_med)
    delta = max(0.05 * step_mm, 6.0 * np.sqrt(2.0) * sigma)
    min_level = 0.25 * step_mm
    band = max(4.0 * sigma, 1e-3 * step_mm)

    change = np.abs(np.interp(t + tau_s, t, gs) - np.interp(t - tau_s, t, gs))
    stationary = change <= delta
    runs = [r for r in _runs(stationary) if t[r[1]] - t[r[0]] >= 2 * tau_s - 1.5 * dt]
    if not runs:
        raise ExperimentError(
            "gap_mm: no dwell found: the gap never stays within "
            f"{delta:.3g} mm for {2 * tau_s:g} s (expected dwells between plate moves "
            f"of about step_mm = {step_mm:g})"
        )
    # Merge neighbouring runs whose levels differ by less than a quarter step.
    merged: list[list[int]] = [[runs[0][0], runs[0][1]]]
    for a, b in runs[1:]:
        lev_prev = float(np.median(g[merged[-1][0] : merged[-1][1] + 1]))
        lev = float(np.median(g[a : b + 1]))
        if abs(lev - lev_prev) < min_level:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    levels = [float(np.median(g[a : b + 1])) for a, b in merged]

    def local_level(a: int, b: int, at_end: bool) -> float:
        if at_end:
            a = max(a, int(np.searchsorted(t, t[b] - 2 * tau_s)))
        else:
            b = min(b, int(np.searchsorted(t, t[a] + 2 * tau_s)))
        return float(np.median(g[a : b + 1]))

    n = t.size
    move_start = [np.nan]
    move_end = []
    # Step 0: the first sample at the first level.
    a0, b0 = merged[0]
    lev0 = local_level(a0, b0, at_end=False)
    off = np.flatnonzero(np.abs(gs[: a0 + 1] - lev0) > band)
    move_end.append(t[off[-1] + 1] if off.size else t[0])
    for j in range(1, len(merged)):
        a_prev, b_prev = merged[j - 1]
        a, b = merged[j]
        lev_a = local_level(a_prev, b_prev, at_end=True)
        lev_b = local_level(a, b, at_end=False)
        seg = slice(b_prev, a + 1)
        idx = np.arange(b_prev, a + 1)
        away_a = np.flatnonzero(np.abs(gs[seg] - lev_a) > band)
        away_b = np.flatnonzero(np.abs(gs[seg] - lev_b) > band)
        i_start = idx[away_a[0] - 1] if away_a.size and away_a[0] > 0 else b_prev
        i_end = idx[away_b[-1] + 1] if away_b.size and away_b[-1] + 1 < idx.size else a
        t_start, t_end = float(t[i_start]), float(t[max(i_end, i_start)])
        if sigma > 0:
            # A noisy reading leaves its band late: extrapolate the first and last
            # quarter of the ramp back to the levels (earlier start, later end).
            t_start = min(t_start, _extrapolate(t, gs, idx, lev_a, lev_b, True))
            t_end = max(t_end, _extrapolate(t, gs, idx, lev_a, lev_b, False))
            t_start, t_end = max(t_start, float(t[b_prev])), min(t_end, float(t[a]))
        move_start.append(t_start)
        move_end.append(t_end)
    # The last dwell ends at the record's end, or where a final move leaves it.
    a_last, b_last = merged[-1]
    lev_last = local_level(a_last, b_last, at_end=True)
    tail = np.flatnonzero(np.abs(gs[b_last:] - lev_last) > band)
    last_end = t[b_last + tail[0] - 1] if tail.size else t[n - 1]
    dwell_end = move_start[1:] + [last_end]

    steps, cycles, branches, before = [], [], [], [np.nan] + levels[:-1]
    cycle, seen_decrease, prev_dec = 0, False, False
    for j, lev in enumerate(levels):
        dec = j > 0 and lev < before[j]
        if dec and not prev_dec:
            if seen_decrease:
                cycle += 1
            seen_decrease = True
        prev_dec = dec
        steps.append(j)
        cycles.append(cycle)
        branches.append("loading" if (j == 0 or dec) else "unloading")
    table = pd.DataFrame(
        {
            "step": np.array(steps, dtype=np.int64),
            "cycle": np.array(cycles, dtype=np.int64),
            "branch": branches,
            "move_start_s": np.array(move_start, dtype=float),
            "move_end_s": np.array(move_end, dtype=float),
            "dwell_end_s": np.array(dwell_end, dtype=float),
            "gap_mm": np.array(levels, dtype=float),
            "gap_before_mm": np.array(before, dtype=float),
        }
    )
    return StepDetection(
        table=table,
        gap_noise_mm=float(sigma_raw),
        threshold_mm=float(delta),
        n_moves=len(levels) - 1,
        message=f"{len(levels) - 1} plate moves, {cycle + 1} cycle(s)",
    )


def cycle_min_gaps(steps: pd.DataFrame) -> dict[int, float]:
    """Smallest held gap of each cycle (mm)."""
    return {int(c): float(g["gap_mm"].min()) for c, g in steps.groupby("cycle")}


def step_at(steps: pd.DataFrame, time_s: float) -> int | None:
    """The step whose dwell ``[move_end_s, dwell_end_s]`` holds ``time_s``, or None
    during a move or outside the record."""
    inside = (steps["move_end_s"] <= time_s) & (time_s <= steps["dwell_end_s"])
    hits = np.flatnonzero(inside.to_numpy())
    return int(steps["step"].iloc[hits[0]]) if hits.size else None


def dwell_index(steps: pd.DataFrame, time_s: np.ndarray) -> np.ndarray:
    """Vectorised :func:`step_at`: the step whose dwell holds each time, -1 during
    a move or outside the record (e.g. to map video frames to equilibrated steps)."""
    t = np.atleast_1d(np.asarray(time_s, dtype=float))
    start = steps["move_end_s"].to_numpy(float)
    end = steps["dwell_end_s"].to_numpy(float)
    j = np.searchsorted(start, t, side="right") - 1
    ok = (j >= 0) & (t <= end[np.clip(j, 0, None)])
    return np.where(ok, steps["step"].to_numpy()[np.clip(j, 0, None)], -1)
