"""The measured force of an experiment folder: the force-log analysis
(:func:`analyse_force_log`: plate steps, sulcification events, the equilibrated force
of every dwell) and its result as a :class:`MeasuredForce`.

The analysis is run once per ``process`` (its force stage stores the tables in
``processed/results.h5``) and is the one way in for ``compare`` and ``fit-force``,
:func:`measured_force`: the stored tables when the folder was processed from its
present inputs, else the same analysis run in memory (nothing written), both through
one conversion. Gaps in mm, forces in N, times in s.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.config import Experiment, default_names, load_experiment
from analysis.curves import CURVE_COLUMNS, force_gap_curve
from analysis.errors import ExperimentError
from analysis.events import EVENT_COLUMNS, EventSearch, find_events
from analysis.folder import Inventory, inventory
from analysis.forcelog import ForceLog, read_force_log
from analysis.steps import StepDetection, find_steps
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.io.provenance import file_sha256
from sulcus_lab.measured.layout import EXPECTED, PROCESSED_DIR, RESULTS_NAME
from sulcus_lab.progress import bars_wanted, new_bar


@dataclass(frozen=True)
class ForceAnalysis:
    """The force log of a folder and what :func:`analyse_force_log` found in it:
    the plate steps, the sulcification events and the equilibrated force per dwell
    (``curve``, the columns of :data:`analysis.curves.CURVE_COLUMNS`)."""

    log: ForceLog
    step_detection: StepDetection
    event_search: EventSearch
    curve: pd.DataFrame


def analyse_force_log(
    inv: Inventory, exp: Experiment, progress: bool = False
) -> ForceAnalysis | None:
    """Read the folder's force log and find its steps, events and force–gap curve
    (:mod:`analysis.steps`, :mod:`analysis.events`, :mod:`analysis.curves`); None
    when the folder has no force log or ``experiment.toml`` no ``[force]``."""
    if inv.force is None or exp.force is None:
        return None
    log = _read_log(inv.force, progress)
    try:
        steps = find_steps(log.time_s, log.gap_mm, exp.protocol.step_mm)
    except ExperimentError as exc:
        raise ExperimentError(f"{inv.force}: {exc}") from None
    search = find_events(
        log.time_s, log.force_N, steps.table, window_s=exp.force.window_s
    )
    curve = force_gap_curve(
        log.time_s,
        log.force_N,
        steps.table,
        window_s=exp.force.window_s,
        events=search.events,
    )
    return ForceAnalysis(log, steps, search, curve)


def _read_log(path: Path, progress: bool) -> ForceLog:
    """:func:`analysis.forcelog.read_force_log`, under a progress bar in bytes."""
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


@dataclass(frozen=True)
class MeasuredForce:
    """Equilibrated force of every dwell and the sulcification events of a folder.

    ``curve`` has the columns of :data:`analysis.curves.CURVE_COLUMNS` (``cycle``,
    ``step``, ``branch``, ``gap_mm``, ``force_N``, ``force_std_N``, ...); ``events``
    those of :mod:`analysis.events` (``cycle``, ``step``, ``time_s``, ``gap_mm``, ...).
    """

    curve: pd.DataFrame
    events: pd.DataFrame

    def compression_branch(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(gap_mm, force_N, std_N)`` of each cycle's loading dwells before its first
        sulcification event: the smooth (compression) branch that the model's loading
        curve describes (the paper fits that section only)."""
        c = self.curve
        first = (
            self.events.groupby("cycle")["step"].min().to_dict()
            if len(self.events)
            else {}
        )
        before = np.array(
            [
                int(s) < first.get(int(cy), np.iinfo(np.int64).max)
                for cy, s in zip(c["cycle"], c["step"], strict=True)
            ],
            dtype=bool,
        )
        ok = np.isfinite(c["force_N"].to_numpy()) & np.isfinite(
            c["force_std_N"].to_numpy()
        )
        m = ok & before & (c["branch"].astype(str).to_numpy() == "loading")
        return (
            c["gap_mm"].to_numpy(float)[m],
            c["force_N"].to_numpy(float)[m],
            c["force_std_N"].to_numpy(float)[m],
        )

    def loops(self) -> list[dict]:
        """One dict per cycle (arrays ``gap_mm``, ``force_N``, ``std_N``, boolean
        ``loading``) for :func:`sulcus_lab.figures.compare.plot_force_fit`."""
        c = self.curve[np.isfinite(self.curve["force_N"].to_numpy(float))]
        out = []
        for _, g in c.groupby("cycle", sort=True):
            out.append(
                {
                    "gap_mm": g["gap_mm"].to_numpy(float),
                    "force_N": g["force_N"].to_numpy(float),
                    "std_N": g["force_std_N"].to_numpy(float),
                    "loading": g["branch"].astype(str).to_numpy() == "loading",
                }
            )
        return out


def measured_force(
    exp_dir: str | os.PathLike[str] | None = None,
    *,
    results: Mapping[str, Any] | None = None,
) -> MeasuredForce:
    """The measured force of a folder, from one source of truth, in this order:

    1. ``results`` (the tree of ``processed/results.h5`` already read, as
       :func:`sulcus_lab.io.hdf5.read_h5` returns it);
    2. ``exp_dir/processed/results.h5`` when it can be read and the folder was
       processed from its present ``experiment.toml`` and force log (their SHA-256
       in the file's provenance; :func:`_made_from`): the tables
       ``force/force_gap`` and ``force/events`` that ``process`` stored;
    3. otherwise the force-log analysis of ``process``
       (:func:`analyse_force_log`) run in memory on ``exp_dir``
       (nothing is written).

    Both sources are the same analysis (:mod:`analysis.curves`,
    :mod:`analysis.events`) and pass through one conversion (:func:`_measured`), so
    the tables are equal to the last bit whichever is read (gaps in mm, forces in N).
    """
    if results is None and exp_dir is not None:
        results = _current_results(Path(exp_dir))
    if results is not None:
        return _measured(*_stored_tables(results))
    if exp_dir is None:
        raise TypeError("measured_force() needs an experiment folder or results")
    return _measured(*_processed_tables(Path(exp_dir)))


def compression_points(
    measured: MeasuredForce, where: str | os.PathLike[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(gap_mm, force_N, std_N)`` of :meth:`MeasuredForce.compression_branch`;
    raises naming ``where`` (the folder) when the branch is empty."""
    gap, force, std = measured.compression_branch()
    if gap.size == 0:
        raise PipelineInputError(
            f"{where}: the force log has no equilibrated loading step before a "
            "sulcification."
        )
    return gap, force, std


def measured_loading_curve(
    exp_dir: str | os.PathLike[str],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured compression branch of a folder: ``(gap_mm, force_N, std_N)`` (see
    :meth:`MeasuredForce.compression_branch`)."""
    return compression_points(measured_force(exp_dir), exp_dir)


def _current_results(root: Path) -> dict[str, Any] | None:
    """The tree of ``root/processed/results.h5`` when it can be read and was made
    from the folder's present inputs (:func:`_made_from`), else None."""
    stored = root / PROCESSED_DIR / RESULTS_NAME
    if not stored.is_file():
        return None

    try:
        tree = read_h5(stored, EXPECTED)
    except PipelineInputError:  # unreadable: the force log is analysed instead
        return None
    return tree if _made_from(tree, root) else None


def _made_from(results: Mapping[str, Any], root: Path) -> bool:
    """Whether the provenance of ``results`` records the present ``experiment.toml``
    and force log of ``root`` (same file names, same SHA-256): an older
    ``results.h5`` is not read, the folder's force log is analysed instead."""

    prov = json.loads(results.get("attrs", {}).get("provenance", "{}"))
    recorded = {Path(k).name: v for k, v in prov.get("inputs", {}).items()}
    toml = root / "experiment.toml"
    log = inventory(root, load_experiment(root)).force
    return all(
        f is not None and f.is_file() and recorded.get(f.name) == file_sha256(f)
        for f in (toml, log)
    )


def _stored_tables(results: Mapping[str, Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``force/force_gap`` and ``force/events`` of a ``results.h5`` tree."""
    try:
        force = results["force"]
        curve, events = (
            pd.DataFrame({k: v for k, v in force[name].items() if k != "attrs"})
            for name in ("force_gap", "events")
        )
    except KeyError as exc:
        raise PipelineInputError(
            f"processed/results.h5 has no force/{exc.args[0]} table: the folder "
            "needs a force log"
        ) from exc
    return curve, events


def _processed_tables(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The force-gap curve and events of :func:`analyse_force_log` on ``root``."""

    exp = load_experiment(root)
    found = analyse_force_log(inventory(root, exp), exp)
    if found is None:
        raise PipelineInputError(
            f"{root}: no force log to fit (expected {default_names('force')})"
        )
    return found.curve, found.event_search.events


def _measured(curve: pd.DataFrame, events: pd.DataFrame) -> MeasuredForce:
    """The one conversion of both sources: columns in the order of
    :data:`analysis.curves.CURVE_COLUMNS` and :data:`analysis.events.EVENT_COLUMNS`
    (``results.h5`` stores them by name), other columns after them, ``branch`` as
    text."""

    tables = []
    for table, order in ((curve, CURVE_COLUMNS), (events, EVENT_COLUMNS)):
        first = [c for c in order if c in table.columns]
        t = table[first + [c for c in table.columns if c not in first]].copy()
        if "branch" in t:
            t["branch"] = t["branch"].astype(str)
        tables.append(t)
    return MeasuredForce(*tables)
