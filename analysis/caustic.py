"""Caustic record against the plate steps: frames to steps, raster history, events.

The shadow decision of one raster row is :mod:`analysis.shadow` (re-exported here).
A frame at time t belongs to the step whose dwell holds it; the raster history
averages each step's frames into one row; per cycle, formation is the first frame
(in time, among frames in a dwell) that shows the shadow and vanishing the first
later frame of the cycle without it. :func:`history_events` does the same for a
raster history (one row per step, e.g. a simulated one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError
from analysis.shadow import (
    FEATURE_COLUMNS,
    ShadowCriteria,
    quantization_step,
    robust_noise,
    shadow_features,
    shadow_table,
)
from analysis.steps import DWELL_COLUMNS

__all__ = [
    "EVENT_COLUMNS",
    "FEATURE_COLUMNS",
    "MeasuredHistory",
    "ShadowCriteria",
    "assign_frames",
    "caustic_events",
    "history_events",
    "quantization_step",
    "raster_history",
    "reference_profile",
    "robust_noise",
    "shadow_features",
    "shadow_table",
]


def _check_steps(steps: pd.DataFrame) -> None:
    missing = [c for c in DWELL_COLUMNS if c not in steps.columns]
    if missing:
        raise ExperimentError(
            f"steps table lacks column(s) {missing}; found {list(steps.columns)},"
            f" expected {list(DWELL_COLUMNS)}"
        )


def assign_frames(
    times_s: np.ndarray, steps: pd.DataFrame, *, settle_s: float = 0.0
) -> pd.DataFrame:
    """Map frames to plate steps by their times.

    A frame at time t belongs to the step whose dwell holds it,
    ``move_end_s + settle_s <= t <= dwell_end_s``; a frame taken during a plate move (or
    before the plate settled) belongs to no step (step = -1, gap NaN).

    Parameters
    ----------
    times_s : numpy.ndarray
        (n_frames,) frame times on the experiment clock (s).
    steps : pandas.DataFrame
        Columns ``step, cycle, branch, move_start_s, move_end_s, dwell_end_s, gap_mm``.
    settle_s : float
        Time after a move's end before a frame counts as equilibrated (s).

    Returns
    -------
    pandas.DataFrame
        One row per frame: ``frame, time_s, step, cycle, branch, gap_mm``.
    """
    _check_steps(steps)
    t = np.asarray(times_s, dtype=float)
    start = steps["move_end_s"].to_numpy(float) + settle_s
    end = steps["dwell_end_s"].to_numpy(float)
    inside = (t[:, None] >= start[None, :]) & (t[:, None] <= end[None, :])
    has = inside.any(axis=1)
    row = np.where(has, inside.argmax(axis=1), -1)
    table = pd.DataFrame({"frame": np.arange(t.size), "time_s": t})
    pick = steps.reset_index(drop=True)
    table["step"] = np.where(has, pick["step"].to_numpy()[row], -1)
    table["cycle"] = np.where(has, pick["cycle"].to_numpy()[row], -1)
    table["branch"] = np.where(has, pick["branch"].to_numpy(object)[row], None)
    table["gap_mm"] = np.where(has, pick["gap_mm"].to_numpy(float)[row], np.nan)
    return table


@dataclass(frozen=True)
class MeasuredHistory:
    """The measured raster history: one row per plate step in cycle order (the
    camera's frames of each step averaged; cf. :class:`optics.render.RasterHistory`,
    the simulated one, a raster per computed state).

    Attributes
    ----------
    image : numpy.ndarray
        (n_steps, n_x) mean linear intensity of the step's frames; NaN rows for steps
        without a frame.
    x_mm : numpy.ndarray
        (n_x,) screen x (mm).
    steps : pandas.DataFrame
        The steps in row order (``step, cycle, branch, gap_mm``) and ``n_frames``.
    """

    image: np.ndarray
    x_mm: np.ndarray
    steps: pd.DataFrame


def raster_history(
    profiles: np.ndarray,
    x_mm: np.ndarray,
    frames: pd.DataFrame,
    steps: pd.DataFrame,
) -> MeasuredHistory:
    """Average each step's frames into one row; rows ordered by (cycle, step).

    Parameters
    ----------
    profiles : numpy.ndarray
        (n_frames, n_x) profiles.
    x_mm : numpy.ndarray
        (n_x,) screen x (mm).
    frames : pandas.DataFrame
        Output of :func:`assign_frames`.
    steps : pandas.DataFrame
        The steps table.
    """
    _check_steps(steps)
    profiles = np.atleast_2d(profiles)
    if len(frames) != profiles.shape[0]:
        raise ExperimentError(
            f"{profiles.shape[0]} profiles but {len(frames)} frame times"
        )
    order = steps.sort_values(["cycle", "step"], kind="stable").reset_index(drop=True)
    image = np.full((len(order), profiles.shape[1]), np.nan)
    counts = np.zeros(len(order), dtype=int)
    step_of = frames["step"].to_numpy()
    for r, s in enumerate(order["step"].to_numpy()):
        sel = step_of == s
        counts[r] = int(sel.sum())
        if counts[r]:
            block = profiles[sel]
            # nanmean would warn on an all-saturated column; keep NaN there instead.
            with np.errstate(invalid="ignore"):
                n = np.isfinite(block).sum(axis=0)
                image[r] = np.where(
                    n > 0, np.nansum(block, axis=0) / np.maximum(n, 1), np.nan
                )
    table = order[["step", "cycle", "branch", "gap_mm"]].copy()
    table["n_frames"] = counts
    return MeasuredHistory(image, np.asarray(x_mm, float), table)


EVENT_COLUMNS = (
    "cycle",
    "formation_gap_mm",
    "formation_step",
    "formation_frame",
    "vanishing_gap_mm",
    "vanishing_step",
    "vanishing_frame",
)


def caustic_events(shows_shadow: np.ndarray, frames: pd.DataFrame) -> pd.DataFrame:
    """Formation and vanishing of the shadow in each cycle.

    ``formation_gap_mm`` is the gap of the cycle's first frame (in time, among frames
    that belong to a step) that shows the shadow; ``vanishing_gap_mm`` the gap of the
    first later frame of the cycle without it. NaN (step/frame -1) when the event is
    not seen.

    Parameters
    ----------
    shows_shadow : numpy.ndarray
        (n_frames,) bool decisions (:func:`shadow_table` column ``shows_shadow``).
    frames : pandas.DataFrame
        Output of :func:`assign_frames`.

    Returns
    -------
    pandas.DataFrame
        One row per cycle with the :data:`EVENT_COLUMNS`.
    """
    shows = np.asarray(shows_shadow, dtype=bool)
    if shows.shape != (len(frames),):
        raise ExperimentError(f"{shows.size} shadow decisions but {len(frames)} frames")
    table = frames.assign(shows=shows)
    table = table[table["step"] >= 0].sort_values("time_s", kind="stable")
    rows = []
    for cycle, group in table.groupby("cycle", sort=True):
        row = dict.fromkeys(EVENT_COLUMNS, np.nan)
        row.update(
            cycle=int(cycle),
            formation_step=-1,
            formation_frame=-1,
            vanishing_step=-1,
            vanishing_frame=-1,
        )
        flags = group["shows"].to_numpy()
        on = np.flatnonzero(flags)
        if on.size:
            f = group.iloc[on[0]]
            row.update(
                formation_gap_mm=float(f["gap_mm"]),
                formation_step=int(f["step"]),
                formation_frame=int(f["frame"]),
            )
            off = np.flatnonzero(~flags[on[0] :])
            if off.size:
                v = group.iloc[on[0] + off[0]]
                row.update(
                    vanishing_gap_mm=float(v["gap_mm"]),
                    vanishing_step=int(v["step"]),
                    vanishing_frame=int(v["frame"]),
                )
        rows.append(row)
    return pd.DataFrame(rows, columns=list(EVENT_COLUMNS))


def reference_profile(
    profiles: np.ndarray, frames: pd.DataFrame
) -> tuple[np.ndarray, np.ndarray]:
    """The unshadowed sheet profile: the median of the frames of the first dwell (in
    time) that holds frames, before any plate move brings the sulcus.

    Parameters
    ----------
    profiles : numpy.ndarray
        (n_frames, n_x) linear intensity; NaN = saturated.
    frames : pandas.DataFrame
        Output of :func:`assign_frames`.

    Returns
    -------
    reference : numpy.ndarray
        (n_x,) median profile (NaN where every frame of the dwell saturated).
    used : numpy.ndarray
        Indices of the frames it was made from.

    Raises
    ------
    ExperimentError
        No frame lies in a dwell.
    """
    profiles = np.atleast_2d(profiles)
    in_dwell = frames[frames["step"] >= 0].sort_values("time_s", kind="stable")
    if in_dwell.empty:
        raise ExperimentError(
            f"none of the {len(frames)} frames lies in a dwell of the plate steps; "
            "expected frames of the first dwell as the unshadowed reference"
        )
    first = in_dwell["step"].iloc[0]
    used = in_dwell.loc[in_dwell["step"] == first].index.to_numpy()
    block = profiles[used]
    with np.errstate(invalid="ignore"):
        n = np.isfinite(block).sum(axis=0)
        ref = np.full(block.shape[1], np.nan)
        ref[n > 0] = np.nanmedian(block[:, n > 0], axis=0)
    return ref, used


def history_events(
    x_mm: np.ndarray,
    history: np.ndarray,
    gap_mm: np.ndarray,
    cycle: np.ndarray | None = None,
    criteria: ShadowCriteria | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Shadow features per row of a raster history and the events of each cycle.

    The rows are steps in time order; the first row with a finite sample (the start
    of the protocol, before the sulcus) is the unshadowed reference of
    :func:`analysis.shadow.shadow_features`. A row without a finite sample (a step
    without frames) shows no shadow.

    Parameters
    ----------
    x_mm : numpy.ndarray
        (n_x,) screen x (mm), increasing and evenly spaced.
    history : numpy.ndarray
        (n_steps, n_x) linear intensity (any scale).
    gap_mm : numpy.ndarray
        (n_steps,) plate gap of each row (mm).
    cycle : numpy.ndarray, optional
        (n_steps,) cycle of each row; default one cycle.
    criteria : ShadowCriteria, optional
        Decision thresholds.

    Returns
    -------
    features : pandas.DataFrame
        One row per history row, :data:`FEATURE_COLUMNS`.
    events : pandas.DataFrame
        :func:`caustic_events` of the rows (``*_frame`` = ``*_step`` = row index).
    """
    h = np.atleast_2d(np.asarray(history, dtype=float))
    g = np.asarray(gap_mm, dtype=float)
    if g.shape != (h.shape[0],):
        raise ExperimentError(
            f"gap_mm must have one gap per history row ({h.shape[0]}), got shape"
            f" {g.shape}"
        )
    c = np.zeros(h.shape[0], int) if cycle is None else np.asarray(cycle, int)
    finite = np.isfinite(h).any(axis=1)
    if not finite.any():
        raise ExperimentError("the raster history has no finite sample")
    reference = h[np.flatnonzero(finite)[0]]
    rows = [
        shadow_features(row, x_mm, criteria, reference) if ok else None
        for row, ok in zip(h, finite, strict=True)
    ]
    empty = dict.fromkeys(FEATURE_COLUMNS, np.nan) | {"shows_shadow": False}
    features = pd.DataFrame(
        [r if r is not None else empty for r in rows], columns=list(FEATURE_COLUMNS)
    )
    k = np.arange(h.shape[0])
    frames = pd.DataFrame(
        {"frame": k, "time_s": k.astype(float), "step": k, "cycle": c, "gap_mm": g}
    )
    events = caustic_events(features["shows_shadow"].to_numpy(bool), frames)
    return features, events
