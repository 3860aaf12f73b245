"""``sulcus-lab process DIR``: an experiment folder into ``DIR/processed/``.

The orchestrator: it reads ``experiment.toml``, checks the folder and the output
path, analyses the force log once (:func:`prepare`), runs the stages in order (the
framework is :mod:`sulcus_lab.pipeline.stage`, the stages the package
:mod:`sulcus_lab.pipeline.stages`; ``extra_stages`` adds stages by name, and one with
the name of a default stage replaces it) and writes what they returned.

A stage, for example (in ``sulcus_lab/pipeline/stages/caustic.py``)::

    def caustic_stage(ctx: Context) -> StageOutput:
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

    Stage("caustic", caustic_stage, "caustic raster history")  # in stages.STAGES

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
(:mod:`sulcus_lab.io.nexus`); :func:`sulcus_lab.measured.results.open_results` reads it
back as pandas objects.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from analysis.config import TOML_NAME, Experiment, load_experiment
from analysis.folder import Inventory, check_named_files, inventory
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_dir, atomic_file
from sulcus_lab.io.hdf5 import write_h5
from sulcus_lab.io.jsonable import jsonable
from sulcus_lab.io.nexus import results_tree
from sulcus_lab.io.output_path import check_not_input, check_replaceable
from sulcus_lab.io.provenance import provenance
from sulcus_lab.log import RunLog
from sulcus_lab.measured.force import analyse_force_log
from sulcus_lab.measured.layout import (
    COMPARE_DIR,
    LOG_NAME,
    PROCESSED_DIR,
    RESULTS_NAME,
    SUMMARY_FORMAT,
    SUMMARY_NAME,
)
from sulcus_lab.pipeline.stage import Context, Stage, StageOutput
from sulcus_lab.pipeline.stages import default_stages

#: The kind of output in the folder's marker: ``process`` replaces only its own.
OUTPUT_KIND = "process"


@dataclass(frozen=True)
class ProcessResult:
    out_dir: Path
    summary: dict[str, Any]
    messages: list[str]
    stages: dict[str, StageOutput]
    elapsed_s: float
    warnings: list[str] = field(default_factory=list)


def _stage_list(extra: Sequence[Stage]) -> list[Stage]:
    stages = {s.name: s for s in default_stages()}
    for s in extra:
        stages[s.name] = s  # same name replaces, new names append in order
    return list(stages.values())


# ------------------------------------------------------------------ orchestration
def prepare(
    root: Path, exp: Experiment, inv: Inventory, out_dir: Path, progress: bool
) -> Context:
    """The stages' context: the force log read and analysed once, when there is one
    (:func:`sulcus_lab.measured.force.analyse_force_log`)."""
    ctx = Context(
        root=root, experiment=exp, inventory=inv, out_dir=out_dir, progress=progress
    )
    found = analyse_force_log(inv, exp, progress)
    if found is not None:
        ctx.log, ctx.step_detection = found.log, found.step_detection
        ctx.event_search, ctx.curve = found.event_search, found.curve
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
    final = Path(out) if out is not None else root / PROCESSED_DIR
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
    option = "--out" if final != root / PROCESSED_DIR else "output folder"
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
    write_h5(tmp / RESULTS_NAME, results_tree(stage_trees, prov, toml_text), prov)
    summary["provenance"] = {
        "inputs": prov["inputs"],
        "versions": prov["versions"],
    }
    with atomic_file(tmp / SUMMARY_NAME) as fh:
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
