"""``sulcus-lab solve dynamics``: the options and the run (leaf module; registered by
:mod:`sulcus_lab.cli.commands.solve`, the work is :mod:`sulcus_lab.pipeline.dynamics`).

Writes into ``--out``: ``traj.h5``
(:func:`sulcus_lab.io.trajectory.write_trajectory`),
``summary.json`` (the √t verdict with β_Λ = 1/(2 − d ln Λ/d ln l), Λ = d(l²)/dt, its
median and spread on the window 15 l_r ≤ l ≤ 0.1 l_f and the window in decades, the
(t − t0)^β fit on the same window beside it, c_eff and the friction, the contact
switching, the transient, the collapse spread, the energy checks, the endpoints),
``growth.png`` (l(t) log–log with the √t line and the energy budget),
``collapse.png`` (the rescaled profiles) and, for the unloading flow,
``shrink.png`` (the vanishing sulcus' depth above the smooth state); each atomically.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sulcus_lab.cli.options import count, number, positive
from sulcus_lab.errors import PipelineInputError

STARTS = {
    "loading": ("loading",),
    "unloading": ("unloading",),
    "both": ("loading", "unloading"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The dynamics scene's own options on the ``solve`` parser."""
    g = parser.add_argument_group("dynamics (the gradient flow of the strip)")
    g.add_argument(
        "--start",
        choices=tuple(STARTS),
        default="both",
        help="dynamics: flow past the loading fold, past the unloading corner, or both",
    )
    g.add_argument(
        "--branches",
        type=Path,
        default=None,
        metavar="FILE",
        help="dynamics: start from this branches.h5 of `solve strip` (its restart "
        "states; --B picks the branch) instead of tracing the S-curve first",
    )
    g.add_argument(
        "--d-delta",
        type=positive("a distance (L_s)"),
        default=2e-3,
        help="dynamics: how far past the fold / corner the plates are held (L_s)",
    )
    g.add_argument(
        "--dt0",
        type=positive("a time step"),
        default=1e-6,
        help="dynamics: first time step (η L_s²/μ0)",
    )
    g.add_argument(
        "--rate-tol",
        type=number(0, 1, lo_open=True, hi_open=True),
        default=0.1,
        help="dynamics: relative velocity change per step the step control allows",
    )
    g.add_argument(
        "--v-stop",
        type=positive(),
        default=1e-7,
        help="dynamics: the flow ends when the velocity |v|_M falls below this "
        "(an equilibrium)",
    )
    g.add_argument(
        "--n-states",
        type=count(2),
        default=40,
        help="dynamics: about this many states stored per flow in traj.h5",
    )


def _check(args: argparse.Namespace) -> None:
    for opt, val in (
        ("--max-wall-s", args.max_wall_s),
        ("--max-steps", args.max_steps),
        ("--force", args.force or None),
        ("--no-restart", args.no_restart or None),
        ("--jobs", args.jobs),
        ("--scheduler", args.scheduler),
        ("--cluster", args.cluster),
        ("--refine", args.refine),
        ("--ds-max", args.ds_max),
        ("--element", args.element),
    ):
        if val is not None:
            raise PipelineInputError(f"{opt} is not used by the dynamics scene")
    if args.B and len(args.B) > 1:
        raise PipelineInputError(f"--B {args.B}: the dynamics scene takes one B")
    if args.B and not (0 < args.B[0] < 1e-2):
        raise PipelineInputError(f"--B {args.B[0]!r}: expected a B in (0, 1e-2)")
    if not args.d_delta > 0:
        raise PipelineInputError(f"--d-delta {args.d_delta!r}: expected > 0")
    if not args.dt0 > 0:
        raise PipelineInputError(f"--dt0 {args.dt0!r}: expected a time step > 0")
    if not 0 < args.rate_tol < 1:
        raise PipelineInputError(f"--rate-tol {args.rate_tol!r}: expected in (0, 1)")
    if not args.v_stop > 0:
        raise PipelineInputError(f"--v-stop {args.v_stop!r}: expected > 0")
    if args.n_states < 2:
        raise PipelineInputError(f"--n-states {args.n_states}: expected >= 2")


def _stored_branch(path: Path, B: float | None) -> tuple[Any, list]:
    from sulcus_lab.compare.diagram import pick_branch
    from sulcus_lab.io.branches import read_branches

    br = pick_branch(read_branches(path), B, str(path))
    restart = getattr(br, "restart", None)
    if restart is None:
        raise PipelineInputError(
            f"{path}: branch B = {br.B:g} has no restart states (written with "
            "--no-restart); solve it again without that option"
        )
    return restart, list(getattr(br, "events", []))


def run(
    args: argparse.Namespace,
    slab_of: Callable[[Path, list[float] | None], tuple[list[float], float]],
) -> int:
    """``solve dynamics`` (module docstring); ``slab_of`` reads (B, W) of a lab
    folder (``--experiment``)."""
    from sulcus_lab.io.atomic import atomic_file
    from sulcus_lab.io.provenance import provenance
    from sulcus_lab.io.trajectory import write_trajectory
    from sulcus_lab.pipeline.dynamics import solve_dynamics, summary_of
    from sulcus_lab.progress import progress_bar

    _check(args)
    B = args.B[0] if args.B else None
    W = None
    if args.experiment is not None:
        Bs, W = slab_of(args.experiment, args.B)
        B = Bs[0]
    restart = events = None
    inputs: list[Path] = []
    if args.branches is not None:
        restart, events = _stored_branch(args.branches, B)
        inputs.append(args.branches)
        B = restart.params.B
    B = 1e-7 if B is None else B
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with progress_bar("solve dynamics", enabled=not args.no_progress) as bar:
        run_ = solve_dynamics(
            B,
            W=W,
            quick=bool(args.quick),
            kinds=STARTS[args.start],
            d_delta=args.d_delta,
            dt0=args.dt0,
            rate_tol=args.rate_tol,
            v_stop=args.v_stop,
            n_states=args.n_states,
            restart=restart,
            events=events,
            progress=bar,
        )
    params: dict[str, Any] = {
        "scene": "dynamics",
        "B": run_.B,
        "W": run_.W,
        "quick": bool(args.quick),
        "start": args.start,
        "d_delta": args.d_delta,
        "dt0": args.dt0,
        "rate_tol": args.rate_tol,
        "v_stop": args.v_stop,
        "n_states": args.n_states,
    }
    prov = provenance(parameters=params, inputs=inputs)
    write_trajectory(out / "traj.h5", run_, prov)
    figures = _draw(out, run_, args.d_delta)
    summary = summary_of(run_)
    summary["figures"] = [str(p) for p in figures]
    with atomic_file(out / "summary.json") as fh:
        json.dump({"summary": summary, "provenance": prov}, fh, indent=1)
    print(json.dumps(summary, indent=1))
    print(f"wrote {out / 'traj.h5'}")
    return 0


def _draw(out: Path, run_: Any, d_delta: float) -> list[Path]:
    """``growth.png`` and ``collapse.png`` of the loading flow, ``shrink.png`` of the
    unloading flow (those the run has)."""
    from sulcus_lab.figures.dynamics import (  # matplotlib only when drawing
        plot_collapse,
        plot_growth,
        plot_shrink,
    )

    figures: list[Path] = []
    title = f"B = {run_.B:.0e}, Δ = Δ_fold − {d_delta:g}"
    if "loading" in run_.flows:
        fl, an = run_.flows["loading"], run_.analyses["loading"]
        r = fl.flow
        size = fl.size.get("l", fl.size["depth"])
        diss = np.r_[0.0, np.cumsum(r.column("dissipation"))]
        figures += plot_growth(
            out / "growth.png", fl.times, size, r.energies, diss,
            an["fits"]["depth"], fl.l_r, title,
        )  # fmt: skip
        c = an["collapse"]
        idx = np.asarray(c["steps"], dtype=int)
        figures += plot_collapse(
            out / "collapse.png", c["xi"], c["v"], fl.profile_X1, fl.profiles[idx],
            fl.profile_s, size[idx],
            {"scaled": c["spread_scaled"], "unscaled": c["spread_unscaled"]}, title,
        )  # fmt: skip
    if "unloading" in run_.flows:
        fl = run_.flows["unloading"]
        figures += plot_shrink(
            out / "shrink.png", fl.times, fl.reference["h"] - fl.size["h"],
            fl.measures["n_active_self"],
            f"B = {run_.B:.0e}, Δ = Δ_corner + {d_delta:g}",
        )  # fmt: skip
    return figures
