"""The scene registry of ``sulcus-lab solve SCENE``: one :class:`Scene` per scene.

An entry names the scene, says in one line what it computes, and gives two
functions: ``params(args)``, the keyword arguments of the scene's ``solve`` (one
dict per run of a ladder; options that are not the scene's raise a one-line
:class:`~sulcus_lab.errors.PipelineInputError`), and ``run(args, runs)``, which
solves and writes ``args.out`` and returns the exit status; ``add_arguments``
declares the scene's own options, if it has any. ``module`` is the
:mod:`solver.scenes` module whose ``solve(**params, progress=None)`` returns a
result with ``summary()`` and ``arrays()`` (the scene contract); None for
``dynamics``, a run of the strip's gradient flow rather than a scene.

Scenes whose results are their ``arrays()`` use :func:`run_states`
(``OUT/states.h5`` + ``OUT/summary.json``, :mod:`sulcus_lab.pipeline.solve`); the
strip runs as a sweep of diagrams (:mod:`sulcus_lab.cli.strip_scene`), the beam
writes its branches and figures (:mod:`sulcus_lab.pipeline.beam`).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sulcus_lab.cli import strip_scene
from sulcus_lab.cli.commands import dynamics as dynamics_command
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.pipeline import beam as beam_pipeline

Params = Callable[[argparse.Namespace], list[dict[str, Any]]]
Run = Callable[[argparse.Namespace, list[dict[str, Any]]], int]
AddArguments = Callable[[argparse.ArgumentParser], None]


@dataclass(frozen=True)
class Scene:
    """One entry of the registry (module docstring)."""

    name: str
    help: str
    params: Params
    run: Run
    module: str | None
    #: the scene's own options of ``sulcus-lab solve`` (None: only the shared ones)
    add_arguments: AddArguments | None = None


def run_states(args: argparse.Namespace, runs: list[dict[str, Any]]) -> int:
    """Solve each run and write ``OUT/states.h5`` and ``OUT/summary.json``."""
    from sulcus_lab.pipeline.solve import solve_scene

    args.out.mkdir(parents=True, exist_ok=True)
    summary = solve_scene(args.scene, runs, args.out, progress=not args.no_progress)
    print(json.dumps(summary, indent=1, default=float))
    return 0


def _biot_params(args: argparse.Namespace) -> list[dict[str, Any]]:
    strip_scene.check_sweep_options(args)
    common = strip_scene.common_params(args)
    levels = args.refine or [1 if args.quick else 3]
    return [{**common, "refine": r} for r in levels]


def _halfspace_params(args: argparse.Namespace) -> list[dict[str, Any]]:
    strip_scene.check_sweep_options(args)
    common = strip_scene.common_params(args)
    if args.refine:
        raise PipelineInputError(
            "--refine is not used by the halfspace scene: it runs its own "
            "ladder of block sizes and meshes (use --quick for a coarse one)"
        )
    if args.quick:
        from solver.scenes.halfspace import QUICK

        common.update(QUICK)
    return [common]


def _dynamics_run(args: argparse.Namespace, runs: list[dict[str, Any]]) -> int:
    from sulcus_lab.compare.mapping import strip_scene_of

    return dynamics_command.run(args, strip_scene_of)


SCENES: dict[str, Scene] = {
    s.name: s
    for s in (
        Scene("biot", "linearized spectrum of a compressed block: the critical "
              "stretch", _biot_params, run_states, "solver.scenes.biot"),
        Scene("halfspace", "zero-energy crease strain of the scale-free auxiliary "
              "problem", _halfspace_params, run_states, "solver.scenes.halfspace"),
        Scene("strip", "the bent strip's bifurcation diagrams, one per skin "
              "stiffness B", strip_scene.params, strip_scene.run,
              "solver.scenes.strip"),
        Scene("beam", "the compressed free beam (--aspect, one --B): buckling "
              "against the sulcus", beam_pipeline.params, beam_pipeline.run,
              "solver.scenes.beam", beam_pipeline.add_arguments),
        Scene("dynamics", "the strip's gradient flow past the loading fold and the "
              "unloading corner", lambda args: [], _dynamics_run, None,
              dynamics_command.add_arguments),
    )
}  # fmt: skip


def scene(name: str) -> Scene:
    """The registry entry of ``name``; a one-line error for an unknown scene."""
    try:
        return SCENES[name]
    except KeyError:
        raise PipelineInputError(
            f"scene {name!r}: unknown; expected one of {', '.join(SCENES)}"
        ) from None
