"""``sulcus-lab process DIR``: an experiment folder into ``DIR/processed/``.

The work is a sequence of *stages*. A stage is a :class:`Stage` (a name and a
function ``(ctx) -> StageOutput``); it reads what it needs from the
:class:`Context` (the Experiment, the folder's inventory, the force log, the steps
table, the events and the outputs of earlier stages) and returns an HDF5 subtree,
per-cycle summary fields, top-level summary fields and the figure files it wrote
into ``ctx.out_dir`` — or one line ``"skipped: <why>"``. Later stages (the caustic
raster history, the high-speed record, the beads image) are those of
:mod:`sulcus_lab.pipeline.stages_video` (:func:`default_stages`); ``extra_stages``
adds stages by name, and one with the name of a default stage replaces it.

A stage, for example (in ``sulcus_lab/pipeline/stages_video.py``)::

    def caustic(ctx: Context) -> StageOutput:
        if ctx.inventory.caustic is None:
            return StageOutput.skip(f"no caustic record in {ctx.root}")
        frames_step = dwell_index(ctx.steps, frame_times)   # -1 during moves
        ...
        return StageOutput(
            h5={"raster": Quantity(raster, "1"), "frame_time_s": Quantity(ft, "s")},
            cycles={0: {"caustic": {"formation_gap_mm": 12.8,
                                    "vanishing_gap_mm": 15.2}}},
            figures=[fig_path],            # written into ctx.out_dir
            inputs=[ctx.inventory.caustic],  # hashed into the provenance
            parameters={"caustic": {...}},
        )

    STAGES = [Stage("caustic", caustic, "caustic raster history")]

Everything is written into a temporary folder and renamed into place
(:func:`sulcus_lab.io.atomic.atomic_dir`): an interrupted run leaves the last good
output or none. The experiment folder itself is never modified, and neither is
``processed/compare/`` (the outputs of ``compare`` and ``fit-force``): a re-run
carries it over into the new ``processed/``. An output path that is, contains or
lies inside an input, or an existing folder that is not a previous output (it lacks
the marker of :mod:`sulcus_lab.io.output_path`), is refused before anything is
read.

Every line a stage reports (skipped analyses included) goes through the
``sulcus_lab.process`` logger and, with timestamps and stage timings, into
``processed/log.txt``. A stage's ``warnings`` (data quality: dropped rows,
disagreeing records, ignored frames) are logged at WARNING level, and every WARNING
record of the packages' loggers during the run (:meth:`sulcus_lab.log.RunLog.capture`)
is listed in ``summary.json`` under ``warnings``. ``results.h5`` is laid out NeXus-style
(:mod:`sulcus_lab.io.nexus`); :func:`sulcus_lab.pipeline.results.open_results` reads it
back as pandas objects.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.config import TOML_NAME, Experiment, load_experiment
from analysis.curves import force_gap_curve, loading_drops
from analysis.errors import ExperimentError
from analysis.events import EventSearch, cycle_events, find_events
from analysis.folder import Inventory, check_named_files, inventory
from analysis.forcelog import ForceLog, read_force_log
from analysis.steps import StepDetection, cycle_min_gaps, find_steps
from analysis.windows import window_stats
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_dir, atomic_file
from sulcus_lab.io.hdf5 import Quantity, write_h5
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.io.nexus import results_tree
from sulcus_lab.io.output_path import check_not_input, check_replaceable
from sulcus_lab.io.provenance import provenance
from sulcus_lab.log import RunLog

SUMMARY_FORMAT = "sulcus-lab-summary/1"
#: Sub-folder of ``processed/`` owned by ``compare`` and ``fit-force``.
COMPARE_DIR = "compare"
LOG_NAME = "log.txt"
#: The kind of output in the folder's marker: ``process`` replaces only its own.
OUTPUT_KIND = "process"
#: Seconds of raw force kept around each event (for its figure), each side.
EVENT_TRACE_HALF_S = 30.0


@dataclass
class StageOutput:
    """What one stage contributes (every field optional)."""

    h5: dict[str, Any] = field(default_factory=dict)
    cycles: dict[int, dict[str, Any]] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    inputs: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    #: data-quality lines: logged as warnings, listed in the summary's ``warnings``
    warnings: list[str] = field(default_factory=list)
    skipped: str | None = None  # "<why>": the stage did nothing

    @classmethod
    def skip(cls, why: str) -> StageOutput:
        return cls(skipped=why)


@dataclass
class Context:
    """What every stage can read."""

    root: Path
    experiment: Experiment
    inventory: Inventory
    out_dir: Path
    log: ForceLog | None = None
    step_detection: StepDetection | None = None
    event_search: EventSearch | None = None
    curve: pd.DataFrame | None = None  # equilibrated force per dwell
    progress: bool = True
    outputs: dict[str, StageOutput] = field(default_factory=dict)

    @property
    def steps(self) -> pd.DataFrame | None:
        return None if self.step_detection is None else self.step_detection.table

    @property
    def events(self) -> pd.DataFrame | None:
        return None if self.event_search is None else self.event_search.events


@dataclass(frozen=True)
class Stage:
    name: str
    run: Callable[[Context], StageOutput]
    description: str = ""


@dataclass(frozen=True)
class ProcessResult:
    out_dir: Path
    summary: dict[str, Any]
    messages: list[str]
    stages: dict[str, StageOutput]
    elapsed_s: float
    warnings: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ table helpers
def table_tree(df: pd.DataFrame, units: Mapping[str, str]) -> dict[str, Any]:
    """A DataFrame as an HDF5 group: one dataset per column, with its unit."""
    out: dict[str, Any] = {}
    for c in df.columns:
        col = df[c]
        if pd.api.types.is_numeric_dtype(col.dtype) or col.dtype == bool:
            arr = col.to_numpy()
        else:
            arr = np.asarray(col.astype(str).to_numpy(), dtype=str)
        out[str(c)] = Quantity(arr, units.get(str(c), "1"))
    return out


def _unit_of(col: str) -> str:
    for suffix, unit in (("_mm_s", "mm/s"), ("_s", "s"), ("_N", "N"), ("_mm", "mm")):
        if col.endswith(suffix):
            return unit
    return "1"


def _auto_units(df: pd.DataFrame) -> dict[str, str]:
    return {c: _unit_of(str(c)) for c in df.columns}


# ------------------------------------------------------------------ built-in stages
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
        "windows": table_tree(windows, {**_auto_units(windows), "t_mid_s": "s"}),
        "steps": table_tree(steps, _auto_units(steps)),
        "events": table_tree(events, _auto_units(events)),
        "dwell_scans": table_tree(search.scans, _auto_units(search.scans)),
        "force_gap": table_tree(curve, _auto_units(curve)),
        "loading_drops": table_tree(drops, _auto_units(drops)),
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
        name = ctx.experiment.force.file if ctx.experiment.force else "force.csv"
        return f"no force log ({name}) in {ctx.root}"
    return "the force log could not be analysed"


#: The force stages; :func:`default_stages` adds the video stages after them.
BUILTIN_STAGES: tuple[Stage, ...] = (
    Stage("force", force_stage, "force log: windows, steps, events, curves"),
    Stage("force_figures", force_figures_stage, "force figures"),
)


def default_stages() -> list[Stage]:
    """The stages of ``process``: the force analysis, then the caustic, high-speed
    and beads stages of :mod:`sulcus_lab.pipeline.stages_video` (imported here, as
    it builds on this module's :class:`Stage` and :class:`Context`)."""
    from sulcus_lab.pipeline import stages_video

    return [*BUILTIN_STAGES, *stages_video.STAGES]


def _stage_list(extra: Sequence[Stage]) -> list[Stage]:
    stages = {s.name: s for s in default_stages()}
    for s in extra:
        stages[s.name] = s  # same name replaces, new names append in order
    return list(stages.values())


# ------------------------------------------------------------------ orchestration
def _read_log(path: Path, progress: bool) -> ForceLog:
    from sulcus_lab.progress import bars_wanted, new_bar

    if not bars_wanted(progress):
        return read_force_log(path)
    with new_bar(
        f"reading {path.name}",
        total=path.stat().st_size,
        unit="B",
        unit_scale=True,
        leave=False,
    ) as bar:

        def update(done: int, total: int) -> None:
            bar.update(done - bar.n)

        return read_force_log(path, progress=update)


def prepare(
    root: Path, exp: Experiment, inv: Inventory, out_dir: Path, progress: bool
) -> Context:
    """Read the force log and find steps and events (when there is a log)."""
    ctx = Context(
        root=root, experiment=exp, inventory=inv, out_dir=out_dir, progress=progress
    )
    if inv.force is not None and exp.force is not None:
        ctx.log = _read_log(inv.force, progress)
        try:
            ctx.step_detection = find_steps(
                ctx.log.time_s, ctx.log.gap_mm, exp.protocol.step_mm
            )
        except ExperimentError as exc:
            raise ExperimentError(f"{inv.force}: {exc}") from None
        ctx.event_search = find_events(
            ctx.log.time_s,
            ctx.log.force_N,
            ctx.step_detection.table,
            window_s=exp.force.window_s,
        )
        ctx.curve = force_gap_curve(
            ctx.log.time_s,
            ctx.log.force_N,
            ctx.step_detection.table,
            window_s=exp.force.window_s,
            events=ctx.event_search.events,
        )
    return ctx


def _check_writable(final: Path) -> None:
    """Refuse a parent folder that is read-only, by its mode bits too: a privileged
    user could write there, but a folder marked read-only (an archive, a shared
    copy) is not ours to change."""
    parent = final.parent
    why = None
    if parent.exists() and not (parent.stat().st_mode & 0o222):
        why = "the folder is marked read-only"
    else:
        try:
            parent.mkdir(parents=True, exist_ok=True)
            probe = parent / f".{final.name}.probe"
            probe.touch()
            probe.unlink()
        except OSError as exc:
            why = exc.strerror or str(exc)
    if why is not None:
        raise PipelineInputError(
            f"{final}: cannot write the output folder ({why}); copy the experiment "
            "folder somewhere writable or pass --out"
        )


def process_folder(
    folder: str | Path,
    *,
    progress: bool = True,
    extra_stages: Sequence[Stage] = (),
    out: str | Path | None = None,
    say: Callable[[str], None] | None = None,
) -> ProcessResult:
    """Process an experiment folder into ``folder/processed`` (or ``out``).

    Each stage's lines go to the ``sulcus_lab.process`` logger (or to ``say``,
    when given) and, timestamped, into ``log.txt`` of the output folder; ``compare/`` of
    an earlier output folder is kept.

    Raises
    ------
    ExperimentError
        bad input in the folder, a file that ``experiment.toml`` names and the
        folder lacks included.
    PipelineInputError
        the output folder cannot be written, or is refused: it is, contains or lies
        inside an input, or it exists and is not a previous output of the project
        (:func:`check_output_path`), checked before anything is read.
    """
    t_start = time.perf_counter()
    root = Path(folder)
    exp = load_experiment(root)
    check_named_files(root, exp)  # a named but absent file is an error, not a skip
    inv = inventory(root, exp)
    final = Path(out) if out is not None else root / "processed"
    check_output_path(final, root, inv)
    target = Path(os.path.realpath(final))  # what was checked ("a/../b" is b)
    _check_writable(target)

    messages: list[str] = []
    runlog = RunLog("process", say=say)

    def note(msg: str, warning: bool = False) -> None:
        messages.append(msg)
        if warning:
            runlog.warning(msg)
        else:
            runlog.info(msg)

    runlog.debug(f"processing {root} into {final}")
    stages = _stage_list(extra_stages)
    with runlog.capture() as warnings, atomic_dir(target, kind=OUTPUT_KIND) as tmp:
        ctx = prepare(root, exp, inv, tmp, progress)
        runlog.debug(f"prepare: {time.perf_counter() - t_start:.2f} s")
        for stage in stages:
            _run_stage(stage, ctx, note, runlog)
        summary = _summary(exp, ctx)
        summary["warnings"] = list(warnings)
        prov = _provenance_of(root, exp, ctx)
        _write_results(tmp, root, ctx, summary, prov)
        _carry_over_compare(target, tmp)
        runlog.debug(f"total: {time.perf_counter() - t_start:.2f} s")
        runlog.write(tmp / LOG_NAME)
    elapsed = time.perf_counter() - t_start
    return ProcessResult(
        out_dir=final,
        summary=jsonable(summary),
        messages=messages,
        stages=ctx.outputs,
        elapsed_s=elapsed,
        warnings=list(summary["warnings"]),
    )


def input_paths(root: Path, inv: Inventory) -> list[Path]:
    """The inputs of a run: ``experiment.toml`` and every record the folder holds."""
    return [Path(p) for p in inv.present().values()]


def check_output_path(final: Path, root: Path, inv: Inventory) -> None:
    """Refuse an output folder that is, contains or lies inside an input (the
    experiment folder itself included; a new folder inside it is fine), or an
    existing folder that is not a previous output of the project."""
    option = "--out" if final != root / "processed" else "output folder"
    check_not_input(final, input_paths(root, inv), container=root, option=option)
    real = Path(os.path.realpath(final))  # "a/missing/../b" is b to the system
    check_replaceable(real, option=option, kind=OUTPUT_KIND, shown=final)


def _run_stage(
    stage: Stage, ctx: Context, note: Callable[..., None], runlog: RunLog
) -> None:
    """Run one stage into ``ctx.outputs``; its skip and its lines go to ``note`` (its
    warnings as warnings), its time to the debug log."""
    t_stage = time.perf_counter()
    result = stage.run(ctx)
    ctx.outputs[stage.name] = result
    if result.skipped is not None:
        note(f"{stage.name}: skipped: {result.skipped}")
    for m in result.messages:
        note(m)
    for m in result.warnings:
        note(m, warning=True)
    runlog.debug(f"{stage.name}: {time.perf_counter() - t_stage:.2f} s")


def _provenance_of(root: Path, exp: Experiment, ctx: Context) -> dict[str, Any]:
    """The run's provenance: ``experiment.toml`` and every stage's input files
    (hashed), the stages' parameters."""
    inputs = [root / TOML_NAME]
    params: dict[str, Any] = {"protocol_step_mm": exp.protocol.step_mm}
    for o in ctx.outputs.values():
        inputs.extend(p for p in o.inputs if p not in inputs)
        params.update(o.parameters)
    return provenance(params, inputs)


def _write_results(
    tmp: Path, root: Path, ctx: Context, summary: dict[str, Any], prov: dict[str, Any]
) -> None:
    """``results.h5`` (every stage's tree, NeXus-style, with a copy of
    ``experiment.toml``) and ``summary.json`` (with the inputs and versions)."""
    stage_trees = {
        name: o.h5 for name, o in ctx.outputs.items() if o.skipped is None and o.h5
    }
    toml_text = (root / TOML_NAME).read_text(encoding="utf-8")
    write_h5(tmp / "results.h5", results_tree(stage_trees, prov, toml_text), prov)
    summary["provenance"] = {
        "inputs": prov["inputs"],
        "versions": prov["versions"],
    }
    with atomic_file(tmp / "summary.json") as fh:
        json.dump(jsonable(summary), fh, indent=1)
        fh.write("\n")


def _carry_over_compare(final: Path, tmp: Path) -> None:
    """Copy ``final/compare/`` (outputs of ``compare`` and ``fit-force``) into the new
    output folder ``tmp``, so that replacing ``final`` keeps it."""
    old = final / COMPARE_DIR
    if old.is_dir():
        shutil.copytree(old, tmp / COMPARE_DIR, symlinks=True)


def _summary(exp: Experiment, ctx: Context) -> dict[str, Any]:
    cycles: dict[int, dict[str, Any]] = {}
    for o in ctx.outputs.values():
        for c, fields in o.cycles.items():
            entry = cycles.setdefault(
                int(c),
                {"index": int(c), "min_gap_mm": None, "sulcus_event": None},
            )
            entry.update(fields)
    for entry in cycles.values():
        entry.setdefault("caustic", None)  # until a caustic stage fills it
    summary: dict[str, Any] = {
        "format": SUMMARY_FORMAT,
        "experiment": exp.name,
        "cycles": [cycles[c] for c in sorted(cycles)],
        "skipped": {
            name: o.skipped for name, o in ctx.outputs.items() if o.skipped is not None
        },
        "figures": sorted(
            p.name for o in ctx.outputs.values() for p in o.figures if p is not None
        ),
    }
    for o in ctx.outputs.values():
        summary.update(o.summary)
    return summary
