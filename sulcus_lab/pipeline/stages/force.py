"""The force stages of ``sulcus-lab process``: ``force`` (windows, plate steps,
sulcification events, the equilibrated force–gap curve and its loading drops, the raw
force around each event) and ``force_figures`` (force–gap loops, the force around
each event: the paper's SI figures).

The force log is read and analysed once, before the stages run
(:func:`sulcus_lab.measured.force.analyse_force_log` through
:func:`sulcus_lab.pipeline.process.prepare`): ``ctx.log``, ``ctx.step_detection``,
``ctx.event_search`` and ``ctx.curve``. Forces in N, gaps in mm, times in s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from analysis.config import default_names
from analysis.curves import loading_drops
from analysis.events import cycle_events
from analysis.forcelog import ForceLog
from analysis.steps import cycle_min_gaps
from analysis.windows import window_stats
from sulcus_lab.io.hdf5 import Quantity
from sulcus_lab.pipeline.stage import Context, Stage, StageOutput, table_tree, units_of

#: Seconds of raw force kept around each event (for its figure), each side.
EVENT_TRACE_HALF_S = 30.0


def force_stage(ctx: Context) -> StageOutput:
    """Windows, steps, events and force–gap curves of the force log."""
    if ctx.log is None or ctx.step_detection is None or ctx.event_search is None:
        return StageOutput.skip(_force_missing_reason(ctx))
    exp, log = ctx.experiment, ctx.log
    assert exp.force is not None  # a force log is read only with its section
    w = exp.force.window_s
    steps, search = ctx.step_detection.table, ctx.event_search
    events = search.events
    curve = ctx.curve
    assert curve is not None  # made with the steps and events in prepare()
    drops = loading_drops(curve)
    messages = [
        f"force: {len(log)} samples, {ctx.step_detection.message}, {search.message}"
    ]
    cycles, warnings = _force_cycles(steps, events, drops)
    windows = _force_windows(log, w)
    h5 = {
        "attrs": {
            "source": str(log.path.name),
            "dropped_rows": log.dropped.count,
            "first_dropped_line": log.dropped.first_line or 0,
            "event_threshold_sigma": search.threshold_sigma,
            "false_alarm_rate": search.false_alarm_rate,
            "gap_noise_mm": ctx.step_detection.gap_noise_mm,
        },
        "windows": table_tree(windows, {**units_of(windows), "t_mid_s": "s"}),
        "steps": table_tree(steps, units_of(steps)),
        "events": table_tree(events, units_of(events)),
        "dwell_scans": table_tree(search.scans, units_of(search.scans)),
        "force_gap": table_tree(curve, units_of(curve)),
        "loading_drops": table_tree(drops, units_of(drops)),
        "event_traces": _event_traces(log, events),
    }
    if log.dropped.count:
        warnings.append("force: " + log.dropped.message(log.path))
    messages += [f"force: {n}" for n in log.notes]  # an export's unit conversions
    return StageOutput(
        h5=h5,
        cycles=cycles,
        summary={
            "force": {
                "file": log.path.name,
                "n_samples": len(log),
                "dropped_rows": log.dropped.count,
                "first_dropped_line": log.dropped.first_line,
                "window_s": w,
                "n_steps": int(len(steps)),
                "event_threshold_sigma": search.threshold_sigma,
            }
        },
        inputs=[log.path],
        parameters={"force": {"window_s": w, **search.parameters}},
        messages=messages,
        warnings=warnings,
    )


def _force_windows(log: ForceLog, window_s: float) -> pd.DataFrame:
    """Mean and std of the force, and the mean gap, in windows of ``window_s``."""
    windows = window_stats(log.time_s, log.force_N, window_s)
    gap_w = window_stats(log.time_s, log.gap_mm, window_s)
    windows["gap_mm"] = gap_w["mean"].to_numpy()
    return windows.rename(
        columns={"mean": "force_N", "std": "force_std_N", "count": "count"}
    )


def _force_cycles(
    steps: pd.DataFrame, events: pd.DataFrame, drops: pd.DataFrame
) -> tuple[dict[int, dict[str, Any]], list[str]]:
    """Each cycle's lowest gap, loading-curve drop and sulcus event for the summary,
    and a note for each cycle whose sulcus shows as a drop but not as an event."""
    per_cycle = cycle_events(events)
    cycles: dict[int, dict[str, Any]] = {}
    notes: list[str] = []
    for c, gmin in cycle_min_gaps(steps).items():
        ev = per_cycle.get(c)
        drop = drops[drops["cycle"] == c]
        if ev is None and len(drop):
            d = drop.iloc[0]
            notes.append(
                f"force: cycle {c}: no drop inside a dwell, but the equilibrated "
                f"force falls {d.drop_N:.3g} N below its trend at step {int(d.step)} "
                f"(gap {d.gap_mm:g} mm): the sulcus may have formed during or right "
                "after that plate move"
            )
        cycles[c] = {
            "index": c,
            "min_gap_mm": gmin,
            "loading_curve_drop": None
            if not len(drop)
            else {
                "step": int(drop.iloc[0].step),
                "gap_mm": float(drop.iloc[0].gap_mm),
                "drop_N": float(drop.iloc[0].drop_N),
            },
            "sulcus_event": None
            if ev is None
            else {
                "time_s": ev["time_s"],
                "gap_mm": ev["gap_mm"],
                "force_jump_N": ev["force_jump_N"],
                "time_err_s": ev["time_err_s"],
                "force_jump_err_N": ev["force_jump_err_N"],
                "step": ev["step"],
                "significance": ev["significance"],
            },
        }
    return cycles, notes


def _event_traces(log: ForceLog, events: pd.DataFrame) -> dict[str, Any]:
    """The raw force and gap within ``EVENT_TRACE_HALF_S`` of each event."""
    traces: dict[str, Any] = {}
    for i, e in enumerate(events.itertuples(index=False)):
        i0, i1 = np.searchsorted(
            log.time_s,
            [e.time_s - EVENT_TRACE_HALF_S, e.time_s + EVENT_TRACE_HALF_S],
        )
        traces[f"event_{i}"] = {
            "time_s": Quantity(log.time_s[i0:i1], "s"),
            "force_N": Quantity(log.force_N[i0:i1], "N"),
            "gap_mm": Quantity(log.gap_mm[i0:i1], "mm"),
            "attrs": {"cycle": int(e.cycle), "step": int(e.step)},
        }
    return traces


def force_figures_stage(ctx: Context) -> StageOutput:
    """Force–gap loops and the force around each event (the paper's SI figures)."""
    out = ctx.outputs.get("force")
    if out is None or out.skipped is not None or ctx.log is None:
        return StageOutput.skip("no force analysis to draw")
    from sulcus_lab.figures import force as figures_force  # matplotlib only here

    curve = ctx.curve
    assert ctx.steps is not None and ctx.events is not None and curve is not None
    files = [figures_force.force_gap_loops(curve, ctx.out_dir / "force_gap.png")]
    if len(ctx.events):
        assert ctx.experiment.force is not None
        files.append(
            figures_force.event_traces(
                ctx.log,
                ctx.steps,
                ctx.events,
                ctx.out_dir / "force_events.png",
                window_s=ctx.experiment.force.window_s,
            )
        )
    return StageOutput(figures=files)


def _force_missing_reason(ctx: Context) -> str:
    if ctx.inventory.force is None:
        force = ctx.experiment.force
        name = force.file if force is not None else default_names("force")
        return f"no force log ({name}) in {ctx.root}"
    return "the force log could not be analysed"


#: The force stages, run first (:data:`sulcus_lab.pipeline.stages.STAGES`).
STAGES: tuple[Stage, ...] = (
    Stage("force", force_stage, "force log: windows, steps, events, curves"),
    Stage("force_figures", force_figures_stage, "force figures"),
)
