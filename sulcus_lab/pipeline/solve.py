"""A mechanics scene solved into a folder (``sulcus-lab solve biot|halfspace``):
``OUT/states.h5`` (the scene's arrays with units, one group per run of a ladder) and
``OUT/summary.json`` (its headline numbers, the last run's, with the ladder), both
atomically and with provenance. The strip family runs as a sweep instead
(:mod:`sulcus_lab.jobs.strip_sweep`)."""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path
from typing import Any

from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.hdf5 import Quantity, write_h5
from sulcus_lab.io.provenance import provenance
from sulcus_lab.progress import progress_bar


def _to_tree(arrays: Any) -> Any:
    """Scene ``arrays()`` output (nested dicts of (value, units) tuples) → h5io tree."""
    if isinstance(arrays, dict):
        return {k: _to_tree(v) for k, v in arrays.items()}
    if isinstance(arrays, tuple) and len(arrays) == 2 and isinstance(arrays[1], str):
        return Quantity(arrays[0], arrays[1])
    return arrays


def solve_scene(
    scene: str, runs: list[dict[str, Any]], out: Path, progress: bool = True
) -> dict[str, Any]:
    """Run ``solver.scenes.<scene>.solve(**params)`` for each of ``runs`` and write
    ``states.h5`` and ``summary.json`` into ``out``; returns the summary."""
    module = importlib.import_module(f"solver.scenes.{scene}")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    for k, params in enumerate(runs):
        label = f"solve {scene}" + (f" ({k + 1}/{len(runs)})" if len(runs) > 1 else "")
        with progress_bar(label, enabled=progress) as bar:
            results.append(module.solve(**params, progress=bar))
    wall = time.perf_counter() - t0
    summaries = [dict(r.summary()) for r in results]
    summary = dict(summaries[-1])
    if len(summaries) > 1:
        summary["ladder"] = summaries
    summary.setdefault("wall_time_s", wall)
    summary["scene"] = scene
    prov = provenance(parameters={"scene": scene, "runs": runs})
    tree = {f"run_{k}": _to_tree(r.arrays()) for k, r in enumerate(results)}
    write_h5(out / "states.h5", tree if len(results) > 1 else tree["run_0"], prov)
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1, default=float)
    return summary
