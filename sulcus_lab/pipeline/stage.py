"""The stage framework of ``sulcus-lab process``: :class:`Stage`, :class:`Context`,
:class:`StageOutput`, and the HDF5 table helper every stage uses.

A stage is a name and a function ``(ctx: Context) -> StageOutput``. It reads what it
needs from the :class:`Context` (the :class:`~analysis.config.Experiment`, the
folder's :class:`~analysis.folder.Inventory`, the force log, the plate steps, the
events, the equilibrated force per dwell and the outputs of earlier stages) and
returns an HDF5 subtree (every dataset a :class:`~sulcus_lab.io.hdf5.Quantity` with
its unit), per-cycle and top-level summary fields, the figures it wrote into
``ctx.out_dir``, the input files (hashed into the provenance) and its parameters —
or :meth:`StageOutput.skip` with one line saying why it did nothing. The stages are
the package :mod:`sulcus_lab.pipeline.stages`; the orchestrator that runs them is
:mod:`sulcus_lab.pipeline.process`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.config import Experiment
from analysis.events import EventSearch
from analysis.folder import Inventory
from analysis.forcelog import ForceLog
from analysis.steps import StepDetection
from sulcus_lab.io.hdf5 import Quantity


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


#: Column-name suffix -> unit, tried in this order (``_mm_s`` before ``_s``).
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_mm2", "mm^2"),
    ("_mm_s", "mm/s"),
    ("_s", "s"),
    ("_N", "N"),
    ("_mm", "mm"),
    ("_px", "px"),
)


def units_of(
    df: pd.DataFrame, extra: Mapping[str, str] | None = None
) -> dict[str, str]:
    """The unit of each column of ``df`` from its name's suffix
    (:data:`UNIT_SUFFIXES`; ``"1"`` for none), ``extra`` overriding."""
    units: dict[str, str] = {}
    for c in map(str, df.columns):
        units[c] = next((u for s, u in UNIT_SUFFIXES if c.endswith(s)), "1")
    units.update(extra or {})
    return units
