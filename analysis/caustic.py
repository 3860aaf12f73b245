"""Caustic record against the plate steps: frames to steps, raster history, events.

What one raster row's light does is :mod:`analysis.shadow` (re-exported here). A
frame at time t belongs to the step whose dwell holds it; the raster history
averages each step's frames into one row.

Events by what the light does (:func:`light_events`, rows in time order per cycle):

- *formation*: the first row whose sheet is gone from its core (the field gone
  dark, or the core's darkest point below ``dark_fraction`` of the light beside
  it: flanks that took its light, in the field or leaving it) through an *abrupt* change
  from the row before: the centre's light fell by at least ``abrupt_ratio`` in that
  one step, or its dark centre widened by that factor, or the row before had no
  dark centre at all. The smooth branch's *precursor*, a dark centre that grows
  continuously over several steps, is no formation: its rows are counted and
  reported (``n_precursor``, ``precursor_gap_mm``). A sheet that only faded away
  continuously gives a formation of kind ``"gradual"`` at its first gone row;
- *vanishing*: the first later row of the cycle whose central sheet has returned:
  no dark centre, and the core's darkest point holds at least
  ``relit_transmission`` of its reference light;
- the formation row's shadow width, a lower bound when a flank lies outside the
  field (``formation_width_lower_bound``).

:func:`caustic_events` keeps the older rule (first frame flagged, first later frame
not flagged) for flags decided elsewhere; :func:`history_events` applies
:func:`light_events` to a raster history (one row per step, e.g. a simulated one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError
from analysis.shadow import (
    FEATURE_COLUMNS,
    LIGHT_COLUMNS,
    LightCriteria,
    ShadowCriteria,
    light_features,
    light_table,
)
from analysis.steps import DWELL_COLUMNS

__all__ = [
    "EVENT_COLUMNS",
    "LIGHT_EVENT_COLUMNS",
    "MeasuredHistory",
    "assign_frames",
    "caustic_events",
    "frame_events",
    "history_events",
    "light_events",
    "raster_history",
    "reference_profile",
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
    light: LightCriteria | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Light features per row of a raster history and the events of each cycle
    (:func:`light_events`).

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
    columns = [*FEATURE_COLUMNS, *LIGHT_COLUMNS]
    empty = dict.fromkeys(columns, np.nan) | {
        "shows_shadow": False,
        "dark_centre": False,
        "sheet_gone": False,
        "width_lower_bound": False,
    }
    rows = [
        light_features(row, x_mm, reference, criteria, light) if ok else empty
        for row, ok in zip(h, finite, strict=True)
    ]
    features = pd.DataFrame(rows, columns=columns)
    k = np.arange(h.shape[0])
    frames = pd.DataFrame(
        {"frame": k, "time_s": k.astype(float), "step": k, "cycle": c, "gap_mm": g}
    )
    in_sulcus, events = light_events(features, frames, light)
    features["shows_shadow"] = in_sulcus
    return features, events


#: :data:`EVENT_COLUMNS` and what :func:`light_events` adds.
LIGHT_EVENT_COLUMNS = (
    *EVENT_COLUMNS,
    "formation_kind",  # "abrupt", "gradual" or "" (no formation)
    "formation_width_mm",  # dark centre's width at formation (mm)
    "formation_width_lower_bound",  # a flank outside the field at formation
    "n_precursor",  # rows of a dark centre before formation (the precursor)
    "precursor_gap_mm",  # gap of the first of them (mm)
)


def _abrupt(row: pd.Series, prev: pd.Series | None, ratio: float) -> bool:
    """Whether ``row`` (a gone sheet) differs abruptly from the row before it."""
    if prev is None or not bool(prev["dark_centre"]):
        return True
    t0, t1 = float(prev["centre_transmission"]), float(row["centre_transmission"])
    if t1 * ratio <= t0:
        return True
    w0, w1 = float(prev["width_mm"]), float(row["width_mm"])
    return bool(np.isfinite(w0) and np.isfinite(w1) and w1 >= ratio * w0)


def _cycle_light_events(
    group: pd.DataFrame, light: LightCriteria
) -> tuple[dict, list[int]]:
    """Events of one cycle's rows (time order) and the index labels in the sulcus."""
    row_out: dict = dict.fromkeys(LIGHT_EVENT_COLUMNS, np.nan)
    row_out.update(
        formation_step=-1,
        formation_frame=-1,
        vanishing_step=-1,
        vanishing_frame=-1,
        formation_kind="",
        formation_width_lower_bound=False,
        n_precursor=0,
    )
    rows = list(group.iterrows())
    start = None
    for i, (_, row) in enumerate(rows):
        prev = rows[i - 1][1] if i > 0 else None
        if bool(row["sheet_gone"]) and _abrupt(row, prev, light.abrupt_ratio):
            start, kind = i, "abrupt"
            break
    if start is None:
        gone = [i for i, (_, r) in enumerate(rows) if bool(r["sheet_gone"])]
        if gone:
            start, kind = gone[0], "gradual"
    before = rows if start is None else rows[:start]
    precursor = [r for _, r in before if bool(r["dark_centre"])]
    row_out["n_precursor"] = len(precursor)
    if precursor:
        row_out["precursor_gap_mm"] = float(precursor[0]["gap_mm"])
    inside: list[int] = []
    if start is None:
        return row_out, inside
    f = rows[start][1]
    row_out.update(
        formation_gap_mm=float(f["gap_mm"]),
        formation_step=int(f["step"]),
        formation_frame=int(f["frame"]),
        formation_kind=kind,
        formation_width_mm=float(f["width_mm"]),
        formation_width_lower_bound=bool(f["width_lower_bound"]),
    )
    for label, row in rows[start:]:
        relit = float(row["centre_transmission"]) >= light.relit_transmission
        if relit and not bool(row["dark_centre"]):
            row_out.update(
                vanishing_gap_mm=float(row["gap_mm"]),
                vanishing_step=int(row["step"]),
                vanishing_frame=int(row["frame"]),
            )
            break
        inside.append(label)
    return row_out, inside


def light_events(
    features: pd.DataFrame,
    frames: pd.DataFrame,
    light: LightCriteria | None = None,
) -> tuple[np.ndarray, pd.DataFrame]:
    """Formation, vanishing and the precursor of each cycle by what the light does
    (module docstring).

    Parameters
    ----------
    features : pandas.DataFrame
        One row per frame, :func:`light_table`.
    frames : pandas.DataFrame
        Output of :func:`assign_frames` (same rows).

    Returns
    -------
    in_sulcus : numpy.ndarray
        (n_frames,) bool: the frame lies between a formation and its vanishing.
    events : pandas.DataFrame
        One row per cycle with the :data:`LIGHT_EVENT_COLUMNS`.
    """
    lc = light or LightCriteria()
    if len(features) != len(frames):
        raise ExperimentError(
            f"{len(features)} light feature rows but {len(frames)} frames"
        )
    table = pd.concat(
        [
            frames.reset_index(drop=True),
            features.reset_index(drop=True).drop(columns=["frame"], errors="ignore"),
        ],
        axis=1,
    )
    # a row without light features (no finite sample) is no evidence either way
    seen = (table["step"] >= 0) & np.isfinite(
        table["centre_transmission"].astype(float)
    )
    table = table[seen].sort_values("time_s", kind="stable")
    in_sulcus = np.zeros(len(frames), dtype=bool)
    rows = []
    for cycle, group in table.groupby("cycle", sort=True):
        ev, inside = _cycle_light_events(group, lc)
        ev["cycle"] = int(cycle)
        in_sulcus[inside] = True
        rows.append(ev)
    return in_sulcus, pd.DataFrame(rows, columns=list(LIGHT_EVENT_COLUMNS))


def frame_events(
    profiles: np.ndarray,
    x_mm: np.ndarray,
    frames: pd.DataFrame,
    reference: np.ndarray,
    criteria: ShadowCriteria | None = None,
    light: LightCriteria | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Light features of every frame (``shows_shadow``: the frame lies in a sulcus,
    :func:`light_events`) and the events of each cycle."""
    features = light_table(profiles, x_mm, reference, criteria, light)
    in_sulcus, events = light_events(features, frames, light)
    features["shows_shadow"] = in_sulcus
    return features, events
