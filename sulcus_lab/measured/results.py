"""Read a processed experiment folder back as pandas objects.

>>> r = open_results("experiments/sample-a")           # or .../processed
>>> r.events[["cycle", "time_s", "gap_mm", "force_jump_N"]]
>>> r.caustic_history.xs(0, level="cycle")             # rows: steps, columns: x_mm

Every table is the group of the same name in ``processed/results.h5`` (see
:mod:`sulcus_lab.io.nexus` for the layout), one column per dataset; a table whose
analysis was skipped is ``None`` (``summary["skipped"]`` says why).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import open_h5
from sulcus_lab.measured.layout import EXPECTED, PROCESSED_DIR, RESULTS_NAME


@dataclass(frozen=True)
class Results:
    """The tables of one processed folder (columns carry units in their names)."""

    folder: Path
    summary: dict[str, Any]
    provenance: dict[str, Any]
    experiment_toml: str
    #: force windows: ``t_mid_s``, ``force_N``, ``force_std_N``, ``gap_mm``, ...
    windows: pd.DataFrame | None
    #: plate steps: ``step``, ``cycle``, ``branch``, ``gap_mm``, move and dwell times
    steps: pd.DataFrame | None
    #: sulcification events: ``cycle``, ``step``, ``time_s``, ``force_jump_N``, ...
    events: pd.DataFrame | None
    #: equilibrated force of each dwell: ``gap_mm``, ``force_N``, ``force_std_N``, ...
    force_gap: pd.DataFrame | None
    #: one row per caustic frame: ``time_s``, ``step``, ``gap_mm``, ``shows_shadow``
    caustic_frames: pd.DataFrame | None
    #: raster history: index (``cycle``, ``step``, ``gap_mm``), columns ``x_mm``
    caustic_history: pd.DataFrame | None
    #: per cycle: formation and vanishing steps and gaps of the shadow
    caustic_events: pd.DataFrame | None
    #: high-speed record, one row per frame: ``time_s``, ``area_mm2``, ...
    highspeed_frames: pd.DataFrame | None
    #: bead scar width along the sulcus: ``z_mm``, ``width_mm``, ...
    beads_profile: pd.DataFrame | None


def _text(value: Any) -> Any:
    return value.decode() if isinstance(value, bytes) else value


def group_frame(group: h5py.Group | None) -> pd.DataFrame | None:
    """The 1-D datasets of ``group`` with the most common length, as columns."""
    if group is None:
        return None
    cols = {k: d for k, d in group.items() if isinstance(d, h5py.Dataset)}
    cols = {k: d for k, d in cols.items() if d.ndim == 1}
    if not cols:
        return None
    lengths = [d.shape[0] for d in cols.values()]
    n = max(set(lengths), key=lengths.count)
    data = {}
    for k, d in cols.items():
        if d.shape[0] != n:
            continue
        values = d[()]
        if values.dtype.kind in "OS":
            values = np.array([_text(v) for v in values], dtype=object)
        data[k] = values
    return pd.DataFrame(data)


def _history(group: h5py.Group | None) -> pd.DataFrame | None:
    """The raster history image indexed by its axes."""
    if group is None or "image" not in group:
        return None
    rows = group_frame(group)
    index = pd.MultiIndex.from_arrays(
        [rows[k].to_numpy() for k in ("cycle", "step", "gap_mm")],
        names=["cycle", "step", "gap_mm"],
    )
    columns = pd.Index(group["x_mm"][()], name="x_mm")
    return pd.DataFrame(group["image"][()], index=index, columns=columns)


def results_path(folder: str | os.PathLike[str]) -> Path:
    """``results.h5`` of an experiment folder or of its ``processed/`` folder."""
    root = Path(folder)
    for candidate in (root / RESULTS_NAME, root / PROCESSED_DIR / RESULTS_NAME):
        if candidate.is_file():
            return candidate
    raise PipelineInputError(
        f"{root}: no processed/results.h5; run `sulcus-lab process {root}` first"
    )


def open_results(folder: str | os.PathLike[str]) -> Results:
    """Every table of a processed folder (the experiment folder or its
    ``processed/``) as pandas objects; see :class:`Results`."""
    path = results_path(folder)
    summary_file = path.with_name("summary.json")
    summary = json.loads(summary_file.read_text()) if summary_file.is_file() else {}
    with open_h5(path, EXPECTED) as fh:

        def group(name: str) -> h5py.Group | None:
            item = fh.get(name)
            return item if isinstance(item, h5py.Group) else None

        prov = json.loads(_text(fh.attrs.get("provenance", "{}")))
        toml = fh.get("provenance/experiment_toml/data")
        return Results(
            folder=path.parent,
            summary=summary,
            provenance=prov,
            experiment_toml=_text(toml[()]) if toml is not None else "",
            windows=group_frame(group("force/windows")),
            steps=group_frame(group("force/steps")),
            events=group_frame(group("force/events")),
            force_gap=group_frame(group("force/force_gap")),
            caustic_frames=group_frame(group("caustic/frames")),
            caustic_history=_history(group("caustic/history")),
            caustic_events=group_frame(group("caustic/events")),
            highspeed_frames=group_frame(group("highspeed/frames")),
            beads_profile=group_frame(group("beads/profile")),
        )
