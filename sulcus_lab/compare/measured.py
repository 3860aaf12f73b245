"""The measured force of an experiment folder: the equilibrated force of every
plate dwell and the sulcification events (:class:`MeasuredForce`).

It has one producer, the force stage of ``process`` (:mod:`analysis.curves`,
:mod:`analysis.events` through :func:`sulcus_lab.pipeline.process.prepare`), and two
ways in: the tables ``process`` stored in ``processed/results.h5``
(:func:`measured_force_from_results`, what ``compare`` fits) or the same analysis run
in memory on a folder that was not processed (:func:`measured_force`, what
``fit-force`` fits).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sulcus_lab.errors import PipelineInputError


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


def measured_force(exp_dir: str | os.PathLike[str]) -> MeasuredForce:
    """The force-log analysis of an unprocessed folder, run in memory by the code of
    ``process`` (:func:`sulcus_lab.pipeline.process.prepare`; nothing is written):
    plate steps, sulcification events and the equilibrated force of every dwell."""
    from analysis.config import load_experiment
    from analysis.folder import inventory
    from sulcus_lab.pipeline.process import prepare

    root = Path(exp_dir)
    exp = load_experiment(root)
    inv = inventory(root, exp)
    ctx = prepare(root, exp, inv, root / "processed", progress=False)
    if ctx.curve is None or ctx.events is None:
        raise PipelineInputError(
            f"{root}: no force log to fit (expected force.csv or force.csv.gz)"
        )
    return MeasuredForce(ctx.curve, ctx.events)


def measured_loading_curve(
    exp_dir: str | os.PathLike[str],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured compression branch of a folder: ``(gap_mm, force_N, std_N)`` (see
    :meth:`MeasuredForce.compression_branch`)."""
    gap, force, std = measured_force(exp_dir).compression_branch()
    if gap.size == 0:
        raise PipelineInputError(
            f"{exp_dir}: the force log has no equilibrated loading step before a "
            "sulcification."
        )
    return gap, force, std


def measured_force_from_results(results: dict[str, Any]) -> MeasuredForce:
    """The force-gap table and events that ``process`` stored in ``results.h5``."""
    try:
        force = results["force"]
        tables = [
            pd.DataFrame({k: v for k, v in force[name].items() if k != "attrs"})
            for name in ("force_gap", "events")
        ]
    except KeyError as exc:
        raise PipelineInputError(
            f"processed/results.h5 has no force/{exc.args[0]} table: the folder "
            "needs a force log"
        ) from exc
    for t in tables:
        if "branch" in t:
            t["branch"] = t["branch"].astype(str)
    return MeasuredForce(*tables)
