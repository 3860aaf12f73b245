"""``sulcus-lab solve beam``: the compressed free beam's bifurcation diagram
(issue 16; :func:`solver.scenes.beam.solve`), the beam's entry of the scene
registry (:mod:`sulcus_lab.cli.scenes`: :func:`params`, :func:`run`).

Writes, each atomically: ``OUT/branches.h5`` (the beam's own record,
:mod:`sulcus_lab.io.beam_branches`, format "sulcus-lab beam branches 2": groups
``straight`` and ``buckled`` with the fields of
:class:`solver.scenes.beam.record.BeamPoint`: ``sway``, ``end_force``,
``inner_strain``, ...; lengths in the beam's thickness H, forces in mu0 H),
``OUT/summary.json`` (thresholds, branch switching, sulcus nucleation and its order
against buckling, provenance) and the figures of :mod:`sulcus_lab.figures.beam`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.io.provenance import provenance
from sulcus_lab.progress import progress_bar


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the beam scene (``--aspect``; ``--B`` is shared with the strip)."""
    parser.add_argument(
        "--aspect",
        type=float,
        default=None,
        help="beam: aspect ratio L/H in [1, 20] (default 4)",
    )


def _arrays(branch) -> dict[str, np.ndarray]:
    return {k: branch.col(k) for k in ("strain", "end_force", "inner_strain", "index")}


def params(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Keyword arguments of :func:`solver.scenes.beam.solve` (one run)."""
    from solver.scenes.beam import ASPECT_DEFAULT, B_DEFAULT
    from solver.scenes.beam.problem import ASPECT_RANGE

    aspect = ASPECT_DEFAULT if args.aspect is None else float(args.aspect)
    lo, hi = ASPECT_RANGE
    if not lo <= aspect <= hi:
        raise PipelineInputError(
            f"--aspect {args.aspect}: expected L/H in [{lo:g}, {hi:g}]"
        )
    Bs = args.B or [B_DEFAULT]
    if len(Bs) != 1 or not Bs[0] > 0:
        raise PipelineInputError(f"--B {Bs}: the beam takes one B > 0, e.g. 1e-4")
    opts: dict[str, Any] = {"aspect": aspect, "B": Bs[0], "quick": bool(args.quick)}
    if args.max_steps is not None:
        opts["max_steps"] = int(args.max_steps)
    if args.max_wall_s is not None:
        opts["max_wall_s"] = float(args.max_wall_s)
    if args.element:
        opts["element"] = args.element
    return [opts]


def run(args: argparse.Namespace, runs: list[dict[str, Any]]) -> int:
    """Solve the beam (``runs[0]``, from :func:`params`) and write ``args.out``
    (the module docstring)."""
    from solver.errors import SolverInputError
    from solver.scenes import beam
    from sulcus_lab.io.beam_branches import write_beam_branches

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with progress_bar("solve beam", enabled=not args.no_progress) as bar:
        try:
            d = beam.solve(**runs[0], progress=bar)
        except SolverInputError as exc:
            raise PipelineInputError(str(exc)) from exc
    summary = d.summary()
    prov = provenance(parameters={"scene": "beam", **d.parameters})
    write_beam_branches(out / "branches.h5", [d.straight, d.buckled], prov)
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1,
                  default=float)  # fmt: skip
    _figures(out, d, summary)
    print(json.dumps({k: summary[k] for k in ("aspect", "B", "buckling_strain",
                                               "nucleation", "sulcus_order",
                                               "buckled_status", "buckled_message")},
                     indent=1, default=float))  # fmt: skip
    return 0


def _figures(out: Path, d, summary: dict[str, Any]) -> None:
    """The figures of :mod:`sulcus_lab.figures.beam` for the diagram ``d``."""
    from solver.scenes.beam import dispersion as dsp
    from solver.scenes.beam.problem import state_fields
    from sulcus_lab.figures import beam as figures_beam

    figures_beam.diagram(out / "beam_diagram.png", summary, _arrays(d.straight),
                         _arrays(d.buckled))  # fmt: skip
    figures_beam.spectrum(
        out / "beam_spectrum.png", d.aspect, [t["strain"] for t in d.thresholds],
        lambda a, n: dsp.critical_strain(n * np.pi / a, "flexural"),
    )  # fmt: skip
    pts = d.buckled.points
    picks = sorted({0, len(pts) // 2, len(pts) - 1}
                   | ({summary["nucleation"]["point_index"]}
                      if summary["nucleation"] else set()))  # fmt: skip
    picks = [i for i in picks if 0 <= i < len(d.states)]
    fields = [state_fields(d.problem, *d.states[i]) for i in picks]
    titles = [f"Δ/L = {pts[i].strain:.4f}, inner strain "
              f"{pts[i].inner_strain:.3f}, index {pts[i].index}"
              for i in picks]  # fmt: skip
    figures_beam.states(out / "beam_states.png", fields, titles)
