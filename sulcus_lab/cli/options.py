"""Options shared by several subcommands (not a subcommand itself)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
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
