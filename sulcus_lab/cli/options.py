"""Options shared by several subcommands (not a subcommand itself), and the
argparse ``type=`` checks of numeric ranges (:func:`number`): a value out of range is
a usage error at parse time (exit status 2, the valid range in the message)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any

from sulcus_lab.log import logger


class DeprecatedAlias(argparse.Action):
    """A hidden old spelling of an option: stores into the new option's ``dest`` and
    logs a warning that names the new spelling."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any):
        self.new = kwargs.pop("new")
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        logger("cli").warning(
            "%s is deprecated: use %s (it does the same)", option_string, self.new
        )
        setattr(namespace, self.dest, values)


def add_out_option(parser: argparse.ArgumentParser, help_: str) -> None:
    """``--out DIR`` (default None: the command's own place, said in ``help_``), with
    the old ``--out-dir`` as a hidden deprecated alias."""
    from pathlib import Path

    parser.add_argument("--out", type=Path, default=None, help=help_)
    parser.add_argument(
        "--out-dir", dest="out", type=Path, action=DeprecatedAlias, new="--out"
    )


def _interval(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    a = "-inf" if lo is None else f"{lo:g}"
    b = "inf" if hi is None else f"{hi:g}"
    return f"{left}{a}, {b}{right}"


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    integer: bool = False,
    what: str | None = None,
) -> Callable[[str], float | int]:
    """An argparse ``type=`` that reads a finite number (an integer with
    ``integer``) in the interval from ``lo`` to ``hi`` (closed unless ``lo_open`` /
    ``hi_open``; None: unbounded). Anything else is a usage error at parse time
    (exit status 2) naming the value and the valid range, e.g. ``argument --B:
    'inf': expected B in (0, 0.01)``."""
    kind = "an integer" if integer else "a number"
    label = what or kind
    if lo is None and hi is None:
        expected = f"{label} (finite)"
    elif hi is None:
        expected = f"{label} {'>' if lo_open else '>='} {lo:g}"
    elif lo is None:
        expected = f"{label} {'<' if hi_open else '<='} {hi:g}"
    else:
        expected = f"{label} in {_interval(lo, hi, lo_open, hi_open)}"

    def convert(text: str) -> float | int:
        try:
            value: float | int = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        inside = math.isfinite(value) and not (
            (lo is not None and (value < lo or (lo_open and value == lo)))
            or (hi is not None and (value > hi or (hi_open and value == hi)))
        )
        if not inside:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
        return value

    convert.__name__ = "integer" if integer else "number"  # argparse's fallback name
    return convert


def positive(what: str | None = None) -> Callable[[str], float | int]:
    """A finite number > 0."""
    return number(0.0, None, lo_open=True, what=what)


def count(lo: int = 1, what: str | None = None) -> Callable[[str], float | int]:
    """An integer >= ``lo``."""
    return number(lo, None, integer=True, what=what)


#: Skin stiffness B of every scene but the strip: (0, 1e-2).
B_MAX = 1e-2
skin_B = number(0.0, B_MAX, lo_open=True, hi_open=True, what="B")
#: The strip scene also takes B = 0 (skinless): [0, 1e-2).
strip_B = number(0.0, B_MAX, hi_open=True, what="B")
