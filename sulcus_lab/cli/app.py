"""The ``sulcus-lab`` command line.

Subcommands live in :mod:`sulcus_lab.cli.commands`, one module each, imported lazily.
The conventions every subcommand follows:

- ``-q``/``-v`` (before or after the subcommand) set how much goes to stderr through
  the ``sulcus_lab`` logger; results go to stdout.
- ``--help`` shows every option's help with its default and an example (``EXAMPLES``).
- Progress bars are drawn only when stderr is a terminal.
- Bad input (any of the packages' input-error types, or a file that cannot be read)
  is printed as one line and the process exits with status 2, without a traceback.
- Numbers out of their range are usage errors at parse time (status 2, the valid
  range in the message): ``type=`` checks of :mod:`sulcus_lab.cli.options`, and a
  subcommand's optional ``check_arguments(args) -> str | None`` for ranges that
  depend on another argument (run right after parsing, before anything else). A
  usage error is one line too (``sulcus-lab solve: error: argument --B: 'inf':
  expected B in [0, 0.01) (see sulcus-lab solve --help)``).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import importlib.util
import sys
from collections.abc import Callable, Sequence

from sulcus_lab.version import __version__

# (subcommand, module in sulcus_lab.cli.commands, one-line help)
COMMANDS: tuple[tuple[str, str, str], ...] = (
    (
        "demo",
        "demo",
        "run the whole pipeline on the bundled sample, write a report",
    ),
    ("validate", "validate", "check an experiment folder and report every problem"),
    ("process", "process", "analyse an experiment folder into DIR/processed/"),
    ("solve", "solve", "solve a scene (biot, halfspace, strip, beam, dynamics)"),
    ("figures", "figures", "draw the bifurcation figures of a solve output folder"),
    ("trace", "trace", "ray-trace shapes with a laser profile into caustic rasters"),
    ("compare", "compare", "compare simulated and measured caustics and forces"),
    ("plan", "plan", "predicted caustic against the camera field; screen distance"),
    ("fit-force", "fit_force", "fit a model force curve to a measured force log"),
    ("synth", "synth", "write a synthetic experiment folder from a simulation"),
    ("report", "report", "write report.html of processed folders (and a batch index)"),
    ("bench", "bench", "run the speed-vs-accuracy benchmarks and draw the charts"),
)

#: Example command lines shown at the end of each subcommand's ``--help``.
EXAMPLES: dict[str, tuple[str, ...]] = {
    "demo": ("sulcus-lab demo --quick --out demo-out",),
    "validate": ("sulcus-lab validate experiments/sample-a",),
    "process": (
        "sulcus-lab process experiments/sample-a",
        "sulcus-lab -q process experiments/run-* -j 2",
    ),
    "solve": (
        "sulcus-lab solve strip --B 1e-7 --quick --ds-max 0.1 --out strip-out",
        "sulcus-lab solve biot --refine 1 --refine 2 --out biot-out",
        "sulcus-lab solve dynamics --B 1e-9 --quick --out dyn-out",
    ),
    "figures": ("sulcus-lab figures strip-out",),
    "trace": (
        "sulcus-lab trace --geometry strip-out/branches.h5 --length-mm 36 "
        "--profile experiments/sample-a/laser_profile.csv --screen-distance-mm 150 "
        "--out trace-out",
    ),
    "compare": (
        "sulcus-lab compare experiments/sample-a --sim strip-out/branches.h5",
        "sulcus-lab compare experiments/sample-a --dynamics dyn-out/traj.h5",
    ),
    "plan": ("sulcus-lab plan experiments/sample-b --sim strip-out/branches.h5",),
    "fit-force": (
        "sulcus-lab fit-force experiments/sample-a --model strip-out/branches.h5",
        "sulcus-lab fit-force experiments/sample-a --model curve.csv --errors absolute",
    ),
    "report": (
        "sulcus-lab report experiments/sample-a",
        "sulcus-lab report experiments --index experiments/index.html",
    ),
    "synth": (
        "sulcus-lab synth --out twin --seed 3 --randomize --quick",
        "sulcus-lab synth --sim strip-out/branches.h5 --out twins --count 8 -j 2",
    ),
    "bench": ("sulcus-lab bench --quick optics",),
}


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (the error and where the
    help is), exit status 2, like every other bad input."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class HelpFormatter(
    argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter
):
    """Help with each option's default (unless its help already states one, or the
    default is unset or a flag's False) and the epilog's examples kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is argparse.SUPPRESS
            or isinstance(default, bool)
            or not (action.option_strings or action.nargs in ("?", "*"))
        ):
            return text
        return text + " (default: %(default)s)"


def _input_error_types() -> tuple[type[BaseException], ...]:
    from analysis.errors import ExperimentError
    from optics.errors import OpticsInputError
    from solver.errors import SolverInputError
    from sulcus_lab.errors import PipelineInputError

    return (ExperimentError, OpticsInputError, SolverInputError, PipelineInputError)


def _available() -> list[tuple[str, str, str]]:
    out = []
    for name, mod, help_ in COMMANDS:
        if importlib.util.find_spec(f"sulcus_lab.cli.commands.{mod}") is not None:
            out.append((name, mod, help_))
    return out


def _add_log_options(parser: argparse.ArgumentParser, *, top: bool) -> None:
    """``-v``/``-q``; on a subcommand they default to unset so that the ones given
    before the subcommand still count."""
    default = 0 if top else argparse.SUPPRESS
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=default,
        help="more detail on stderr (debug lines, stage timings); repeatable",
    )
    parser.add_argument(
        "-q",
        "--quiet",
        action="count",
        default=default,
        help="only warnings and errors on stderr",
    )


def epilog(name: str) -> str:
    """The ``--help`` epilog of a subcommand: its example command lines."""
    lines = EXAMPLES.get(name, ())
    return "examples:\n" + "\n".join(f"  {line}" for line in lines) if lines else ""


def build_parser() -> argparse.ArgumentParser:
    """The ``sulcus-lab`` parser with every available subcommand."""
    parser = Parser(
        prog="sulcus-lab",
        description="Sulcification in bent elastomer slabs: simulate, trace, measure, "
        "compare.",
        epilog="examples:\n  sulcus-lab demo --quick\n  sulcus-lab process --help",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=__version__)
    _add_log_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod, help_ in _available():
        p = sub.add_parser(
            name,
            help=help_,
            description=help_,
            epilog=epilog(name),
            formatter_class=HelpFormatter,
        )
        _add_log_options(p, top=False)
        module = importlib.import_module(f"sulcus_lab.cli.commands.{mod}")
        module.add_arguments(p)
        check = getattr(module, "check_arguments", None)
        p.set_defaults(
            _run=module.run,
            _check=None if check is None else functools.partial(_check_with, p, check),
        )
    return parser


def _check_with(
    parser: argparse.ArgumentParser,
    check: Callable[[argparse.Namespace], str | None],
    args: argparse.Namespace,
) -> None:
    """A subcommand's ``check_arguments``: its message is a usage error (exit 2)."""
    message = check(args)
    if message is not None:
        parser.error(message)


def os_error_line(exc: OSError) -> str:
    """One line for a file that cannot be read or written: the file and why."""
    why = exc.strerror or str(exc)
    return f"{exc.filename}: {why}" if exc.filename else why


def _setup(args: argparse.Namespace, argv: Sequence[str]) -> None:
    """Logging level, the recorded command line, and no bars off a terminal."""
    from sulcus_lab.io.provenance import set_command_line
    from sulcus_lab.log import configure, level_for
    from sulcus_lab.progress import bars_wanted

    configure(level_for(args.verbose, args.quiet))
    set_command_line(argv)
    if hasattr(args, "no_progress") and not bars_wanted():
        args.no_progress = True


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``sulcus-lab`` with ``argv`` (default: the process's arguments)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        check = vars(args).pop("_check", None)
        if check is not None:
            check(args)
    except SystemExit as exc:
        if exc.code == 2:
            return 2  # a usage error, printed as one line
        raise  # --help, --version
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    _setup(args, argv)
    try:
        return int(args._run(args) or 0)
    except _input_error_types() as exc:
        print(f"sulcus-lab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file that cannot be read or written
        line = os_error_line(exc)
        print(f"sulcus-lab {args.command}: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sulcus-lab {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
