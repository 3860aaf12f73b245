"""The ``sulcus-lab`` command line.

Subcommands live in :mod:`sulcus_lab.commands`, one module each, imported lazily. Bad
input (any of the packages' input-error types) is printed as one message and the process
exits with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from sulcus_lab import __version__

# (subcommand, module in sulcus_lab.commands, one-line help)
COMMANDS: tuple[tuple[str, str, str], ...] = (
    (
        "demo",
        "demo",
        "run the whole pipeline on the bundled sample, write a report",
    ),
    ("validate", "validate", "check an experiment folder and report every problem"),
    ("process", "process", "analyse an experiment folder into DIR/processed/"),
    ("solve", "solve", "solve a mechanics scene (biot, halfspace, strip)"),
    ("figures", "figures", "draw the bifurcation figures of a solve output folder"),
    ("trace", "trace", "ray-trace shapes with a laser profile into caustic rasters"),
    ("compare", "compare", "compare simulated and measured caustics and forces"),
    ("fit-force", "fit_force", "fit a model force curve to a measured force log"),
    ("synth", "synth", "write a synthetic experiment folder from a simulation"),
    ("bench", "bench", "run the speed-vs-accuracy benchmarks and draw the charts"),
)


def _input_error_types() -> tuple[type[BaseException], ...]:
    from analysis.errors import ExperimentError
    from optics.errors import OpticsInputError
    from solver.errors import SolverInputError
    from sulcus_lab.errors import PipelineInputError

    return (ExperimentError, OpticsInputError, SolverInputError, PipelineInputError)


def _available() -> list[tuple[str, str, str]]:
    out = []
    for name, mod, help_ in COMMANDS:
        if importlib.util.find_spec(f"sulcus_lab.commands.{mod}") is not None:
            out.append((name, mod, help_))
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sulcus-lab",
        description="Sulcification in bent elastomer slabs: simulate, trace, measure, "
        "compare.",
    )
    parser.add_argument("--version", action="version", version=__version__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod, help_ in _available():
        p = sub.add_parser(name, help=help_, description=help_)
        module = importlib.import_module(f"sulcus_lab.commands.{mod}")
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except _input_error_types() as exc:
        print(f"sulcus-lab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sulcus-lab {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
